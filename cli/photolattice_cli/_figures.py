"""PNG bytes of a matplotlib drawing (the Agg backend, so no display is needed)."""

import io


def figure_png(draw, *, figsize=(8, 6.5), dpi=110):
    """Call ``draw(ax)`` on a new figure and return it encoded as PNG bytes."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=figsize, dpi=dpi)
    try:
        draw(ax)
        buffer = io.BytesIO()
        fig.savefig(buffer, format="png", bbox_inches="tight")
    finally:
        plt.close(fig)
    return buffer.getvalue()
