"""``photolattice simulate --shear-strain``: the lattice type model in simple shear (seed Part I 4.4-4.8)."""

import sys
import time

import click
import numpy as np

from photolattice import io as plio
from photolattice import lattice

from ._errors import ComputationFailure, UsageFailure
from ._figures import figure_png
from ._network import network_line, network_png, network_rows


def _parse_strains(text):
    try:
        values = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise UsageFailure(f"--picture-strains: expected numbers separated by commas, got {text!r}") from None
    return values


def _picture_steps(steps, wanted):
    """Step indices to draw: the start, the first mechanism, the ones nearest ``wanted``, the end."""
    strains = np.array([s.shear_strain for s in steps])
    chosen = {0, len(steps) - 1}
    mechanism = [k for k, s in enumerate(steps) if s.mechanism]
    if mechanism:
        chosen.add(mechanism[0])
    for g in wanted:
        if 0 < g <= strains[-1] * (1 + 1e-9):
            chosen.add(int(np.argmin(np.abs(strains - g))))
    return sorted(chosen)


def _label(gamma):
    return f"{100 * gamma:.4g}pct".replace(".", "p")


def run_shear(packing, material, record, vertical_load, shear_strain, *, elastic_increment, mechanism_increment,
              elastic_per_step, picture_strains, contact_tolerance, no_plots, out_dir, quiet, source, dropped,
              parameters, started, mechanism_at_flow_load, elastic_phase="carried", pairs=None, n_paths=1, jobs=1):
    """Run the test, write its tables and pictures (also when a step fails), and report.

    With ``n_paths`` > 1 the test is also run under the loads of paths 1 .. n_paths - 1
    (:func:`photolattice.lattice.shear_paths`), in ``jobs - 1`` processes beside this one while it
    runs path 0 (the load as given, with all its outputs), or after it with ``jobs`` 1.
    """
    wanted = _parse_strains(picture_strains)
    # Bad strains or increments are said before anything is printed or computed.
    lattice.check_shear_inputs(shear_strain, elastic_increment, mechanism_increment)
    if not quiet:
        click.echo(f"{packing.name}: {len(packing)} disks, load {vertical_load:g} N, simple shear to "
                   f"{shear_strain:g}" + (f", {n_paths} paths" if n_paths > 1 else ""), err=True)
    options = dict(elastic_increment=elastic_increment, mechanism_increment=mechanism_increment,
                   elastic_per_step=elastic_per_step, gap_rtol=contact_tolerance,
                   mechanism_at_flow_load=mechanism_at_flow_load, elastic_phase=elastic_phase,
                   contacts=None if pairs is None else lattice.contacts_from_pairs(packing, pairs))
    pool = futures = None
    if n_paths > 1 and jobs > 1:
        # The other paths start first, in their own processes, and run while this one runs path 0.
        pool = lattice.path_pool(min(jobs - 1, n_paths - 1))
        futures = lattice.submit_paths(pool, packing, material, vertical_load, shear_strain, range(1, n_paths),
                                       options)
    try:
        return _run_and_write(packing, material, record, vertical_load, shear_strain, options, wanted, no_plots,
                          out_dir, quiet, source, dropped, parameters, started, n_paths, futures)
    finally:
        if pool is not None:
            # Every path collected, unless path 0 failed first: then the paths not started are
            # cancelled and the running ones finish (a pool left running breaks its pipes at exit).
            pool.shutdown(wait=True, cancel_futures=True)


