"""``photolattice simulate``: a packing -> lattice type model contact forces under the vertical load."""

import functools
import time
import warnings
from pathlib import Path

import click
import numpy as np

from photolattice import InputError
from photolattice import io as plio
from photolattice import lattice
from photolattice.compare import closed_contacts, force_chains
from photolattice.optics import load_material

from ._errors import UsageFailure, user_errors
from ._figures import figure_png
from ._network import network_line, network_png, network_rows

PACKINGS = ("loose", "dense", "random")


class AreaProgress:
    """Progress lines of the area iterations: the first, every ``every``-th, and any that ends
    ``seconds`` or more after the last line (a 1e5-disk packing's iterations take minutes each,
    its first most of an hour), each with the time since the analysis began."""

    def __init__(self, echo, *, every=10, seconds=30.0, clock=time.monotonic):
        self.echo, self.every, self.seconds, self.clock = echo, every, seconds, clock
        self.started = self.last = clock()

    def __call__(self, stage, iteration, change):
        now = self.clock()
        if iteration == 1 or iteration % self.every == 0 or now - self.last >= self.seconds:
            self.last = now
            self.echo(f"  bar areas (eq. 3.19), iteration {iteration}: change {change:.2g} "
                      f"({_duration(now - self.started)})")


def _duration(seconds):
    """``42 s``, ``3 min 20 s``, ``1 h 05 min``."""
    seconds = int(round(seconds))
    if seconds < 60:
        return f"{seconds} s"
    if seconds < 3600:
        return f"{seconds // 60} min {seconds % 60:02d} s"
    return f"{seconds // 3600} h {seconds % 3600 // 60:02d} min"


def _packing(spec, n_disks, seed, px_per_m, disk_diameter, frame):
    """The packing, the file it came from (or None), and the contacts of the analysis that wrote
    it (or None): the frame's rows of the ``contacts.csv`` beside a ``disks.csv`` that
    ``photolattice analyze`` wrote."""
    if spec in PACKINGS and frame is not None:
        raise UsageFailure(f"--frame: only for a disks.csv, not --packing {spec}")
    if spec == "loose":
        return lattice.loose_packing(), None, None
    if spec == "dense":
        return lattice.dense_packing(), None, None
    if spec == "random":
        return lattice.deposited_packing(n_disks, rng=seed), None, None
    path = Path(spec)
    if not path.is_file():
        raise UsageFailure(f"--packing: {spec!r} is neither one of {', '.join(PACKINGS)} nor a disks.csv file")
    table = plio.read_table(path)
    packing = lattice.packing_from_table(table, px_per_m=px_per_m, disk_diameter_m=disk_diameter,
                                         name=f"packing from {path.name}", frame=frame)
    analysis = _analysis_contacts(path.with_name("contacts.csv"), table, frame)
    return packing, path, analysis


def _analysis_contacts(path, disks_table, frame):
    """The rows of the disks table's frame in the ``contacts.csv`` an analysis wrote beside it
    (None if there is none: no such file, or one that another command wrote)."""
    if not path.is_file():
        return None
    table = plio.read_table(path)
    if not {"disk", "other", "fx_raw_N", "method"} <= set(table):
        return None
    if frame is None and "frame" in disks_table and len(disks_table["frame"]):
        frame = np.asarray(disks_table["frame"])[0]
    if frame is None or "frame" not in table:
        return table
    rows = np.asarray(table["frame"]).astype(str) == str(frame)
    return {k: np.asarray(v)[rows] for k, v in table.items()}


def _analysis_pairs(contacts):
    """``(disk id, other)`` of an analysis's contacts with disks and with the box's walls."""
    disks = np.asarray(contacts["disk"])
    others = np.asarray(contacts["other"]).astype(str)
    walls = set(lattice.WALL_CODES)
    kept = np.array([o in walls or o.lstrip("-").isdigit() for o in others], dtype=bool)
    left_out = sorted(set(others[~kept].tolist()))
    if left_out:
        # The lattice's boundaries are the box's four walls (Part I 4.4): an analysis's straight
        # walls (--wall: an inclined plane, a hopper's side) have no counterpart in it.
        click.echo(f"warning: the analysis's contacts with {', '.join(left_out)} are left out: the lattice's "
                   "boundaries are the box's four walls", err=True)
    return [(int(d), o) for d, o in zip(disks[kept], others[kept])]


