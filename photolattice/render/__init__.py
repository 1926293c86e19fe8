"""Synthetic circular-polariscope images of disk packings under given contact forces.

The renderer shares physics with the analysis (``elastic``, ``optics``) but no
code path: a render -> analyze round trip is an honest test (ARCHITECTURE.md).
"""

from .scene import Scene, scene_from_dict, scene_truth_tables
from .renderer import render_packing, render_scene
from .synthetic import rotated_scene, synthetic_scene

__all__ = ["Scene", "render_packing", "render_scene", "scene_from_dict", "scene_truth_tables", "rotated_scene",
           "synthetic_scene"]
