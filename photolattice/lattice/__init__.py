"""Lattice type model (seed Part I): packings -> truss -> contact forces.

Build a packing (:func:`loose_packing`, :func:`dense_packing`,
:func:`deposited_packing`, :func:`packing_from_table`), solve it under the
vertical load (:func:`solve_vertical_load`), read the tables
(:func:`lattice_contact_table`, ...), or shear it to large strain (:func:`simple_shear`)
and take the assembly measures of each step (:func:`steps_table`, :mod:`.measures`), on
several paths of a chaotic test (:func:`shear_paths`, :mod:`.paths`).
Never touches images.
"""

from .contacts import (
    DEFAULT_GAP_RTOL,
    WALL_CODES,
    Contacts,
    FloatingDisksError,
    OverlapError,
    contacts_from_pairs,
    find_contacts,
    floating_disks,
    remove_floating,
    require_held,
)
from .model import (AWBAR_RATIO, PLATEN_RATIO, CheckpointMismatchError, DiskMaterial, LatticeState, LatticeTables,
                    bar_shortenings, solve_held_disks, solve_vertical_load)
from .packings import (
    SEED_DIAMETER_M,
    Packing,
    close_touching_gaps,
    dense_packing,
    deposited_packing,
    loose_packing,
    packing_from_table,
)
from .measures import assembly_measures, boundary_distribution, hill_stress, principal_stresses
from .shear import (
    ELASTIC_PHASES,
    STEP_COLUMNS,
    ShearStep,
    ShearStepError,
    check_shear_inputs,
    framework_table,
    initial_shear_modulus,
    mechanism_framework,
    simple_shear,
    step_disk_table,
    steps_table,
)
from .paths import (PATH_LOAD_STEP, PATH_STRAINS, path_figures, path_load, path_pool, paths_spread, paths_table,
                    run_path, submit_paths,
                    shear_paths)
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
    "CheckpointMismatchError", "Contacts", "DiskMaterial", "FloatingDisksError", "Lattice", "OverlapError", "LatticeState", "LatticeTables", "Packing",
    "ELASTIC_PHASES", "STEP_COLUMNS", "ShearStep", "ShearStepError", "SingularLatticeError", "TrussSolver",
    "assembly_measures", "boundary_distribution", "check_shear_inputs", "framework_table", "hill_stress",
    "initial_shear_modulus", "mechanism_framework", "principal_stresses", "simple_shear",
    "step_disk_table", "steps_table",
    "build_lattice", "close_touching_gaps", "constraint_ratio", "contact_states", "contacts_from_pairs",
    "dense_packing", "deposited_packing",
    "find_contacts", "floating_disks", "lattice_bar_table", "lattice_contact_table",
    "lattice_disk_table", "loose_packing", "packing_from_table", "remove_floating", "require_held",
    "bar_shortenings", "solve_held_disks", "solve_vertical_load",
    "PATH_LOAD_STEP", "PATH_STRAINS", "path_figures", "path_load", "path_pool", "paths_spread", "paths_table",
    "run_path", "submit_paths",
    "shear_paths",
    "wall_force_sums",
]
