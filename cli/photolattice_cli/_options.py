"""Option values shared by several commands."""

import numpy as np

from photolattice import InputError
from photolattice.optics import leak_coefficients

from ._errors import UsageFailure


def leak_pair(text, option="--polariscope-leak"):
    """'K1,K2' -> (k1, k2), each |k| < 1, or a UsageFailure that says what was expected."""
    try:
        k1, k2 = (float(part) for part in str(text).split(","))
        return leak_coefficients((k1, k2))
    except (ValueError, InputError):
        raise UsageFailure(f"{option}: expected two numbers K1,K2 (each |k| < 1), got {text!r}") from None


def frame_selection(text, option="--frames"):
    """'START:STOP[:STEP]' (or one frame's number) -> a FrameSelection, or None for no text."""
    from photolattice import io as plio

    if text is None:
        return None
    try:
        return plio.FrameSelection.parse(text)
    except InputError as exc:
        raise UsageFailure(str(exc).replace("--frames", option, 1)) from None


def blur_sigma(text, option="--blur-px"):
    """A camera blur's option: a number of pixels >= 0 or 'auto' -> what analyze_frame's
    ``blur_px`` takes, or a UsageFailure that says what was expected."""
    value = str(text).strip().lower()
    if value == "auto":
        return "auto"
    try:
        sigma = float(value)
    except ValueError:
        sigma = float("nan")
    if not (np.isfinite(sigma) and sigma >= 0):
        raise UsageFailure(f"{option}: expected a number of pixels >= 0 or auto, got {text!r}")
    return sigma
