"""Make the README's picture with photolattice itself: python docs/make_readme_figure.py"""

import json
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from bench.scenes import square_packing_scene  # noqa: E402
from photolattice.render import render_scene, scene_from_dict  # noqa: E402


def main(out=REPO / "docs" / "images" / "render_fixtures.png"):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = []
    for name, title in (("diametral", "diametral compression, 500 N"),
                        ("four_forces", "four forces with tangential parts"),
                        ("chain3", "chain of three disks, 300 N, dark field")):
        spec = json.loads((REPO / "fixtures" / "scenes" / f"{name}.json").read_text())
        options = {"field": "dark", "rim_px": 2.0} if name == "chain3" else {}
        panels.append((render_scene(scene_from_dict(spec), supersample=2, **options), title))
    rng = np.random.default_rng(4)
    packing = square_packing_scene(4, 5, 60.0, column_loads=rng.uniform(60, 400, 5),
                                   row_loads=rng.uniform(40, 200, 4), field="dark")
    panels.append((render_scene(scene_from_dict(packing), blur_px=0.8, noise=0.02, rim_px=2.0, rng=0,
                                supersample=2),
                   "4 x 5 packing, biaxial load, blur + noise"))
    fig, axes = plt.subplots(1, 4, figsize=(14, 3.8), gridspec_kw={"width_ratios": [1, 1.1, 0.6, 1.2]})
    for ax, (image, title) in zip(axes, panels):
        ax.imshow(image, cmap="gray", vmin=0, vmax=1)
        ax.set_title(title, fontsize=9)
        ax.set_axis_off()
    fig.suptitle("photolattice render: Michell stresses -> circular polariscope (PSM-1, 0.75 in disks)",
                 fontsize=10)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
