"""Lattice type model (seed Part I): packings -> truss -> contact forces.

Build a packing (:func:`loose_packing`, :func:`dense_packing`,
:func:`deposited_packing`, :func:`packing_from_table`), solve it under the
vertical load (:func:`solve_vertical_load`), read the tables
(:func:`lattice_contact_table`, ...). Never touches images.
"""

from .contacts import (
    DEFAULT_GAP_RTOL,
    WALL_CODES,
    Contacts,
    FloatingDisksError,
    find_contacts,
    floating_disks,
    remove_floating,
)
from .model import AWBAR_RATIO, PLATEN_RATIO, DiskMaterial, LatticeState, solve_vertical_load
from .packings import (
    SEED_DIAMETER_M,
    Packing,
    dense_packing,
    deposited_packing,
    loose_packing,
    packing_from_table,
)
from .solver import SingularLatticeError, TrussSolver
from .tables import (
    constraint_ratio,
    contact_states,
    lattice_bar_table,
    lattice_contact_table,
    lattice_disk_table,
    wall_force_sums,
)
from .truss import Lattice, build_lattice

__all__ = [
    "AWBAR_RATIO", "PLATEN_RATIO", "DEFAULT_GAP_RTOL", "SEED_DIAMETER_M", "WALL_CODES",
    "Contacts", "DiskMaterial", "FloatingDisksError", "Lattice", "LatticeState", "Packing",
    "SingularLatticeError", "TrussSolver",
    "build_lattice", "constraint_ratio", "contact_states", "dense_packing", "deposited_packing",
    "find_contacts", "floating_disks", "lattice_bar_table", "lattice_contact_table",
    "lattice_disk_table", "loose_packing", "packing_from_table", "remove_floating", "solve_vertical_load",
    "wall_force_sums",
]
