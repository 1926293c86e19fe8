"""Pictures: force-chain overlays, contact maps and curves (matplotlib imported inside functions)."""

from .distributions import (force_magnitudes, plot_force_distribution, plot_force_distributions,
                            plot_g2_against_pressure, plot_sequence, sequence_series)
from .forces import (block_mean, display_step, on_display_grid, plot_contact_values, plot_force_chains,
                     plot_force_vectors, plot_overlay)
from .network import plot_contact_rose, plot_network_series, plot_sequence_comparison
from .shear import (
    plot_boundary_forces,
    plot_displacements,
    plot_framework,
    plot_paths,
    plot_shear_ratios,
    plot_stresses,
    plot_volume_change,
)

__all__ = ["block_mean", "display_step", "force_magnitudes", "on_display_grid", "plot_boundary_forces",
           "plot_contact_rose", "plot_contact_values", "plot_displacements", "plot_force_chains",
           "plot_force_distribution", "plot_force_distributions", "plot_force_vectors", "plot_framework",
           "plot_g2_against_pressure", "plot_network_series", "plot_overlay", "plot_paths", "plot_sequence", "plot_sequence_comparison", "plot_shear_ratios",
           "plot_stresses", "plot_volume_change", "sequence_series"]
