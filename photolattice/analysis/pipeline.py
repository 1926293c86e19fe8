"""One frame -> disks, contacts and contact forces by the ROI method (seed Part II chapter 4)."""

import numbers
import warnings
from typing import NamedTuple

import numpy as np

from .._shared.errors import InputError
from .._shared.tables import CONTACT_COLUMNS
from .._shared.validation import choice, positive_number
from .blur import estimate_blur_px
from ..elastic import equilibrium_matrix, normal_tangential
from ..optics import leak_coefficients
from .contacts import box_tilt, find_contacts, packing_box, wall_segments
from .disks import cut_by_border, detect_disks
from .fit import fit_disk_forces, force_uncertainties
from .fringe_density import density_forces, mean_gradient_energy
from .joint import contact_unknowns, joint_forces
from .gradient import disk_gradient_squared, g2_pressure_rank_correlation
from .stress import STRESS_COLUMNS, disk_stresses
from .preprocess import to_float_image
from .roi import roi_force

#: A disk fit whose relative residual exceeds this is tried again by a global search.
RETRY_RESIDUAL = 0.15
#: The scale check (_check_scales): disks that reach this fringe order (an extremum of
#: cos^2 / sin^2 at 0.5) with a good residual measure the frame's intensity scale (dark
#: field) or contrast (light), if at least SCALE_MIN_DISKS do; a disk whose scale is off theirs
#: by more than SCALE_FACTOR is refitted with it, kept unless its RMS misfit grows by more than
#: SCALE_SLACK x the scale.
SCALE_ORDER = 0.5
SCALE_MIN_DISKS = 3
SCALE_FACTOR = 1.5
SCALE_SLACK = 0.05
#: In light field the check compares contrasts b / (a + b), which vignetting does not change
#: (_light_field_scales): a disk's b may be off the frame's contrast times its own unloaded
#: level by CONTRAST_FACTOR, and a contrast above CONTRAST_MAX (a dark level below 0) is none.
CONTRAST_FACTOR = 1.1
CONTRAST_MAX = 1.05
#: A disk fitted flat is refitted with the frame's scale from this fraction of the frame's
#: typical force along each normal (the start of contacts the ROI method could not read).
FLAT_START = 0.1
#: A fitted side whose normal force pulls by more than this fraction of its disk's largest
#: force has its disk refitted with every contact held to pushing (_pushing).
PULL_TOL = 1e-3
#: Random force sets tried for a disk whose first fit stays poor (fit.fit_disk_forces ``search``).
SEARCH_SETS = 1000
#: A disk still poor after the search from the frame's typical force is searched again from its
#: one-fringe force (one_fringe_force) when the two are at least this factor apart.
ONE_FRINGE_APART = 3.0
#: A disk still poor after its searches is fitted once more from the density of its fringes
#: (fringe_density.density_forces) when its fit reaches at least DENSITY_MIN_ORDER fringes or its
#: image is at least DENSITY_BUSY x as busy as the frame's quietest disk's
#: (fringe_density.mean_gradient_energy). Below a few fringes the density map is the fringes' own
#: oscillation, not their spacing, and an unloaded disk (fitted flat, rightly) shows the noise
#: alone; but a heavy disk greyed by the blur can be fitted flat too (held-out frames at 8 x
#: their load: unloaded disks 1.8-3.6e-4, the ~2,000 N disks 1.4-2.6e-2, 2 % noise).
DENSITY_MIN_ORDER = 5.0
DENSITY_BUSY = 10.0
#: A disk still poor after its own searches and the scale check is refitted from its good
#: neighbours' forces on it (Newton's third law, _from_neighbours), its other contacts taking
#: what balances them, along their normals where balance allows: a tangential force costs this
#: many times a normal one of the same size in that completion (at 10, two contacts balancing
#: 67 N and 6.3 N on a square's disk took 3.3 N of shear to shorten their normal forces).
TANGENTIAL_COST = 1e4
#: The pushes, in fractions of the frame's typical force, that _from_neighbours adds along the
#: normals of the contacts its balance leaves slack, each a start of its own (a factor of 3
#: apart: a side force's basin spans about 4, 0.3-1.4 x its value, on the square below).
NEIGHBOUR_PUSHES = (0.1, 0.3, 1.0)
#: At most this many passes of _from_neighbours: a disk fitted well in one is a neighbour to
#: start from in the next.
NEIGHBOUR_PASSES = 3
#: A fit whose relative residual is above this is reported as ``fit-poor``: its fringes miss
#: the image by more than their own contrast. A disk fitted with no fringes (all forces ~0)
#: has the image's own scatter as its misfit, a residual of 1; the margin keeps such disks,
#: which are right to be flat, out (held-out synthetic frames: 1.0 at most, PeGS Step09's
#: worst fits 1.57 and 1.85, disks whose wall contacts the walls at the packing's box missed).
POOR_RESIDUAL = 1.1
#: The packing-level step (joint.joint_forces) takes a disk's fit, and holds the disk to balance,
#: only where its relative residual is at most this (the search's threshold for a good fit). At
#: 8 x the load without the blur given, some disks fit at 0.16-0.24 (six on seed 20), the model
#: missing the blur: their covariances are small at tens of fringes, and taken with the rest they
#: moved four frames' median errors from 0.07-0.16 % to 1.0-4.4 % (with this limit 0.07-0.12 %).
#: The other disks' sides are weighted by their residuals, as before the step.
JOINT_RESIDUAL = 0.15
#: The fits' bars carry the image noise (scaled by the misfit's correlation area) but not the
#: model's own error, which dominates on clean frames (bench/RESULTS.md, session 42: 2.5-6 x too
#: narrow on the demo's closed loop). Each frame calibrates them against what needs no model:
#: its disk pairs fitted on both sides. Were the bars right, |F_a + F_b| / sqrt(u_a^2 + u_b^2)
#: would have a median of at most BAR_PAIR_MEDIAN (an isotropic 2-D error's; 0.67 along one
#: direction), so every bar of the frame is widened by its median over that, never narrowed;
#: from BAR_MIN_PAIRS pairs on.
BAR_PAIR_MEDIAN = float(np.sqrt(np.log(2.0)))
BAR_MIN_PAIRS = 8

#: The polariscope's leak (fit.fit_disk_forces ``leak``, optics.intensity), estimated per frame
#: (_estimate_leak) from the disks that reach LEAK_ORDER with a residual <= RETRY_RESIDUAL, at
#: least LEAK_MIN_DISKS of them, in at most LEAK_ITERATIONS steps (each a refit of those disks),
#: stopping at a step below LEAK_STEP_TOL; trial leaks stay within LEAK_LIMIT. An estimate
#: smaller than LEAK_NEGLIGIBLE (|k|, a term of 2 % of the fringes' contrast at most; held-out
#: frames of an ideal polariscope give 0.001-0.007) is reported but not applied.
LEAK_ORDER = 0.8
LEAK_MIN_DISKS = 3
LEAK_ITERATIONS = 3
LEAK_STEP_TOL = 1e-3
LEAK_LIMIT = 0.5
LEAK_NEGLIGIBLE = 0.02

#: Columns of the contacts table written by the analysis (ARCHITECTURE.md plus these).
ANALYSIS_CONTACT_COLUMNS = CONTACT_COLUMNS + ("fringe_order", "roi_d_px", "order_counted", "ambiguous",
                                               "residual", "evidence", "fx_raw_N", "fy_raw_N", "uncertainty_N",
                                               "magnitude_uncertainty_N", "direction_uncertainty_deg",
                                               "final_magnitude_uncertainty_N", "final_direction_uncertainty_deg",
                                               "fit_note")


