"""Synthetic jammed packings with balanced contact forces, as scene dicts.

Used for held-out test frames and benchmarks. The geometry comes from
minimising a soft-disk overlap energy in a box; the forces from alternating
projections between (a) the affine set where every disk is in force and
torque equilibrium, with one unknown per contact shared by both disks
(Newton's third law by construction), and (b) the friction cone
``N >= 0, |T| <= mu N``. The walls take whatever load balances the disks.
"""

import numpy as np
from scipy import optimize, sparse
from scipy.sparse import linalg as splinalg
from scipy.spatial import cKDTree

from .._shared.errors import NumericalError
from .._shared.validation import positive_number


def _overlap_energy(flat, radii, width, height):
    xy = flat.reshape(-1, 2)
    grad = np.zeros_like(xy)
    energy = 0.0
    tree = cKDTree(xy)
    pairs = tree.query_pairs(2 * radii.max(), output_type="ndarray")
    if len(pairs):
        i, j = pairs[:, 0], pairs[:, 1]
        d = xy[j] - xy[i]
        dist = np.hypot(d[:, 0], d[:, 1])
        overlap = radii[i] + radii[j] - dist
        hit = overlap > 0
        i, j, d, dist, overlap = i[hit], j[hit], d[hit], dist[hit], overlap[hit]
        energy += 0.5 * np.sum(overlap**2)
        g = (overlap / np.maximum(dist, 1e-12))[:, None] * d
        np.add.at(grad, i, g)
        np.add.at(grad, j, -g)
    for axis, size in ((0, width), (1, height)):
        low = radii - xy[:, axis]
        high = xy[:, axis] + radii - size
        energy += 0.5 * np.sum(np.clip(low, 0, None) ** 2 + np.clip(high, 0, None) ** 2)
        grad[:, axis] += -np.clip(low, 0, None) + np.clip(high, 0, None)
    return energy, grad.ravel()


def _max_overlap(xy, radii, width, height):
    tree = cKDTree(xy)
    pairs = tree.query_pairs(2 * radii.max(), output_type="ndarray")
    worst = 0.0
    if len(pairs):
        d = xy[pairs[:, 1]] - xy[pairs[:, 0]]
        worst = float(np.max(radii[pairs[:, 0]] + radii[pairs[:, 1]] - np.hypot(d[:, 0], d[:, 1])))
    walls = np.concatenate([radii - xy[:, 0], xy[:, 0] + radii - width, radii - xy[:, 1], xy[:, 1] + radii - height])
    return max(worst, float(walls.max()))


def _relax(xy, radii, width, height):
    result = optimize.minimize(_overlap_energy, xy.ravel(), args=(radii, width, height), jac=True,
                               method="L-BFGS-B", options={"maxiter": 20000, "gtol": 1e-12, "ftol": 1e-16})
    return result.x.reshape(-1, 2)


def jammed_packing(n_disks, radius_px, *, size_ratio=1.4, aspect=1.0, max_overlap_px=0.3, rng=None):
    """A bidisperse packing of soft disks compressed in a box just past jamming.

    The box is shrunk step by step (relaxing the overlap energy each time) and
    then bisected until the largest overlap lies in ``(max_overlap_px / 10,
    max_overlap_px]``: the disks touch, and no contact point is further than
    half that from either rim.

    Returns
    -------
    xy : (n, 2) ndarray
        Centres, px, origin at the box corner.
    radii : (n,) ndarray
        Half the disks ``radius_px``, half ``size_ratio * radius_px``.
    width, height : float
        The box, px.
    """
    rng = np.random.default_rng(rng)
    radii = np.where(np.arange(n_disks) % 2 == 0, radius_px, size_ratio * radius_px).astype(float)
    rng.shuffle(radii)
    disk_area = np.pi * np.sum(radii**2)

    def box(fraction):
        height = np.sqrt(disk_area / fraction / aspect)
        return aspect * height, height

    fraction = 0.6
    width, height = box(fraction)
    xy = _relax(np.column_stack([rng.uniform(radii, width - radii), rng.uniform(radii, height - radii)]),
                radii, width, height)
    loose = (fraction, xy)
    while True:
        new_fraction = loose[0] + 0.01
        new_w, new_h = box(new_fraction)
        xy = _relax(loose[1] * [new_w / width, new_h / height], radii, new_w, new_h)
        if _max_overlap(xy, radii, new_w, new_h) > max_overlap_px:
            tight = new_fraction
            break
        loose, (width, height) = (new_fraction, xy), (new_w, new_h)
    for _ in range(30):
        middle = 0.5 * (loose[0] + tight)
        mid_w, mid_h = box(middle)
        xy = _relax(loose[1] * [mid_w / width, mid_h / height], radii, mid_w, mid_h)
        worst = _max_overlap(xy, radii, mid_w, mid_h)
        if worst > max_overlap_px:
            tight = middle
            continue
        loose, (width, height) = (middle, xy), (mid_w, mid_h)
        if worst > 0.1 * max_overlap_px:
            break
    return loose[1], radii, width, height


