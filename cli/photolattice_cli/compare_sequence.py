"""``photolattice compare --sequence``: a filmed shear test against a predicted one, frame by frame."""

import sys
import time

import click
import numpy as np

from photolattice import InputError
from photolattice import io as plio
from photolattice.compare import SEQUENCE_COLUMNS, compare_sequence, figure_html, provenance_html, report_html, table_html

from ._figures import figure_png

#: The sequence table's columns shown in the report (all of them in sequence.csv).
SHOWN = ("frame", "shear_strain", "step", "matched_disks", "matched_contacts", "magnitude_err_median",
         "rank_correlation", "measured_mean_force_N", "predicted_mean_force_N", "measured_backbone_coordination",
         "predicted_backbone_coordination", "measured_fabric_anisotropy", "predicted_fabric_anisotropy",
         "measured_stress_ratio", "predicted_stress_ratio", "error")


def run_sequence(measured_dir, predicted_dir, out_dir, *, start_strain, strain_per_frame, read, summary_of,
                 started):
    """Compare every measured frame with the predicted step at its strain; write the outputs."""
    m_disks = read(measured_dir, "disks.csv", "measured folder")
    m_contacts = read(measured_dir, "contacts.csv", "measured folder")
    p_disks = read(predicted_dir, "disks.csv", "predicted folder")
    p_contacts = read(predicted_dir, "contacts.csv", "predicted folder")
    if "frame" not in m_disks or not len(m_disks["frame"]):
        raise InputError(f"--sequence: measured folder {measured_dir} holds no frames (no frame column); "
                         "analyze the test's frames (a video, a TIFF stack or a folder) first")
    for column in ("step", "shear_strain"):
        if column not in p_contacts:
            raise InputError(f"--sequence: predicted folder {predicted_dir}: contacts.csv has no {column} column; "
                             "give a simulate output")
    frames = np.unique(np.asarray(m_disks["frame"]).astype(np.int64))
    strains = {int(f): start_strain + strain_per_frame * int(f) for f in frames}
    bar = click.progressbar(length=len(frames), label="frames compared", file=sys.stderr)
    with bar:
        table = compare_sequence(m_disks, m_contacts, p_disks, p_contacts, strains,
                                 progress=lambda done, total: bar.update(1))
    compared = np.asarray(table["error"]).astype(str) == ""
    if not compared.any():
        raise InputError(f"--sequence: no frame could be compared ({table['error'][0]})")
    for message in np.asarray(table["error"]).astype(str)[~compared]:
        click.echo(f"skipped: {message}", err=True)

    from photolattice.plot import plot_sequence_comparison

    def draw(axes):
        plot_sequence_comparison(table, axes=axes, title=f"{measured_dir.name} against {predicted_dir.name}")
        axes[0].figure.tight_layout()

    png = figure_png(draw, ncols=4, figsize=(17, 4.4))
    results = {"frames": int(len(frames)), "compared": int(compared.sum()),
               "skipped": int((~compared).sum()),
               "magnitude_err_median_over_frames": float(np.nanmedian(table["magnitude_err_median"][compared])),
               "rank_correlation_median_over_frames": float(np.nanmedian(table["rank_correlation"][compared]))}
    summary = plio.provenance("photolattice compare --sequence",
                              {"measured_dir": str(measured_dir), "predicted_dir": str(predicted_dir),
                               "start_strain": start_strain, "strain_per_frame": strain_per_frame},
                              inputs=[], timings={"total": time.perf_counter() - started}, results=results)
    sections = [
        ("Along the test", figure_html(png, "Measured frames (points) and the predicted steps at their shear "
                                            "strains (lines): the mean force of the matched contacts, the backbone "
                                            "coordination number, the fabric and force-weighted anisotropies, and "
                                            "the stress ratio.")),
        ("Frame by frame", table_html(table, SHOWN)),
        ("Provenance: measured", provenance_html(summary_of(measured_dir))),
        ("Provenance: predicted", provenance_html(summary_of(predicted_dir))),
        ("Provenance: this comparison", provenance_html(summary)),
    ]
    outputs = plio.OutputSet()
    outputs.add(out_dir / "sequence.csv", plio.encode_csv(table, SEQUENCE_COLUMNS).encode())
    outputs.add(out_dir / "sequence.png", png)
    outputs.add(out_dir / "summary.json", plio.encode_json(summary))
    outputs.add(out_dir / "report.html",
                report_html("photolattice comparison: a measured sequence against its prediction", sections).encode())
    outputs.commit()
    click.echo(f"wrote {out_dir}: {results['compared']} of {results['frames']} frames compared; median over them "
               f"of the median magnitude error {results['magnitude_err_median_over_frames']:.1%}, of the rank "
               f"correlation {results['rank_correlation_median_over_frames']:.3f}")
