"""The ``photolattice`` command line: a click group with one module per command.

A command parses strings, makes one library call, and writes its results.
Errors the user can fix (:class:`photolattice.InputError`) become a one-line
message on stderr and exit code 2; nothing is left half-written.
"""

import logging

# First, before anything loads NumPy: the same floating-point loops on every x86-64 machine
# with AVX2, so that a lattice run takes the same path on each (photolattice.pin_arithmetic).
from photolattice import pin_arithmetic

ARITHMETIC = pin_arithmetic()

import click  # noqa: E402

from photolattice import __version__  # noqa: E402

from .analyze import analyze_command  # noqa: E402
from .calibrate import calibrate_group  # noqa: E402
from .compare import compare_command  # noqa: E402
from .demo import demo_command  # noqa: E402
from .render import render_command  # noqa: E402
from .simulate import simulate_command  # noqa: E402

CONTEXT_SETTINGS = {"help_option_names": ["-h", "--help"], "show_default": True}


@click.group(context_settings=CONTEXT_SETTINGS)
@click.version_option(__version__, "--version", prog_name="photolattice")
@click.option("-v", "--verbose", count=True, help="More log output (-v info, -vv debug).")
def main(verbose):
    """photolattice: measure, predict and compare contact forces in photoelastic disk packings."""
    level = logging.WARNING if verbose == 0 else logging.INFO if verbose == 1 else logging.DEBUG
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s")


main.add_command(analyze_command)
main.add_command(calibrate_group)
main.add_command(compare_command)
main.add_command(demo_command)
main.add_command(render_command)
main.add_command(simulate_command)