def _contacts(xy, radii, width, height, gap_px):
    """Contact list: (i, j) with j >= 0 a disk, or a wall name; unit normal from i towards j."""
    rows = []
    tree = cKDTree(xy)
    for i, j in tree.query_pairs(2 * radii.max() + gap_px):
        d = xy[j] - xy[i]
        dist = np.hypot(*d)
        if dist - radii[i] - radii[j] < gap_px:
            rows.append((i, int(j), d / dist))
    for i, (x, y) in enumerate(xy):
        r = radii[i]
        for name, clearance, normal in (("left", x - r, (-1.0, 0.0)), ("right", width - x - r, (1.0, 0.0)),
                                        ("top", y - r, (0.0, -1.0)), ("bottom", height - y - r, (0.0, 1.0))):
            if clearance < gap_px:
                rows.append((i, name, np.array(normal)))
    return rows


def balanced_contact_forces(xy, radii, contacts, target_normal, *, friction=0.3, tangential_fraction=0.3,
                            rng=None, iterations=5000):
    """Normal and tangential force per contact, every disk balanced, within the friction cone.

    Returns
    -------
    normal, tangential : (n_contacts,) ndarray
        Compression positive; tangential along ``t = (-n_y, n_x)`` of disk i's normal.
    """
    rng = np.random.default_rng(rng)
    n_c = len(contacts)
    rows, cols, vals = [], [], []
    for c, (i, j, n) in enumerate(contacts):
        t = np.array([-n[1], n[0]])
        # on disk i the force is -N n + T t, at arm r_i n (torque = r_i T)
        for side, disk, sign in ((0, i, 1.0), (1, j, -1.0)):
            if side == 1 and not isinstance(disk, (int, np.integer)):
                continue
            r = radii[disk]
            for k in range(2):
                rows += [3 * disk + k, 3 * disk + k]
                cols += [2 * c, 2 * c + 1]
                vals += [-sign * n[k], sign * t[k]]
            rows.append(3 * disk + 2)
            cols.append(2 * c + 1)
            vals.append(r)  # torque: disk i gets +r T; disk j gets -T t at arm -r_j n -> +r_j T
    a = sparse.csr_matrix((vals, (rows, cols)), shape=(3 * len(radii), 2 * n_c))
    gram = (a @ a.T).tocsc()
    gram = gram + sparse.identity(gram.shape[0]) * 1e-12 * abs(gram).max()
    solve = splinalg.factorized(gram)
    x = np.empty(2 * n_c)
    x[0::2] = target_normal
    x[1::2] = tangential_fraction * target_normal * rng.uniform(-1, 1, n_c)
    # Alternating projections (balance, cone) until the cone holds: most scenes within a few
    # hundred, but how many depends on the last digits (a test scene took 500 with one set of
    # BLAS kernels and about 2,000 with another), so the cap is well above that.
    for _ in range(iterations):
        x = x - a.T @ solve(a @ x)
        nrm, tan = x[0::2], x[1::2]
        residual_cone = max(np.max(np.clip(-nrm, 0, None)), np.max(np.clip(np.abs(tan) - friction * nrm, 0, None)))
        if residual_cone <= 1e-9 * np.max(np.abs(target_normal)):
            break
        # project onto the friction cone, contact by contact
        inside = np.abs(tan) <= friction * nrm
        below = friction * np.abs(tan) <= -nrm
        edge = ~inside & ~below
        scale = (nrm[edge] + friction * np.abs(tan[edge])) / (1 + friction**2)
        nrm = np.where(below, 0.0, nrm)
        tan = np.where(below, 0.0, tan)
        nrm[edge] = scale
        tan[edge] = friction * scale * np.sign(tan[edge])
        x[0::2], x[1::2] = nrm, tan
    x = x - a.T @ solve(a @ x)  # end on the balanced set
    return x[0::2], x[1::2]


