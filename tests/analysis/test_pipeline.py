"""Frames -> disks, contacts and ROI forces on held-out synthetic frames (issue targets)."""

import warnings

import numpy as np
import pytest
from scipy.spatial import cKDTree

from photolattice import InputError
from photolattice.analysis import analyze_frame, find_contacts
from photolattice.optics import load_material
from photolattice.render import render_scene, scene_from_dict, synthetic_scene

PSM1 = load_material("psm1")
WALLS = ("top", "bottom", "left", "right")


@pytest.fixture(scope="module", params=[11, 12])
def measured(request):
    # Held out: these seeds were not used while the method was tuned (3, 4, 5 were).
    seed = request.param
    spec = synthetic_scene(12, 150.0, mean_force_N=60.0, rng=seed)
    image = render_scene(scene_from_dict(spec), bit_depth=16, rim_px=3.0, blur_px=0.8, noise=0.02,
                         vignetting=0.3, rng=seed)
    disks, contacts = analyze_frame(image, image, radius_range=(130, 220),
                                    pnd_N_per_m=PSM1.theoretical_pnd_N_per_m, px_per_m=spec["px_per_m"])
    return spec, disks, contacts


def _truth(spec, contacts):
    """True disk-pair contact points and forces, which of them are loaded, and the found points."""
    pairs = [c for c in spec["contacts"] if c["other"] not in WALLS]
    xy = np.array([[c["x_px"], c["y_px"]] for c in pairs])
    force = np.array([[c["fx_N"], c["fy_N"]] for c in pairs])
    magnitude = np.hypot(*force.T)
    found = np.column_stack([contacts["x_px"], contacts["y_px"]]).astype(float)
    return xy, force, magnitude > 0.02 * magnitude.max(), found


def test_every_disk_is_found(measured):
    spec, disks, _ = measured
    truth = np.array([[d["x_px"], d["y_px"]] for d in spec["disks"]])
    dist, _ = cKDTree(np.column_stack([disks["x_px"], disks["y_px"]])).query(truth)
    assert len(disks["disk"]) == len(truth) and dist.max() < 0.5


def test_loaded_contacts_are_found_and_none_invented(measured):
    spec, disks, contacts = measured
    xy, _, loaded, found = _truth(spec, contacts)
    dist, _ = cKDTree(found).query(xy)
    assert np.mean(dist[loaded] < 3.0) >= 0.95
    back, _ = cKDTree(xy).query(found)
    # A found contact the scene does not list must be a pair the image cannot tell from
    # touching: true rims within find_contacts' default tolerance, max(0.5, 0.002 (r_i + r_j))
    # px (the scene lists pairs within 0.5 px; seed 12 has one 0.6 px apart at r = 150 / 210),
    # and read as unloaded, with no force.
    true_disks = np.array([[d["x_px"], d["y_px"], d["r_px"]] for d in spec["disks"]])
    row_of = dict(zip(np.asarray(disks["disk"]).tolist(), range(len(disks["disk"]))))
    _, truth_of = cKDTree(true_disks[:, :2]).query(np.column_stack([disks["x_px"], disks["y_px"]]))
    for k in np.flatnonzero(back >= 3.0):
        i, j = (true_disks[truth_of[row_of[contacts[key][k]]]] for key in ("disk", "other"))
        true_gap = np.hypot(*(i[:2] - j[:2])) - i[2] - j[2]
        assert true_gap <= max(0.5, 0.002 * (i[2] + j[2])), "a contact between disks that do not touch"
        assert contacts["method"][k] == "unloaded" and contacts["fx_N"][k] == contacts["fy_N"][k] == 0.0


def test_roi_forces_meet_the_targets_at_r_150(measured):
    spec, _, contacts = measured
    xy, force, loaded, found = _truth(spec, contacts)
    _, index = cKDTree(found).query(xy)
    methods = contacts["method"][index].astype(str)
    read = loaded & (methods == "roi")
    assert read.sum() >= 0.7 * loaded.sum()
    est = np.column_stack([contacts["fx_N"][index], contacts["fy_N"][index]]).astype(float)[read]
    true = force[read]
    relative = np.hypot(*est.T) / np.hypot(*true.T) - 1
    angle = np.degrees(np.arccos(np.clip(np.sum(est * true, axis=1)
                                         / (np.hypot(*est.T) * np.hypot(*true.T)), -1, 1)))
    assert np.median(np.abs(relative)) <= 0.08
    assert np.median(angle) <= 5.0
    # Unreadable contacts carry no force, not a guess.
    unreadable = contacts["method"].astype(str) == "roi-unreadable"
    assert np.all(np.isnan(contacts["fx_N"][unreadable].astype(float)))


