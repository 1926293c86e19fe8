"""Matching measured and predicted tables: alignment, assignment, metrics and bad input."""

import numpy as np
import pytest

from photolattice import InputError
from photolattice.compare import compare_tables


def _predicted(n_side=4, r=0.01):
    """A square array in metres with simple, distinct vertical forces (y up)."""
    xs, ys = np.meshgrid(r + 2 * r * np.arange(n_side), r + 2 * r * np.arange(n_side))
    disks = {"disk": np.arange(n_side * n_side), "x_m": xs.ravel(), "y_m": ys.ravel(),
             "r_m": np.full(n_side * n_side, r)}
    rows = {k: [] for k in ("step", "shear_strain", "disk", "other", "x_m", "y_m", "fx_N", "fy_N")}
    for d in range(n_side * n_side):
        above = d + n_side
        load = 10.0 + d  # distinct magnitudes
        for other, sign in ((above if above < n_side * n_side else "top", 1), (d - n_side if d >= n_side else "bottom", -1)):
            rows["step"].append(0)
            rows["shear_strain"].append(0.0)
            rows["disk"].append(d)
            rows["other"].append(str(other))
            rows["x_m"].append(disks["x_m"][d])
            rows["y_m"].append(disks["y_m"][d] + sign * r)
            rows["fx_N"].append(0.0)
            rows["fy_N"].append(-sign * load)
    contacts = {k: np.asarray(v, dtype=object if k == "other" else None) for k, v in rows.items()}
    return disks, contacts


def _measured_from(disks, contacts, *, scale_px_per_m=5000.0, angle_deg=2.0, shift=(100.0, 900.0),
                   force_factor=1.0, shuffle=True, rng=0):
    """The same packing as an image would give it: px, y down, rotated, shuffled ids."""
    rng = np.random.default_rng(rng)
    a = np.radians(angle_deg)
    rot = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])

    def to_px(x, y):
        p = np.column_stack([x, y]) @ rot.T * scale_px_per_m
        return p[:, 0] + shift[0], shift[1] - p[:, 1]

    n = len(disks["disk"])
    new_id = rng.permutation(n) if shuffle else np.arange(n)
    x, y = to_px(disks["x_m"], disks["y_m"])
    m_disks = {"frame": np.zeros(n, int), "disk": new_id, "x_px": x, "y_px": y,
               "r_px": disks["r_m"] * scale_px_per_m}
    cx, cy = to_px(contacts["x_m"].astype(float), contacts["y_m"].astype(float))
    f = np.column_stack([contacts["fx_N"], contacts["fy_N"]]).astype(float) @ rot.T * force_factor
    other = np.array([o if not o.isdigit() else str(new_id[int(o)]) for o in contacts["other"]], dtype=object)
    m_contacts = {"frame": np.zeros(len(cx), int), "disk": new_id[contacts["disk"].astype(int)], "other": other,
                  "x_px": cx, "y_px": cy, "fx_N": f[:, 0], "fy_N": -f[:, 1], "method": np.full(len(cx), "fit")}
    return m_disks, m_contacts


def test_identical_packings_match_exactly_through_a_rotated_flipped_scaled_frame():
    p_disks, p_contacts = _predicted()
    m_disks, m_contacts = _measured_from(p_disks, p_contacts)
    result = compare_tables(m_disks, m_contacts, p_disks, p_contacts)
    m = result.metrics
    assert m["matched_disks"] == 16 and m["unmatched_disks"] == 0
    assert m["matched_contacts"] == 16 * 2 - 12  # each disk pair once, walls once each (4 + 4)
    assert m["magnitude_err_median"] == pytest.approx(0.0, abs=1e-9)
    assert m["angle_err_deg_median"] == pytest.approx(0.0, abs=1e-6)
    assert m["rank_correlation"] == pytest.approx(1.0)
    assert m["strong_chain_overlap"] == pytest.approx(1.0)
    assert result.alignment.scale == pytest.approx(1 / 5000.0, rel=1e-9)
    assert m["alignment_rms_m"] < 1e-12
    # Each synthetic disk is pushed equally from above and below: balanced.
    assert m["measured_balance_max"] < 1e-9