def _run_and_write(packing, material, record, vertical_load, shear_strain, options, wanted, no_plots, out_dir, quiet,
                   source, dropped, parameters, started, n_paths, futures):
    steps = []
    failure = None
    path_started = time.perf_counter()
    generator = lattice.simple_shear(packing, material, vertical_load, shear_strain, **options)
    length = 1000

    def label(step):
        return "" if step is None else f"gamma {100 * step.shear_strain:.4g} %"

    bar = None if quiet else click.progressbar(length=length, label="simple shear", item_show_func=label,
                                               show_pos=False, file=sys.stderr)
    done = 0
    try:
        if bar is not None:
            bar.__enter__()
        for step in generator:
            if steps:
                # Only the last step's lattice is written (bars.csv); the others live on in
                # their tables. A 50 % run has thousands of steps (0.25 MB of lattice each).
                steps[-1].state = None
            steps.append(step)
            target = int(length * min(1.0, step.shear_strain / shear_strain)) if shear_strain else length
            if bar is not None and target > done:
                bar.update(target - done, step)
                done = target
    except lattice.ShearStepError as exc:
        failure = exc
    finally:
        if bar is not None:
            bar.__exit__(None, None, None)
    if not steps:
        raise ComputationFailure(str(failure))
    path_seconds = time.perf_counter() - path_started
    steps_tab = lattice.steps_table(steps)
    # The other paths (--paths): collected, or run here now, before anything is written.
    others = _other_paths(packing, material, vertical_load, shear_strain, options, n_paths, futures, quiet)
    elapsed = time.perf_counter() - started
    contacts = _concat([s.table for s in steps])
    disks = _concat([lattice.step_disk_table(s, packing) for s in steps])
    last = steps[-1]
    # Coordination, rattlers, fabric and stress of each step's closed contacts (network.csv).
    network_tab, rattler, last_network = network_rows(disks, contacts, "step", track="disk")
    disks["rattler"] = rattler.astype(np.int64)
    network_tab = {"step": network_tab["step"], "shear_strain": steps_tab["shear_strain"],
                   **{k: v for k, v in network_tab.items() if k != "step"}}
    bars = lattice.lattice_bar_table(last.state)
    mechanism_steps = [s for s in steps if s.mechanism]
    # 3.2.1's measure of the elastic increments: how far each raised the loaded contacts' shear
    # ratios, in units of mu (the seed chose 1e-5 to keep that below SEED_RATIO_RISE). The first
    # increment, from the vertical load, is the one the rule is judged by: later ones can jump
    # at contacts that start to slide or let go whatever the increment.
    rise_all = steps_tab["ratio_rise"] / record.friction_coefficient
    elastic_phase = np.arange(len(steps)) <= (steps.index(mechanism_steps[0]) if mechanism_steps else len(steps))
    rise = rise_all[elastic_phase & np.isfinite(rise_all)]
    first_rise = float(rise_all[1]) if len(steps) > 1 and np.isfinite(rise_all[1]) else None
    peak = int(np.nanargmax(steps_tab["ratio_vertical"])) if len(steps) > 1 else 0
    results = {
        "steps": len(steps),
        "final_shear_strain": last.shear_strain,
        "completed": failure is None,
        "failure": None if failure is None else str(failure),
        "first_mechanism_shear_strain": mechanism_steps[0].shear_strain if mechanism_steps else None,
        "mechanism_steps": len(mechanism_steps),
        "initial_shear_modulus_Pa": lattice.initial_shear_modulus(steps),
        "initial_void_ratio": float(steps_tab["void_ratio"][0]),
        "final_void_ratio": float(steps_tab["void_ratio"][-1]),
        "peak_ratio_vertical": float(steps_tab["ratio_vertical"][peak]),
        "peak_ratio_vertical_shear_strain": float(steps_tab["shear_strain"][peak]),
        "max_contact_force_N": float(np.nanmax(steps_tab["max_contact_N"])),
        "bars_csv_step": last.step,
        "dropped_floating_disks": dropped,
        "rounding_floor_solves": int(np.sum(steps_tab["rounding_floor_solves"])),
        "extended_precision_solves": int(np.sum(steps_tab["extended_precision_solves"])),
        "friction_unsettled_solves": int(np.sum(steps_tab["friction_unsettled_solves"])),
        "capped_area_updates": int(np.sum(steps_tab["capped_area_updates"])),
        "wall_normal_placements": int(np.sum(steps_tab["wall_normal_placements"])),
        "newton_placements": int(np.sum(steps_tab["newton_placements"])),
        "force_limit_refusals": int(np.sum(steps_tab["force_limit_refusals"])),
        "first_increment_ratio_rise_mu": first_rise,
        "ratio_rise_median_mu": float(np.median(rise)) if rise.size else None,
        "ratio_rise_p90_mu": float(np.percentile(rise, 90)) if rise.size else None,
        "ratio_rise_max_mu": float(np.max(rise)) if rise.size else None,
        "network_at_last_step": {k: v[-1].item() for k, v in network_tab.items()
                                 if k not in ("step", "shear_strain", "contacts_made", "contacts_broken")},
    }
    if mechanism_steps:
        m = mechanism_steps[0].measures
        results.update(psi_deg_at_first_mechanism=m["psi_deg"],
                       ratio_vertical_at_first_mechanism=m["ratio_vertical"],
                       core_vertical_over_horizontal_at_first_mechanism=(
                           m["ratio_vertical_core"] / m["ratio_horizontal_core"]
                           if m.get("ratio_horizontal_core") else None),
                       max_contact_N_at_first_mechanism=m["max_contact_N"])
    summary = plio.provenance(
        "photolattice simulate --shear-strain", dict(parameters, youngs_modulus_Pa=record.youngs_modulus_Pa,
                                                     poisson_ratio=record.poisson_ratio,
                                                     friction_coefficient=record.friction_coefficient,
                                                     thickness_m=record.thickness_m),
        inputs=[source] if source else [], timings={"total": elapsed}, results=results)
    outputs = plio.OutputSet()
    outputs.add(out_dir / "steps.csv", plio.encode_csv(steps_tab, lattice.STEP_COLUMNS).encode())
    outputs.add(out_dir / "contacts.csv", plio.encode_csv(contacts).encode())
    outputs.add(out_dir / "disks.csv", plio.encode_csv(disks).encode())
    outputs.add(out_dir / "network.csv", plio.encode_csv(network_tab).encode())
    outputs.add(out_dir / "bars.csv", plio.encode_csv(bars).encode())
    if not no_plots:
        _pictures(outputs, out_dir, steps, steps_tab, contacts, disks, packing, wanted)
        outputs.add(out_dir / "network.png", network_png(
            network_tab, last_network, which=f"shear strain {100 * last.shear_strain:.4g} %", name=packing.name,
            y_down=False, x="shear_strain", xlabel="shear strain (%)", x_scale=100.0))
    if n_paths > 1:
        every = [{"path": 0, "load_N": vertical_load, "steps": steps_tab,
                  "failure": None if failure is None else str(failure), "seconds": path_seconds}] + others
        paths_tab = lattice.paths_table(every)
        results["paths"] = {"count": n_paths, "load_step": lattice.PATH_LOAD_STEP,
                            "completed": int(np.sum(paths_tab["completed"])),
                            "spread": lattice.paths_spread(paths_tab)}
        outputs.add(out_dir / "paths.csv", plio.encode_csv(paths_tab).encode())
        for other in others:
            if other["steps"] is not None:
                outputs.add(out_dir / "paths" / f"path_{other['path']}_steps.csv",
                            plio.encode_csv(other["steps"], lattice.STEP_COLUMNS).encode())
        if not no_plots:
            from photolattice.plot import plot_paths

            drawn = [(_path_label(p), p["steps"]) for p in every if p["steps"] is not None]
            outputs.add(out_dir / "paths.png", figure_png(
                lambda axes: plot_paths(drawn, axes=axes, title=f"{packing.name}: {n_paths} paths"),
                figsize=(15, 4.8), ncols=3))
    outputs.add(out_dir / "summary.json", plio.encode_json(summary))
    outputs.commit()
    first = results["first_mechanism_shear_strain"]
    message = (f"wrote {out_dir}: {len(steps)} steps to shear strain {100 * last.shear_strain:.4g} %, first "
               f"mechanism at {'none' if first is None else f'{100 * first:.4g} %'}, void ratio "
               f"{results['initial_void_ratio']:.3f} -> {results['final_void_ratio']:.3f}, in {elapsed:.1f} s")
    click.echo(message)
    if not quiet:
        line = network_line(results["network_at_last_step"])
        click.echo(f"contact network at {100 * last.shear_strain:.4g} %: {line} (network.csv)", err=True)
    if results["extended_precision_solves"]:
        refined = np.flatnonzero(steps_tab["extended_precision_solves"] > 0)
        click.echo(f"note: {results['extended_precision_solves']} solve(s) in {len(refined)} step(s) (first: step "
                   f"{int(steps_tab['step'][refined[0]])}) were over the float64 rounding floor and were refined "
                   "in extended precision (steps.csv: extended_precision_solves)", err=True)
    if results["friction_unsettled_solves"]:
        unsettled = np.flatnonzero(steps_tab["friction_unsettled_solves"] > 0)
        click.echo(f"note: {results['friction_unsettled_solves']} solve(s) in {len(unsettled)} step(s) (first: step "
                   f"{int(steps_tab['step'][unsettled[0]])}) kept friction passes that had not settled, with every "
                   "shear ratio within 2 % of mu (steps.csv: friction_unsettled_solves)", err=True)
    if results["wall_normal_placements"]:
        placed = np.flatnonzero(steps_tab["wall_normal_placements"] > 0)
        click.echo(f"note: {results['wall_normal_placements']} framework increment(s) in {len(placed)} step(s) "
                   f"(first: step {int(steps_tab['step'][placed[0]])}) could be placed only with the disks moved "
                   "out of the turned side walls along their normals (steps.csv: wall_normal_placements)", err=True)
    if results["force_limit_refusals"]:
        refused = np.flatnonzero(steps_tab["force_limit_refusals"] > 0)
        click.echo(f"note: {results['force_limit_refusals']} solve(s) in {len(refused)} step(s) (first: step "
                   f"{int(steps_tab['step'][refused[0]])}) carried a contact force over "
                   f"{lattice.shear.FORCE_LIMIT_LOADS:g} times the platen load and were refused (the increment "
                   "halved or dropped; steps.csv: force_limit_refusals)", err=True)
    if first_rise is not None and first_rise > lattice.shear.SEED_RATIO_RISE:
        click.echo(f"note: the first elastic increment raised a loaded contact's shear ratio by {first_rise:.2g} mu, "
                   f"more than the {lattice.shear.SEED_RATIO_RISE:g} mu the seed chose its 1e-5 for (Part I 3.2.1): "
                   "a smaller --elastic-increment follows the elastic phase more closely (steps.csv: ratio_rise)",
                   err=True)
    if n_paths > 1:
        click.echo(_spread_line(results["paths"]))
    if failure is not None:
        raise ComputationFailure(f"{failure}; the {len(steps)} steps before it are written to {out_dir}")