def test_normal_and_tangential_follow_the_sign_convention(measured):
    _, disks, contacts = measured
    index = {d: k for k, d in enumerate(disks["disk"])}
    rows = np.array([index[d] for d in contacts["disk"]])
    n = np.column_stack([contacts["x_px"] - disks["x_px"][rows], contacts["y_px"] - disks["y_px"][rows]])
    n = n.astype(float) / np.hypot(*n.astype(float).T)[:, None]
    f = np.column_stack([contacts["fx_N"], contacts["fy_N"]]).astype(float)
    ok = np.isfinite(f[:, 0])
    np.testing.assert_allclose(contacts["normal_N"][ok].astype(float), -(f[ok] * n[ok]).sum(axis=1), atol=1e-9)
    assert np.all(contacts["normal_N"][ok].astype(float) >= 0)


def test_touching_unloaded_disks_give_a_zero_force_contact_and_a_gap_gives_none():
    image = np.full((300, 500), 0.9)
    disks = {"disk": np.array([0, 1, 2]), "x_px": np.array([100.0, 200.0, 320.0]),
             "y_px": np.array([150.0, 150.0, 150.0]), "r_px": np.array([50.0, 50.0, 50.0])}
    found = find_contacts(disks, image)
    pairs = {(int(a), str(b)) for a, b in zip(found["disk"], found["other"])}
    assert pairs == {(0, "1"), (1, "0")}
    assert not found["loaded"].any()


def test_no_disks_is_a_warning_and_empty_tables():
    image = np.full((200, 200), 0.5)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        disks, contacts = analyze_frame(image, image, radius_range=(30, 40), pnd_N_per_m=25000.0,
                                        px_per_m=5000.0)
    assert any("no disks found" in str(w.message) for w in caught)
    assert len(disks["disk"]) == 0 and len(contacts["disk"]) == 0


def test_an_apparent_overlap_of_a_misread_radius_still_touches_and_a_real_gap_does_not():
    # Radii read ~0.5 px large on both disks of a low-fringe pair show ~1.1 px of overlap
    # (bench_pepe, seed 31): still one contact. Up to 3 % of the radius counts; a 3 px gap not.
    image = np.full((300, 600), 0.9)
    disks = {"disk": np.array([0, 1, 2, 3]), "x_px": np.array([100.0, 238.9, 400.0, 543.0]),
             "y_px": np.full(4, 150.0), "r_px": np.full(4, 70.0)}
    found = find_contacts(disks, image)
    pairs = {(int(a), str(b)) for a, b in zip(found["disk"], found["other"])}
    assert (0, "1") in pairs and (1, "0") in pairs      # 1.1 px overlap
    assert not any(a in (2, 3) for a, _ in pairs)          # 3 px gap


def test_touching_radius_is_what_the_touching_neighbours_imply():
    """Touching disks touch: a neighbour at centre distance D implies R_d = D R_d / (R_d + R_o);
    the median over neighbours; a disk that touches only walls keeps its detected radius."""
    from photolattice.analysis.pipeline import _touching_radius

    disks = {"disk": np.array([0, 1, 2]), "x_px": np.array([0.0, 101.0, 0.0]),
             "y_px": np.array([0.0, 0.0, 151.0]), "r_px": np.array([50.0, 50.0, 100.0])}
    index = {"0": 0, "1": 1, "2": 2}
    # Both radii read 0.5 px large against a centre distance of 101 px: 50.5 each would touch.
    assert _touching_radius(disks, index, 0, np.array([1], dtype=object)) == pytest.approx(50.5)
    # Unequal radii share the distance in proportion: 151 * 50 / 150.
    assert _touching_radius(disks, index, 0, np.array([2], dtype=object)) == pytest.approx(151 * 50 / 150)
    assert _touching_radius(disks, index, 0, np.array([1, 2, "left"], dtype=object)) == pytest.approx(
        np.median([50.5, 151 * 50 / 150]))
    assert _touching_radius(disks, index, 0, np.array(["left", "bottom"], dtype=object)) == 50.0


def _hexagonal(rows, cols, r, shrink):
    """A touching hexagonal patch of radius-r disks, each reported shrink px too small."""
    x, y = [], []
    for i in range(rows):
        for j in range(cols):
            x.append(100 + 2 * r * j + (r if i % 2 else 0.0))
            y.append(100 + np.sqrt(3) * r * i)
    n = len(x)
    return {"disk": np.arange(n), "x_px": np.array(x), "y_px": np.array(y), "r_px": np.full(n, r - shrink)}