def pixel_scale(disks, *, px_per_m=None, disk_diameter_m=None):
    """Pixels per metre, given or from the median detected diameter (seed Part II 4.2.1)."""
    if px_per_m is not None and disk_diameter_m is not None:
        raise InputError("give either --px-per-m or --disk-diameter, not both")
    if px_per_m is not None:
        return positive_number(px_per_m, "px_per_m")
    if disk_diameter_m is None:
        raise InputError("forces need a pixel scale: pass --px-per-m or --disk-diameter (the disks' "
                         "physical diameter, m)")
    positive_number(disk_diameter_m, "disk_diameter_m")
    if len(disks["r_px"]) == 0:
        return None
    return 2.0 * float(np.median(disks["r_px"])) / disk_diameter_m


def analyze_frame(disk_image, fringe_image, *, radius_range, pnd_N_per_m, field="light", px_per_m=None,
                  disk_diameter_m=None, box_px=None, box_tilt_deg=0.0, walls_px=None, frame=0, evidence_ratio=3.0,
                  gap_px=None,
                  method="roi", fringe_constant_N_per_m=None, thickness_m=None, jobs=1, leak="auto", blur_px=0.0,
                  info=None):
    """Disks, contacts and ROI forces of one frame.

    Parameters
    ----------
    disk_image, fringe_image : (M, N) ndarray
        The channels to find disks in and to read fringes from (any dtype).
    radius_range : (float, float)
        Disk radii to look for, px.
    pnd_N_per_m : float
        The P/Nd constant C (N/m per fringe).
    field : {'light', 'dark'}
    px_per_m, disk_diameter_m : float
        The scale, given or from the disks' known diameter (one of the two).
    box_px : (left, right, top, bottom) or 'auto', optional
        Walls, image coordinates; contacts with them are reported too. ``'auto'`` puts them
        along the detected disks' bounding box (:func:`.contacts.packing_box`): a packing in
        a box whose walls the frame does not show, the box turned by the tilt at which the
        outermost disks of every side line up (:func:`.contacts.box_tilt`, within a few
        degrees: a camera askew of the box). ``method='fit'`` without walls warns: a disk
        that touches one is fitted without that contact, and its forces cannot balance.
    box_tilt_deg : float
        A given box turned by this angle about its centre, degrees from the image's x axis
        towards its y axis (clockwise on screen); not with ``'auto'``, which finds its own.
    walls_px : sequence of (x1, y1, x2, y2), optional
        Straight walls at any angle, each a segment between two points, px (an inclined
        plane, a hopper's sides, an obstacle's faces); with ``box_px`` or alone. Their
        contacts are named ``wall1``, ``wall2``, ... (:func:`.contacts.wall_segments`).
    gap_px : float, optional
        Contact gap tolerance (:func:`.contacts.find_contacts`).
    method : {'roi', 'fit'}
        ``fit`` refines the ROI forces by fitting each disk's whole fringe pattern
        (:func:`.fit.fit_disk_forces`; needs ``fringe_constant_N_per_m`` and
        ``thickness_m``), then reconciles the two sides of each disk pair (Newton's third
        law); ``fx_raw_N, fy_raw_N`` keep the per-disk result.
    jobs : int
        Processes for the per-disk fits (the result does not depend on it).
    blur_px : float or 'auto'
        With ``fit``: the camera's blur, a Gaussian's standard deviation in pixels
        (:func:`.fit.fit_disk_forces`); 0 fits ideal pixels. ``'auto'`` measures it from the
        disks' outer edges (:func:`.blur.estimate_blur_px`: the fringe channel's, else the disk
        channel's), not from the fit's misfit: on PeGS Step09 a blur lowers every disk's misfit
        (0.085 -> 0.071 at 2 px) while its pairs' two sides agree less (0.213 -> 0.236), so the
        misfit cannot tell the camera's blur from what else the point-force model misses near a
        contact. A frame whose edges show no step is fitted with 0, with a warning.
    leak : 'auto', None or (float, float)
        With ``fit``: the polariscope's first-order leak (:func:`..optics.intensity`, the term
        ``sin(2 pi N) (k1 cos 2 theta + k2 sin 2 theta)`` of an analyser or quarter-wave plate
        slightly off). ``'auto'`` estimates one (k1, k2) for the frame from its fringed disks
        and refits every disk with it (not applied when it is below LEAK_NEGLIGIBLE); None
        takes the polariscope as ideal; two numbers give it (a calibration of the set-up).
    info : dict, optional
        Filled with frame-level results: ``polariscope_leak`` ([k1, k2] or None),
        ``polariscope_leak_applied`` (whether the fits used it), ``polariscope_leak_disks`` (the
        disks it was estimated from) and ``polariscope_leak_source`` (what was done, in words);
        with ``box_px='auto'`` also ``box_px`` and ``box_tilt_deg``, the box found; with ``fit``
        ``blur_px`` (the blur the fits used) and ``blur_px_source``.

    Returns
    -------
    disks : dict of arrays
        ``frame, disk, x_px, y_px, r_px, x_m, y_m, r_m, g2`` and the stresses: ``g2`` is G^2, the mean squared
        gradient of the fringe channel (on [0, 1] of its bit depth, per px^2) over the disk's
        inner 0.9 of its radius (:func:`.gradient.disk_gradient_squared`), a fit-free measure
        of its load; ``info["g2_pressure_rank_correlation"]`` ranks it against the pressures. Then
        the disk's mean stress from its forces, :data:`.stress.STRESS_COLUMNS` (``sxx_Pa,
        syy_Pa, sxy_Pa`` in image axes, tension positive, and ``pressure_Pa``; NaN without
        ``thickness_m`` or where a row has no force: :func:`.stress.disk_stresses`).
    contacts : dict of arrays
        :data:`ANALYSIS_CONTACT_COLUMNS`, one row per contact per disk side; ``method`` is
        ``roi``, ``roi-unreadable`` (loaded, order too low to read: no force) or
        ``unloaded`` (touching, no photoelastic evidence: zero force); with ``fit``,
        ``fit``, ``fit-poor`` (forces given, relative residual above POOR_RESIDUAL),
        ``fit-failed``, or ``fit-skipped`` (a disk cut by the image border: not fitted, its
        pairs take the other side's fit); ``fit_note`` says why (empty otherwise).
    """
    method = choice(method, "method", ("roi", "fit"))
    if isinstance(leak, str):
        if leak != "auto":
            raise InputError(f"leak: expected 'auto', None or two numbers (k1, k2), got {leak!r}")
    elif leak is not None:
        leak = leak_coefficients(leak)
    info = {} if info is None else info
    if method == "fit" and (fringe_constant_N_per_m is None or thickness_m is None):
        raise InputError("method fit: needs the fringe constant and the thickness (the material)")
    auto_blur = isinstance(blur_px, str)
    if auto_blur and blur_px != "auto":
        raise InputError(f"blur_px: expected a number of pixels >= 0 or 'auto', got {blur_px!r}")
    if auto_blur and method != "fit":
        raise InputError("blur_px='auto': only the full-field fit models the camera's blur; use method='fit'")
    if not auto_blur:
        blur_px = positive_number(blur_px, "blur_px", allow_zero=True)
    auto_box = isinstance(box_px, str)
    if auto_box and box_px != "auto":
        raise InputError(f"box_px: expected (left, right, top, bottom) in px or 'auto', got {box_px!r}")
    if isinstance(box_tilt_deg, bool) or not isinstance(box_tilt_deg, numbers.Real) or not abs(box_tilt_deg) < 45:
        raise InputError(f"box_tilt_deg: expected a turn of the box under 45 degrees, got {box_tilt_deg!r}")
    box_tilt_deg = float(box_tilt_deg)
    if auto_box and box_tilt_deg != 0:
        raise InputError("box_tilt_deg: box_px='auto' finds its own tilt; give a box with the tilt, or 'auto' alone")
    walls_px = wall_segments(walls_px) if walls_px is not None else None
    found = detect_disks(disk_image, radius_range)
    scale = pixel_scale(found, px_per_m=px_per_m, disk_diameter_m=disk_diameter_m)
    n = len(found["disk"])
    disks = {"frame": np.full(n, frame, dtype=np.int64), "disk": np.asarray(found["disk"]),
             "x_px": found["x_px"], "y_px": found["y_px"], "r_px": found["r_px"]}
    if n == 0:
        warnings.warn(f"frame {frame}: no disks found in the radius range {tuple(radius_range)} px; "
                      "check --radius-range and --disk-channel", RuntimeWarning, stacklevel=2)
        disks.update(x_m=np.array([]), y_m=np.array([]), r_m=np.array([]), g2=np.array([]),
                     cut_by_border=np.array([], dtype=np.int64),
                     **{c: np.array([]) for c in STRESS_COLUMNS})
        return disks, {c: np.array([]) for c in ANALYSIS_CONTACT_COLUMNS}
    disks.update(x_m=disks["x_px"] / scale, y_m=disks["y_px"] / scale, r_m=disks["r_px"] / scale)
    fringes = to_float_image(fringe_image)
    if fringes.shape != np.asarray(disk_image).shape[:2]:
        raise InputError("fringe and disk channels differ in shape")
    disks["g2"] = disk_gradient_squared(fringes, disks["x_px"], disks["y_px"], disks["r_px"])
    disks["cut_by_border"] = cut_by_border(disks["x_px"], disks["y_px"], disks["r_px"], fringes.shape).astype(np.int64)
    if auto_box:
        box_tilt_deg = box_tilt(disks)
        box_px = packing_box(disks, box_tilt_deg)
        info.update(box_px=list(box_px), box_tilt_deg=box_tilt_deg)
    elif box_px is None and walls_px is None and method == "fit":
        warnings.warn(f"frame {frame}: method fit without walls: a disk that touches a wall is fitted without "
                      "that contact, so its forces cannot balance; give the walls (box_px, --box; walls_px, --wall) "
                      "or put them along the disks' bounding box (box_px='auto', --box-auto)", RuntimeWarning,
                      stacklevel=2)
    found_contacts = find_contacts(disks, fringes, gap_px=gap_px, box_px=box_px, box_tilt_deg=box_tilt_deg,
                                   walls_px=walls_px, evidence_ratio=evidence_ratio)
    rows = len(found_contacts["disk"])
    index = {d: k for k, d in enumerate(disks["disk"])}
    out = {c: [] for c in ANALYSIS_CONTACT_COLUMNS}
    for k in range(rows):
        d = index[found_contacts["disk"][k]]
        centre = (disks["x_px"][d], disks["y_px"][d])
        point = (found_contacts["x_px"][k], found_contacts["y_px"][k])
        if found_contacts["loaded"][k]:
            res = roi_force(fringes, centre, disks["r_px"][d], point, field=field, pnd_N_per_m=pnd_N_per_m,
                            px_per_m=scale)
            fx, fy, row_method = res["fx_N"], res["fy_N"], res["method"]
            order, roi_d, residual = res["fringe_order"], res["roi_d_px"], res["residual"]
            counted, ambiguous = res["order_counted"], res["ambiguous"]
        else:
            fx = fy = 0.0
            row_method, order, roi_d, residual = "unloaded", 0.0, np.nan, np.nan
            counted, ambiguous = 0.0, False
        out["frame"].append(frame)
        out["disk"].append(found_contacts["disk"][k])
        out["other"].append(found_contacts["other"][k])
        out["x_px"].append(point[0])
        out["y_px"].append(point[1])
        out["fx_N"].append(fx)
        out["fy_N"].append(fy)
        out["normal_N"].append(np.nan)       # resolved below, once the forces are final
        out["tangential_N"].append(np.nan)
        out["method"].append(row_method)
        out["fringe_order"].append(order)
        out["roi_d_px"].append(roi_d)
        out["order_counted"].append(counted)
        out["ambiguous"].append(int(ambiguous))
        out["residual"].append(residual)
        out["evidence"].append(found_contacts["evidence"][k])
        out["fx_raw_N"].append(fx)
        out["fy_raw_N"].append(fy)
        out["uncertainty_N"].append(np.nan)
        out["magnitude_uncertainty_N"].append(np.nan)
        out["direction_uncertainty_deg"].append(np.nan)
        out["final_magnitude_uncertainty_N"].append(np.nan)
        out["final_direction_uncertainty_deg"].append(np.nan)
        out["fit_note"].append("")
    contacts = {c: np.array(v, dtype=object if c in ("other", "method", "fit_note") else None)
                for c, v in out.items()}
    if method == "fit":
        blur_px = _frame_blur(blur_px, fringes, disk_image, fringe_image, disks, frame, info)
    if method == "fit" and len(contacts["disk"]):
        _fit_all(contacts, disks, fringes, field=field, fringe_constant=fringe_constant_N_per_m,
                 thickness=thickness_m, px_per_m=scale, jobs=int(jobs), leak=leak, blur_px=blur_px, info=info)
    _resolve_components(contacts, disks)
    disks.update(disk_stresses(disks, contacts, px_per_m=scale, thickness_m=thickness_m))
    info["g2_pressure_rank_correlation"] = g2_pressure_rank_correlation(disks)
    return disks, contacts


