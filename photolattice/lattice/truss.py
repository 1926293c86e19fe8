"""The lattice (truss) of a packing: Part I 3.1.1 and the boundaries of 4.4.

Nodes sit at the contacts; a disk with fewer than four contacts gets bondless
nodes on its rim (in the middle of its widest free arcs) so that every disk has at
least four; every pair of a disk's nodes is linked by a bar with the disk's E.
The top platen is a rigid truss (Part I 3.3.2): its bottom chord is the top contact
nodes, its top chord lies one mean diameter above, panels braced both ways.

Boundary conditions (4.4): bottom contact nodes hinged (x and y fixed), side-wall
contact nodes on rollers (x fixed), every platen node restrained in x and free in y.
"""

from dataclasses import dataclass

import numpy as np

from .._shared.errors import InputError
from .contacts import WALL_CODES, Contacts

MIN_NODES_PER_DISK = 4

NODE_CONTACT, NODE_BONDLESS, NODE_PLATEN = 0, 1, 2


@dataclass(frozen=True)
class Lattice:
    """A truss built from a packing.

    Attributes
    ----------
    node_xy : (M, 2) ndarray
        Node positions, m.
    node_kind : (M,) int ndarray
        ``NODE_CONTACT``, ``NODE_BONDLESS`` or ``NODE_PLATEN``.
    node_contact : (M,) int ndarray
        Contact row of a contact node, -1 otherwise.
    bar_nodes : (B, 2) int ndarray
        End nodes (back, fore) of each bar.
    bar_disk : (B,) int ndarray
        Disk the bar belongs to; -1 for platen bars.
    disk_nodes : (D, n_max) int ndarray
        Each disk's nodes in counter-clockwise order, padded with -1.
    bar_slots : (B, 2) int ndarray
        Flat index ``disk * n_max + position`` of each end in ``disk_nodes`` (-1 for platen bars).
    fixed : (2M,) bool ndarray
        Restrained degrees of freedom (x of node m is 2m, y is 2m + 1).
    top_chord : (T,) int ndarray
        Platen nodes that carry the vertical load.
    contacts : Contacts
    """

    node_xy: np.ndarray
    node_kind: np.ndarray
    node_contact: np.ndarray
    bar_nodes: np.ndarray
    bar_disk: np.ndarray
    disk_nodes: np.ndarray
    bar_slots: np.ndarray
    fixed: np.ndarray
    top_chord: np.ndarray
    contacts: Contacts

    @property
    def n_nodes(self):
        return len(self.node_xy)

    @property
    def n_bars(self):
        return len(self.bar_nodes)

    @property
    def is_platen_bar(self):
        return self.bar_disk < 0

    def bar_geometry(self):
        """Lengths (B,) and unit vectors (B, 2) from back to fore node."""
        d = self.node_xy[self.bar_nodes[:, 1]] - self.node_xy[self.bar_nodes[:, 0]]
        length = np.hypot(d[:, 0], d[:, 1])
        return length, d / length[:, None]


def _bondless_angles(contact_angles, n_missing):
    """Angles for new rim nodes: each one bisects the currently widest free arc."""
    angles = list(np.sort(np.mod(contact_angles, 2 * np.pi)))
    new = []
    if not angles:
        return list(np.arange(n_missing) * 2 * np.pi / n_missing)
    for _ in range(n_missing):
        ordered = np.sort(np.array(angles))
        gaps = np.diff(np.concatenate([ordered, [ordered[0] + 2 * np.pi]]))
        k = int(np.argmax(gaps))
        a = float(np.mod(ordered[k] + gaps[k] / 2, 2 * np.pi))
        angles.append(a)
        new.append(a)
    return new


