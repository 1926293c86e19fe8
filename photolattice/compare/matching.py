"""Match a measured frame (``analyze`` tables, px, y down) to a prediction (``simulate`` tables, m, y up).

The seed compares its measured and predicted force chains by eye (Part II 5.2, Figs.
5.12-5.13); this puts numbers on it. Steps:

1. align: a similarity transform from image pixels to metres, with the image's y axis
   flipped, fitted to the disk centres (Umeyama's least squares), alternating with
2. match disks: a one-to-one assignment on centre distance (Hungarian), a pair kept
   when its centres are within half the median radius;
3. match contacts: the same disk pair, or the same disk and wall;
4. per contact the magnitude and direction error of the measured force against the
   predicted one (forces turned into the predicted frame by the transform's rotation),
   and for the frame: Spearman rank correlation of the magnitudes, strong-chain overlap,
   the measured side's force balance, and the wall loads of both;
5. force chains on each side as granular physics defines them (:mod:`.chains`, Peters et al.
   2005), and the overlap of their disks.

Knows the two halves only through their tables (ARCHITECTURE.md).
"""

from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import linear_sum_assignment
from scipy.stats import spearmanr

from .._shared.errors import InputError
from .._shared.tables import WALLS
from .chains import chain_overlap, force_chains
from .network import NETWORK_COLUMNS, closed_contacts, contact_network

#: The side walls' share of the top wall's load (mean side-wall normal load over the top's) in the
#: frame and in the prediction differing by more than this factor, either way: the frame was
#: loaded otherwise than the lattice is (its side walls frictionless rollers and the load on the
#: platen alone, Part I 4.4), and its forces differ from the prediction's for that reason too
#: (``boundaries_differ``; the PeGS Step09 frames: 0.85 against 0.26).
LATERAL_SHARE_FACTOR = 2.0

#: The network measures given in the metrics beside each other (all of them under ``network``).
NETWORK_HEADLINE = ("backbone_coordination", "rattlers", "fabric_anisotropy", "force_anisotropy", "stress_ratio")

#: Disks match when their aligned centres are within this fraction of the median radius.
MATCH_RADIUS_FRACTION = 0.5
#: Fewer matched disks than this fraction of the smaller packing: not the same packing.
MIN_MATCHED_FRACTION = 0.5
#: Contacts whose predicted force is below this fraction of the mean are left out of the
#: error statistics (their relative error says nothing), as in the analysis issues' targets.
ERROR_FLOOR_FRACTION = 0.05


@dataclass
class Alignment:
    """``x_m = scale * R @ (x_px, -y_px) + offset``."""

    scale: float
    rotation: np.ndarray
    offset: np.ndarray
    rms_m: float

    def points(self, x_px, y_px):
        p = np.column_stack([np.asarray(x_px, float), -np.asarray(y_px, float)])
        return self.scale * p @ self.rotation.T + self.offset

    def vectors(self, fx, fy):
        """Force vectors from the image frame (y down) into the predicted frame (no scaling)."""
        v = np.column_stack([np.asarray(fx, float), -np.asarray(fy, float)])
        return v @ self.rotation.T


@dataclass
class Comparison:
    """What :func:`compare_tables` found.

    ``disk_pairs`` maps measured disk ids to predicted ones; ``contacts`` is the matched
    contacts table (one row per contact); the ``unmatched_*`` lists name what has no
    partner (contacts as ``"disk-other"``); ``metrics`` is :func:`frame_metrics`;
    ``measured_in_m`` the measured disks and contacts moved into the predicted frame;
    ``chains`` the force chain of each measured and each predicted disk (:func:`.chains.force_chains`);
    ``networks`` the measured (in the predicted frame) and the predicted contact network
    (:func:`.network.contact_network`).
    """

    alignment: Alignment
    disk_pairs: dict
    contacts: dict
    unmatched_measured_disks: list = field(default_factory=list)
    unmatched_predicted_disks: list = field(default_factory=list)
    unmatched_measured_contacts: list = field(default_factory=list)
    unmatched_predicted_contacts: list = field(default_factory=list)
    metrics: dict = field(default_factory=dict)
    measured_in_m: dict = field(default_factory=dict)
    chains: tuple = ()
    networks: tuple = ()


