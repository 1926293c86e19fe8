"""Each disk's mean stress from its measured forces (analysis.stress)."""

import numpy as np

from photolattice.analysis import analyze_frame, disk_stresses
from photolattice.elastic import mean_disk_stress
from photolattice.optics import load_material
from photolattice.render import render_scene, scene_from_dict, synthetic_scene

PSM1 = load_material("psm1")


def test_a_disk_in_diametral_compression_carries_p_over_pi_r_t():
    # Disk 0 pressed by P along y (image axes), at 2,000 px per m: sxx 0, syy -2P / (pi R t),
    # pressure P / (pi R t). Disk 1 has a row without a force, disk 2 none: not measured.
    P, r_px, scale, t = 30.0, 50.0, 2000.0, 0.006
    disks = {"disk": np.array([0, 1, 2]), "x_px": np.array([100.0, 300.0, 500.0]), "y_px": np.full(3, 100.0),
             "r_px": np.full(3, r_px)}
    contacts = {"disk": np.array([0, 0, 1, 1]), "x_px": np.array([100.0, 100.0, 250.0, 350.0]),
                "y_px": np.array([50.0, 150.0, 100.0, 100.0]), "fx_N": np.array([0.0, 0.0, 5.0, np.nan]),
                "fy_N": np.array([P, -P, 0.0, np.nan])}
    out = disk_stresses(disks, contacts, px_per_m=scale, thickness_m=t)
    r = r_px / scale
    np.testing.assert_allclose([out["sxx_Pa"][0], out["syy_Pa"][0], out["sxy_Pa"][0]],
                               [0.0, -2 * P / (np.pi * r * t), 0.0], atol=1e-6)
    np.testing.assert_allclose(out["pressure_Pa"][0], P / (np.pi * r * t))
    assert np.all(np.isnan(out["pressure_Pa"][1:]))
    assert np.all(np.isnan(disk_stresses(disks, contacts, px_per_m=scale, thickness_m=None)["sxx_Pa"]))
    # The same disk 0 cut by the image border: its contacts beyond the frame are unknown.
    cut = dict(disks, cut_by_border=np.array([1, 0, 0]))
    assert np.all(np.isnan(disk_stresses(cut, contacts, px_per_m=scale, thickness_m=t)["pressure_Pa"]))


def test_fitted_frames_give_each_disk_its_true_stress():
    # Held out (seed 44): the pressures and stresses from the fitted forces against those of the
    # scene's true forces (the same formula, the truth's forces and points).
    spec = synthetic_scene(10, 70.0, mean_force_N=40.0, rng=44)
    image = render_scene(scene_from_dict(spec), bit_depth=16, rim_px=3.0, blur_px=0.8, noise=0.01, rng=44)
    height, width = spec["shape"]
    disks, _ = analyze_frame(image, image, radius_range=(60, 105), pnd_N_per_m=PSM1.theoretical_pnd_N_per_m,
                             px_per_m=spec["px_per_m"], box_px=(12.0, width - 12.0, 12.0, height - 12.0),
                             method="fit", fringe_constant_N_per_m=PSM1.fringe_constant_N_per_m,
                             thickness_m=PSM1.thickness_m)
    scale, errors, pressure_errors = spec["px_per_m"], [], []
    for d in spec["disks"]:
        # The scene lists each contact once per side, the force acting on its disk.
        on = np.array([(c["x_px"], c["y_px"], c["fx_N"], c["fy_N"]) for c in spec["contacts"] if c["disk"] == d["disk"]])
        truth = mean_disk_stress(np.array([d["x_px"], d["y_px"]]) / scale, d["r_px"] / scale, PSM1.thickness_m,
                                 on[:, :2] / scale, on[:, 2:])
        k = int(np.argmin(np.hypot(disks["x_px"] - d["x_px"], disks["y_px"] - d["y_px"])))
        found = np.array([[disks["sxx_Pa"][k], disks["sxy_Pa"][k]], [disks["sxy_Pa"][k], disks["syy_Pa"][k]]])
        errors.append(np.abs(found - truth).max() / np.abs(truth).max())
        pressure = -0.5 * np.trace(truth)
        assert disks["pressure_Pa"][k] > 0
        pressure_errors.append(abs(disks["pressure_Pa"][k] - pressure) / pressure)
    # As the issue's contact targets (median 2 %): the forces' errors carry over. The least loaded
    # disks err most (here one at a seventh of the mean pressure, its forces 6 N of a 40 N mean,
    # by 14 %).
    assert np.median(errors) < 0.02 and np.median(pressure_errors) < 0.02