def test_rim_offset_of_a_touching_packing_read_small_is_twice_the_shortfall():
    from photolattice.analysis.contacts import rim_offset

    disks = _hexagonal(5, 6, 50.0, 2.0)
    offset, scatter = rim_offset(disks["x_px"], disks["y_px"], disks["r_px"])
    assert offset == pytest.approx(4.0, abs=1e-9)
    assert scatter == pytest.approx(0.0, abs=1e-9)


def test_a_systematic_rim_offset_widens_the_gap_tolerance_and_a_dilute_frame_does_not():
    # Radii read 2 px short (real frames: the detected edge inside the physical rim): the
    # touching neighbours are 4 px apart and still all touch; the default 0.5 px would find none.
    image = np.full((700, 800), 0.9)
    disks = _hexagonal(5, 6, 50.0, 2.0)
    found = find_contacts(disks, image)
    pairs = {(int(a), str(b)) for a, b in zip(found["disk"], found["other"])}
    assert len(pairs) == 2 * (5 * 5 + 4 * 11)     # every touching pair (5 rows of 6, hexagonal)
    assert len(find_contacts(disks, image, gap_px=0.5)["disk"]) == 0
    # Spread out by 30 px between rims: no packing, no contacts (the offset is past 10 % of r).
    sparse = dict(disks, x_px=disks["x_px"] * 1.3, y_px=disks["y_px"] * 1.3)
    assert len(find_contacts(sparse, image)["disk"]) == 0


def test_rims_that_overlap_where_disks_touch_widen_the_overlap_tolerance_only():
    # Radii read 4 +- 1.5 px large at r = 120 px (an oblique view: each disk's side wall widens
    # its circle, as on the large PeGS2 frame): touching neighbours overlap by about 8 px, past
    # the 3 % of r (3.6 px) that an overlap otherwise gets. Every touching pair is found; a
    # disk 20 px clear of its neighbours is not.
    from photolattice.analysis.contacts import rim_offset

    r = 120.0
    image = np.full((1100, 1600), 0.9)
    disks = _hexagonal(5, 6, r, 0.0)
    misread = np.random.default_rng(4).normal(4.0, 1.5, len(disks["disk"]))
    disks["r_px"] = disks["r_px"] + misread
    offset, scatter = rim_offset(disks["x_px"], disks["y_px"], disks["r_px"])
    assert -10 < offset < -6 and scatter < 0.05 * r
    found = find_contacts(disks, image)
    pairs = {(int(a), str(b)) for a, b in zip(found["disk"], found["other"])}
    assert len(pairs) == 2 * (5 * 5 + 4 * 11)     # every touching pair, none other
    # The fixed tolerance (overlaps up to 3 % of r) misses most of them.
    assert len(find_contacts(disks, image, gap_px=0.5)["disk"]) < len(pairs) / 2
    # A disk 20 px (by its detected rim) right of the first row's last disk stays apart: gaps
    # keep the default tolerance.
    apart = {k: v.copy() for k, v in disks.items()}
    apart["x_px"] = np.append(apart["x_px"], apart["x_px"][5] + apart["r_px"][5] + 20.0 + r + 4.0)
    apart["y_px"] = np.append(apart["y_px"], apart["y_px"][5])
    apart["r_px"] = np.append(apart["r_px"], r + 4.0)
    apart["disk"] = np.append(apart["disk"], 99)
    assert 99 not in set(find_contacts(apart, image)["disk"].tolist())
    # With the rims read true, the same packing touches as before.
    assert len(find_contacts(_hexagonal(5, 6, r, 0.0), image)["disk"]) == 2 * (5 * 5 + 4 * 11)
    # A wall is one rim: the bottom row's detected rims overlap a wall along the physical one
    # (y = 100 - r) by their misread, 4 +- 1.5 px, half a pair's; each bottom disk touches it,
    # in a segment and in a box alike, and a wall 8 px clear of the rims touches none.
    wall_y = 100.0 - r
    segment = find_contacts(disks, image, walls_px=[(0.0, wall_y, 1600.0, wall_y)])
    on_wall = segment["disk"][segment["other"].astype(str) == "wall1"]
    assert sorted(on_wall.tolist()) == list(range(6))
    box = find_contacts(disks, image, box_px=(-1e4, 1e4, wall_y, 1e4))
    assert sorted(box["disk"][box["other"].astype(str) == "top"].tolist()) == list(range(6))
    clear = min(disks["y_px"][:6] - disks["r_px"][:6]) - 8.0
    assert "wall1" not in set(find_contacts(disks, image, walls_px=[(0.0, clear, 1600.0, clear)])["other"].astype(str))