def _frame_blur(blur_px, fringes, disk_image, fringe_image, disks, frame, info):
    """The blur the frame's fits use (px): as given, or measured from the disks' edges; ``info``
    says which."""
    if blur_px != "auto":
        info.update(blur_px=float(blur_px), blur_px_source="given")
        return float(blur_px)
    channels = [("fringe channel", fringes)]
    if not np.array_equal(np.asarray(disk_image), np.asarray(fringe_image)):
        channels.append(("disk channel", to_float_image(disk_image)))
    reasons = []
    for name, channel in channels:
        edges = {}
        try:
            sigma = estimate_blur_px(channel, disks["x_px"], disks["y_px"], disks["r_px"], info=edges)
        except InputError as exc:
            reasons.append(f"{name}: {exc}")
            continue
        info.update(blur_px=sigma, blur_px_source=(
            f"measured on the {name}'s disk edges ({edges['blur_sectors']} stretches of {edges['blur_disks']} "
            f"disks, interquartile range {edges['blur_spread_px']:.2f} px)"))
        return sigma
    warnings.warn(f"frame {frame}: blur 'auto' fitted with no blur (0 px): " + "; ".join(reasons),
                  RuntimeWarning, stacklevel=3)
    info.update(blur_px=0.0, blur_px_source="not measurable (no disk edge against the background); 0 used")
    return 0.0


def _resolve_components(contacts, disks):
    """Normal (compression positive) and tangential (t = (-n_y, n_x)) force of every row with a force."""
    index = {d: k for k, d in enumerate(disks["disk"])}
    rows = np.array([index[d] for d in contacts["disk"]], dtype=np.int64)
    force = np.column_stack([contacts["fx_N"], contacts["fy_N"]]).astype(float)
    known = np.isfinite(force).all(axis=1)
    normal = np.full(len(rows), np.nan)
    tangential = np.full(len(rows), np.nan)
    if known.any():
        centres = np.column_stack([disks["x_px"][rows[known]], disks["y_px"][rows[known]]])
        points = np.column_stack([contacts["x_px"][known], contacts["y_px"][known]]).astype(float)
        normal[known], tangential[known] = normal_tangential(centres, points, force[known])
    contacts["normal_N"] = normal
    contacts["tangential_N"] = tangential


