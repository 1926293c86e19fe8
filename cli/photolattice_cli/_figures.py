"""PNG bytes of a matplotlib drawing (the Agg backend, so no display is needed)."""

import io


def figure_png(draw, *, figsize=(8, 6.5), dpi=110, ncols=1, width_ratios=None):
    """Call ``draw(ax)`` (``draw(axes)`` for ``ncols`` > 1, their widths in ``width_ratios``)
    on a new figure; its PNG bytes."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    grid = {} if width_ratios is None else {"gridspec_kw": {"width_ratios": list(width_ratios)}}
    fig, ax = plt.subplots(1, ncols, figsize=figsize, dpi=dpi, **grid)
    try:
        draw(ax)
        buffer = io.BytesIO()
        fig.savefig(buffer, format="png", bbox_inches="tight")
    finally:
        plt.close(fig)
    return buffer.getvalue()