def test_a_disk_left_with_one_contact_takes_its_nearest_neighbour_within_the_touching_spread(monkeypatch):
    # Radii misread by 4 +- 3.5 px at r = 120 px: touching pairs read from deep overlaps to
    # gaps of a few px (rim_offset's scatter ~5 px, as on the large PeGS2 frame's oblique
    # view). A disk resting on one disk of the top row, its rim read 2 px clear, has no
    # contact by the gap tolerance; it takes that one. A disk 20 px clear stays apart, and in
    # the packing itself only disks left with fewer than two contacts gain one.
    from photolattice.analysis import contacts as contacts_module
    from photolattice.analysis.contacts import rim_offset

    r = 120.0
    image = np.full((1500, 1700), 0.9)
    disks = _hexagonal(5, 6, r, 0.0)
    disks["r_px"] = disks["r_px"] + np.random.default_rng(5).normal(4.0, 3.5, len(disks["disk"]))
    top = int(np.argmax(disks["y_px"]))
    resting = dict(x=disks["x_px"][top], y=disks["y_px"][top] + disks["r_px"][top] + 2.0 + r)
    clear = dict(x=disks["x_px"][0] - disks["r_px"][0] - 20.0 - r, y=disks["y_px"][0])
    extra = {k: v.copy() for k, v in disks.items()}
    for disk_id, where in ((98, resting), (99, clear)):
        extra["x_px"] = np.append(extra["x_px"], where["x"])
        extra["y_px"] = np.append(extra["y_px"], where["y"])
        extra["r_px"] = np.append(extra["r_px"], r)
        extra["disk"] = np.append(extra["disk"], disk_id)
    offset, scatter = rim_offset(extra["x_px"], extra["y_px"], extra["r_px"])
    assert -0.1 * r <= offset < 0 and scatter <= 0.05 * r and offset + 3 * scatter > 2.0
    found = find_contacts(extra, image)
    pairs = {(int(a), str(b)) for a, b in zip(found["disk"], found["other"])}
    assert {b for a, b in pairs if a == 98} == {str(disks["disk"][top])}
    assert not any(a == 99 or b == "99" for a, b in pairs)
    # Without the completion: 98 has no contact, and every pair the completion adds in the
    # packing is one of a disk that had fewer than two.
    monkeypatch.setattr(contacts_module, "_complete_lonely_disks", lambda keep, *args: keep)
    plain = find_contacts(extra, image)
    before = {(int(a), str(b)) for a, b in zip(plain["disk"], plain["other"])}
    assert not any(a == 98 for a, b in before) and before < pairs
    count = {d: sum(1 for a, _ in before if a == d) for d in extra["disk"].tolist()}
    assert all(count[a] < 2 or count[int(b)] < 2 for a, b in pairs - before)


def test_packing_box_runs_along_the_outermost_rims():
    from photolattice.analysis import packing_box

    disks = {"disk": np.array([0, 1, 2]), "x_px": np.array([100.0, 238.0, 180.0]),
             "y_px": np.array([150.0, 160.0, 300.0]), "r_px": np.array([50.0, 70.0, 60.0])}
    assert packing_box(disks) == (50.0, 308.0, 90.0, 360.0)
    with pytest.raises(InputError, match="no disks"):
        packing_box({"disk": np.array([]), "x_px": np.array([]), "y_px": np.array([]), "r_px": np.array([])})


def _square_grid_turned(rows, cols, r, tilt_deg):
    """A touching square grid of radius-r disks in a box, the whole turned by ``tilt_deg``
    about the grid's centre (a camera askew of the box)."""
    j, i = np.meshgrid(np.arange(cols), np.arange(rows))
    x, y = 200 + 2 * r * j.ravel(), 200 + 2 * r * i.ravel()
    t = np.radians(tilt_deg)
    cx, cy = x.mean(), y.mean()
    xt = cx + np.cos(t) * (x - cx) - np.sin(t) * (y - cy)
    yt = cy + np.sin(t) * (x - cx) + np.cos(t) * (y - cy)
    n = len(xt)
    return {"disk": np.arange(n), "x_px": xt, "y_px": yt, "r_px": np.full(n, float(r))}, i.ravel(), j.ravel()