_WORKER = {}


class _DiskTask(NamedTuple):
    """One disk's fit (_fit_one): its centre, touching radius and contact points (px), the
    starting forces, which of them are guesses, the frame's typical force, the disk's one-fringe
    force (N), and whether its image is busy (DENSITY_BUSY)."""
    centre: np.ndarray
    radius: float
    points: np.ndarray
    start: np.ndarray
    doubtful: np.ndarray
    typical: float
    one_fringe: float
    busy: bool = False


def one_fringe_force(radius_m, fringe_constant_N_per_m):
    """The contact force that puts fringe order 1 half a radius in from the contact, N.

    Flamant's point load on a half-plane: sigma_1 - sigma_2 = 2 P cos(theta) / (pi t r), so the
    order 2 P / (pi r f_sigma) on the load's line is 1 at r = R / 2 when P = pi R f_sigma / 4.
    The scale of a disk's forces where no reading gives one.
    """
    return float(np.pi * radius_m * fringe_constant_N_per_m / 4.0)


def _init_worker(fringes, options):
    _WORKER["fringes"] = fringes
    _WORKER["options"] = options


def _inward_normals(centre, points):
    """Unit vectors from each contact point towards the disk's centre (K, 2)."""
    inward = centre - points
    inward /= np.hypot(inward[:, 0], inward[:, 1])[:, None]
    return inward


def _fit_one(task):
    """One disk's fit (a worker's job): from the ROI start, then by a global search when poor,
    then from the density of its fringes when still poor and fringed or busy."""
    fringes, options = _WORKER["fringes"], _WORKER["options"]
    centre, radius, points, start, doubtful, typical, one_fringe, busy = _DiskTask(*task)
    result = fit_disk_forces(fringes, centre, radius, points, start, uncertain=doubtful, **options)
    if result["residual"] > RETRY_RESIDUAL:
        # A poor fit: the start's relative magnitudes are wrong, not only its overall scale (a
        # strong chain whose ROI readings saturated, or contacts read as unloaded), so wider
        # scaled restarts do not help (they were tried: held-out p90 24-65 %). A random search
        # over the normal forces, from at least the frame's typical force, finds the basin.
        # Where it does not and the ROI's typical force is far from the disk's one-fringe force
        # (the ROI method misreads crowded fringes), the search is made again from that.
        inward = _inward_normals(centre, points)
        levels = [typical]
        if typical <= 0 or abs(np.log(one_fringe / typical)) >= np.log(ONE_FRINGE_APART):
            levels.append(one_fringe)
        for level in levels:
            if result["residual"] <= RETRY_RESIDUAL:
                break
            weak = np.hypot(start[:, 0], start[:, 1]) < level
            floored = np.where(weak[:, None], level * inward, start)
            rescan = fit_disk_forces(fringes, centre, radius, points, floored, search=SEARCH_SETS, restarts=(1.0,),
                                     accept_residual=RETRY_RESIDUAL, **options)
            if rescan["residual"] < result["residual"]:
                result = rescan
        if result["residual"] > RETRY_RESIDUAL and (busy or result.get("max_order", 0.0) >= DENSITY_MIN_ORDER):
            # Still poor: at tens of fringes the misfit's basins are a few per cent wide in the
            # forces' proportions, and the searches' sets seldom land in one (the held-out
            # frames at 8 x their load: a chain of ~2,000 N contacts along a wall, the typical
            # force 165 N). The density of the fringes is smooth in the forces, and its fit
            # (fringe_density) brings them within a few per cent: a start for one more fit.
            dense = density_forces(fringes, centre, radius, points, max(levels),
                                   fringe_constant_N_per_m=options["fringe_constant_N_per_m"],
                                   thickness_m=options["thickness_m"], px_per_m=options["px_per_m"],
                                   blur_px=options.get("blur_px", 0.0))
            if dense is not None:
                refit = fit_disk_forces(fringes, centre, radius, points, dense["forces_N"], **options)
                if refit["residual"] < result["residual"]:
                    result = refit
    return result


def _rms_misfit(result):
    """A fit's RMS intensity misfit: how two fits of one disk compare (their relative residuals
    divide by different scales; a fit that ends flat reports the image's own spread as its scale)."""
    return result["residual"] * abs(result["scale"])


def _refit_one(item):
    """A disk's fit from given forces with given options (a worker's job): ``(task, forces, options)``."""
    task, forces, options = item
    centre, radius, points = task[:3]
    return fit_disk_forces(_WORKER["fringes"], centre, radius, points, forces, **options)


def _check_scales(tasks, results, fringes, options):
    """Refit, with the frame's intensity scale, the disks whose own fit let the scale collapse.

    Each disk's fit solves its intensity scale b with its forces. Where the fringes do not fix
    b (an unloaded disk, or one below half a fringe, where ``b sin^2(pi N) ~ b pi^2 N^2`` is
    fixed, not b and N apart), b can run off to a small value with large forces behind it, or
    the other way: on PeGS Step09 b ran from 0.06 to 1.33 where the fringed, well-fitted disks
    agree on 0.2-0.35, and unloaded-looking disks were given strong patterns. In dark field the
    frame's b is the median over the disks that reached SCALE_ORDER with a good residual; a disk
    whose b is off it by more than SCALE_FACTOR either way (vignetting changes b by ~15 %) is
    refitted with it. In light field each disk's b is the frame's contrast times its own
    unloaded level, within CONTRAST_FACTOR (:func:`_light_field_scales`). The refit is kept
    unless its RMS misfit grows by more than SCALE_SLACK x b. The
    refit starts from the disk's own forces and from a push of FLAT_START x its task's typical
    force along each normal, and the lower misfit of the two counts (a disk fitted flat, every
    force 0, only from the push: from its zeros the fit cannot move).
    Runs in this process after the pool, disk by disk in a fixed order: the same for any jobs.
    ``options`` are fit_disk_forces's (field, material, scale).
    """
    scale = np.array([r["scale"] for r in results], dtype=float)
    order = np.array([r.get("max_order", np.nan) for r in results], dtype=float)
    residual = np.array([r["residual"] for r in results], dtype=float)
    # bool even when no disk was fitted (every one cut by the border): [] is a float array.
    fitted = np.array([bool(r["success"]) and np.all(np.isfinite(r["forces_N"])) for r in results], dtype=bool)
    trusted = fitted & (order >= SCALE_ORDER) & (residual <= RETRY_RESIDUAL) & (scale > 0)
    if trusted.sum() < SCALE_MIN_DISKS:
        return results
    if options.get("field", "light") == "light":
        target, factor = _light_field_scales(results, scale, residual, trusted, fitted)
    else:
        target = np.full(len(results), float(np.median(scale[trusted])))
        factor = np.full(len(results), SCALE_FACTOR)
    with np.errstate(invalid="ignore", divide="ignore"):
        off = fitted & np.isfinite(target) & ~(np.abs(np.log(scale / target)) <= np.log(factor))
    results = list(results)
    for j in np.flatnonzero(off):
        centre, radius, points = tasks[j][:3]
        own = results[j]["forces_N"]
        # A small push along the normals (the task's typical force) is a start of its own: a
        # disk fitted flat (every force 0) cannot move from its zeros, a stationary point of
        # the misfit (the ideal fringes are quadratic in the forces there), and with the
        # frame's scale the push finds what weak fringes say (PeGS Step09: 0.2-2 N where it
        # said 0). And a disk whose own scale ran off with large forces behind it (b < 0 on
        # disk 4 of PeGS Step09-0003, which shows no fringes: 186 N) keeps them in a refit from
        # them (149 N at 9 x its own misfit), where the push finds the weak pattern the image
        # shows (0.4 N).
        push = FLAT_START * tasks[j][5] * _inward_normals(centre, points)
        refit, rms_frame = None, np.inf
        for start in ((push,) if not np.any(own) else (own, push)):
            trial = fit_disk_forces(fringes, centre, radius, points, start, fixed_scale=target[j], **options)
            trial_rms = _rms_misfit(trial)
            if trial["success"] and trial_rms < rms_frame:
                refit, rms_frame = trial, trial_rms
        if refit is None:
            continue
        rms_own = _rms_misfit(results[j])
        if rms_frame <= rms_own + SCALE_SLACK * target[j]:
            results[j] = refit
    return results


