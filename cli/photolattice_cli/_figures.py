"""PNG bytes of a matplotlib drawing (the Agg backend, so no display is needed)."""

import io


def figure_png(draw, *, figsize=(8, 6.5), dpi=110, ncols=1):
    """Call ``draw(ax)`` (``draw(axes)`` for ``ncols`` > 1) on a new figure; its PNG bytes."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, ncols, figsize=figsize, dpi=dpi)
    try:
        draw(ax)
        buffer = io.BytesIO()
        fig.savefig(buffer, format="png", bbox_inches="tight")
    finally:
        plt.close(fig)
    return buffer.getvalue()