def _analysis_hint(contacts, summary_path):
    """How to load the lattice as the analysed frame was: its top wall's measured force and
    the analysis's material (a line for the user; '' when there is nothing to say)."""
    top_rows = np.asarray(contacts["other"]).astype(str) == "top"
    top = float(np.nansum(np.abs(np.asarray(contacts["fy_N"], float)[top_rows]))) if "fy_N" in contacts else 0.0
    if not top > 0:
        return ""
    material = None
    if summary_path.is_file():
        try:
            material = plio.read_json(summary_path).get("parameters", {}).get("material")
        except (InputError, AttributeError):     # a hint only: a summary it cannot read gives none
            material = None
    options = (f"--material {material} " if material else "") + f"--vertical-load {top:.3g}"
    return (f"the analysis measured {top:.3g} N on the top wall"
            + (f" with material {material}" if material else "") + f": {options} loads the lattice as the frame was")


@click.command("simulate")
@click.option("--packing", "packing_spec", default="dense", show_default=True,
              help="loose (12 x 8 square), dense (9-row hexagonal), random (deposited bidisperse), "
                   "or a disks.csv (x_m,y_m,r_m; or x_px,y_px,r_px with a scale).")
@click.option("--material", default="quartz", show_default=True, help="Material preset name or JSON file.")
@click.option("--vertical-load", type=float, default=268.0, show_default=True,
              help="Total vertical load on the top platen, N (seed Part I 4.5).")
@click.option("--n-disks", type=int, default=1000, show_default=True, help="Disks of a random packing.")
@click.option("--seed", type=int, default=0, show_default=True, help="Seed of the random packing.")
@click.option("--px-per-m", type=float, default=None, help="Scale of a disks.csv in pixels.")
@click.option("--frame", type=int, default=None,
              help="The frame of a disks.csv that holds several (an analysis of a sequence).")
@click.option("--disk-diameter", type=float, default=None,
              help="Physical diameter (m) of the median disk of a disks.csv in pixels (gives the scale).")
@click.option("--contact-tolerance", type=float, default=lattice.DEFAULT_GAP_RTOL, show_default=True,
              help="Gap (or overlap) counted as a contact, as a fraction of the sum of the radii. A "
                   "disks.csv that photolattice analyze wrote takes the analysis's contacts (its "
                   "contacts.csv) instead, its radii changed so that those pairs touch.")
@click.option("--drop-floating", is_flag=True, help="Remove disks no load path holds (rattlers) instead of failing.")
@click.option("--shear-strain", type=float, default=None,
              help="Shear the packing (non-ideal simple shear, seed Part I 4.4-4.8) to this strain "
                   "(platen displacement / initial height, e.g. 0.5 for 50 %) under the vertical load.")
@click.option("--elastic-increment", type=float, default=1e-5, show_default=True,
              help="Shear-strain increment while the lattice carries the load elastically (3.2.1).")
@click.option("--mechanism-increment", type=float, default=1e-3, show_default=True,
              help="Shear-strain increment of the mechanism framework (3.2.2).")
@click.option("--elastic-per-step", type=click.IntRange(min=0), default=10, show_default=True,
              help="After a framework increment whose re-formed lattice is no mechanism, at most this "
                   "many elastic increments to reach one again (3.2.2; bench/RESULTS.md measures 1, 3, 10).")
@click.option("--mechanism-at-flow-load/--no-mechanism-at-flow-load", default=True, show_default=True,
              help="After the first mechanism, count reloading back to the last mechanism's shear load as a "
                   "mechanism (a mechanism flows at constant stress): the loose test stays near the seed's "
                   "forces, and the dense and loose tests take 5 and 15 x fewer steps (bench/RESULTS.md). "
                   "--no-mechanism-at-flow-load reloads until one of 3.2.2's two rules holds.")
@click.option("--elastic-phase", type=click.Choice(lattice.ELASTIC_PHASES), default="carried", show_default=True,
              help="How the elastic increments before the first mechanism are solved: 'carried', each "
                   "increment on top of the previous step's bar forces; 'total', the whole distortion so far "
                   "solved afresh with the bar areas (eq. 3.19) to convergence, so that every disk's truss "
                   "follows the elastic disk (8-9 x stiffer in shear than carried; bench/RESULTS.md, session 47).")
