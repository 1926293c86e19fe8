"""Scene builders for benchmarks and pictures: square packings under biaxial load.

Each disk of a rows x cols square packing carries a vertical diametral pair
(its column's load) and a horizontal one (its row's load): balanced by
construction, and Newton's third law holds between neighbours.
"""

import numpy as np

D_M = 0.75 * 0.0254  # seed Part II disk diameter, m


def square_packing_scene(rows, cols, r_px, *, column_loads, row_loads, margin_px=4.0, field="light",
                         material="psm1"):
    """A scene dict (README, "The scene file") of a square packing between four walls."""
    column_loads = np.broadcast_to(np.asarray(column_loads, dtype=float), (cols,))
    row_loads = np.broadcast_to(np.asarray(row_loads, dtype=float), (rows,))
    disks, contacts = [], []
    for i in range(rows):
        for j in range(cols):
            k = i * cols + j
            x = margin_px + r_px * (2 * j + 1)
            y = margin_px + r_px * (2 * i + 1)
            disks.append({"disk": k, "x_px": x, "y_px": y, "r_px": r_px})
            P, Q = float(column_loads[j]), float(row_loads[i])
            up = "top" if i == 0 else None  # the disk above lists the shared contact
            down = "bottom" if i == rows - 1 else k + cols
            left = "left" if j == 0 else None
            right = "right" if j == cols - 1 else k + 1
            if up:
                contacts.append({"disk": k, "other": up, "x_px": x, "y_px": y - r_px, "fx_N": 0.0, "fy_N": P})
            contacts.append({"disk": k, "other": down, "x_px": x, "y_px": y + r_px, "fx_N": 0.0, "fy_N": -P})
            if left:
                contacts.append({"disk": k, "other": left, "x_px": x - r_px, "y_px": y, "fx_N": Q, "fy_N": 0.0})
            contacts.append({"disk": k, "other": right, "x_px": x + r_px, "y_px": y, "fx_N": -Q, "fy_N": 0.0})
    size = [int(np.ceil(2 * margin_px + 2 * r_px * rows)), int(np.ceil(2 * margin_px + 2 * r_px * cols))]
    return {"shape": size, "px_per_m": r_px / (D_M / 2), "material": material, "field": field,
            "disks": disks, "contacts": contacts}