def test_the_same_force_chains_are_found_through_the_frames_transform():
    # 6 x 6 disks loaded 10-45 N from the bottom row up: the upper half is above the mean major
    # stress, in six vertical chains of three; measured in pixels, turned, flipped and shuffled,
    # the same six.
    p_disks, p_contacts = _predicted(n_side=6)
    m_disks, m_contacts = _measured_from(p_disks, p_contacts)
    m = compare_tables(m_disks, m_contacts, p_disks, p_contacts).metrics
    assert (m["measured_chains"], m["predicted_chains"]) == (6, 6)
    assert m["measured_chain_disks"] == m["predicted_chain_disks"] == 18
    assert m["chain_disk_overlap"] == pytest.approx(1.0)
    # The measured forces on the disks of the predicted row 4 a fifth as strong: their two rows'
    # chain disks drop out of the measured chains, and the overlap says how many.
    row4 = m_disks["disk"][24:30]
    weaker = dict(m_contacts, fy_N=np.where(np.isin(m_contacts["disk"], row4), 0.2, 1.0) * m_contacts["fy_N"])
    m = compare_tables(m_disks, weaker, p_disks, p_contacts).metrics
    assert m["measured_chain_disks"] < 18 and m["chain_disk_overlap"] == pytest.approx(m["measured_chain_disks"] / 18)


def test_a_uniform_force_error_shows_as_the_median_magnitude_error():
    p_disks, p_contacts = _predicted()
    m_disks, m_contacts = _measured_from(p_disks, p_contacts, force_factor=1.1)
    m = compare_tables(m_disks, m_contacts, p_disks, p_contacts).metrics
    assert m["magnitude_err_median"] == pytest.approx(0.1, rel=1e-9)
    assert m["rank_correlation"] == pytest.approx(1.0)


def test_the_prediction_is_judged_against_the_measurements_own_error_bars():
    # Measured 10 % over the prediction, with final bars of 0.04 x and 0.2 x the prediction on
    # alternate rows: each contact is z = 2.5 or 0.5 measured sigma off.
    p_disks, p_contacts = _predicted()
    m_disks, m_contacts = _measured_from(p_disks, p_contacts, force_factor=1.1)
    magnitude = np.hypot(m_contacts["fx_N"].astype(float), m_contacts["fy_N"].astype(float))
    ratio = np.where(np.arange(len(magnitude)) % 2 == 0, 0.04, 0.2) / 1.1
    bars = dict(m_contacts, final_magnitude_uncertainty_N=ratio * magnitude)
    result = compare_tables(m_disks, bars, p_disks, p_contacts)
    z = result.contacts["z"].astype(float)
    assert np.all(np.isclose(z, 2.5, rtol=1e-9) | np.isclose(z, 0.5, rtol=1e-9))
    assert 0 < np.sum(np.isclose(z, 0.5)) < len(z)
    np.testing.assert_allclose(result.contacts["measured_uncertainty_N"].astype(float) * z,
                               result.contacts["measured_N"] - result.contacts["predicted_N"], rtol=1e-9)
    m = result.metrics
    assert m["contacts_with_error_bars"] == m["contacts_in_error_statistics"] == len(z)
    assert m["predicted_within_2_sigma"] == pytest.approx(np.mean(np.isclose(z, 0.5)))
    assert m["abs_z_median"] == pytest.approx(np.median(z))
    # Without bars (ROI tables, older analyses) nothing is judged.
    m = compare_tables(m_disks, m_contacts, p_disks, p_contacts).metrics
    assert m["contacts_with_error_bars"] == 0 and np.isnan(m["predicted_within_2_sigma"])


def test_a_missing_disk_is_listed_not_dropped_silently():
    p_disks, p_contacts = _predicted()
    m_disks, m_contacts = _measured_from(p_disks, p_contacts, shuffle=False)
    keep = m_disks["disk"] != 5
    m_disks = {k: v[keep] for k, v in m_disks.items()}
    rows = (m_contacts["disk"] != 5) & (m_contacts["other"] != "5")
    m_contacts = {k: v[rows] for k, v in m_contacts.items()}
    result = compare_tables(m_disks, m_contacts, p_disks, p_contacts)
    assert result.metrics["unmatched_predicted_disks"] == [5]
    assert any(c.startswith("5-") or c.endswith("-5") for c in result.metrics["unmatched_predicted_contacts"])


def test_different_packings_are_refused():
    p_disks, p_contacts = _predicted()
    m_disks, m_contacts = _measured_from(p_disks, p_contacts)
    rng = np.random.default_rng(3)
    m_disks["x_px"] = rng.uniform(0, 4000, len(m_disks["x_px"]))
    m_disks["y_px"] = rng.uniform(0, 4000, len(m_disks["y_px"]))
    with pytest.raises(InputError, match="do not look like the same packing"):
        compare_tables(m_disks, m_contacts, p_disks, p_contacts)


