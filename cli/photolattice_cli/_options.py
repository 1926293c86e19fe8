"""Option values shared by several commands."""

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