@pytest.mark.parametrize("tilt", [0.6, -1.5, 0.0])
def test_the_box_of_a_packing_seen_askew_is_turned_to_its_tilt(tilt):
    """A boxed grid turned by the camera: box_tilt finds the turn, packing_box's turned box runs
    along every outer row's rims, and find_contacts finds each outer disk against its wall, with
    the wall's turned normal. The box in the image's own axes misses most of them (their rims
    fall up to 10 px off it, against a wall tolerance of 2 px)."""
    from photolattice.analysis import box_corners, box_tilt, packing_box

    r, rows, cols = 50.0, 5, 7
    disks, i, j = _square_grid_turned(rows, cols, r, tilt)
    image = np.full((1200, 1400), 0.9)
    found = box_tilt(disks)
    assert found == pytest.approx(tilt, abs=0.011)
    box = packing_box(disks, found)
    corners = box_corners(box, found)
    sides = {"top": (corners[0], corners[1], i == 0), "right": (corners[1], corners[2], j == cols - 1),
             "bottom": (corners[2], corners[3], i == rows - 1), "left": (corners[3], corners[0], j == 0)}
    contacts = find_contacts(disks, image, box_px=box, box_tilt_deg=found)
    other = contacts["other"].astype(str)
    for name, (p, q, outer) in sides.items():
        along = (q - p) / np.hypot(*(q - p))
        offset = (disks["x_px"] - p[0]) * along[1] - (disks["y_px"] - p[1]) * along[0]
        # The outer row's centres one radius inside that side (within the search step's turn).
        assert np.allclose(np.abs(offset[outer]), r, atol=0.2)
        on = other == name
        assert sorted(contacts["disk"][on].tolist()) == np.flatnonzero(outer).tolist()
        outward = np.array([along[1], -along[0]])      # the corners run clockwise on screen
        assert np.allclose(np.column_stack([contacts["nx"][on], contacts["ny"][on]]), outward, atol=1e-12)
    plain = find_contacts(disks, image, box_px=packing_box(disks))
    missed = sum(int(np.sum(outer)) for _, _, outer in sides.values()) - int(np.isin(plain["other"].astype(str),
                                                                                 list(sides)).sum())
    assert (missed > 10) if tilt else (missed == 0)


def test_too_few_disks_fix_no_turn_of_the_box():
    # Two disks, their rims 10 px apart in height, would line up at 2.9 deg; so would any
    # few. Fewer than BOX_TILT_MIN_DISKS disks leave the box square to the image.
    from photolattice.analysis import box_tilt
    from photolattice.analysis.contacts import BOX_TILT_MIN_DISKS

    disks, _, _ = _square_grid_turned(3, 4, 50.0, 1.0)
    assert len(disks["disk"]) == BOX_TILT_MIN_DISKS
    assert box_tilt(disks) == pytest.approx(1.0, abs=0.011)
    few = {k: v[:BOX_TILT_MIN_DISKS - 1] for k, v in disks.items()}
    assert box_tilt(few) == 0.0
    pair = {"disk": np.arange(2), "x_px": np.array([100.0, 300.0]), "y_px": np.array([100.0, 110.0]),
            "r_px": np.full(2, 50.0)}
    assert box_tilt(pair) == 0.0


def test_auto_walls_are_the_detected_disks_bounding_box():
    """box_px='auto' measures the same contacts as the explicit box through the outer rims,
    and on a boxed synthetic packing it finds walls where the scene has them."""
    from photolattice.analysis import box_tilt, packing_box

    spec = synthetic_scene(12, 150.0, mean_force_N=60.0, rng=11)
    image = render_scene(scene_from_dict(spec), bit_depth=16, rim_px=3.0, blur_px=0.8, noise=0.02,
                         vignetting=0.3, rng=11)
    common = dict(radius_range=(130, 220), pnd_N_per_m=PSM1.theoretical_pnd_N_per_m, px_per_m=spec["px_per_m"])
    info = {}
    found, auto = analyze_frame(image, image, box_px="auto", info=info, **common)
    tilt = box_tilt(found)
    assert info["box_tilt_deg"] == tilt and abs(tilt) < 0.1       # the scene's box is square to the frame
    assert info["box_px"] == list(packing_box(found, tilt))
    _, explicit = analyze_frame(image, image, box_px=packing_box(found, tilt), box_tilt_deg=tilt, **common)
    for column in ("disk", "other", "x_px", "y_px", "fx_N", "fy_N"):
        np.testing.assert_array_equal(np.asarray(auto[column]), np.asarray(explicit[column]))
    # The scene's packing touches its box: auto walls find every wall contact it lists (within
    # a pixel, on the same wall), and no other.
    other = np.asarray(auto["other"]).astype(str)
    on_wall = np.isin(other, WALLS)
    found = np.column_stack([auto["x_px"], auto["y_px"]]).astype(float)[on_wall]
    truth = [c for c in spec["contacts"] if c["other"] in WALLS]
    assert len(truth) >= 4 and on_wall.sum() == len(truth)
    for c in truth:
        same = other[on_wall] == c["other"]
        assert np.min(np.hypot(*(found[same] - [c["x_px"], c["y_px"]]).T)) < 1.0


