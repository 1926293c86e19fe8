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
    made = [0]     # nodes so far (summing xy's lengths at every call was quadratic in the disks)

    def new_nodes(points, what):
        start = made[0]
        xy.append(np.asarray(points, dtype=np.float64).reshape(-1, 2))
        kind.append(np.full(len(xy[-1]), what))
        made[0] += len(xy[-1])
        return start + np.arange(len(xy[-1]))

    contact_nodes = np.full((k_contacts, 2), -1, dtype=np.int64)
    contact_nodes[:, 0] = new_nodes(contacts.point, NODE_CONTACT)
    contact_nodes[pair, 1] = new_nodes(contacts.point[pair], NODE_CONTACT)

    # Each disk's contact nodes in contact order (the second side of a pair on the other disk).
    member_disk = np.concatenate([contacts.disk, contacts.other[pair]])
    member_node = np.concatenate([contact_nodes[:, 0], contact_nodes[pair, 1]])
    in_order = np.lexsort((np.concatenate([np.arange(k_contacts), np.flatnonzero(pair)]), member_disk))
    member_disk, member_node = member_disk[in_order], member_node[in_order]
    node_points = np.concatenate(xy)
    offsets = node_points[member_node] - centres[member_disk]
    member_angle = np.arctan2(offsets[:, 1], offsets[:, 0])
    count = np.bincount(member_disk, minlength=n_disks)
    # Disks with fewer than four contacts get bondless nodes (in disk order).
    first = np.concatenate([[0], np.cumsum(count)])
    extra_disk, extra_node, extra_angle = [], [], []
    for d in np.flatnonzero(count < MIN_NODES_PER_DISK):
        extra = _bondless_angles(list(member_angle[first[d]:first[d + 1]]), MIN_NODES_PER_DISK - count[d])
        points = centres[d] + packing.r_m[d] * np.column_stack([np.cos(extra), np.sin(extra)])
        extra_node.append(new_nodes(points, NODE_BONDLESS))
        extra_disk.append(np.full(len(extra), d))
        extra_angle.append(np.asarray(extra, dtype=np.float64))
    node_disk = np.concatenate([member_disk] + extra_disk)
    node_ids = np.concatenate([member_node] + extra_node).astype(np.int64)
    node_angle = np.concatenate([member_angle] + extra_angle)
    # Counter-clockwise from the +x axis on each disk; ties (none in practice) keep the list order.
    ccw = np.lexsort((np.arange(len(node_ids)), np.mod(node_angle, 2 * np.pi), node_disk))
    node_disk, node_ids = node_disk[ccw], node_ids[ccw]
    per_disk = np.bincount(node_disk, minlength=n_disks)
    n_max = int(per_disk.max())
    position = np.arange(len(node_ids)) - np.concatenate([[0], np.cumsum(per_disk)])[node_disk]
    disk_nodes = np.full((n_disks, n_max), -1, dtype=np.int64)
    disk_nodes[node_disk, position] = node_ids
    # A bar between every two nodes of a disk, pairs (i, j), i < j, in row order per disk.
    pair_i, pair_j = np.triu_indices(n_max, 1)
    has = pair_j[None, :] < per_disk[:, None]
    bar_disk_of, which = np.nonzero(has)
    disk_bars = np.column_stack([disk_nodes[bar_disk_of, pair_i[which]], disk_nodes[bar_disk_of, pair_j[which]]])
    disk_slots = np.column_stack([bar_disk_of * n_max + pair_i[which], bar_disk_of * n_max + pair_j[which]])

    # Rigid platen truss over the top contacts (Part I 3.3.2, Fig. 4.1).
    top = np.flatnonzero(contacts.other == WALL_CODES["top"])
    if len(top) == 0:
        raise InputError("packing: no disk touches the top platen; the vertical load has nowhere to go")
    top = top[np.argsort(contacts.point[top, 0])]
    depth = 2 * float(np.mean(packing.r_m))
    bottom_chord = new_nodes(contacts.point[top], NODE_PLATEN)
    contact_nodes[top, 1] = bottom_chord
    top_chord = new_nodes(contacts.point[top] + np.array([0.0, depth]), NODE_PLATEN)
    platen_bars = []
    for i in range(len(top)):
        platen_bars.append((int(bottom_chord[i]), int(top_chord[i])))
        if i + 1 < len(top):
            b0, b1, t0, t1 = (int(bottom_chord[i]), int(bottom_chord[i + 1]),
                              int(top_chord[i]), int(top_chord[i + 1]))
            platen_bars.extend([(b0, b1), (t0, t1), (b0, t1), (t0, b1)])
    n_platen = len(platen_bars)
    bars = np.concatenate([disk_bars, np.array(platen_bars, dtype=np.int64).reshape(-1, 2)])
    bar_disk = np.concatenate([bar_disk_of, np.full(n_platen, -1)])
    slots = np.concatenate([disk_slots, np.full((n_platen, 2), -1)])

    return Lattice(
        node_xy=np.concatenate(xy),
        node_kind=np.concatenate(kind),
        contact_nodes=contact_nodes,
        bar_nodes=bars.astype(np.int64),
        bar_disk=bar_disk.astype(np.int64),
        disk_nodes=disk_nodes,
        bar_slots=slots.astype(np.int64),
        platen_nodes=np.concatenate([bottom_chord, top_chord]),
        top_chord=top_chord,
        contacts=contacts,
    )
