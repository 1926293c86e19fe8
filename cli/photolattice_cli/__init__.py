"""The ``photolattice`` command line: a click group with one module per command.

A command parses strings, makes one library call, and writes its results.
Errors the user can fix (:class:`photolattice.InputError`) become a one-line
message on stderr and exit code 2; nothing is left half-written.
"""

import logging

import click

from photolattice import __version__

from .analyze import analyze_command
from .calibrate import calibrate_group
from .compare import compare_command
from .demo import demo_command
from .render import render_command
from .simulate import simulate_command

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