def _umeyama(src, dst):
    """Similarity (scale, proper rotation, offset) taking ``src`` to ``dst`` in least squares."""
    mu_s, mu_d = src.mean(axis=0), dst.mean(axis=0)
    a, b = src - mu_s, dst - mu_d
    cov = b.T @ a / len(src)
    u, sig, vt = np.linalg.svd(cov)
    d = np.diag([1.0, np.sign(np.linalg.det(u @ vt))])
    rotation = u @ d @ vt
    var = float(np.mean(np.sum(a**2, axis=1)))
    scale = float(np.trace(np.diag(sig) @ d) / var) if var > 0 else 1.0
    offset = mu_d - scale * rotation @ mu_s
    return scale, rotation, offset


def _assign(points, targets, limit):
    cost = np.hypot(points[:, None, 0] - targets[None, :, 0], points[:, None, 1] - targets[None, :, 1])
    rows, cols = linear_sum_assignment(cost)
    keep = cost[rows, cols] <= limit
    return rows[keep], cols[keep], cost[rows, cols][keep]


def align_and_match_disks(measured, predicted, *, iterations=8):
    """Alignment and disk matching (steps 1-2). Returns (Alignment, rows_m, rows_p)."""
    xm, ym = np.asarray(measured["x_px"], float), np.asarray(measured["y_px"], float)
    rm = np.asarray(measured["r_px"], float)
    xp, yp = np.asarray(predicted["x_m"], float), np.asarray(predicted["y_m"], float)
    rp = np.asarray(predicted["r_m"], float)
    if len(xm) == 0 or len(xp) == 0:
        raise InputError("compare: a packing with no disks; nothing to match")
    src = np.column_stack([xm, -ym])
    dst = np.column_stack([xp, yp])
    scale = float(np.median(rp) / np.median(rm))
    rotation = np.eye(2)
    offset = dst.mean(axis=0) - scale * src.mean(axis=0)
    limit = MATCH_RADIUS_FRACTION * float(np.median(rp))
    rows_m = rows_p = np.zeros(0, dtype=np.int64)
    for _ in range(iterations):
        moved = scale * src @ rotation.T + offset
        rows_m, rows_p, _ = _assign(moved, dst, 2.0 * float(np.median(rp)))
        if len(rows_m) < 3:
            break
        scale, rotation, offset = _umeyama(src[rows_m], dst[rows_p])
    moved = scale * src @ rotation.T + offset
    rows_m, rows_p, dist = _assign(moved, dst, limit)
    needed = MIN_MATCHED_FRACTION * min(len(xm), len(xp))
    if len(rows_m) < max(needed, 3):
        raise InputError(
            f"compare: only {len(rows_m)} of {len(xm)} measured and {len(xp)} predicted disks match "
            f"(need at least {int(np.ceil(max(needed, 3)))}); the two folders do not look like the same "
            "packing")
    rms = float(np.sqrt(np.mean(dist**2)))
    return Alignment(scale, rotation, offset, rms), rows_m, rows_p


def _key(disk, other):
    return (int(disk), str(other))


def _is_wall(other):
    """A contact's ``other`` names a wall: the box's four, or any other name (a measured
    frame's straight walls, ``wall1``, ...), which no predicted contact has."""
    return other in WALLS or not other.lstrip("-").isdigit()


def _force_rows(table):
    return {_key(d, o): k for k, (d, o) in enumerate(zip(table["disk"], np.asarray(table["other"]).astype(str)))}


