"""Pictures: force-chain overlays, contact maps and curves (matplotlib imported inside functions)."""

from .forces import plot_contact_values, plot_force_vectors, plot_overlay

__all__ = ["plot_contact_values", "plot_force_vectors", "plot_overlay"]