def _light_field_scales(results, scale, residual, trusted, fitted):
    """Each light-field disk's intensity scale b from the frame's contrast, and the factor a
    disk's own b may be off it (_check_scales).

    In light field an unloaded pixel shows a + b (``unloaded_level``), and the contrast
    b / (a + b) is the polariscope's and the camera's (its dark level a), the same over the
    frame: vignetting scales a and b alike (held-out frames with 30 % fall-off: b 0.77-0.96
    over the disks, the contrast 0.973-0.995). A fit that matches its image fixes a + b whatever
    its forces (below half a fringe the image is a + b - b pi^2 N^2), so such a disk's b is the
    frame's contrast times its own unloaded level, and it may be off that by CONTRAST_FACTOR,
    not the SCALE_FACTOR that vignetting asks of one b for all. A disk whose fit misses its
    image (relative residual above RETRY_RESIDUAL) has no level to trust: it gets the contrast
    times the good disks' median level, within SCALE_FACTOR, as in dark field.
    A fit that let its b fall where its fringes do not fix it (b sin^2(pi N) fixes b N^2)
    reads high orders from weak fringes, so passes the order test, but a low contrast (weak
    held-out frames, 5 N: 0.39-0.66 beside 0.96-0.97): the frame's contrast is the median over
    the trusted disks within CONTRAST_FACTOR of the highest, and contrasts above CONTRAST_MAX
    (a < 0) are not the polariscope's."""
    count = len(results)
    level = np.array([r.get("unloaded_level", np.nan) for r in results], dtype=float)
    with np.errstate(invalid="ignore", divide="ignore"):
        contrast = np.where(level > 0, scale / level, np.nan)
    usable = trusted & fitted & (contrast > 0) & (contrast <= CONTRAST_MAX)
    good = fitted & (level > 0) & (residual <= RETRY_RESIDUAL)
    if not usable.any():
        return np.full(count, np.nan), np.full(count, SCALE_FACTOR)
    top = usable & (contrast >= np.max(contrast[usable]) / CONTRAST_FACTOR)
    frame_contrast = float(np.median(contrast[top]))
    typical_level = float(np.median(level[good])) if good.any() else np.nan
    target = frame_contrast * np.where(good, level, typical_level)
    return target, np.where(good, CONTRAST_FACTOR, SCALE_FACTOR)


def _leak_fits(tasks, results, trusted, options, leak, mapper):
    """The trusted disks refitted with a given leak, from their forces in ``results``, each with
    its misfit and Jacobians (fit.fit_disk_forces ``with_leak_jacobian``)."""
    leaky = dict(options, leak=leak, with_leak_jacobian=True)
    return dict(zip(trusted, mapper(_refit_one, [(tasks[j], results[j]["forces_N"], leaky) for j in trusted])))


def _leak_normal_equations(fits):
    """Cost, gradient and Gauss-Newton Hessian of the frame's misfit in the leak, each disk's
    forces at their optimum for it (variable projection again: the forces are profiled out).

    Each disk counts by its mean squared misfit over its intensity scale, so bright and dim,
    large and small disks weigh alike. At a disk's optimum its misfit r is orthogonal to its
    force Jacobian J_p, so the profile's gradient is ``J_k^T r``, and its Hessian the Schur
    complement ``J_k^T J_k - J_k^T J_p (J_p^T J_p)^-1 J_p^T J_k``: what the forces cannot take up.
    """
    cost, gradient, hessian = 0.0, np.zeros(2), np.zeros((2, 2))
    for fit in fits.values():
        weight = 1.0 / (fit["scale"] ** 2 * fit["pixels"])
        r, jp, jk = fit["fun"], fit["jacobian"], fit["leak_jacobian"]
        cost += weight * float(r @ r)
        gradient += weight * (jk.T @ r)
        cross = jp.T @ jk
        hessian += weight * (jk.T @ jk - cross.T @ np.linalg.lstsq(jp.T @ jp, cross, rcond=None)[0])
    return cost, gradient, hessian


def _estimate_leak(tasks, results, options, mapper):
    """The frame's polariscope leak (k1, k2) (or None), the number of disks it rests on, and
    those disks' fits at it (by index; empty where no refit was made).

    The leak is a property of the polariscope, not of a disk: one (k1, k2) for the frame,
    fitted to the disks whose fringes fix it (they reach LEAK_ORDER with a good residual, at
    least LEAK_MIN_DISKS of them), with each disk's forces refitted for every trial leak.
    Gauss-Newton on the two unknowns (damped), from the ideal polariscope (0, 0), whose first
    fits bring their Jacobians: at most LEAK_ITERATIONS steps, each a refit of those disks,
    ending at the first step that does not lower their misfit. On held-out frames rendered
    with a leak of (-0.2, +0.15) the first step lands near (-0.16, +0.13) and the next two
    within 0.006 of it; on Step09 the first step is where the misfit is least.
    """
    # The fits of the first pass carry their Jacobians in the leak at (0, 0) (those refitted
    # with the frame's scale do not, and do not count: their scale is not their own).
    trusted = [j for j, r in enumerate(results)
               if r["success"] and np.all(np.isfinite(r["forces_N"])) and "leak_jacobian" in r
               and r.get("max_order", 0.0) >= LEAK_ORDER and r["residual"] <= RETRY_RESIDUAL]
    if len(trusted) < LEAK_MIN_DISKS:
        return None, len(trusted), {}
    leak = np.zeros(2)
    fits = {j: results[j] for j in trusted}
    cost, gradient, hessian = _leak_normal_equations(fits)
    damping = 1e-3
    for iteration in range(LEAK_ITERATIONS):
        try:
            step = -np.linalg.solve(hessian + damping * np.diag(np.diag(hessian)), gradient)
        except np.linalg.LinAlgError:
            return None, len(trusted), {}
        if iteration == 0 and np.hypot(*step) < 0.5 * LEAK_NEGLIGIBLE:
            # The ideal polariscope's neighbourhood: the first Gauss-Newton step is the estimate
            # (no refits), and it will not be applied.
            return (float(step[0]), float(step[1])), len(trusted), {}
        trial = leak + step
        if not np.all(np.abs(trial) < LEAK_LIMIT):
            damping *= 10.0
            continue
        current = [fits.get(j, r) for j, r in enumerate(results)]
        trial_fits = _leak_fits(tasks, current, trusted, options, tuple(trial), mapper)
        trial_cost, trial_gradient, trial_hessian = _leak_normal_equations(trial_fits)
        if not trial_cost < cost:
            break       # the profile is flat here: a refit round per further try buys nothing
        leak, fits, cost, gradient, hessian = trial, trial_fits, trial_cost, trial_gradient, trial_hessian
        damping /= 3.0
        if np.hypot(*step) < LEAK_STEP_TOL:
            break
    if not leak.any():      # no step lowered the misfit: the ideal polariscope fits best
        return (0.0, 0.0), len(trusted), {}
    return (float(leak[0]), float(leak[1])), len(trusted), fits