def synthetic_scene(n_disks, radius_px, *, mean_force_N, material="psm1", disk_diameter_m=None,
                    size_ratio=1.4, aspect=1.0, friction=0.3, field="light",
                    margin_px=12.0, gap_px=0.5, rng=None):
    """A scene dict of a jammed bidisperse packing with balanced, Newton-consistent forces.

    Parameters
    ----------
    n_disks : int
    radius_px : float
        Radius of the small disks, px.
    mean_force_N : float
        Mean normal force over the contacts.
    disk_diameter_m : float, optional
        Physical diameter of the small disks (sets ``px_per_m``); default 0.75 in.
    Other parameters as :func:`jammed_packing` and :func:`balanced_contact_forces`.

    Returns
    -------
    dict
        A scene (README, "The scene file"); every contact listed from both sides.
    """
    positive_number(radius_px, "radius_px")
    positive_number(mean_force_N, "mean_force_N")
    rng = np.random.default_rng(rng)
    xy, radii, width, height = jammed_packing(n_disks, radius_px, size_ratio=size_ratio, aspect=aspect, rng=rng)
    contacts = _contacts(xy, radii, width, height, gap_px)
    if not contacts:
        raise NumericalError("synthetic_scene: the packing has no contacts")
    overlap = []
    for i, j, n in contacts:
        if isinstance(j, str):
            clearance = {"left": xy[i, 0], "right": width - xy[i, 0], "top": xy[i, 1],
                         "bottom": height - xy[i, 1]}[j] - radii[i]
            overlap.append(-clearance)
        else:
            overlap.append(radii[i] + radii[j] - np.hypot(*(xy[j] - xy[i])))
    # stiffer where the overlap is larger, never zero: a jammed network's forces, roughly
    target = np.clip(np.array(overlap), 0, None) + 0.02 * max(overlap)
    normal, tangential = balanced_contact_forces(xy, radii, contacts, target, friction=friction, rng=rng)
    scale = mean_force_N / np.mean(normal)
    normal, tangential = normal * scale, tangential * scale
    # contacts the network leaves unloaded (rattlers' neighbours) carry exactly zero
    unloaded = np.hypot(normal, tangential) < 1e-9 * mean_force_N
    normal[unloaded], tangential[unloaded] = 0.0, 0.0

    d_m = disk_diameter_m if disk_diameter_m is not None else 0.75 * 0.0254
    offset = np.array([margin_px, margin_px])
    scene_contacts = []
    for (i, j, n), fn, ft in zip(contacts, normal, tangential):
        t = np.array([-n[1], n[0]])
        force = -fn * n + ft * t
        p = xy[i] + offset + radii[i] * n
        scene_contacts.append({"disk": int(i), "other": j, "x_px": float(p[0]), "y_px": float(p[1]),
                               "fx_N": float(force[0]), "fy_N": float(force[1])})
        if not isinstance(j, str):
            q = xy[j] + offset - radii[j] * n
            scene_contacts.append({"disk": int(j), "other": int(i), "x_px": float(q[0]), "y_px": float(q[1]),
                                   "fx_N": float(-force[0]), "fy_N": float(-force[1])})
    disks = [{"disk": k, "x_px": float(x + margin_px), "y_px": float(y + margin_px), "r_px": float(r)}
             for k, ((x, y), r) in enumerate(zip(xy, radii))]
    shape = [int(np.ceil(height + 2 * margin_px)), int(np.ceil(width + 2 * margin_px))]
    return {"shape": shape, "px_per_m": radius_px / (d_m / 2), "material": material, "field": field,
            "disks": disks, "contacts": scene_contacts}


def rotated_scene(spec, angle_deg, *, margin_px=12.0):
    """A scene turned by ``angle_deg`` (counter-clockwise on the screen, image y down) about
    its box's centre, in a frame large enough to hold it, and its box's four walls as
    segments ``(x1, y1, x2, y2)``, px: a packing against inclined walls.

    ``spec`` is a scene of :func:`synthetic_scene` (its box runs ``margin_px`` inside the
    frame). Positions and force vectors turn together, so every disk stays balanced and
    every pair opposite. The contacts keep their wall names; the walls come in the order top,
    right, bottom, left.
    """
    height, width = spec["shape"]
    corners = np.array([[margin_px, margin_px], [width - margin_px, margin_px],
                        [width - margin_px, height - margin_px], [margin_px, height - margin_px]])
    centre = corners.mean(axis=0)
    a = np.radians(angle_deg)
    # Image y points down, so a turn that looks counter-clockwise is clockwise in (x, y).
    turn = np.array([[np.cos(a), np.sin(a)], [-np.sin(a), np.cos(a)]])
    turned = (corners - centre) @ turn.T
    half = np.abs(turned).max(axis=0) + margin_px
    new_centre = half
    out = dict(spec, shape=[int(np.ceil(2 * half[1])), int(np.ceil(2 * half[0]))])

    def move(x, y):
        return (np.array([x, y]) - centre) @ turn.T + new_centre

    out["disks"] = []
    for disk in spec["disks"]:
        x, y = move(disk["x_px"], disk["y_px"])
        out["disks"].append(dict(disk, x_px=float(x), y_px=float(y)))
    out["contacts"] = []
    for contact in spec["contacts"]:
        x, y = move(contact["x_px"], contact["y_px"])
        fx, fy = turn @ np.array([contact["fx_N"], contact["fy_N"]])
        out["contacts"].append(dict(contact, x_px=float(x), y_px=float(y), fx_N=float(fx), fy_N=float(fy)))
    ends = turned + new_centre
    walls = [tuple(float(v) for v in (*ends[k], *ends[(k + 1) % 4])) for k in range(4)]
    return out, walls
