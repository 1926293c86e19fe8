"""Elastic disk solutions: stress under rim point forces and disk displacements.

Conventions (PHYSICS.md section 1): forces in newtons act *on* the disk at rim
points; positions in metres; the formulas are tensorial, so they hold in image
coordinates (y down) as well as in y-up coordinates.
"""

from .michell import (
    BALANCE_RTOL,
    check_equilibrium,
    disk_stress,
    equilibrium_matrix,
    equilibrium_residual,
    isochromatic_unit_fields,
    isochromatic_unit_gradients,
    isochromatic_unit_hessians,
    mean_disk_stress,
    mean_disk_stresses,
    normal_tangential,
    principal_stress_difference,
    project_to_equilibrium,
    rim_points,
)
from .flamant import half_plane_stress
from .displacement import (
    diametral_expansion,
    diametral_shortening,
    disk_displacement,
    hertz_core_radius,
    hertz_half_width,
    plane_strain_moduli,
    RimDisplacements,
    rim_displacements,
)

__all__ = [
    "BALANCE_RTOL",
    "check_equilibrium",
    "diametral_expansion",
    "diametral_shortening",
    "disk_displacement",
    "disk_stress",
    "equilibrium_matrix",
    "equilibrium_residual",
    "half_plane_stress",
    "hertz_core_radius",
    "hertz_half_width",
    "isochromatic_unit_fields",
    "isochromatic_unit_gradients",
    "isochromatic_unit_hessians",
    "mean_disk_stress",
    "mean_disk_stresses",
    "normal_tangential",
    "plane_strain_moduli",
    "principal_stress_difference",
    "project_to_equilibrium",
    "RimDisplacements",
    "rim_displacements",
    "rim_points",
]