def _apply_leak(tasks, results, fringes, options, leak, mapper, done=()):
    """Every fitted disk refitted with the frame's leak (from its own forces), then the scale
    check again; a refit that fails keeps the disk's fit without it. The disks in ``done``
    are fitted with it already (the estimate's own disks)."""
    leaky = dict(options, leak=leak)
    todo = [j for j, r in enumerate(results)
            if j not in done and r["success"] and np.all(np.isfinite(r["forces_N"]))]
    out = list(results)
    for j, refit in zip(todo, mapper(_refit_one, [(tasks[j], results[j]["forces_N"], leaky) for j in todo])):
        if refit["success"]:
            out[j] = refit
    return _check_scales(tasks, out, fringes, leaky)


def _balancing_rest(centre, points, forces, known):
    """``forces`` with its unknown rows (``~known``) replaced by the forces that balance the
    known ones, least in ``sum N^2 + TANGENTIAL_COST T^2`` over the unknown contacts (normal N
    and tangential T): a contact pushes along its normal unless balance asks otherwise."""
    out = np.where(known[:, None], forces, 0.0)
    unknown = np.flatnonzero(~known)
    if not len(unknown):
        return out
    inward = _inward_normals(centre, points[unknown])
    tangent = np.column_stack([-inward[:, 1], inward[:, 0]])
    constraints = equilibrium_matrix(centre, points)
    columns = np.column_stack([2 * unknown, 2 * unknown + 1])
    # Forces on the unknown contacts in the weighted coordinates z = (N, sqrt(c) T).
    on_normal = np.einsum("rkc,kc->rk", constraints[:, columns], inward)
    on_tangent = np.einsum("rkc,kc->rk", constraints[:, columns], tangent) / np.sqrt(TANGENTIAL_COST)
    z = np.linalg.lstsq(np.hstack([on_normal, on_tangent]), -constraints @ out.ravel(), rcond=None)[0]
    n, t = z[:len(unknown)], z[len(unknown):] / np.sqrt(TANGENTIAL_COST)
    out[unknown] = n[:, None] * inward + t[:, None] * tangent
    return out


def _from_neighbours(tasks, results, mates, options, mapper):
    """Refit each disk whose fit is still poor from its well-fitted neighbours' forces on it.

    Newton's third law: where disk m fitted well, its contact with disk j puts minus its force
    on j. A poor disk (relative residual above RETRY_RESIDUAL) whose every own search missed
    the basin (a 2 x 2 square of 2.54 mm PSM-1 disks under 67 N a column: one disk of four
    fitted at 0.77, then flat, where its three neighbours fitted at 0.11) starts again from
    those forces, its other contacts balancing them (_balancing_rest), and keeps the refit when
    its RMS intensity misfit is lower. A disk fitted well so takes its part in the next pass,
    up to NEIGHBOUR_PASSES; a disk is tried again only when it has a new good neighbour.
    ``mates[j]`` lists ``(i, m, q)``: contact i of disk j is contact q of disk m. Each pass
    starts from the fits before it: the same for any jobs.
    """
    out, tried = list(results), {}
    for _ in range(NEIGHBOUR_PASSES):
        todo, items = [], []
        for j, (task, result) in enumerate(zip(tasks, out)):
            if not (result["success"] and result["residual"] > RETRY_RESIDUAL):
                continue
            centre, _, points = task[:3]
            forces, known = np.zeros_like(points), np.zeros(len(points), dtype=bool)
            for i, m, q in mates[j]:
                mate = out[m]
                if mate["success"] and mate["residual"] <= RETRY_RESIDUAL and np.all(np.isfinite(mate["forces_N"][q])):
                    forces[i], known[i] = -mate["forces_N"][q], True
            if not known.any() or tried.get(j) == tuple(np.flatnonzero(known)):
                continue
            tried[j] = tuple(np.flatnonzero(known))
            balanced = _balancing_rest(centre, points, forces, known)
            # More starts: the same with a push added along the normals of the contacts that
            # the balance leaves slack, at each of NEIGHBOUR_PUSHES x the task's typical force.
            # From the balance alone, the square's two lower disks under 100 N a column (side
            # forces 9.4 N, started at 0) settled at a residual of 0.76 with none; from side
            # forces of 3-13 N they find them (0.14), from 2 N or 16 N they do not.
            inward = _inward_normals(centre, points)
            slack = ~known & (np.sum(balanced * inward, axis=1) < task[5])
            starts = [balanced] + [np.where(slack[:, None], balanced + level * task[5] * inward, balanced)
                                   for level in (NEIGHBOUR_PUSHES if slack.any() else ())]
            todo.append((j, len(starts)))
            items += [(task, start, options) for start in starts]
        if not todo:
            break
        fits, improved = iter(mapper(_refit_one, items)), list(out)
        for j, count in todo:
            kept = [f for f in (next(fits) for _ in range(count)) if f["success"]]
            best = min(kept, key=_rms_misfit) if kept else None
            if best is not None and _rms_misfit(best) < _rms_misfit(out[j]):
                improved[j] = best
        out = improved
    return out


def _first_pass_options(options, leak):
    """The first fits' options: an estimate of the leak (``leak='auto'``) starts from their
    Jacobians in it, at the ideal polariscope; a leak given (or None) is in them already."""
    if isinstance(leak, str):
        return dict(options, leak=None, with_leak_jacobian=True)
    return dict(options, leak=leak)


def _fitted(tasks, fringes, options, leak, info, mapper, mates):
    """Every disk's fit: the first pass (``mapper`` runs it over the disks, in a pool or not),
    the scale check, the poor disks refitted from their neighbours (``mates``, see
    _from_neighbours), and the polariscope's leak, estimated (``leak='auto'``), given or not
    (None, or in the first fits already when given); what was done goes into ``info``. Last,
    the disks with a side that pulls are refitted with their contacts held to pushing."""
    given = None if isinstance(leak, str) else leak
    results = _check_scales(tasks, mapper(_fit_one, tasks), fringes, dict(options, leak=given))
    results = _from_neighbours(tasks, results, mates, _first_pass_options(options, leak), mapper)
    if isinstance(leak, str):
        estimate, used, fitted = _estimate_leak(tasks, results, options, mapper)
        info.update(polariscope_leak=list(estimate) if estimate is not None else None, polariscope_leak_disks=used,
                    polariscope_leak_applied=False)
        if estimate is None and used < LEAK_MIN_DISKS:
            info["polariscope_leak_source"] = (f"not estimated: {used} disks reach order {LEAK_ORDER:g} with a good "
                                               f"fit, {LEAK_MIN_DISKS} needed")
        elif estimate is None:
            info["polariscope_leak_source"] = f"not estimated: the fits of {used} disks do not fix it"
        elif np.hypot(*estimate) < LEAK_NEGLIGIBLE:
            info["polariscope_leak_source"] = (f"estimated from {used} disks, below {LEAK_NEGLIGIBLE:g}: not applied "
                                               "(an ideal polariscope)")
        else:
            info.update(polariscope_leak_source=f"estimated from {used} disks, applied", polariscope_leak_applied=True)
            results = [fitted.get(j, r) for j, r in enumerate(results)]
            results = _apply_leak(tasks, results, fringes, options, estimate, mapper, done=set(fitted))
    elif leak is not None:
        info.update(polariscope_leak=list(leak), polariscope_leak_disks=0, polariscope_leak_source="given",
                    polariscope_leak_applied=True)
    else:
        info.update(polariscope_leak=None, polariscope_leak_disks=0, polariscope_leak_source="none (ideal polariscope)",
                    polariscope_leak_applied=False)
    used = tuple(info["polariscope_leak"]) if info.get("polariscope_leak_applied") else None
    return _pushing(tasks, results, fringes, dict(options, leak=used), mapper)


