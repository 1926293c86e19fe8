"""Compare measured and predicted force chains through their tables (ARCHITECTURE.md).

:func:`compare_tables` aligns an ``analyze`` frame with a ``simulate`` step, matches
disks and contacts and computes the frame's metrics; :func:`compare_sequence` does so for every
frame of a filmed shear test against the step at its strain; :mod:`.report` assembles the
self-contained HTML page.
"""

from .chains import chain_overlap, force_chains, major_principal_stresses
from .network import NETWORK_COLUMNS, closed_contacts, contact_network, network_table
from .matching import Alignment, Comparison, align_and_match_disks, compare_tables, frame_metrics
from .report import figure_html, metrics_html, provenance_html, report_html, table_html
from .sequence import SEQUENCE_COLUMNS, SEQUENCE_MEASURES, compare_sequence, nearest_steps

__all__ = ["NETWORK_COLUMNS", "SEQUENCE_COLUMNS", "SEQUENCE_MEASURES", "Alignment", "Comparison", "align_and_match_disks", "chain_overlap", "closed_contacts",
           "compare_sequence", "compare_tables", "contact_network", "figure_html", "force_chains", "frame_metrics",
           "major_principal_stresses", "metrics_html", "nearest_steps", "network_table", "provenance_html", "report_html",
           "table_html"]