def test_walls_must_be_a_box_or_auto_and_a_fit_without_walls_warns():
    image = np.full((200, 200), 0.5)
    with pytest.raises(InputError, match="'auto'"):
        analyze_frame(image, image, radius_range=(30, 40), pnd_N_per_m=25000.0, px_per_m=5000.0, box_px="bounding")
    spec = synthetic_scene(4, 70.0, mean_force_N=60.0, rng=5)
    frame = render_scene(scene_from_dict(spec), bit_depth=16, rim_px=3.0, blur_px=0.8, noise=0.01, rng=5)
    with pytest.warns(RuntimeWarning, match="without walls"):
        analyze_frame(frame, frame, radius_range=(60, 105), pnd_N_per_m=PSM1.theoretical_pnd_N_per_m,
                      px_per_m=spec["px_per_m"], method="fit", fringe_constant_N_per_m=PSM1.fringe_constant_N_per_m,
                      thickness_m=PSM1.thickness_m)


def test_straight_walls_touch_disks_along_their_perpendicular_and_at_their_ends():
    """A wall at 30 deg: a disk whose rim meets it touches it at the foot of the perpendicular
    from its centre; one 5 px off does not; a disk past the wall's end touches its corner."""
    a = np.radians(30.0)
    along, normal = np.array([np.cos(a), np.sin(a)]), np.array([-np.sin(a), np.cos(a)])
    start = np.array([100.0, 100.0])
    wall = (*start, *(start + 400 * along))
    r = 50.0
    centres = np.array([start + 200 * along - r * normal,                 # on the wall
                        start + 50 * along - (r + 5.0) * normal,          # 5 px off it
                        start + 400 * along + r * np.array([np.cos(0.3), np.sin(0.3)])])   # at its end
    disks = {"disk": np.array([0, 1, 2]), "x_px": centres[:, 0], "y_px": centres[:, 1], "r_px": np.full(3, r)}
    found = find_contacts(disks, np.full((700, 800), 0.5), walls_px=[wall])
    assert list(found["disk"]) == [0, 2] and list(found["other"]) == ["wall1", "wall1"]
    np.testing.assert_allclose([found["x_px"][0], found["y_px"][0]], start + 200 * along, atol=1e-9)
    np.testing.assert_allclose([found["nx"][0], found["ny"][0]], normal, atol=1e-12)
    np.testing.assert_allclose([found["x_px"][1], found["y_px"][1]], start + 400 * along, atol=1e-9)
    np.testing.assert_allclose([found["nx"][1], found["ny"][1]], -np.array([np.cos(0.3), np.sin(0.3)]), atol=1e-12)
    # Straight walls and a box together: each names its own.
    both = find_contacts(disks, np.full((700, 800), 0.5), walls_px=[wall], box_px=(0.0, 800.0, 0.0, centres[1, 1] + r))
    assert {"wall1", "bottom"} <= set(both["other"].astype(str))


@pytest.mark.parametrize("walls, message", [
    ([(0.0, 0.0, 10.0)], "x1, y1, x2, y2"),
    ([(0.0, 0.0, np.nan, 5.0)], "finite"),
    ([(0.0, 0.0, 100.0, 0.0), (5.0, 5.0, 5.2, 5.0)], "wall2"),
])
def test_straight_walls_are_checked(walls, message):
    from photolattice.analysis import wall_segments

    with pytest.raises(InputError, match=message):
        wall_segments(walls)
    with pytest.raises(InputError, match=message):
        analyze_frame(np.zeros((50, 50)), np.zeros((50, 50)), radius_range=(5, 10), pnd_N_per_m=1.0, px_per_m=1.0,
                      walls_px=walls)


def _square_of_small_disks(vertical_N, horizontal_N):
    """Two by two 2.54 mm PSM-1 disks seen at 70 px a radius, each column carrying
    ``vertical_N`` between the platen and the floor and each row ``horizontal_N`` between the
    side walls (every disk balanced); light field, blur 0.8 px, noise 1 %."""
    r, margin = 70.0, 30.0
    px_per_m = r / 1.27e-3
    centres = [(margin + r + 2 * r * i, margin + r + 2 * r * j) for j in range(2) for i in range(2)]
    disks = [{"disk": k, "x_px": x, "y_px": y, "r_px": r} for k, (x, y) in enumerate(centres)]
    contacts = []
    for k, (x, y) in enumerate(centres):
        i, j = k % 2, k // 2
        for dx, dy, force, other in ((0, -1, vertical_N, "top" if j == 0 else k - 2),
                                     (0, 1, vertical_N, "bottom" if j == 1 else k + 2),
                                     (-1, 0, horizontal_N, "left" if i == 0 else k - 1),
                                     (1, 0, horizontal_N, "right" if i == 1 else k + 1)):
            contacts.append({"disk": k, "other": other, "x_px": x + dx * r, "y_px": y + dy * r,
                             "fx_N": -dx * force, "fy_N": -dy * force})
    side = 4 * r + 2 * margin
    scene = {"shape": [int(side), int(side)], "px_per_m": px_per_m, "material": "psm1", "field": "light",
             "disks": disks, "contacts": contacts}
    image = render_scene(scene_from_dict(scene), bit_depth=16, blur_px=0.8, noise=0.01, rim_px=2.0, rng=100)
    return image, px_per_m, (margin, side - margin, margin, side - margin)