def _pulling(task, forces):
    """Which of a disk's sides pull: a normal force below -PULL_TOL of its largest force (K,)."""
    centre, _, points = task[:3]
    normal = np.sum(forces * _inward_normals(centre, points), axis=1)
    return normal < -PULL_TOL * float(np.max(np.hypot(*forces.T)))


def _pulls(task, result):
    """Whether a fitted disk has a side that pulls (:func:`_pulling`)."""
    forces = result["forces_N"]
    if not (result["success"] and np.all(np.isfinite(forces))):
        return False
    return bool(np.any(_pulling(task, forces)))


def _pushing(tasks, results, fringes, options, mapper):
    """Disks with a side that pulls refitted from their forces with every contact held to
    pushing (fit.fit_disk_forces ``push_only``), then the scale check with the same hold.

    Contacts only push. The fringes do not see a force's sign, and a weak contact's
    direction is loosely fixed, so 9-11 of the ~100 fitted sides of a PeGS Step09 frame pulled,
    all weak (0.15-4.2 N). The first fits stay free (the leak's estimate trusts their
    residuals; held, a weak frame lost it, bench/RESULTS.md); the final ones are held.
    ``options`` are the final fits' (with the frame's leak, if applied).
    """
    held = dict(options, push_only=True)
    todo = [j for j, (task, result) in enumerate(zip(tasks, results)) if _pulls(task, result)]
    if not todo:
        return results
    items = []
    for j in todo:
        own = results[j]["forces_N"]
        # Two starts: the free fit's forces, and the same with its pulling sides set to zero.
        # From the first, the hold can only turn a pulling side's force along the rim (disk 16
        # of PeGS Step09-0001: its side on disk 8 went from a 2.3 N pull to a 6.3 N shear, at
        # 1.4 x the free fit's misfit), where the second finds the side unloaded (0.8 N, at
        # 0.7 x the misfit of the first; disk 8 puts 0.3 N on that contact).
        released = np.where(_pulling(tasks[j], own)[:, None], 0.0, own)
        items += [(tasks[j], own, held), (tasks[j], released, held)]
    fits = list(mapper(_refit_one, items))
    out = list(results)
    for j, pair in zip(todo, zip(fits[0::2], fits[1::2])):
        kept = [f for f in pair if f["success"]]
        if kept:
            out[j] = min(kept, key=_rms_misfit)
    return _check_scales(tasks, out, fringes, held)


def _joint_step(contacts, tasks, task_rows, results):
    """The contact forces of the packing-level step (:func:`.joint.joint_forces`): the disks fitted
    well (method ``fit``, relative residual <= JOINT_RESIDUAL, a finite covariance) inform their
    contacts and are held to balance; None where no disk qualifies or the solve fails (the
    weighted sides then stand). Returns (forces, covariance) as :func:`.joint.joint_forces` with
    its covariance, or None."""
    methods = contacts["method"].astype(str)
    blocks = []
    for task, rows, result in zip(tasks, task_rows, results):
        covariance = result.get("covariance_N2")
        if (not result["success"] or covariance is None or not np.all(np.isfinite(result["forces_N"]))
                or not np.all(np.isfinite(covariance)) or not np.all(methods[rows] == "fit")
                or not result["residual"] <= JOINT_RESIDUAL):
            continue
        blocks.append((rows, result["forces_N"], covariance, task[0], task[2], True))
    if not blocks:
        return None
    forces, covariance = joint_forces(contacts["disk"], contacts["other"], blocks, with_covariance=True)
    return None if forces is None else (forces, covariance)


def _touching_radius(disks, row_of, d, others):
    """Disk d's radius as its touching neighbours imply it: touching disks touch, so each
    neighbour at centre distance D says ``R_d = D R_d / (R_d + R_o)``; their median, or the
    detected radius when d touches no disk.

    Detected radii carry a common bias of a fraction of a pixel (dark rims, blur); the
    fitted pixels nearest a contact, where the point-force field is steepest, feel it most.
    ``row_of`` maps a disk id, as a string (the contacts' ``other``), to its row.
    """
    r = float(disks["r_px"][d])
    implied = []
    for o in (row_of.get(str(other)) for other in others):
        if o is None:           # a wall
            continue
        distance = float(np.hypot(disks["x_px"][o] - disks["x_px"][d], disks["y_px"][o] - disks["y_px"][d]))
        implied.append(distance * r / (r + float(disks["r_px"][o])))
    return float(np.median(implied)) if implied else r


