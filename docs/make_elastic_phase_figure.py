"""Draw the README's picture of the shear test's onset: the elastic phase carried and solved whole.

The seed's loose and dense quartz packings under 268 N, sheared through their elastic phase
(`simple_shear`, `elastic_phase` "carried" and "total"): the loose packing's vertical-plane
contact obliquity (Fig. 4.9b), the dense packing's vertical-plane shear stress ratio and its
largest contact force (Figs. 4.20a, 4.14), each against the seed's figures. A marker shows each
test's first mechanism (3.2.2).

Run from the repository root:  python docs/make_elastic_phase_figure.py
"""

import importlib
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))
# First, before NumPy: the command line's floating-point loops (bench/pinned_arithmetic.py), so
# that the dense test takes the path of photolattice simulate and of bench/RESULTS.md.
importlib.import_module("pinned_arithmetic")

import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from photolattice import lattice  # noqa: E402
from readme_figure import save  # noqa: E402  (docs/, beside this script)
from seed_onset import QUARTZ, vertical_plane_obliquity  # noqa: E402  (bench/: the onset's measures)

#: How far each test is sheared (past the carried test's first mechanism) and what is drawn.
STRAINS = {"loose": 4.5e-4, "dense": 5.0e-3}
PHASES = {"carried": ("tab:blue", "carried (default)"), "total": ("tab:red", "solved whole (--elastic-phase total)")}


def run(kind, phase):
    packing = lattice.loose_packing() if kind == "loose" else lattice.dense_packing()
    rows = []
    for step in lattice.simple_shear(packing, QUARTZ, 268.0, STRAINS[kind], elastic_phase=phase):
        if step.phase == "mechanism":
            break       # the elastic phase only: the framework's steps are 100 x longer
        rows.append((step.shear_strain, vertical_plane_obliquity(step.table), step.measures["ratio_vertical"],
                     step.measures["max_contact_N"], step.mechanism))
    strain, obliquity, ratio, largest, mechanism = (np.array(v) for v in zip(*rows))
    return {"strain_pct": 100 * strain, "obliquity": obliquity, "ratio": ratio, "largest": largest,
            "mechanism": mechanism.astype(bool)}


def draw(ax, runs, key, seed_points, ylabel, title, log_x=False):
    for phase, (colour, label) in PHASES.items():
        r = runs[phase]
        x = r["strain_pct"][1:] if log_x else r["strain_pct"]       # no step 0 on a log axis
        y = r[key][1:] if log_x else r[key]
        ax.plot(x, y, color=colour, label=label)
        first = np.flatnonzero(r["mechanism"])
        if first.size:
            k = first[0]
            ax.plot(r["strain_pct"][k], r[key][k], "o", color=colour, markersize=7)
    for i, (x, y, text) in enumerate(seed_points):
        ax.plot(x, y, "k*", markersize=12, label="seed" if i == 0 else None)
        ax.annotate(text, (x, y), textcoords="offset points", xytext=(6, -12), fontsize=8)
    if log_x:
        ax.set_xscale("log")
    ax.set_xlabel("shear strain (%)")
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)


def main():
    runs = {kind: {phase: run(kind, phase) for phase in PHASES} for kind in STRAINS}
    fig, axes = plt.subplots(1, 3, figsize=(17, 4.8), dpi=90)
    draw(axes[0], runs["loose"], "obliquity", [(0.002, np.degrees(np.arctan(0.5)), "26.5 deg at 0.002 %")],
         "median vertical-plane contact obliquity (deg)", "loose: the columns' contacts (Fig. 4.9b)")
    axes[0].axhline(np.degrees(np.arctan(0.5)), color="0.5", linestyle=":", linewidth=1)
    draw(axes[1], runs["dense"], "ratio", [(0.04, 1.35, "1.35 at 0.04 %, first mechanism")],
         "vertical-plane shear stress ratio", "dense: the ratio of Fig. 4.20a", log_x=True)
    draw(axes[2], runs["dense"], "largest", [(0.01, 28.069, "28.1 N"), (0.04, 50.248, "50.2 N")],
         "largest contact force (N)", "dense: the largest force (Fig. 4.14)", log_x=True)
    axes[0].legend(fontsize=8, loc="lower right")
    fig.suptitle("The elastic phase to the first mechanism (o): each increment on the carried bar forces, or "
                 "solved whole so that every disk's truss follows the elastic disk", fontsize=11)
    save(fig, "elastic_phase.png")
    for kind, by_phase in runs.items():
        for phase, r in by_phase.items():
            first = np.flatnonzero(r["mechanism"])
            at = f"{r['strain_pct'][first[0]]:.3g} %" if first.size else "none"
            print(f"{kind} {phase}: {len(r['strain_pct'])} elastic steps, first mechanism {at}, "
                  f"largest force {r['largest'].max():.2f} N, peak vertical-plane ratio {np.nanmax(r['ratio']):.3f}")


if __name__ == "__main__":
    main()
