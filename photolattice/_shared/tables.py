"""Table schemas: the column names the two halves exchange (ARCHITECTURE.md).

A table in the library is a dict of equal-length 1-D numpy arrays (the style of
scikit-image's ``regionprops_table``); on disk it is a CSV file.
"""

import numpy as np

WALLS = ("top", "bottom", "left", "right")

DISK_COLUMNS = ("frame", "disk", "x_px", "y_px", "r_px")
DISK_COLUMNS_SCALED = DISK_COLUMNS + ("x_m", "y_m", "r_m")

CONTACT_COLUMNS = (
    "frame", "disk", "other", "x_px", "y_px",
    "fx_N", "fy_N", "normal_N", "tangential_N", "method",
)

LATTICE_CONTACT_COLUMNS = (
    "step", "shear_strain", "disk", "other", "x_m", "y_m",
    "normal_N", "shear_N", "shear_ratio", "state",
)


def table_length(table):
    """Number of rows of a column-dict table (0 for an empty dict)."""
    lengths = {len(np.asarray(col)) for col in table.values()}
    if len(lengths) > 1:
        raise ValueError(f"table columns have different lengths: {sorted(lengths)}")
    return lengths.pop() if lengths else 0


def empty_table(columns):
    """A table with the given columns and no rows."""
    return {name: np.array([]) for name in columns}
