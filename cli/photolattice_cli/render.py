"""``photolattice render``: a scene file -> a synthetic fringe image and its truth tables."""

import time
from pathlib import Path

import click

from photolattice import io as plio
from photolattice.render import render_scene, scene_from_dict, scene_truth_tables

from ._errors import UsageFailure, user_errors
from ._options import leak_pair


@click.command("render")
@click.argument("scene_path", metavar="SCENE.json", type=click.Path(dir_okay=False, path_type=Path))
@click.option("-o", "--output", "output", required=True, type=click.Path(dir_okay=False, path_type=Path),
              help="Image to write (.png or .tif for 8/16 bit; .jpg, .bmp 8 bit). "
                   "disks.csv, contacts.csv and summary.json are written beside it.")
@click.option("--bit-depth", type=click.Choice(["8", "16"]), default="8", help="Bits per pixel.")
@click.option("--field", type=click.Choice(["light", "dark"]), default=None,
              help="Polariscope field; default: the scene's 'field'.")
@click.option("--blur-px", type=float, default=0.0, help="Gaussian optical blur, standard deviation in px.")
@click.option("--noise", type=float, default=0.0, help="Additive Gaussian noise, std as a fraction of full scale.")
@click.option("--black-level", type=float, default=0.0,
              help="The camera's dark offset, fraction of full scale, added before the noise (so that the "
                   "noise on dark pixels is not cut at 0).")
@click.option("--rim-px", type=float, default=0.0, help="Width of a dark band inside each disk edge, px.")
@click.option("--vignetting", type=float, default=0.0,
              help="Lens fall-off towards the corners, fraction of the centre level (0: none).")
@click.option("--background", type=float, default=None,
              help="Level outside the disks (fraction of full scale); default: light 1, dark 0.")
@click.option("--supersample", type=int, default=1, help="Sub-samples per pixel side (anti-aliasing).")
@click.option("--seed", type=int, default=0, help="Seed of the noise generator.")
@click.option("--polariscope-leak", "leak", default=None, metavar="K1,K2",
              help="An imperfect polariscope's first-order leak: sin(2 pi N) (k1 cos 2 theta + k2 sin 2 theta) "
                   "added to the fringes (an analyser or quarter-wave plate slightly off; what "
                   "'analyze --method fit' estimates).")
@user_errors
def render_command(scene_path, output, bit_depth, field, blur_px, noise, black_level, rim_px, vignetting, background,
                   supersample, seed, leak):
    """Render SCENE.json as a circular-polariscope fringe image."""
    start = time.perf_counter()
    suffix = output.suffix.lower()
    if suffix not in plio.IMAGE_SUFFIXES:
        raise UsageFailure(f"--output: unknown image format {suffix!r}; use one of "
                           + ", ".join(plio.IMAGE_SUFFIXES))
    if bit_depth == "16" and suffix not in (".png", ".tif", ".tiff"):
        raise UsageFailure(f"--bit-depth 16: {suffix} holds 8 bits only; write a .png or .tif")
    scene = scene_from_dict(plio.read_json(scene_path, what="scene"))
    options = dict(bit_depth=int(bit_depth), blur_px=blur_px, noise=noise, black_level=black_level, rim_px=rim_px,
                   vignetting=vignetting, background=background, supersample=supersample, rng=seed)
    if leak is not None:
        options["leak"] = list(leak_pair(leak))
    if field is not None:
        options["field"] = field
    image = render_scene(scene, **options)
    disks, contacts = scene_truth_tables(scene)
    elapsed = time.perf_counter() - start

    folder = output.parent
    summary = plio.provenance(
        "photolattice render",
        {"scene": str(scene_path), "output": str(output), "field": field or scene.field, **options,
         "px_per_m": scene.px_per_m, "thickness_m": scene.thickness_m,
         "fringe_constant_N_per_m": scene.fringe_constant_N_per_m, "material": scene.material},
        inputs=[scene_path],
        timings={"render": elapsed},
        results={"shape": list(image.shape), "disks": len(disks["disk"]), "contacts": len(contacts["disk"])},
    )
    outputs = plio.OutputSet()
    outputs.add(output, plio.encode_image(image, suffix))
    outputs.add(folder / "disks.csv", plio.encode_csv(disks).encode())
    outputs.add(folder / "contacts.csv", plio.encode_csv(contacts).encode())
    outputs.add(folder / "summary.json", plio.encode_json(summary))
    outputs.commit()
    click.echo(f"wrote {output} ({image.shape[1]}x{image.shape[0]}, {bit_depth}-bit, {scene.field if field is None else field} field), "
               f"{len(disks['disk'])} disks, {len(contacts['disk'])} contact rows, in {elapsed:.2f} s")