def _path_label(result):
    k = result["path"]
    return "path 0 (the load as given)" if k == 0 else f"path {k} (load x (1 + {k:g}e-12))"


def _other_paths(packing, material, vertical_load, shear_strain, options, n_paths, futures, quiet):
    """Paths 1 .. n_paths - 1, in order of k.

    Without ``futures`` they run here, one after the other. With them, this process (done with
    path 0) takes paths from the end of the queue, each one the pool has not started yet (its
    future cancelled), while the pool works from the front; then it collects the pool's. A path
    that raises (or whose process dies) is a row with its reason; the others go on.
    """
    if n_paths < 2:
        return []

    def report(result):
        if not quiet:
            click.echo(f"  {_path_label(result)}: {_path_line(result)}", err=True)

    def outcome(k, compute):
        try:
            return compute()
        except Exception as exc:   # a path that raised, or a process that died: its row says why
            return {"path": k, "load_N": lattice.path_load(vertical_load, k), "steps": None,
                    "failure": f"{type(exc).__name__}: {exc}", "seconds": float("nan")}

    def here(k):
        return lambda: lattice.run_path(packing, material, vertical_load, shear_strain, k, options)

    results = {}
    if futures is None:
        for k in range(1, n_paths):
            if not quiet:
                click.echo(f"  {_path_label({'path': k})}: running ({k} of {n_paths - 1})", err=True)
            results[k] = outcome(k, here(k))
            report(results[k])
        return [results[k] for k in range(1, n_paths)]
    pending = dict(futures)
    # From the last back, one at a time: a path is taken here only if its process has not
    # started it by then (the pool starts them in order of k, so none before it is left).
    for k in reversed(range(1, n_paths)):
        if not pending[k].cancel():
            break
        del pending[k]
        if not quiet:
            click.echo(f"  {_path_label({'path': k})}: running in this process", err=True)
        results[k] = outcome(k, here(k))
        report(results[k])
    for k in sorted(pending):
        if not quiet and not pending[k].done():
            click.echo(f"  {_path_label({'path': k})}: waiting for its process", err=True)
        results[k] = outcome(k, pending[k].result)
        report(results[k])
    return [results[k] for k in range(1, n_paths)]