def build_lattice(packing, contacts: Contacts):
    """The truss of ``packing`` with the given contacts (Part I 3.1.1, 4.4)."""
    n_disks = len(packing)
    centres = np.column_stack([packing.x_m, packing.y_m])
    k_contacts = len(contacts)
    node_xy = [contacts.point]
    node_kind = [np.full(k_contacts, NODE_CONTACT)]
    node_contact = [np.arange(k_contacts)]

    # Each disk's contact nodes (a disk-disk contact node belongs to both disks).
    members = [[] for _ in range(n_disks)]
    for k, (a, b) in enumerate(zip(contacts.disk, contacts.other)):
        members[a].append(k)
        if b >= 0:
            members[b].append(k)

    next_node = k_contacts
    extra_xy = []
    disk_node_lists = []
    for d in range(n_disks):
        nodes = list(members[d])
        offsets = contacts.point[nodes] - centres[d] if nodes else np.zeros((0, 2))
        angles = list(np.arctan2(offsets[:, 1], offsets[:, 0])) if nodes else []
        missing = MIN_NODES_PER_DISK - len(nodes)
        if missing > 0:
            for a in _bondless_angles(angles, missing):
                extra_xy.append(centres[d] + packing.r_m[d] * np.array([np.cos(a), np.sin(a)]))
                nodes.append(next_node)
                angles.append(a)
                next_node += 1
        order = np.argsort(np.mod(angles, 2 * np.pi))
        disk_node_lists.append([nodes[i] for i in order])
    if extra_xy:
        node_xy.append(np.array(extra_xy))
        node_kind.append(np.full(len(extra_xy), NODE_BONDLESS))
        node_contact.append(np.full(len(extra_xy), -1))

    n_max = max(len(n) for n in disk_node_lists)
    disk_nodes = np.full((n_disks, n_max), -1, dtype=np.int64)
    bars, bar_disk, slots = [], [], []
    for d, nodes in enumerate(disk_node_lists):
        disk_nodes[d, : len(nodes)] = nodes
        for i in range(len(nodes)):
            for j in range(i + 1, len(nodes)):
                bars.append((nodes[i], nodes[j]))
                bar_disk.append(d)
                slots.append((d * n_max + i, d * n_max + j))

    # Rigid platen truss over the top contact nodes (Part I 3.3.2, Fig. 4.1).
    top_nodes = np.flatnonzero(contacts.other == WALL_CODES["top"])
    if len(top_nodes) == 0:
        raise InputError("packing: no disk touches the top platen; the vertical load has nowhere to go")
    top_nodes = top_nodes[np.argsort(contacts.point[top_nodes, 0])]
    depth = 2 * float(np.mean(packing.r_m))
    chord_xy = contacts.point[top_nodes] + np.array([0.0, depth])
    chord = next_node + np.arange(len(top_nodes))
    node_xy.append(chord_xy)
    node_kind.append(np.full(len(chord), NODE_PLATEN))
    node_contact.append(np.full(len(chord), -1))
    for i in range(len(top_nodes)):
        bars.append((int(top_nodes[i]), int(chord[i])))
        if i + 1 < len(top_nodes):
            bars.extend([(int(top_nodes[i]), int(top_nodes[i + 1])), (int(chord[i]), int(chord[i + 1])),
                         (int(top_nodes[i]), int(chord[i + 1])), (int(chord[i]), int(top_nodes[i + 1]))])
    n_platen_bars = len(bars) - len(bar_disk)
    bar_disk.extend([-1] * n_platen_bars)
    slots.extend([(-1, -1)] * n_platen_bars)

    node_xy = np.concatenate(node_xy)
    node_kind = np.concatenate(node_kind)
    fixed = np.zeros(2 * len(node_xy), dtype=bool)
    other = contacts.other
    bottom = np.flatnonzero(other == WALL_CODES["bottom"])
    sides = np.flatnonzero((other == WALL_CODES["left"]) | (other == WALL_CODES["right"]))
    fixed[2 * bottom] = fixed[2 * bottom + 1] = True
    fixed[2 * sides] = True
    fixed[2 * top_nodes] = True
    fixed[2 * chord] = True
    return Lattice(
        node_xy=node_xy,
        node_kind=node_kind,
        node_contact=np.concatenate(node_contact),
        bar_nodes=np.array(bars, dtype=np.int64),
        bar_disk=np.array(bar_disk, dtype=np.int64),
        disk_nodes=disk_nodes,
        bar_slots=np.array(slots, dtype=np.int64),
        fixed=fixed,
        top_chord=chord,
        contacts=contacts,
    )
