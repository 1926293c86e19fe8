"""Compare measured and predicted force chains through their tables (ARCHITECTURE.md).

:func:`compare_tables` aligns an ``analyze`` frame with a ``simulate`` step, matches
disks and contacts and computes the frame's metrics; :mod:`.report` assembles the
self-contained HTML page.
"""

from .chains import chain_overlap, force_chains, major_principal_stresses
from .network import NETWORK_COLUMNS, closed_contacts, contact_network, network_table
from .matching import Alignment, Comparison, align_and_match_disks, compare_tables, frame_metrics
from .report import figure_html, metrics_html, provenance_html, report_html, table_html

__all__ = ["NETWORK_COLUMNS", "Alignment", "Comparison", "align_and_match_disks", "chain_overlap", "closed_contacts",
           "compare_tables", "contact_network", "figure_html", "force_chains", "frame_metrics",
           "major_principal_stresses", "metrics_html", "network_table", "provenance_html", "report_html",
           "table_html"]