def _path_line(result):
    steps = result["steps"]
    if steps is None:
        return f"failed: {result['failure']}"
    figures = lattice.path_figures(steps)
    first = figures["first_mechanism_shear_strain"]
    line = (f"to {100 * figures['reached_shear_strain']:.4g} %, "
            f"{'no mechanism' if not np.isfinite(first) else f'first mechanism at {100 * first:.4g} %'}, "
            f"in {result['seconds']:.1f} s")
    return line + (f"; stopped: {result['failure']}" if result["failure"] else "")


def _spread_line(paths):
    """One line: the first mechanism's strain and psi at it over the paths (paths.csv has the rest)."""
    spread = paths["spread"]

    def span(name, scale, unit):
        s = spread[name]
        return f"{scale * s['median']:.4g}{unit} (range {scale * s['min']:.4g}-{scale * s['max']:.4g})"

    mechanisms = spread["first_mechanism_shear_strain"]["paths"]
    line = f"{paths['count']} paths ({paths['completed']} to the end): "
    if mechanisms:
        line += (f"first mechanism on {mechanisms} at {span('first_mechanism_shear_strain', 100, ' %')}, psi at it "
                 f"{span('psi_deg_at_first_mechanism', 1, ' deg')}, ")
    else:
        line += "no mechanism on any, "
    return line + f"largest force {span('largest_contact_N', 1, ' N')} (paths.csv)"