def compare_tables(measured_disks, measured_contacts, predicted_disks, predicted_contacts):
    """Steps 1-4 on one measured frame and one predicted step (tables as written by the CLI).

    Raises
    ------
    InputError
        No disk or too few disks match, or the measured side has no force at all.
    """
    forces = np.hypot(np.asarray(measured_contacts["fx_N"], float), np.asarray(measured_contacts["fy_N"], float))
    if not np.any(np.isfinite(forces) & (forces > 0)):
        raise InputError("compare: the measured contacts carry no force (every fx_N, fy_N empty or zero); "
                         "analyze a frame with forces first")
    alignment, rows_m, rows_p = align_and_match_disks(measured_disks, predicted_disks)
    id_m = np.asarray(measured_disks["disk"]).astype(int)
    id_p = np.asarray(predicted_disks["disk"]).astype(int)
    pairs = {int(id_m[a]): int(id_p[b]) for a, b in zip(rows_m, rows_p)}
    unmatched_m = sorted(set(id_m.tolist()) - set(pairs))
    unmatched_p = sorted(set(id_p.tolist()) - set(pairs.values()))

    pred_rows = _force_rows(predicted_contacts)
    meas_other = np.asarray(measured_contacts["other"]).astype(str)
    meas_disk = np.asarray(measured_contacts["disk"]).astype(int)
    vectors = alignment.vectors(measured_contacts["fx_N"], measured_contacts["fy_N"])
    points = alignment.points(measured_contacts["x_px"], measured_contacts["y_px"])
    # The measured final force's magnitude bar (analyze --method fit, where the packing-level step
    # gave the force); absent in tables without it (ROI, older analyses).
    bars = (np.asarray(measured_contacts["final_magnitude_uncertainty_N"], float)
            if "final_magnitude_uncertainty_N" in measured_contacts else np.full(len(meas_disk), np.nan))
    out = {k: [] for k in ("disk", "other", "predicted_disk", "predicted_other", "x_m", "y_m", "measured_N",
                           "predicted_N", "magnitude_err", "angle_err_deg", "measured_uncertainty_N", "z",
                           "measured_fx_N", "measured_fy_N", "predicted_fx_N", "predicted_fy_N", "method")}
    unmatched_mc, seen_pred = [], set()
    for k, (d, o) in enumerate(zip(meas_disk, meas_other)):
        is_wall = _is_wall(o)
        if not is_wall and int(o) < d:
            continue  # each disk-disk contact once, from its lower id's side
        if d not in pairs or (not is_wall and int(o) not in pairs):
            unmatched_mc.append(f"{d}-{o}")
            continue
        pd = pairs[d]
        po = o if is_wall else str(pairs[int(o)])
        row = pred_rows.get(_key(pd, po))
        if row is None:
            unmatched_mc.append(f"{d}-{o}")
            continue
        seen_pred.add((min(pd, int(po)), max(pd, int(po))) if not is_wall else (pd, po))
        fp = np.array([predicted_contacts["fx_N"][row], predicted_contacts["fy_N"][row]], float)
        fm = vectors[k]
        mag_m, mag_p = float(np.hypot(*fm)), float(np.hypot(*fp))
        if np.isfinite(mag_m) and mag_m > 0 and mag_p > 0:
            cos = np.clip(fm @ fp / (mag_m * mag_p), -1.0, 1.0)
            angle = float(np.degrees(np.arccos(cos)))
        else:
            angle = np.nan
        out["disk"].append(d)
        out["other"].append(o)
        out["predicted_disk"].append(pd)
        out["predicted_other"].append(po)
        out["x_m"].append(points[k, 0])
        out["y_m"].append(points[k, 1])
        out["measured_N"].append(mag_m)
        out["predicted_N"].append(mag_p)
        out["magnitude_err"].append((mag_m - mag_p) / mag_p if mag_p > 0 else np.nan)
        out["angle_err_deg"].append(angle)
        bar = float(bars[k]) if np.isfinite(bars[k]) and bars[k] > 0 else np.nan
        out["measured_uncertainty_N"].append(bar)
        # How many of the measurement's own standard deviations the prediction is away.
        out["z"].append((mag_m - mag_p) / bar)
        out["measured_fx_N"].append(fm[0])
        out["measured_fy_N"].append(fm[1])
        out["predicted_fx_N"].append(fp[0])
        out["predicted_fy_N"].append(fp[1])
        out["method"].append(str(measured_contacts["method"][k]) if "method" in measured_contacts else "")
    table = {k: np.asarray(v, dtype=object if k in ("other", "predicted_other", "method") else float)
             for k, v in out.items()}
    for k in ("disk", "predicted_disk"):
        table[k] = np.asarray(out[k], dtype=np.int64)
    pred_disk = np.asarray(predicted_contacts["disk"]).astype(int)
    pred_other = np.asarray(predicted_contacts["other"]).astype(str)
    unmatched_pc = []
    for d, o in zip(pred_disk, pred_other):
        is_wall = o in WALLS
        if not is_wall and int(o) < d:
            continue
        key = (d, o) if is_wall else (d, int(o))
        if key not in seen_pred:
            unmatched_pc.append(f"{d}-{o}")
    comparison = Comparison(alignment, pairs, table, unmatched_measured_disks=unmatched_m,
                            unmatched_predicted_disks=unmatched_p, unmatched_measured_contacts=unmatched_mc,
                            unmatched_predicted_contacts=unmatched_pc)
    comparison.metrics = frame_metrics(comparison, measured_contacts, predicted_contacts)
    comparison.measured_in_m = _measured_in_metres(alignment, measured_disks, measured_contacts)
    # Force chains as granular physics counts them (Peters et al. 2005), each side on its own.
    chains_m = force_chains(measured_disks, measured_contacts)
    chains_p = force_chains(predicted_disks, predicted_contacts)
    comparison.metrics.update(
        measured_chains=int(chains_m.max(initial=-1) + 1), predicted_chains=int(chains_p.max(initial=-1) + 1),
        measured_chain_disks=int(np.sum(chains_m >= 0)), predicted_chain_disks=int(np.sum(chains_p >= 0)),
        chain_disk_overlap=chain_overlap(chains_m, chains_p, pairs, id_m, id_p))
    comparison.chains = (chains_m, chains_p)
    # The two contact networks, the measured one in the predicted frame (so that their angles
    # compare), the predicted one of its closed contacts.
    network_m = contact_network(*comparison.measured_in_m)
    network_p = contact_network(predicted_disks, closed_contacts(predicted_contacts))
    comparison.networks = (network_m, network_p)
    comparison.metrics["network"] = {side: {k: net[k] for k in NETWORK_COLUMNS}
                                     for side, net in (("measured", network_m), ("predicted", network_p))}
    for key in NETWORK_HEADLINE:
        comparison.metrics[f"measured_{key}"] = network_m[key]
        comparison.metrics[f"predicted_{key}"] = network_p[key]
    return comparison


