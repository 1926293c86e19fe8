"""The lattice (truss) of a packing: Part I 3.1.1 and the boundaries of 4.4.

Nodes sit at the contacts; a disk with fewer than four contacts gets bondless
nodes on its rim (in the middle of its widest free arcs) so that every disk has at
least four; every pair of a disk's nodes is linked by a bar with the disk's E.
The top platen is a rigid truss (Part I 3.3.2): its bottom chord lies at the top
contacts, its top chord one mean diameter above, panels braced both ways.

Each contact has one node *per side* at the same point: the node of the first
disk, and the node of the second disk or of the wall (the platen's bottom-chord
node for the top wall). A *bond* ties the two sides together: a bonded contact
is the seed's single shared node; a sliding one keeps the normal tie and frees
the tangential one (see :mod:`.solver`). Boundary conditions (4.4): bottom nodes
hinged, side-wall nodes on (frictionless) rollers, platen nodes restrained in x
and free in y.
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
    contact_nodes : (K, 2) int ndarray
        Node of each side of each contact: column 0 on ``contacts.disk``, column 1 on
        ``contacts.other`` (the platen node for the top wall; -1 for the other walls).
    bar_nodes : (B, 2) int ndarray
        End nodes (back, fore) of each bar.
    bar_disk : (B,) int ndarray
        Disk the bar belongs to; -1 for platen bars.
    disk_nodes : (D, n_max) int ndarray
        Each disk's nodes in counter-clockwise order, padded with -1.
    bar_slots : (B, 2) int ndarray
        Flat index ``disk * n_max + position`` of each end in ``disk_nodes`` (-1 for platen bars).
    platen_nodes : (P,) int ndarray
        Every node of the platen truss (restrained in x, free in y).
    top_chord : (T,) int ndarray
        Platen nodes that carry the vertical load.
    contacts : Contacts
    """

    node_xy: np.ndarray
    node_kind: np.ndarray
    contact_nodes: np.ndarray
    bar_nodes: np.ndarray
    bar_disk: np.ndarray
    disk_nodes: np.ndarray
    bar_slots: np.ndarray
    platen_nodes: np.ndarray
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
    if len(contact_angles) == 0:
        return list(np.arange(n_missing) * 2 * np.pi / n_missing)
    angles = list(np.mod(contact_angles, 2 * np.pi))
    new = []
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
    pair = contacts.other >= 0

    xy, kind = [], []

    def new_nodes(points, what):
        start = sum(len(p) for p in xy)
        xy.append(np.asarray(points, dtype=np.float64).reshape(-1, 2))
        kind.append(np.full(len(xy[-1]), what))
        return start + np.arange(len(xy[-1]))

    contact_nodes = np.full((k_contacts, 2), -1, dtype=np.int64)
    contact_nodes[:, 0] = new_nodes(contacts.point, NODE_CONTACT)
    contact_nodes[pair, 1] = new_nodes(contacts.point[pair], NODE_CONTACT)

    members = [[] for _ in range(n_disks)]
    for k in range(k_contacts):
        members[contacts.disk[k]].append(contact_nodes[k, 0])
        if pair[k]:
            members[contacts.other[k]].append(contact_nodes[k, 1])

    node_points = np.concatenate(xy)
    disk_node_lists = []
    for d in range(n_disks):
        nodes = list(members[d])
        offsets = node_points[nodes] - centres[d] if nodes else np.zeros((0, 2))
        angles = list(np.arctan2(offsets[:, 1], offsets[:, 0])) if nodes else []
        missing = MIN_NODES_PER_DISK - len(nodes)
        if missing > 0:
            extra = _bondless_angles(angles, missing)
            points = centres[d] + packing.r_m[d] * np.column_stack([np.cos(extra), np.sin(extra)])
            nodes.extend(new_nodes(points, NODE_BONDLESS).tolist())
            angles.extend(extra)
        order = np.argsort(np.mod(angles, 2 * np.pi))
        disk_node_lists.append([nodes[i] for i in order])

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

    # Rigid platen truss over the top contacts (Part I 3.3.2, Fig. 4.1).
    top = np.flatnonzero(contacts.other == WALL_CODES["top"])
    if len(top) == 0:
        raise InputError("packing: no disk touches the top platen; the vertical load has nowhere to go")
    top = top[np.argsort(contacts.point[top, 0])]
    depth = 2 * float(np.mean(packing.r_m))
    bottom_chord = new_nodes(contacts.point[top], NODE_PLATEN)
    contact_nodes[top, 1] = bottom_chord
    top_chord = new_nodes(contacts.point[top] + np.array([0.0, depth]), NODE_PLATEN)
    n_disk_bars = len(bars)
    for i in range(len(top)):
        bars.append((int(bottom_chord[i]), int(top_chord[i])))
        if i + 1 < len(top):
            b0, b1, t0, t1 = (int(bottom_chord[i]), int(bottom_chord[i + 1]),
                              int(top_chord[i]), int(top_chord[i + 1]))
            bars.extend([(b0, b1), (t0, t1), (b0, t1), (t0, b1)])
    n_platen = len(bars) - n_disk_bars
    bar_disk.extend([-1] * n_platen)
    slots.extend([(-1, -1)] * n_platen)

    return Lattice(
        node_xy=np.concatenate(xy),
        node_kind=np.concatenate(kind),
        contact_nodes=contact_nodes,
        bar_nodes=np.array(bars, dtype=np.int64),
        bar_disk=np.array(bar_disk, dtype=np.int64),
        disk_nodes=disk_nodes,
        bar_slots=np.array(slots, dtype=np.int64),
        platen_nodes=np.concatenate([bottom_chord, top_chord]),
        top_chord=top_chord,
        contacts=contacts,
    )
