"""Where the README's pictures go: ``docs/images/NAME``, cropped to what is drawn."""

from pathlib import Path

IMAGES = Path(__file__).resolve().parent / "images"


def save(fig, name):
    """Write ``fig`` as ``docs/images/NAME`` and say so."""
    out = IMAGES / name
    fig.savefig(out, bbox_inches="tight")
    print(f"wrote {out}")
