"""A measured sequence (a filmed shear test: ``analyze`` tables with a ``frame`` column) against a
predicted one (``simulate --shear-strain``: tables with a ``step`` column), frame by frame.

Each measured frame is given its shear strain (the test's own record: a start and a strain per
frame), compared with the predicted step nearest that strain by :func:`.matching.compare_tables`,
and one row of numbers kept: what was matched, the force errors, and the contact network's
measures on both sides (Z, rattlers, fabric and force anisotropy, stress ratio). The seed
compares single states by eye (Part II 5.2); a sequence asks whether the model follows the
packing through the test.
"""

import numpy as np

from .._shared.errors import InputError
from .matching import compare_tables

#: The measures kept for each side, ``measured_<name>`` and ``predicted_<name>``.
SEQUENCE_MEASURES = ("mean_force_N", "backbone_coordination", "rattlers", "fabric_anisotropy",
                     "force_anisotropy", "stress_ratio")
#: Columns of the sequence table (``sequence.csv``), in order.
SEQUENCE_COLUMNS = (("frame", "shear_strain", "step", "step_shear_strain", "matched_disks", "matched_contacts",
                     "magnitude_err_median", "angle_err_deg_median", "rank_correlation", "strong_chain_overlap")
                    + tuple(f"{side}_{name}" for name in SEQUENCE_MEASURES for side in ("measured", "predicted"))
                    + ("error",))


class _Groups:
    """The rows of a table by the value of one integer column, sorted once (a sequence of
    thousands of frames is not scanned once per frame)."""

    def __init__(self, table, column):
        self.table = {k: np.asarray(v) for k, v in table.items()}
        keys = self.table[column].astype(np.int64)
        order = np.argsort(keys, kind="stable")
        values, starts = np.unique(keys[order], return_index=True)
        ends = np.append(starts[1:], len(order))
        self.rows = {int(v): order[a:b] for v, a, b in zip(values, starts, ends)}

    def __contains__(self, value):
        return int(value) in self.rows

    def __getitem__(self, value):
        rows = self.rows.get(int(value), np.array([], dtype=np.int64))
        return {k: v[rows] for k, v in self.table.items()}


def nearest_steps(step_strains, strains):
    """For each of ``strains``, the index of the nearest of ``step_strains`` (sorted), or -1 where
    the strain lies beyond the predicted run by more than half its largest step of strain."""
    step_strains = np.asarray(step_strains, dtype=np.float64)
    strains = np.asarray(strains, dtype=np.float64)
    if step_strains.size == 0:
        return np.full(strains.shape, -1, dtype=np.int64)
    spacing = float(np.max(np.diff(step_strains))) if step_strains.size > 1 else 0.0
    slack = 0.5 * spacing + 1e-12
    nearest = np.abs(strains[:, None] - step_strains[None, :]).argmin(axis=1)
    beyond = (strains < step_strains[0] - slack) | (strains > step_strains[-1] + slack)
    return np.where(beyond, -1, nearest).astype(np.int64)


def compare_sequence(measured_disks, measured_contacts, predicted_disks, predicted_contacts, frame_strains,
                     *, progress=None):
    """Every measured frame against the predicted step nearest its shear strain.

    Parameters
    ----------
    measured_disks, measured_contacts : dict of arrays
        ``analyze`` tables (with a ``frame`` column).
    predicted_disks, predicted_contacts : dict of arrays
        ``simulate`` tables (contacts with ``step`` and ``shear_strain`` columns; disks with
        ``step`` after a shear test).
    frame_strains : dict
        Frame number -> its shear strain (frames not in it are left out).
    progress : callable, optional
        Called as ``progress(done, total)`` after each frame.

    Returns
    -------
    dict of arrays
        :data:`SEQUENCE_COLUMNS`, one row per frame. A frame that cannot be compared (beyond the
        prediction, too few disks matched, no forces) keeps its row with the reason in ``error``
        and the others go on.
    """
    for name, table, column in (("measured disks", measured_disks, "frame"),
                                ("measured contacts", measured_contacts, "frame"),
                                ("predicted contacts", predicted_contacts, "step")):
        if column not in table:
            raise InputError(f"compare_sequence: the {name} have no {column!r} column: a sequence compares "
                             "an analysis of several frames with a shear test's steps")
    # Each step's strain from its first contact row.
    step_ids, first = np.unique(np.asarray(predicted_contacts["step"]).astype(np.int64), return_index=True)
    step_strains = np.asarray(predicted_contacts["shear_strain"], dtype=np.float64)[first]
    order = np.argsort(step_strains, kind="stable")
    step_ids, step_strains = step_ids[order], step_strains[order]
    frames = sorted(int(f) for f in frame_strains)
    m_disks, m_contacts = _Groups(measured_disks, "frame"), _Groups(measured_contacts, "frame")
    p_contacts = _Groups(predicted_contacts, "step")
    # A vertical-load prediction's disks have no step: the same at each.
    p_disks = _Groups(predicted_disks, "step") if "step" in predicted_disks else None
    strains = np.array([float(frame_strains[f]) for f in frames])
    chosen = nearest_steps(step_strains, strains)
    rows = {c: [] for c in SEQUENCE_COLUMNS}
    for k, (frame, strain, at) in enumerate(zip(frames, strains, chosen)):
        row = dict.fromkeys(SEQUENCE_COLUMNS, np.nan)
        row.update(frame=frame, shear_strain=strain, step=-1, error="")
        if frame not in m_disks:
            row["error"] = f"frame {frame}: not in the measured tables"
        elif at < 0:
            row["error"] = (f"frame {frame}: its shear strain {strain:.4g} is beyond the prediction "
                            f"({step_strains[0]:.4g} to {step_strains[-1]:.4g})")
        else:
            step = int(step_ids[at])
            row.update(step=step, step_shear_strain=float(step_strains[at]))
            try:
                comparison = compare_tables(m_disks[frame], m_contacts[frame],
                                            predicted_disks if p_disks is None else p_disks[step], p_contacts[step])
            except InputError as exc:
                row["error"] = f"frame {frame}: {exc}"
            else:
                metrics = comparison.metrics
                for key in ("matched_disks", "matched_contacts", "magnitude_err_median", "angle_err_deg_median",
                            "rank_correlation", "strong_chain_overlap"):
                    row[key] = metrics[key]
                matched = comparison.contacts
                for side, column in (("measured", "measured_N"), ("predicted", "predicted_N")):
                    forces = np.asarray(matched[column], dtype=np.float64)
                    forces = forces[np.isfinite(forces)]
                    row[f"{side}_mean_force_N"] = float(np.mean(forces)) if forces.size else np.nan
                for side, network in zip(("measured", "predicted"), comparison.networks):
                    for name in SEQUENCE_MEASURES[1:]:
                        row[f"{side}_{name}"] = network[name]
        for c in SEQUENCE_COLUMNS:
            rows[c].append(row[c])
        if progress is not None:
            progress(k + 1, len(frames))
    table = {}
    for c in SEQUENCE_COLUMNS:
        if c in ("frame", "step", "matched_disks", "matched_contacts", "measured_rattlers", "predicted_rattlers"):
            values = np.asarray(rows[c], dtype=np.float64)
            table[c] = values.astype(np.int64) if np.all(np.isfinite(values)) else values
        elif c == "error":
            table[c] = np.asarray(rows[c], dtype=object)
        else:
            table[c] = np.asarray(rows[c], dtype=np.float64)
    return table