def test_a_measurement_without_forces_is_refused():
    p_disks, p_contacts = _predicted()
    m_disks, m_contacts = _measured_from(p_disks, p_contacts)
    m_contacts["fx_N"] = np.full(len(m_contacts["fx_N"]), np.nan)
    m_contacts["fy_N"] = np.full(len(m_contacts["fy_N"]), np.nan)
    with pytest.raises(InputError, match="carry no force"):
        compare_tables(m_disks, m_contacts, p_disks, p_contacts)


def test_a_measured_straight_wall_contact_is_listed_as_unmatched():
    """A frame analysed with ``--wall`` names its wall contacts ``wall1``, ...; no prediction has them."""
    p_disks, p_contacts = _predicted()
    m_disks, m_contacts = _measured_from(p_disks, p_contacts, shuffle=False)
    m_contacts["other"] = np.where(m_contacts["other"] == "bottom", "wall1", m_contacts["other"]).astype(object)
    result = compare_tables(m_disks, m_contacts, p_disks, p_contacts)
    assert result.metrics["matched_contacts"] == 16 * 2 - 12 - 4
    assert sum(c.endswith("-wall1") for c in result.metrics["unmatched_measured_contacts"]) == 4


def test_the_same_contact_network_is_found_through_the_frames_transform():
    # Columns of disks pressed only vertically: every force-bearing disk pair is upright, a = 2
    # at 90 degrees; the measured side, turned 2 degrees, flipped and in pixels, is moved back
    # into the predicted frame, so its angles are the predicted ones too.
    p_disks, p_contacts = _predicted(n_side=5)
    m_disks, m_contacts = _measured_from(p_disks, p_contacts)
    result = compare_tables(m_disks, m_contacts, p_disks, p_contacts)
    measured, predicted = result.metrics["network"]["measured"], result.metrics["network"]["predicted"]
    assert predicted["fabric_anisotropy"] == pytest.approx(2.0) and predicted["fabric_angle_deg"] == pytest.approx(90.0)
    assert predicted["coordination"] == pytest.approx(2.0) and predicted["rattlers"] == 0
    for key, value in predicted.items():
        assert measured[key] == pytest.approx(value, rel=1e-9, abs=1e-6), key
    assert result.metrics["measured_stress_ratio"] == pytest.approx(result.metrics["predicted_stress_ratio"])


def _with_side_walls(contacts, disks, load_N, n_side=4, r=0.01):
    """``contacts`` with each disk of the left and right columns pressed by its wall with
    ``load_N`` (these tables need not balance: only the wall loads are compared)."""
    rows = {k: list(v) for k, v in contacts.items()}
    for d in range(n_side * n_side):
        column = d % n_side
        for wall, sign, edge in (("left", 1.0, 0), ("right", -1.0, n_side - 1)):
            if column != edge:
                continue
            rows["step"].append(0)
            rows["shear_strain"].append(0.0)
            rows["disk"].append(d)
            rows["other"].append(wall)
            rows["x_m"].append(disks["x_m"][d] - sign * r)
            rows["y_m"].append(disks["y_m"][d])
            rows["fx_N"].append(sign * load_N)
            rows["fy_N"].append(0.0)
    return {k: np.asarray(v, dtype=object if k == "other" else None) for k, v in rows.items()}


def test_side_walls_that_carry_another_share_of_the_load_say_the_boundaries_differ():
    p_disks, p_contacts = _predicted()
    top = float(np.sum(np.abs(p_contacts["fy_N"][p_contacts["other"] == "top"].astype(float))))
    # The prediction's side walls carry 2 N on each of their four disks (8 N a wall).
    predicted = _with_side_walls(p_contacts, p_disks, 2.0)
    cases = {2.0: False, 3.5: False, 7.0: True, 0.9: True}   # measured N a disk: differ?
    for side_load, differ in cases.items():
        m_disks, m_contacts = _measured_from(p_disks, _with_side_walls(p_contacts, p_disks, side_load), angle_deg=0.0)
        m = compare_tables(m_disks, m_contacts, p_disks, predicted).metrics
        assert m["lateral_share_predicted"] == pytest.approx(8.0 / top)
        assert m["lateral_share_measured"] == pytest.approx(4 * side_load / top)
        assert m["boundaries_differ"] is differ, side_load
    # A frame analysed without its side walls has no share to compare: None, not a difference.
    m_disks, m_contacts = _measured_from(p_disks, p_contacts, angle_deg=0.0)
    m = compare_tables(m_disks, m_contacts, p_disks, predicted).metrics
    assert m["lateral_share_measured"] is None and m["boundaries_differ"] is None