@click.option("--paths", "n_paths", type=click.IntRange(min=1), default=1, show_default=True,
              help="With --shear-strain: also run the test under loads changed by 1e-12, 2e-12, ... of "
                   "themselves, PATHS paths in all, and write each figure's spread over them (paths.csv, "
                   "paths.png, summary.json: paths). The dense test is chaotic: each such load takes another "
                   "path through the same physics (bench/RESULTS.md).")
@click.option("--jobs", type=click.IntRange(min=1), default=1, show_default=True,
              help="Processes for --paths (the paths do not depend on it).")
@click.option("--picture-strains", default="0.0001,0.0004,0.1,0.3", show_default=True,
              help="Shear strains (comma separated) at which to draw forces, frameworks and boundaries "
                   "(besides the start, the first mechanism and the end).")
@click.option("--no-plots", is_flag=True, help="Skip the pictures.")
@click.option("--out", "out_dir", required=True, type=click.Path(file_okay=False, path_type=Path),
              help="Folder for contacts.csv, disks.csv, bars.csv, summary.json and the pictures.")
@click.option("--checkpoint", "checkpoint_path", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Vertical load only: save the analysis's state to this .npz after every area iteration, and "
                   "if the file is there, continue from it (a run interrupted after hours loses one iteration); "
                   "removed once the outputs are written.")
