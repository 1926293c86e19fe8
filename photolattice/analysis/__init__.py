"""Image -> disks -> contacts -> fringe orders -> forces (seed Part II).

Shares physics with ``render`` through ``elastic`` and ``optics``, never code:
the render -> analyze round trip is an honest test.
"""

from .contacts import box_corners, box_tilt, find_contacts, packing_box, wall_segments
from .disks import detect_disks
from .pipeline import ANALYSIS_CONTACT_COLUMNS, analyze_frame, pixel_scale
from .preprocess import to_float_image
from .roi import roi_force
from .fit import fit_disk_forces
from .fringes import count_fringe_order
from .gradient import disk_gradient_squared, g2_pressure_rank_correlation, squared_gradient
from .stress import STRESS_COLUMNS, disk_stresses
from .tracking import link_disks, particle_columns

__all__ = ["ANALYSIS_CONTACT_COLUMNS", "STRESS_COLUMNS", "analyze_frame", "box_corners", "box_tilt",
           "count_fringe_order", "detect_disks", "disk_gradient_squared", "disk_stresses", "find_contacts",
           "fit_disk_forces", "g2_pressure_rank_correlation", "link_disks", "packing_box", "particle_columns",
           "pixel_scale", "roi_force", "squared_gradient", "to_float_image", "wall_segments"]