def _fit_all(contacts, disks, fringes, *, field, fringe_constant, thickness, px_per_m, jobs=1, leak="auto", blur_px=0.0,
             info=None):
    """Replace the ROI forces by full-field fits, disk by disk (``jobs`` processes), then reconcile.

    ``leak``: 'auto' (estimated from the frame's fringed disks, :func:`_estimate_leak`), None
    (an ideal polariscope) or (k1, k2); what was used goes into ``info``.
    """
    methods = contacts["method"].astype(str)
    read = methods == "roi"
    magnitudes = np.hypot(contacts["fx_N"][read].astype(float), contacts["fy_N"][read].astype(float))
    if len(magnitudes):
        typical = float(np.median(magnitudes))
    else:
        # No force read (every contact unreadable, or so crowded that it looked unloaded): the
        # force that puts one fringe half a radius from a contact (Flamant, 2 P / (pi r f_sigma)
        # = 1 at r = R / 2), the scale at which the searches for a disk's forces look. It was
        # 1 N: the loose packing of 2.54 mm PSM-1 disks under 402 N (33 N a column) kept every
        # force at zero.
        typical = one_fringe_force(float(np.median(disks["r_px"])) / px_per_m, fringe_constant)
    index = {d: k for k, d in enumerate(disks["disk"])}
    row_of = {str(d): k for d, k in index.items()}
    tasks, task_rows = [], []
    cut = np.asarray(disks["cut_by_border"]).astype(bool)     # analyze_frame's, from the fringes' shape
    for disk in np.unique(contacts["disk"]):
        rows = np.flatnonzero(contacts["disk"] == disk)
        d = index[disk]
        centre = np.array([disks["x_px"][d], disks["y_px"][d]])
        if cut[d]:
            # Cut by the image border: contacts beyond it are unknown, so no balanced set of
            # the visible ones is its load. Not fitted; its pairs take their other sides' fits.
            contacts["method"][rows] = "fit-skipped"
            contacts["fit_note"][rows] = "cut by the image border: its contacts beyond the frame are unknown"
            contacts["fx_raw_N"][rows] = contacts["fy_raw_N"][rows] = np.nan
            contacts["residual"][rows] = np.nan
            continue
        points = np.column_stack([contacts["x_px"][rows], contacts["y_px"][rows]]).astype(float)
        inward = _inward_normals(centre, points)
        start = np.column_stack([contacts["fx_N"][rows], contacts["fy_N"][rows]]).astype(float)
        # Unreadable contacts start as a small push along the normal and are scanned first
        # (fit.fit_disk_forces); unloaded ones start at zero (a disk that stays flat is pushed
        # off zero by the scale check, _check_scales).
        unread = methods[rows] == "roi-unreadable"
        start[unread] = FLAT_START * typical * inward[unread]
        # ROI readings whose fringe count was ambiguous are guesses too.
        doubtful = unread | ((methods[rows] == "roi") & (contacts["ambiguous"][rows].astype(int) == 1))
        radius = _touching_radius(disks, row_of, d, contacts["other"][rows])
        tasks.append(_DiskTask(centre, radius, points, start, doubtful, typical,
                               one_fringe_force(radius / px_per_m, fringe_constant)))
        task_rows.append(rows)
    # How busy each disk's image is against the frame's quietest (DENSITY_BUSY): the density's
    # start is tried on a poor disk fitted flat only where its image is busy.
    energy = np.array([mean_gradient_energy(fringes, *task[:3]) for task in tasks])
    quiet = np.nanmin(energy) if np.any(np.isfinite(energy)) else np.nan
    tasks = [task._replace(busy=bool(np.isfinite(quiet) and e >= DENSITY_BUSY * quiet))
             for task, e in zip(tasks, energy)]
    # Which contact of which fitted disk is each disk-disk contact's other side.
    side = {(str(contacts["disk"][row]), str(contacts["other"][row])): (j, i)
            for j, rows in enumerate(task_rows) for i, row in enumerate(rows)}
    mates = [[] for _ in tasks]
    for (d, o), (j, i) in side.items():
        if (o, d) in side:
            mates[j].append((i, *side[(o, d)]))
    options = dict(field=field, fringe_constant_N_per_m=fringe_constant, thickness_m=thickness, px_per_m=px_per_m,
                   blur_px=blur_px)
    first = _first_pass_options(options, leak)
    if jobs > 1 and len(tasks) > 1:
        from concurrent.futures import ProcessPoolExecutor

        # Each disk's fit depends on its own inputs only, so the result is the same for any jobs.
        with ProcessPoolExecutor(max_workers=jobs, initializer=_init_worker, initargs=(fringes, first)) as pool:
            def mapper(function, items):
                return list(pool.map(function, items, chunksize=max(1, len(items) // (4 * jobs))))

            results = _fitted(tasks, fringes, options, leak, info, mapper, mates)
    else:
        _init_worker(fringes, first)
        results = _fitted(tasks, fringes, options, leak, info, lambda function, items: [function(i) for i in items],
                          mates)
    for rows, result in zip(task_rows, results):
        forces = result["forces_N"]
        ok = result["success"] and np.all(np.isfinite(forces))
        contacts["fx_raw_N"][rows] = forces[:, 0]
        contacts["fy_raw_N"][rows] = forces[:, 1]
        contacts["uncertainty_N"][rows] = result["uncertainty_N"]
        covariance = result.get("covariance_N2")
        if covariance is not None:
            contacts["magnitude_uncertainty_N"][rows], contacts["direction_uncertainty_deg"][rows] = (
                force_uncertainties(forces, covariance))
        contacts["residual"][rows] = result["residual"]
        if not ok:
            contacts["method"][rows] = "fit-failed"
            contacts["fit_note"][rows] = (str(result["message"]) if not result["success"]
                                          else "the fit gave forces that are not finite")
        elif result["residual"] > POOR_RESIDUAL:
            contacts["method"][rows] = "fit-poor"
            contacts["fit_note"][rows] = (f"relative residual {result['residual']:.3g} > {POOR_RESIDUAL:g}: the "
                                          "fitted fringes miss the image by more than their contrast (a contact "
                                          "missing, a wall not given?)")
        else:
            contacts["method"][rows] = "fit"
    # Newton's third law: each disk pair's two fits become one force, opposite on the two
    # disks. First the sides weighted by how well their disks' fringe patterns were matched
    # (inverse square of the relative residual): a side stuck in a wrong minimum hardly counts.
    # A side with no fitted force (skipped, or failed without one) counts for nothing. Then, where
    # the fits' covariances allow it, the joint estimate (joint.joint_forces) replaces that.
    raw = np.column_stack([contacts["fx_raw_N"], contacts["fy_raw_N"]]).astype(float)
    known = np.all(np.isfinite(raw), axis=1)
    weight = np.where(known, 1.0 / np.maximum(np.nan_to_num(contacts["residual"].astype(float), nan=1.0), 1e-3) ** 2,
                      0.0)
    unknown, sign, count = contact_unknowns(contacts["disk"], contacts["other"])
    total = np.bincount(unknown, weights=weight, minlength=count)
    signed = np.where(known[:, None], raw, 0.0) * (weight * sign)[:, None]
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.column_stack([np.bincount(unknown, weights=signed[:, i], minlength=count) for i in (0, 1)]) \
            / total[:, None]
    forces = np.where((total[unknown] > 0)[:, None], sign[:, None] * mean[unknown], np.nan)
    fx, fy = forces[:, 0].copy(), forces[:, 1].copy()
    joint = _joint_step(contacts, tasks, task_rows, results)
    if joint is not None:
        joint, covariance = joint
        have = np.all(np.isfinite(joint), axis=1)
        fx[have], fy[have] = joint[have, 0], joint[have, 1]
        # The final force's error bars where the joint step gave it (the weighted sides have none).
        rows = np.flatnonzero(have)
        (contacts["final_magnitude_uncertainty_N"][rows],
         contacts["final_direction_uncertainty_deg"][rows]) = force_uncertainties(joint[rows], covariance[rows])
    contacts["fx_N"] = fx
    contacts["fy_N"] = fy
    _calibrate_bars(contacts, info)


#: The error-bar columns that :func:`_calibrate_bars` widens (each scales as the covariance's root).
BAR_COLUMNS = ("uncertainty_N", "magnitude_uncertainty_N", "direction_uncertainty_deg",
               "final_magnitude_uncertainty_N", "final_direction_uncertainty_deg")


def _calibrate_bars(contacts, info):
    """Widen the frame's error bars by what its two-sided pairs say (BAR_PAIR_MEDIAN); the
    factor and the pairs behind it go into ``info`` (1 where too few pairs or none too wide).

    A covariance scaled by s^2 leaves the packing-level step's forces as they are (its weights
    all scale alike) and its own covariance scaled by s^2, so every bar scales by s.
    """
    unknown, _, count = contact_unknowns(contacts["disk"], contacts["other"])
    raw = np.column_stack([contacts["fx_raw_N"], contacts["fy_raw_N"]]).astype(float)
    u = contacts["uncertainty_N"].astype(float)
    usable = ((contacts["method"].astype(str) == "fit") & np.all(np.isfinite(raw), axis=1) & np.isfinite(u)
              & (u > 0))
    # The two rows of a pair share an unknown (a wall contact has one row): sums over each
    # unknown's usable rows, kept where both rows are usable, give F_a + F_b and u_a^2 + u_b^2.
    rows = unknown[usable]
    pair = np.bincount(rows, minlength=count) == 2
    total = [np.bincount(rows, raw[usable, i], minlength=count)[pair] for i in (0, 1)]
    ratios = np.hypot(*total) / np.sqrt(np.bincount(rows, u[usable] ** 2, minlength=count)[pair])
    scale = 1.0
    if len(ratios) >= BAR_MIN_PAIRS:
        scale = max(1.0, float(np.median(ratios)) / BAR_PAIR_MEDIAN)
    for column in BAR_COLUMNS:
        contacts[column] = contacts[column].astype(float) * scale
    info.update(uncertainty_scale=scale, uncertainty_scale_pairs=int(len(ratios)))
