"""Photoelasticity: stress-optic law, circular-polariscope intensity, materials."""

from .stress_optic import (
    fringe_order,
    fringe_order_field,
    stress_difference_from_order,
    theoretical_pnd,
)
from .polariscope import FIELDS, intensity
from .materials import Material, list_materials, load_material, material_from_dict

__all__ = [
    "FIELDS",
    "Material",
    "fringe_order",
    "fringe_order_field",
    "intensity",
    "list_materials",
    "load_material",
    "material_from_dict",
    "stress_difference_from_order",
    "theoretical_pnd",
]
