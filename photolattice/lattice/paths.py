"""Several paths of one simple shear test: the same packing under loads a few units of 1e-12 apart.

The dense packing's shear test is chaotic (bench/RESULTS.md, "Simple shear"): which contacts
split, slide or rebond turns on the last digits of the arithmetic, so a load changed by 1e-12
of itself takes another path through the same physics, as another packing built to the same
drawing would. A figure read off one path is one draw. The spread over a few paths says how
much of it belongs to the packing and how much to the path: over four paths of the dense
packing the first mechanism came at 0.188-0.533 % and psi at it at 17.7-30.8 deg, while the
elastic phase's figures agree to four digits (bench/RESULTS.md, session 48). The loose packing's
figures are the same on every path (527-528 steps).

:func:`shear_paths` runs them (in a process pool with ``jobs`` > 1: the result does not depend
on it); :func:`path_figures` reads one path's figures off its steps table (:func:`.shear.steps_table`),
:func:`paths_table` puts one row per path, and :func:`paths_spread` gives each figure's median and
range over the paths.
"""

import time

import numpy as np

from .._shared.validation import whole_number
from .shear import ShearStepError, simple_shear, steps_table

#: Path k is loaded with ``vertical_load_N * (1 + k * PATH_LOAD_STEP)``: far under any physical
#: precision, far over the arithmetic's rounding (2.2e-16), so each k is a path of its own.
PATH_LOAD_STEP = 1e-12

#: Strains at which each path's largest contact force and void ratio are read: the seed's
#: (Figs. 4.9, 4.14, 4.20-4.21: 0.002, 0.01 and 0.04 % early, 10, 30 and 50 % late).
PATH_STRAINS = (2e-5, 1e-4, 4e-4, 0.1, 0.3, 0.5)

#: The figures of :func:`path_figures` that :func:`paths_spread` summarises (numbers only).
SPREAD_FIGURES = ("reached_shear_strain", "first_mechanism_shear_strain", "psi_deg_at_first_mechanism",
                  "ratio_vertical_at_first_mechanism", "core_ratio_at_first_mechanism",
                  "max_contact_N_at_first_mechanism", "peak_ratio_vertical", "initial_shear_modulus_Pa",
                  "final_void_ratio", "largest_contact_N")


def strain_label(gamma):
    """``0p002pct`` for 2e-5: a column name's part for a strain."""
    return f"{100 * gamma:.4g}pct".replace(".", "p")


def path_load(vertical_load_N, k):
    """The platen load of path ``k`` (path 0: the load as given)."""
    return vertical_load_N * (1.0 + k * PATH_LOAD_STEP)


def run_path(packing, material, vertical_load_N, shear_strain, k, shear_options=None):
    """One path's steps table, how it ended and its time.

    Returns a dict: ``path`` (k), ``load_N``, ``steps`` (the :func:`.shear.steps_table` of every
    step computed), ``failure`` (None, or the message of the step that failed: the steps before
    it stand), ``seconds``. Module level, so that a process pool can run it.
    """
    load = path_load(vertical_load_N, k)
    kept = []
    failure = None
    started = time.perf_counter()
    try:
        for step in simple_shear(packing, material, load, shear_strain, **(shear_options or {})):
            # Only the measures go into the table: the lattice, the contact table and the
            # framework of each step are let go (a 50 % dense run has about a thousand steps).
            step.state = step.table = step.framework = None
            kept.append(step)
    except ShearStepError as exc:
        failure = str(exc)
    return {"path": int(k), "load_N": load, "steps": steps_table(kept) if kept else None, "failure": failure,
            "seconds": time.perf_counter() - started}


def shear_paths(packing, material, vertical_load_N, shear_strain, n_paths, *, jobs=1, first=0, progress=None,
                **shear_options):
    """Paths ``first .. n_paths - 1`` of the test (:func:`run_path`), in order of k.

    Parameters
    ----------
    packing, material, vertical_load_N, shear_strain
        As :func:`.shear.simple_shear`; ``shear_options`` are its keywords (``contacts`` too).
    n_paths : int
        Paths 0 .. n_paths - 1 (path 0 under the load as given).
    jobs : int
        Processes that run them; the paths do not depend on it (each is the test run alone).
    first : int
        The first path to run (1: a caller that runs path 0 itself, with all its outputs).
    progress : callable, optional
        Called with each path's result as it ends.
    """
    n_paths = whole_number(n_paths, "n_paths", least=1)
    jobs = whole_number(jobs, "jobs", least=1)
    ks = list(range(whole_number(first, "first"), n_paths))
    results = {}
    if jobs == 1 or len(ks) <= 1:
        for k in ks:
            results[k] = run_path(packing, material, vertical_load_N, shear_strain, k, shear_options)
            if progress is not None:
                progress(results[k])
    else:
        with path_pool(jobs) as pool:
            futures = submit_paths(pool, packing, material, vertical_load_N, shear_strain, ks, shear_options)
            for k, future in futures:
                results[k] = future.result()
                if progress is not None:
                    progress(results[k])
    return [results[k] for k in ks]