@click.option("-q", "--quiet", is_flag=True, help="No progress messages.")
@user_errors
def simulate_command(packing_spec, material, vertical_load, n_disks, seed, px_per_m, frame, disk_diameter,
                     contact_tolerance, drop_floating, shear_strain, elastic_increment, mechanism_increment,
                     elastic_per_step, mechanism_at_flow_load, elastic_phase, n_paths, jobs, picture_strains,
                     no_plots, out_dir, checkpoint_path, quiet):
    """Contact forces of a packing under a vertical load (and simple shear) by the lattice type model
    (seed Part I)."""
    start = time.perf_counter()
    if not vertical_load > 0:
        raise UsageFailure(f"--vertical-load: must be > 0 N, got {vertical_load!r}")
    record = load_material(material)
    if record.friction_coefficient is None:
        raise UsageFailure(f"--material {material}: has no friction coefficient 'mu'; add one to its JSON")
    disk_material = lattice.DiskMaterial(record.youngs_modulus_Pa, record.poisson_ratio,
                                         record.friction_coefficient, record.thickness_m, record.name)
    packing, source, analysis = _packing(packing_spec, n_disks, seed, px_per_m, disk_diameter, frame)
    pairs = None
    if analysis is not None:
        pairs = _analysis_pairs(analysis)
        # Detected radii lie inside the physical rims on real frames (touching disks show gaps
        # of a few pixels): the radii are changed so that the pairs the analysis found touch.
        packing = lattice.close_touching_gaps(packing, pairs)

    def contacts_of(p):
        return lattice.find_contacts(p, gap_rtol=contact_tolerance) if pairs is None else \
            lattice.contacts_from_pairs(p, pairs)

    dropped = []
    if drop_floating:
        packing, dropped = lattice.remove_floating(packing, contacts_of=contacts_of)
    else:
        lattice.require_held(packing, contacts_of(packing),
                             advice="--drop-floating leaves them out (rattlers)"
                             + ("" if pairs is not None else ", or raise --contact-tolerance"))
    if not quiet:
        click.echo(f"{packing.name}: {len(packing)} disks, load {vertical_load:g} N, material {record.name}"
                   + (f" ({len(dropped)} floating disks dropped)" if dropped else ""), err=True)
        if pairs is not None:
            click.echo(f"  contacts from the analysis ({source.with_name('contacts.csv')}): "
                       f"{len(contacts_of(packing).disk)}; radii changed so that they touch", err=True)
            hint = _analysis_hint(analysis, source.with_name("summary.json"))
            if hint:
                click.echo("  " + hint, err=True)

    if shear_strain is not None and checkpoint_path is not None:
        raise UsageFailure("--checkpoint: only for the vertical-load analysis (without --shear-strain)")
    if n_paths > 1 and not shear_strain:
        raise UsageFailure("--paths: only for a shear test (give --shear-strain > 0): under the vertical load "
                           "alone every path is the same")
    if shear_strain is not None:
        from .simulate_shear import run_shear

        if pairs is not None:
            # The radii's change leaves the analysis's pairs near touching, either way, not
            # exactly (within 2.7 % of their radii's sum on PeGS Step09-0001): the test's later
            # steps, which find contacts from the geometry, count gaps and overlaps up to that.
            found = contacts_of(packing)
            between = found.other >= 0
            reach = packing.r_m[found.disk[between]] + packing.r_m[found.other[between]]
            spread = float(np.max(np.abs(found.gap_m[between]) / reach)) if between.any() else 0.0
            if spread * 1.05 > contact_tolerance:
                contact_tolerance = spread * 1.05
                if not quiet:
                    click.echo(f"  contact tolerance {contact_tolerance:.3g} (the analysis's pairs touch within "
                               f"{spread:.3g} of their radii's sum)", err=True)

        return run_shear(packing, disk_material, record, vertical_load, shear_strain,
                         elastic_increment=elastic_increment, mechanism_increment=mechanism_increment,
                         elastic_per_step=elastic_per_step, mechanism_at_flow_load=mechanism_at_flow_load,
                         elastic_phase=elastic_phase, picture_strains=picture_strains,
                         contact_tolerance=contact_tolerance,
                         no_plots=no_plots, out_dir=out_dir, quiet=quiet, source=source, dropped=dropped,
                         pairs=pairs, n_paths=n_paths, jobs=jobs,
                         parameters={"packing": packing_spec, "material": record.name,
                                     "vertical_load_N": vertical_load, "shear_strain": shear_strain,
                                     "elastic_increment": elastic_increment,
                                     "mechanism_increment": mechanism_increment,
                                     "elastic_per_step": elastic_per_step,
                                     "mechanism_at_flow_load": mechanism_at_flow_load,
                                     "elastic_phase": elastic_phase, "paths": n_paths,
                                     "n_disks": n_disks if packing_spec == "random" else None, "seed": seed,
                                     "px_per_m": px_per_m, "frame": frame, "disk_diameter_m": disk_diameter,
                                     "contact_tolerance": contact_tolerance,
                                     "contacts_from_analysis": pairs is not None, "drop_floating": drop_floating},
                         started=start)

    progress = None if quiet else AreaProgress(lambda line: click.echo(line, err=True))

    resume = save = None
    if checkpoint_path is not None:
        if checkpoint_path.exists():
            resume = plio.read_checkpoint(checkpoint_path)
            if not quiet and "area_iteration" in resume:
                click.echo(f"  continuing from {checkpoint_path} (after area iteration "
                           f"{int(resume['area_iteration'])})", err=True)
        save = functools.partial(plio.write_checkpoint, checkpoint_path)

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", RuntimeWarning)
        try:
            state = lattice.solve_vertical_load(packing, disk_material, vertical_load, gap_rtol=contact_tolerance,
                                                contacts=None if pairs is None else contacts_of(packing),
                                                progress=progress, checkpoint=save, resume=resume)
        except lattice.CheckpointMismatchError as exc:
            raise UsageFailure(f"--checkpoint {checkpoint_path}: {exc}") from None
    for w in caught:
        click.echo(f"warning: {w.message}", err=True)
    contacts = lattice.lattice_contact_table(state)
    disks = lattice.lattice_disk_table(state)
    # The force chains as compare counts them (Peters et al. 2005), for the predicted side alone.
    disks["chain"] = force_chains(disks, contacts)
    # Coordination, rattlers, fabric and stress of the closed contacts' network.
    network_table, rattler, network = network_rows({**disks, "step": np.zeros(len(disks["disk"]), dtype=np.int64)},
                                                   contacts, "step")
    disks["rattler"] = rattler.astype(np.int64)
    bars = lattice.lattice_bar_table(state)
    magnitude = np.hypot(contacts["normal_N"], contacts["shear_N"])
    walls = lattice.wall_force_sums(state)
    results = {
        "disks": len(packing),
        "contacts": int(len(state.lattice.contacts)),
        "max_contact_force_N": float(magnitude.max()),
        "constraint_ratio": lattice.constraint_ratio(state),
        "sliding_contacts": int(np.sum(lattice.contact_states(state) == "sliding")),
        "debonded_contacts": int(np.sum(lattice.contact_states(state) == "debonded")),
        "wall_normal_force_N": walls,
        "bottom_over_applied": walls["bottom"] / vertical_load,
        "void_ratio": packing.void_ratio(),
        "dropped_floating_disks": dropped,
        "network": {k: v[0].item() for k, v in network_table.items() if k != "step"},
        **state.report,
    }
    elapsed = time.perf_counter() - start
    summary = plio.provenance(
        "photolattice simulate",
        {"packing": packing_spec, "material": record.name, "vertical_load_N": vertical_load,
         "n_disks": n_disks if packing_spec == "random" else None, "seed": seed,
         "px_per_m": px_per_m, "frame": frame, "disk_diameter_m": disk_diameter,
         "contact_tolerance": contact_tolerance, "contacts_from_analysis": pairs is not None,
         "drop_floating": drop_floating, "youngs_modulus_Pa": record.youngs_modulus_Pa,
         "poisson_ratio": record.poisson_ratio, "friction_coefficient": record.friction_coefficient,
         "thickness_m": record.thickness_m},
        inputs=[source] if source else [],
        timings={"total": elapsed, **{k: v for k, v in state.report["timings_s"].items()}},
        results=results,
    )
    outputs = plio.OutputSet()
    outputs.add(out_dir / "contacts.csv", plio.encode_csv(contacts).encode())
    outputs.add(out_dir / "disks.csv", plio.encode_csv(disks).encode())
    outputs.add(out_dir / "bars.csv", plio.encode_csv(bars).encode())
    if not no_plots:
        from photolattice.plot import plot_contact_values, plot_force_distribution, plot_force_vectors

        name = f"{packing.name}, vertical load {vertical_load:g} N"
        outputs.add(out_dir / "force_vectors.png", figure_png(
            lambda ax: plot_force_vectors(disks, contacts, ax=ax, box=packing.box,
                                          title=f"Contact forces: {name}")))
        outputs.add(out_dir / "normal_forces.png", figure_png(
            lambda ax: plot_contact_values(disks, contacts, "normal_N", ax=ax, box=packing.box,
                                           title=f"Normal forces: {name}", label="normal force (N)",
                                           cmap="magma_r")))
        outputs.add(out_dir / "shear_ratios.png", figure_png(
            lambda ax: plot_contact_values(disks, contacts, "shear_ratio", ax=ax, box=packing.box,
                                           title=f"Shear stress ratios |S|/N (mu = {record.friction_coefficient:g}): {name}",
                                           label="shear ratio |S|/N", cmap="coolwarm", vmin=0,
                                           vmax=record.friction_coefficient)))
        outputs.add(out_dir / "network.png", network_png(network_table, network, which=name, name=name,
                                                         y_down=False))
        outputs.add(out_dir / "force_distribution.png", figure_png(
            lambda ax: plot_force_distribution(closed_contacts(contacts), ax=ax,
                                               title=f"Contact force distribution: {name}"), figsize=(6.5, 5)))
    outputs.add(out_dir / "summary.json", plio.encode_json(summary))
    outputs.commit()
    if checkpoint_path is not None:
        # The outputs are in place: the analysis needs no continuing.
        checkpoint_path.unlink(missing_ok=True)
    click.echo(f"wrote {out_dir}: {len(packing)} disks, {len(state.lattice.contacts)} contacts, max contact force "
               f"{results['max_contact_force_N']:.3f} N, CR {results['constraint_ratio']:.2f}, "
               f"bottom/applied {results['bottom_over_applied']:.6f}, in {elapsed:.2f} s")
    if not quiet:
        click.echo(f"contact network: {network_line(results['network'])} (summary.json: network)", err=True)
    if state.report.get("rounding_floor_solves"):
        click.echo(f"note: {state.report['rounding_floor_solves']} solve(s) ended at the rounding floor of this large "
                   f"lattice (relative residual up to {state.report['max_relative_residual']:.2g}, limit 1e-6) and were "
                   "accepted: every node balances within 1e-6 of the load (summary.json: rounding_floor_solves)",
                   err=True)
    if state.report.get("extended_precision_solves"):
        click.echo(f"note: {state.report['extended_precision_solves']} solve(s) were over the float64 rounding floor "
                   "of this lattice and were refined in extended precision "
                   "(summary.json: extended_precision_solves)", err=True)
