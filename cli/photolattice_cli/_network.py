"""The contact network's table and picture, for analyze (frame by frame) and simulate (step by step)."""

import numpy as np

from ._figures import figure_png


def network_rows(disks, contacts, by, *, rose="last", track=None, groups=None):
    """:func:`photolattice.compare.network_table` grouped ``by`` frame or step (with the contacts
    made and broken between groups where ``track`` names the disks alike in each), whether each
    disk row is a rattler, and the :func:`~photolattice.compare.contact_network` of the ``rose``
    (first or last) group, for its roses; ``groups`` as network_table takes them."""
    from photolattice.compare import closed_contacts, contact_network, network_table

    contacts = closed_contacts(contacts)
    table, rattler = network_table(disks, contacts, by=by, track=track, rattler_rows=True, groups=groups)
    shown = None
    if len(table[by]):
        g = table[by][0 if rose == "first" else -1]
        d_rows, c_rows = np.asarray(disks[by]) == g, np.asarray(contacts[by]) == g
        shown = contact_network({k: np.asarray(v)[d_rows] for k, v in disks.items()},
                                {k: np.asarray(v)[c_rows] for k, v in contacts.items()})
    return table, rattler, shown


def network_line(row):
    """One line on a packing's contact network (what it has: a frame may have no contacts)."""
    if not row["contacts"] and not row["wall_contacts"]:
        return f"no force-bearing contacts among its {int(row['disks'])} disk(s)"
    parts = [f"Z {row['coordination']:.2f}"]
    if row["rattlers"]:
        parts[0] += f" ({row['backbone_coordination']:.2f} without {int(row['rattlers'])} rattler(s))"
    finite = np.isfinite
    if finite(row["fabric_anisotropy"]):
        parts.append(f"fabric anisotropy {row['fabric_anisotropy']:.2f} at {row['fabric_angle_deg']:.0f} deg")
    if finite(row["stress_ratio"]):
        parts.append(f"stress ratio {row['stress_ratio']:.2f} at {row['stress_angle_deg']:.0f} deg")
    return ", ".join(parts)


def network_png(table, network, *, which, name, y_down, x=None, xlabel=None, x_scale=1.0):
    """PNG bytes: the roses of ``network``'s contact directions (by count and by normal force),
    titled ``which``, and where ``table`` has more than one row, its coordination and anisotropies
    along ``x``."""
    from photolattice.plot import plot_contact_rose, plot_network_series

    series = x is not None and len(table[x]) > 1

    def draw(axes):
        plot_contact_rose(network["directions_deg"], anisotropy=network["fabric_anisotropy"],
                          angle_deg=network["fabric_angle_deg"], y_down=y_down, ax=axes[0],
                          title=f"{which}: force-bearing contact directions")
        plot_contact_rose(network["directions_deg"], weights=network["normal_N"],
                          anisotropy=network["force_anisotropy"], angle_deg=network["force_angle_deg"],
                          y_down=y_down, ax=axes[1], label="normal force", title=f"{which}: weighted by normal force")
        if series:
            plot_network_series(table, x, ax=axes[2], xlabel=xlabel, x_scale=x_scale,
                                title=f"{name}: the contact network")

    return figure_png(draw, figsize=(17, 5.6) if series else (11, 5.2), ncols=3 if series else 2,
                      width_ratios=(1, 1, 1.6) if series else None)
