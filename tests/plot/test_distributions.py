"""The packing's statistics pictures: P(f / <f>) and G^2 against pressure."""

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from photolattice.plot import (force_magnitudes, plot_force_distribution, plot_force_distributions,  # noqa: E402
                               plot_g2_against_pressure, plot_sequence, sequence_series)


def _contacts(rng, n_pairs):
    # Each pair on both sides' rows (opposite forces), and one wall contact.
    f = rng.exponential(10.0, n_pairs)
    angle = rng.uniform(0, 2 * np.pi, n_pairs)
    fx, fy = f * np.cos(angle), f * np.sin(angle)
    disk = np.concatenate([np.arange(n_pairs), np.arange(n_pairs) + 1, [0]])
    other = np.concatenate([(np.arange(n_pairs) + 1).astype(str), np.arange(n_pairs).astype(str), ["bottom"]])
    return {"disk": disk, "other": other.astype(object), "fx_N": np.concatenate([fx, -fx, [3.0]]),
            "fy_N": np.concatenate([fy, -fy, [4.0]])}, np.append(f, 5.0)


def test_the_force_distribution_counts_each_contact_once_as_a_density():
    contacts, truth = _contacts(np.random.default_rng(7), 300)
    np.testing.assert_allclose(np.sort(force_magnitudes(contacts)), np.sort(truth))
    fig, ax = plt.subplots()
    plot_force_distribution(contacts, ax=ax, bins=15)
    bars = ax.containers[0]
    area = sum(np.nan_to_num(b.get_height()) * b.get_width() for b in bars)
    assert abs(area - 1.0) < 1e-9 and len(bars) == 15
    assert any("301 contacts" in t.get_text() for t in ax.get_legend().get_texts())
    assert ax.get_yscale() == "log"
    plt.close(fig)


def test_nothing_measured_is_said_not_drawn():
    fig, (a, b) = plt.subplots(1, 2)
    nan = np.array([np.nan])
    plot_force_distribution({"disk": np.array([0]), "other": np.array(["top"], dtype=object), "fx_N": nan,
                             "fy_N": nan}, ax=a)
    plot_g2_against_pressure({"g2": np.array([1.0]), "pressure_Pa": nan}, ax=b)
    assert a.texts[0].get_text() == "no contact forces measured"
    assert b.texts[0].get_text().startswith("no disk with both")
    plt.close(fig)


def test_g2_is_drawn_against_the_disks_with_a_pressure():
    disks = {"g2": np.array([1.0, 2.0, 3.0, 4.0]), "pressure_Pa": np.array([1e3, 3e3, 2e3, np.nan])}
    fig, ax = plt.subplots()
    plot_g2_against_pressure(disks, ax=ax)
    np.testing.assert_allclose(ax.collections[0].get_offsets(), [[1.0, 1.0], [3.0, 2.0], [2.0, 3.0]])
    assert "3 disks, Spearman 0.50" in ax.get_title()
    plt.close(fig)


def test_two_distributions_share_one_axes_each_over_its_own_mean():
    rng = np.random.default_rng(8)
    measured, _ = _contacts(rng, 200)
    predicted, truth = _contacts(rng, 120)
    predicted = dict(predicted, fx_N=3.0 * predicted["fx_N"], fy_N=3.0 * predicted["fy_N"])
    fig, ax = plt.subplots()
    plot_force_distributions([measured, predicted], ["measured", "predicted"], ax=ax, bins=12)
    steps = ax.lines[:2]
    for line in steps:
        x, y = line.get_xdata(), line.get_ydata()
        assert abs(np.sum(y[:-1] * np.diff(x)) - 1.0) < 1e-9       # a density over the shared bins
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels[1].startswith("predicted: 121 contacts") and f"{3 * np.mean(truth):.3g} N" in labels[1]
    plt.close(fig)


def test_a_sequence_is_summed_frame_by_frame():
    disks = {"frame": np.array([0, 0, 2, 2]), "g2": np.array([1.0, 3.0, 5.0, np.nan]),
             "pressure_Pa": np.array([10.0, 30.0, 50.0, 70.0])}
    contacts = {"frame": np.array([0, 0, 0, 2, 2]), "disk": np.array([0, 1, 0, 0, 1]),
                "other": np.array(["1", "0", "top", "1", "0"], dtype=object),
                "fx_N": np.array([3.0, -3.0, 0.0, 6.0, -6.0]), "fy_N": np.array([4.0, -4.0, 2.0, 8.0, -8.0]),
                "normal_N": np.array([5.0, 5.0, 2.0, 10.0, 10.0])}
    series = sequence_series(disks, contacts)
    assert series["frame"].tolist() == [0, 2]
    np.testing.assert_allclose(series["mean_force_N"], [3.5, 10.0])     # (5 + 2) / 2: the pair once
    np.testing.assert_allclose(series["top_wall_N"], [2.0, np.nan])
    np.testing.assert_allclose(series["mean_g2"], [2.0, 5.0])
    np.testing.assert_allclose(series["mean_pressure_Pa"], [20.0, 60.0])
    left, right = plot_sequence(disks, contacts)
    np.testing.assert_allclose(left.lines[0].get_ydata(), [3.5, 10.0])
    plt.close(left.figure)


def test_a_sequences_frames_are_each_taken_over_their_own_mean():
    # The same contacts at 1 x and 10 x the load: over their own means the two frames are one
    # distribution, so the pooled histogram is that of one frame.
    contacts, _ = _contacts(np.random.default_rng(9), 100)
    one = dict(contacts, frame=np.zeros(len(contacts["disk"]), int))
    loaded = dict(one, frame=np.ones(len(contacts["disk"]), int), fx_N=10 * contacts["fx_N"], fy_N=10 * contacts["fy_N"])
    both = {k: np.concatenate([one[k], loaded[k]]) for k in one}
    fig, (a, b) = plt.subplots(1, 2)
    plot_force_distribution(one, ax=a, bins=10)
    plot_force_distribution(both, ax=b, bins=10)
    np.testing.assert_allclose([r.get_height() for r in a.containers[0]], [r.get_height() for r in b.containers[0]])
    assert any("2 frames" in t.get_text() for t in b.get_legend().get_texts())
    plt.close(fig)