def _measured_in_metres(alignment, disks, contacts):
    """The measured tables moved into the predicted frame (for side-by-side pictures)."""
    xy = alignment.points(disks["x_px"], disks["y_px"])
    c_xy = alignment.points(contacts["x_px"], contacts["y_px"])
    f = alignment.vectors(contacts["fx_N"], contacts["fy_N"])
    moved = {"disk": np.asarray(disks["disk"]), "x_m": xy[:, 0], "y_m": xy[:, 1],
             "r_m": alignment.scale * np.asarray(disks["r_px"], float)}
    if "cut_by_border" in disks:
        moved["cut_by_border"] = np.asarray(disks["cut_by_border"])
    return (moved,
            {"disk": np.asarray(contacts["disk"]), "other": np.asarray(contacts["other"]).astype(str),
             "x_m": c_xy[:, 0], "y_m": c_xy[:, 1], "fx_N": f[:, 0], "fy_N": f[:, 1]})


def frame_metrics(comparison, measured_contacts, predicted_contacts):
    """The frame's numbers (``metrics.json``)."""
    t = comparison.contacts
    m, p = t["measured_N"].astype(float), t["predicted_N"].astype(float)
    read = np.isfinite(m)
    mean_p = float(np.mean(p)) if len(p) else 0.0
    judged = read & (p >= ERROR_FLOOR_FRACTION * mean_p)
    err = np.abs(t["magnitude_err"].astype(float)[judged])
    ang = t["angle_err_deg"].astype(float)[judged]
    both = read & np.isfinite(p)
    if both.sum() >= 3 and np.ptp(m[both]) > 0 and np.ptp(p[both]) > 0:
        rank = float(spearmanr(m[both], p[both]).statistic)
    else:
        rank = float("nan")
    strong_m = both & (m > np.mean(m[both])) if both.any() else both
    strong_p = both & (p > np.mean(p[both])) if both.any() else both
    union = int(np.sum(strong_m | strong_p))
    overlap = float(np.sum(strong_m & strong_p) / union) if union else float("nan")
    z = np.abs(t["z"].astype(float)[judged]) if "z" in t else np.array([])
    z = z[np.isfinite(z)]
    balance = _measured_balance(measured_contacts)
    walls = {}
    for wall in WALLS:
        wm = _wall_normal_sum(measured_contacts, wall)
        wp = _wall_normal_sum(predicted_contacts, wall)
        walls[wall] = {"measured_N": wm, "predicted_N": wp,
                       "ratio": (wm / wp) if wp and np.isfinite(wm) else None}
    share_m = _lateral_share({w: v["measured_N"] for w, v in walls.items()}, measured_contacts)
    share_p = _lateral_share({w: v["predicted_N"] for w, v in walls.items()}, predicted_contacts)
    differ = (None if share_m is None or share_p is None or not share_p > 0 else
              not 1.0 / LATERAL_SHARE_FACTOR <= share_m / share_p <= LATERAL_SHARE_FACTOR)
    return {
        "matched_disks": len(comparison.disk_pairs),
        "unmatched_disks": len(comparison.unmatched_measured_disks) + len(comparison.unmatched_predicted_disks),
        "unmatched_measured_disks": comparison.unmatched_measured_disks,
        "unmatched_predicted_disks": comparison.unmatched_predicted_disks,
        "matched_contacts": int(len(m)),
        "matched_contacts_with_measured_force": int(read.sum()),
        "contacts_in_error_statistics": int(judged.sum()),
        "unmatched_measured_contacts": comparison.unmatched_measured_contacts,
        "unmatched_predicted_contacts": comparison.unmatched_predicted_contacts,
        "magnitude_err_median": float(np.median(err)) if len(err) else float("nan"),
        "magnitude_err_p90": float(np.percentile(err, 90)) if len(err) else float("nan"),
        "angle_err_deg_median": float(np.median(ang[np.isfinite(ang)])) if np.isfinite(ang).any() else float("nan"),
        # Against the measured final forces' own bars (final_magnitude_uncertainty_N): whether the
        # prediction differs from the measurement by more than the measurement can tell.
        "contacts_with_error_bars": int(len(z)),
        "abs_z_median": float(np.median(z)) if len(z) else float("nan"),
        "predicted_within_2_sigma": float(np.mean(z <= 2.0)) if len(z) else float("nan"),
        "rank_correlation": rank,
        "strong_chain_overlap": overlap,
        "measured_balance_median": balance[0],
        "measured_balance_max": balance[1],
        "wall_loads": walls,
        # The side walls' load over the top wall's, measured and predicted, and whether they
        # differ by more than LATERAL_SHARE_FACTOR (None where either has no such walls).
        "lateral_share_measured": share_m,
        "lateral_share_predicted": share_p,
        "boundaries_differ": differ,
        "alignment_rms_m": comparison.alignment.rms_m,
        "alignment_scale_m_per_px": comparison.alignment.scale,
    }