def _concat(tables):
    return {c: np.concatenate([np.asarray(t[c]) for t in tables]) for c in tables[0]}


def _pictures(outputs, out_dir, steps, steps_tab, contacts, disks, packing, wanted):
    from photolattice.plot import (plot_boundary_forces, plot_displacements, plot_force_vectors,
                                   plot_framework, plot_shear_ratios, plot_stresses, plot_volume_change)

    name = packing.name
    outputs.add(out_dir / "shear_ratios.png", figure_png(
        lambda ax: plot_shear_ratios(steps_tab, ax=ax, title=f"Shear stress ratios: {name} (Figs. 4.20-4.21)")))
    outputs.add(out_dir / "volume_change.png", figure_png(
        lambda ax: plot_volume_change(steps_tab, ax=ax, title=f"Void ratio and volumetric strain: {name}")))
    outputs.add(out_dir / "stresses.png", figure_png(
        lambda ax: plot_stresses(steps_tab, ax=ax, title=f"Hill average stresses: {name} (Fig. 4.22)")))
    for k in _picture_steps(steps, wanted):
        st = steps[k]
        tag = _label(st.shear_strain)
        rows_c = contacts["step"] == st.step
        rows_d = disks["step"] == st.step
        c = {key: v[rows_c] for key, v in contacts.items()}
        d = {key: v[rows_d] for key, v in disks.items()}
        box = st.packing.box + (st.packing.wall_slope,)
        when = f"shear strain {100 * st.shear_strain:.4g} %"
        outputs.add(out_dir / f"force_vectors_{tag}.png", figure_png(
            lambda ax: plot_force_vectors(d, c, ax=ax, title=f"Contact forces, {when} (Figs. 4.9, 4.14)")))
        outputs.add(out_dir / f"boundaries_{tag}.png", figure_png(
            lambda ax: plot_boundary_forces(c, ax=ax, title=f"Boundary forces, {when} (Figs. 4.15-4.16)")))
        if st.step > 0:
            outputs.add(out_dir / f"displacements_{tag}.png", figure_png(
                lambda ax: plot_displacements(d, ax=ax, box=box, title=f"Displacements, {when} (Fig. 4.19)")))
        if st.framework is not None:
            links = lattice.framework_table(st.framework)
            outputs.add(out_dir / f"framework_{tag}.png", figure_png(
                lambda ax: plot_framework(d, links, ax=ax, box=box)))