@pytest.mark.parametrize("vertical_N, horizontal_N", [(22.3, 2.1), (33.5, 3.15), (67.0, 6.3), (100.0, 9.4)])
def test_a_contact_whose_fringes_crowd_past_the_blur_is_still_loaded_and_fitted(vertical_N, horizontal_N):
    # 22 N on a 2.54 mm PSM-1 disk: the fringes within 0.12 r of the contact are finer than the
    # blur (a flat grey), and the disk's fringe lobes busy its rim elsewhere. Read just inside
    # the rim alone, the contact looked unloaded (0.26 of the rim's energy): zero ROI force, and
    # the fit, started from zero, settled at half the force. Deeper in, its fringes open out.
    # At 33.5 N the whole disk is as busy as its contacts and none looks loaded: the fit's search
    # then looks at the disk's one-fringe force (it looked at 1 N, and every force stayed 0).
    # At 67 and 100 N one or two disks of four missed their basin in every own search (fitted
    # flat, or at a residual of 0.54): they are refitted from their neighbours' forces on them.
    image, px_per_m, box = _square_of_small_disks(vertical_N, horizontal_N)
    psm1 = load_material("psm1")
    options = dict(radius_range=(56, 87.5), pnd_N_per_m=psm1.pnd_N_per_m, field="light", px_per_m=px_per_m,
                   box_px=box, fringe_constant_N_per_m=psm1.fringe_constant_N_per_m, thickness_m=psm1.thickness_m)
    disks, contacts = analyze_frame(image, image, method="fit", **options)
    row_of = {d: k for k, d in enumerate(disks["disk"])}
    centre_y = np.array([disks["y_px"][row_of[d]] for d in contacts["disk"]])
    vertical = np.abs(np.asarray(contacts["y_px"], float) - centre_y) > 35.0     # above or below its centre
    magnitude = np.hypot(contacts["fx_N"].astype(float), contacts["fy_N"].astype(float))
    assert len(disks["disk"]) == 4 and vertical.sum() == 8 and len(magnitude) == 16
    np.testing.assert_allclose(magnitude[vertical], vertical_N, rtol=0.03)
    np.testing.assert_allclose(magnitude[~vertical], horizontal_N, rtol=0.15)
    if vertical_N > 30:
        return      # the ROI method reads no contact so crowded as loaded (the seed's 0.1 d ROI)
    roi_disks, roi_contacts = analyze_frame(image, image, method="roi", **options)
    methods = np.asarray(roi_contacts["method"]).astype(str)
    row_of = {d: k for k, d in enumerate(roi_disks["disk"])}
    centre_y = np.array([roi_disks["y_px"][row_of[d]] for d in roi_contacts["disk"]])
    roi_vertical = np.abs(np.asarray(roi_contacts["y_px"], float) - centre_y) > 35.0
    assert roi_vertical.sum() == 8 and not np.any(methods[roi_vertical] == "unloaded")


def test_the_one_fringe_force_puts_order_one_half_a_radius_in():
    # Flamant: sigma_1 - sigma_2 = 2 P / (pi t r) on the load's line; order (sigma_1 - sigma_2) t / f.
    from photolattice.analysis.pipeline import one_fringe_force
    from photolattice.elastic import half_plane_stress, principal_stress_difference

    radius, f_sigma, t = 1.27e-3, 16111.7, 6.35e-3
    force = one_fringe_force(radius, f_sigma)
    sxx, syy, sxy = half_plane_stress(np.array([0.0]), np.array([radius / 2]), load_point=np.array([0.0, 0.0]),
                                      force=np.array([0.0, force]), thickness=t)
    assert principal_stress_difference(sxx, syy, sxy)[0] * t / f_sigma == pytest.approx(1.0, rel=1e-9)


