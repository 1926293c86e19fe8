"""One self-contained HTML page for a comparison: figures embedded, no external resources."""

import base64
import html
import json

import numpy as np

_STYLE = """
body { font-family: system-ui, sans-serif; margin: 2em auto; max-width: 1100px; color: #222; }
h1 { font-size: 1.5em; } h2 { font-size: 1.2em; margin-top: 1.6em; border-bottom: 1px solid #ccc; }
table { border-collapse: collapse; font-size: 0.85em; margin: 0.5em 0; }
td, th { border: 1px solid #ccc; padding: 2px 6px; text-align: right; }
th { background: #f3f3f3; } td.text { text-align: left; }
figure { display: inline-block; margin: 0.5em; vertical-align: top; }
figure img { max-width: 520px; border: 1px solid #ddd; }
figcaption { font-size: 0.85em; color: #555; max-width: 520px; }
pre { background: #f7f7f7; padding: 0.6em; overflow-x: auto; font-size: 0.8em; }
"""


def figure_html(png_bytes, caption):
    """An embedded PNG with its caption."""
    data = base64.b64encode(png_bytes).decode("ascii")
    return (f'<figure><img alt="{html.escape(caption)}" src="data:image/png;base64,{data}">'
            f"<figcaption>{html.escape(caption)}</figcaption></figure>")


def _cell(value):
    if isinstance(value, (float, np.floating)):
        if not np.isfinite(value):
            return "<td></td>"
        return f"<td>{value:.4g}</td>"
    if isinstance(value, (int, np.integer)):
        return f"<td>{int(value)}</td>"
    return f'<td class="text">{html.escape(str(value))}</td>'


def table_html(table, columns=None, *, max_rows=500):
    """A column-dict table as HTML (at most ``max_rows`` rows, the rest counted)."""
    columns = list(table) if columns is None else list(columns)
    n = len(np.asarray(table[columns[0]])) if columns else 0
    head = "".join(f"<th>{html.escape(c)}</th>" for c in columns)
    rows = []
    for i in range(min(n, max_rows)):
        rows.append("<tr>" + "".join(_cell(np.asarray(table[c])[i]) for c in columns) + "</tr>")
    more = f"<p>{n - max_rows} more rows in the CSV.</p>" if n > max_rows else ""
    return f"<table><tr>{head}</tr>{''.join(rows)}</table>{more}"


def metrics_html(metrics, keys):
    """The headline numbers as a two-column table."""
    rows = "".join(f'<tr><td class="text">{html.escape(k)}</td>{_cell(metrics.get(k))}</tr>' for k in keys)
    return f"<table>{rows}</table>"


def report_html(title, sections):
    """The page: ``sections`` is a list of (heading, inner HTML)."""
    body = "".join(f"<h2>{html.escape(h)}</h2>{inner}" for h, inner in sections)
    return (f'<!DOCTYPE html><html lang="en"><head><meta charset="utf-8">'
            f"<title>{html.escape(title)}</title><style>{_STYLE}</style></head>"
            f"<body><h1>{html.escape(title)}</h1>{body}</body></html>")


def provenance_html(summary):
    """A summary.json (provenance) shown as-is."""
    return f"<pre>{html.escape(json.dumps(summary, indent=2, default=str))}</pre>"