def _measured_balance(contacts):
    """Per disk |sum F| / sum |F| over its measured forces: median and largest."""
    disk = np.asarray(contacts["disk"]).astype(int)
    fx = np.asarray(contacts["fx_N"], float)
    fy = np.asarray(contacts["fy_N"], float)
    values = []
    for d in np.unique(disk):
        rows = (disk == d) & np.isfinite(fx) & np.isfinite(fy)
        total = np.sum(np.hypot(fx[rows], fy[rows]))
        if rows.sum() >= 2 and total > 0:
            values.append(float(np.hypot(fx[rows].sum(), fy[rows].sum()) / total))
    if not values:
        return float("nan"), float("nan")
    return float(np.median(values)), float(np.max(values))


def _lateral_share(loads, contacts):
    """The side walls' mean normal load over the top wall's (``loads``: the wall loads of
    ``contacts`` by wall): None without a loaded top wall or without any side-wall contact (a
    frame analysed without its side walls)."""
    other = np.asarray(contacts["other"]).astype(str)
    sides = [loads[wall] for wall in ("left", "right") if np.any(other == wall)]
    if not sides or not loads["top"] > 0:
        return None
    return float(np.mean(sides)) / loads["top"]


def _wall_normal_sum(contacts, wall):
    other = np.asarray(contacts["other"]).astype(str)
    rows = other == wall
    if not rows.any():
        return 0.0
    fx = np.asarray(contacts["fx_N"], float)[rows]
    fy = np.asarray(contacts["fy_N"], float)[rows]
    component = fy if wall in ("top", "bottom") else fx
    return float(np.nansum(np.abs(component)))