def path_pool(jobs):
    """A process pool for :func:`submit_paths` (its workers inherit the pinned arithmetic)."""
    from concurrent.futures import ProcessPoolExecutor

    return ProcessPoolExecutor(max_workers=whole_number(jobs, "jobs", least=1))


def submit_paths(pool, packing, material, vertical_load_N, shear_strain, ks, shear_options=None):
    """``[(k, future)]``: paths ``ks`` submitted to ``pool``, each :func:`run_path`."""
    return [(k, pool.submit(run_path, packing, material, vertical_load_N, shear_strain, k, shear_options))
            for k in ks]


def path_figures(steps, *, strains=PATH_STRAINS):
    """One path's figures from its steps table (:func:`.shear.steps_table`).

    The first mechanism's strain, and psi, the vertical-plane ratio, the central core's
    vertical- over horizontal-plane ratio and the largest contact force at it (Part I 4.8.2-4.8.5);
    the peak vertical-plane ratio and its strain; the initial shear modulus (the first
    increment's d tau_xy / d gamma, as :func:`.shear.initial_shear_modulus`); the largest
    contact force and the void ratio at each of ``strains`` reached (NaN beyond the path's
    end); the void ratio at the end and the largest contact force of any step.
    """
    g = np.asarray(steps["shear_strain"], dtype=np.float64)
    mechanism = np.flatnonzero(np.asarray(steps["mechanism"]) > 0)
    out = {"step_count": int(len(g)), "reached_shear_strain": float(g[-1])}
    if mechanism.size:
        m = int(mechanism[0])
        horizontal = float(steps["ratio_horizontal_core"][m])
        out.update(first_mechanism_shear_strain=float(g[m]), psi_deg_at_first_mechanism=float(steps["psi_deg"][m]),
                   ratio_vertical_at_first_mechanism=float(steps["ratio_vertical"][m]),
                   core_ratio_at_first_mechanism=(float(steps["ratio_vertical_core"][m]) / horizontal
                                                  if horizontal else np.nan),
                   max_contact_N_at_first_mechanism=float(steps["max_contact_N"][m]))
    else:
        out.update({name: np.nan for name in ("first_mechanism_shear_strain", "psi_deg_at_first_mechanism",
                                              "ratio_vertical_at_first_mechanism", "core_ratio_at_first_mechanism",
                                              "max_contact_N_at_first_mechanism")})
    ratio = np.asarray(steps["ratio_vertical"], dtype=np.float64)
    if len(g) > 1 and np.any(np.isfinite(ratio[1:])):
        peak = 1 + int(np.nanargmax(ratio[1:]))
        out.update(peak_ratio_vertical=float(ratio[peak]), peak_ratio_vertical_shear_strain=float(g[peak]))
    else:
        out.update(peak_ratio_vertical=np.nan, peak_ratio_vertical_shear_strain=np.nan)
    txy = np.asarray(steps["txy_Pa"], dtype=np.float64)
    out["initial_shear_modulus_Pa"] = float((txy[1] - txy[0]) / (g[1] - g[0])) if len(g) > 1 else np.nan
    for gamma in strains:
        label = strain_label(gamma)
        if gamma <= g[-1] * (1 + 1e-9):
            k = int(np.argmin(np.abs(g - gamma)))
            out[f"max_contact_N_at_{label}"] = float(steps["max_contact_N"][k])
            out[f"void_ratio_at_{label}"] = float(steps["void_ratio"][k])
        else:
            out[f"max_contact_N_at_{label}"] = out[f"void_ratio_at_{label}"] = np.nan
    out["final_void_ratio"] = float(steps["void_ratio"][-1])
    out["largest_contact_N"] = float(np.nanmax(steps["max_contact_N"]))
    return out


def paths_table(results, *, strains=PATH_STRAINS):
    """One row per path: ``path, load_N, load_change, completed, failure, seconds`` and its
    :func:`path_figures` (NaN for a path that failed before its first step)."""
    rows = []
    for result in results:
        row = {"path": result["path"], "load_N": result["load_N"], "load_change": result["path"] * PATH_LOAD_STEP,
               "completed": int(result["failure"] is None), "failure": result["failure"] or "",
               "seconds": result["seconds"]}
        if result["steps"] is not None:
            row.update(path_figures(result["steps"], strains=strains))
        rows.append(row)
    columns = []
    for row in rows:
        columns += [c for c in row if c not in columns]
    table = {}
    for c in columns:
        values = [row.get(c, np.nan) for row in rows]
        table[c] = np.asarray(values, dtype=object if c == "failure" else None)
    return table


def paths_spread(table, figures=SPREAD_FIGURES):
    """Each figure's ``median``, ``min``, ``max`` and ``paths`` (how many have it) over the rows of
    :func:`paths_table`."""
    spread = {}
    for name in figures:
        if name not in table:
            continue
        values = np.asarray(table[name], dtype=np.float64)
        values = values[np.isfinite(values)]
        spread[name] = ({"median": float(np.median(values)), "min": float(values.min()),
                         "max": float(values.max()), "paths": int(values.size)}
                        if values.size else {"median": None, "min": None, "max": None, "paths": 0})
    return spread

