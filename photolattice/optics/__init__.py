"""Photoelasticity: stress-optic law, circular-polariscope intensity, materials, calibration arithmetic."""

from .stress_optic import (
    fringe_order,
    fringe_order_field,
    stress_difference_from_order,
    theoretical_pnd,
)
from .polariscope import FIELDS, blur_attenuation, intensity, leak_coefficients, quadratic_blur
from .materials import Material, list_materials, load_material, material_from_dict
from .calibration import fsigma_from_series, pnd_from_half_plane

__all__ = [
    "FIELDS",
    "Material",
    "blur_attenuation",
    "fringe_order",
    "fsigma_from_series",
    "fringe_order_field",
    "intensity",
    "leak_coefficients",
    "list_materials",
    "load_material",
    "material_from_dict",
    "pnd_from_half_plane",
    "quadratic_blur",
    "stress_difference_from_order",
    "theoretical_pnd",
]