def test_the_contacts_a_neighbour_does_not_give_balance_the_ones_it_does_along_their_normals():
    # _from_neighbours' start: the forces known from neighbours (Newton's third law) kept, the
    # rest of the disk's contacts balancing them, pushing along their normals where they can.
    from photolattice.analysis.pipeline import _balancing_rest
    from photolattice.elastic import equilibrium_matrix

    centre = np.array([100.0, 100.0])
    points = np.array([[100.0, 30.0], [30.0, 100.0], [170.0, 100.0], [100.0, 170.0]])   # top, left, right, bottom
    known_forces = np.array([[0.0, 67.0], [6.3, 0.0], [0.0, 0.0], [0.0, 0.0]])            # pushes in, from above and the left
    known = np.array([True, True, False, False])
    forces = _balancing_rest(centre, points, known_forces, known)
    np.testing.assert_array_equal(forces[known], known_forces[known])
    np.testing.assert_allclose(equilibrium_matrix(centre, points) @ forces.ravel(), 0.0, atol=1e-9)
    np.testing.assert_allclose(forces[2], [-6.3, 0.0], atol=0.01)       # the right wall pushes back
    np.testing.assert_allclose(forces[3], [0.0, -67.0], atol=0.01)      # and the floor up
    # An oblique known force: the unknown contacts balance it, with as little shear as they can.
    oblique = _balancing_rest(centre, points, np.array([[5.0, 67.0], [0, 0], [0, 0], [0, 0]]),
                              np.array([True, False, False, False]))
    np.testing.assert_allclose(equilibrium_matrix(centre, points) @ oblique.ravel(), 0.0, atol=1e-9)
    assert abs(oblique[3, 0]) < abs(oblique[3, 1]) / 10


def test_with_the_camera_blur_given_the_fit_matches_fringes_finer_than_the_blur():
    # 100 N a column on the square: near the contacts the fringes are finer than the render's
    # 0.8 px blur (ndimage's Gaussian over point samples), which the ideal model draws at full
    # contrast. With blur_px the model fades them (exp(-2 pi^2 sigma^2 |grad N|^2), from the
    # analytic gradients): the misfit falls to the image's noise and the side forces come closer.
    image, px_per_m, box = _square_of_small_disks(100.0, 9.4)
    psm1 = load_material("psm1")
    options = dict(radius_range=(56, 87.5), pnd_N_per_m=psm1.pnd_N_per_m, field="light", px_per_m=px_per_m,
                   box_px=box, fringe_constant_N_per_m=psm1.fringe_constant_N_per_m, thickness_m=psm1.thickness_m)
    results = {}
    for blur in (0.0, 0.8):
        disks, contacts = analyze_frame(image, image, method="fit", blur_px=blur, **options)
        row_of = {d: k for k, d in enumerate(disks["disk"])}
        centre_y = np.array([disks["y_px"][row_of[d]] for d in contacts["disk"]])
        vertical = np.abs(np.asarray(contacts["y_px"], float) - centre_y) > 35.0
        magnitude = np.hypot(contacts["fx_N"].astype(float), contacts["fy_N"].astype(float))
        results[blur] = (np.asarray(contacts["residual"], float), magnitude, vertical)
    residual, magnitude, vertical = results[0.8]
    assert residual.max() < 0.05 < 0.1 < results[0.0][0].min()
    np.testing.assert_allclose(magnitude[vertical], 100.0, rtol=1e-3)
    np.testing.assert_allclose(magnitude[~vertical], 9.4, rtol=0.015)
    ideal_side = np.abs(results[0.0][1][~results[0.0][2]] / 9.4 - 1).max()
    assert np.abs(magnitude[~vertical] / 9.4 - 1).max() < ideal_side


def test_a_square_at_eight_fringes_is_found_by_the_search_at_each_sets_best_scale():
    # 134 N a column (order about 8 at the centres), the blur given: the random search's sets
    # were never within the few per cent of the right size that their basin allows, and every
    # disk ended flat or poor. Each kept set is now scored at its best overall scale.
    image, px_per_m, box = _square_of_small_disks(134.0, 12.6)
    psm1 = load_material("psm1")
    disks, contacts = analyze_frame(image, image, method="fit", blur_px=0.8, radius_range=(56, 87.5),
                                    pnd_N_per_m=psm1.pnd_N_per_m, field="light", px_per_m=px_per_m, box_px=box,
                                    fringe_constant_N_per_m=psm1.fringe_constant_N_per_m, thickness_m=psm1.thickness_m)
    row_of = {d: k for k, d in enumerate(disks["disk"])}
    centre_y = np.array([disks["y_px"][row_of[d]] for d in contacts["disk"]])
    vertical = np.abs(np.asarray(contacts["y_px"], float) - centre_y) > 35.0
    magnitude = np.hypot(contacts["fx_N"].astype(float), contacts["fy_N"].astype(float))
    assert vertical.sum() == 8 and len(magnitude) == 16
    np.testing.assert_allclose(magnitude[vertical], 134.0, rtol=2e-3)
    np.testing.assert_allclose(magnitude[~vertical], 12.6, rtol=0.02)
    assert np.all(np.asarray(contacts["residual"], float) < 0.05)
