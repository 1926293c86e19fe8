"""Sparse assembly and solution of K D = R for a lattice (Part I eqs. 3.1-3.11).

The element matrix of eq. 3.7 is ``(A E / L) g g^T`` with ``g = (-c, -s, c, s)``;
K is their sum (eq. 3.2), assembled at once from COO triplets. The three load
types of 3.1.3 enter as: nodal loads added to R; prescribed displacements as an
offset ``u0`` moved to the right-hand side (eq. 3.9), with their rows and columns
removed (eq. 3.9's "1 on the diagonal" without the extra unknowns); initial bar
forces F0 (compression positive) as the end forces of eq. 3.10, ``R += G^T F0``.

Supports and contact bonds are a linear map ``u = T q + u0`` from the unknowns q to
the nodal displacements u (:func:`bond_map`); the solved system is
``T^T K T q = T^T (R + G^T F0 - K u0)``. Each contact has a node per side; they
move together (the seed's single shared node). Bottom-wall nodes are hinged,
side-wall nodes are frictionless rollers, platen nodes are restrained in x and
free in y (Part I 4.4), and a top contact's disk node follows its platen node.

One factorisation serves every right-hand side with the same areas, so the
friction iterations, which change only initial forces, reuse it (PHYSICS.md section 6). On a
large lattice it also serves, through a low-rank (Woodbury) update, the tension passes
(3.1.6) that turn a few bars weak at a time (:meth:`TrussSolver.with_areas`). After every solve the
relative residual is checked: the areas span 1e-8 to 1e6 of the typical
(condition numbers near 1e14), and a singular lattice must be reported, never
returned as NaN.
"""

import collections
import functools

import numpy as np
from scipy import linalg, sparse
from scipy.linalg import lapack
from scipy.sparse import csgraph
from scipy.sparse import linalg as splinalg

try:  # the kernels behind ``@`` (see matvec)
    from scipy.sparse import _sparsetools
except ImportError:  # pragma: no cover - a SciPy that moved them: fall back to ``@``
    _sparsetools = None

from .._shared.errors import NumericalError
from .contacts import WALL_CODES

#: Largest acceptable relative residual |K q - R| / |R| (2-norms) of a solve: 1e-6 is the
#: equilibrium target of the contact forces; a singular matrix gives residuals of order one.
#: The largest nodal imbalance over the total load (max|r| / sum|R|) was tried for the 1e5-disk
#: case: with it the dense shear test took another path and stopped at 42.9 % on an exactly
#: singular factorisation; with this check it reaches 50 % (bench/RESULTS.md).
RESIDUAL_RTOL = 1e-6
PIVOT = 0.0
#: A failed solve's residual below this is rounding (a free part of the lattice gives ~1).
ROUNDING_RESIDUAL = 1e-4
#: Low-rank updates of a factorisation (TrussSolver.with_areas) from this many unknowns on.
#: The seed packings (400-600 unknowns) factorise in a few ms and gained nothing from them;
#: 1,000 disks (4,500 unknowns) did (bench/RESULTS.md).
UPDATE_MIN_UNKNOWNS = 2000
#: Further refinement steps for a solve whose residual one step leaves over RESIDUAL_RTOL:
#: factors that lost more digits than one step wins back (planted in the tests). A rounding
#: floor does not move (the 1e5-disk residual of 1.1e-6 did not, bench/RESULTS.md), nor does
#: a free part of the lattice, which is still reported.
EXTRA_REFINEMENTS = 3
#: A first solve whose relative residual is already at most this is kept without refinement:
#: one step cannot go below the rounding floor it is at. Measured before and after the step
#: (medians over every solve): loose 2.6e-9 / 2.5e-9, dense 1.4e-9 / 1.4e-9, 1,000 disks
#: 6.0e-9 / 2.3e-8. The step cost a second back-substitution in every solve (bench/RESULTS.md).
REFINE_ABOVE = 1e-8
#: Largest float64 relative residual that the extended-precision refinement is tried on (up
#: to session 22, ROUNDING_RESIDUAL). A lattice whose condition number nears 1 / eps leaves
#: float64 residuals of 1e-4 to 1e-2 that refinement still wins back: the loose lattice with
#: platen bars 1e5 to 1e6 times stiffer, 2.5e-4 to 1.5e-3, refined to 5e-8 to 7e-7. The dense
#: shear test met such solves (2e-4 to 1.3e-3) at 18 % and 46 % strain; taken for free parts,
#: the disks they named were left out, round after round, until the top rows were out of the
#: lattice and the platen was lost (bench/RESULTS.md, session 23). A free part does not refine
#: (its residuals are of order one and more) and is reported as before, as is every solve the
#: refinement leaves over the limit.
EXTENDED_MAX_RESIDUAL = 1e-2
#: Steps of the extended-precision refinement (TrussSolver._refine_extended) at most: each
#: wins back about as many digits as the float64 factors keep (8 or more at 30,000 disks).
EXTENDED_REFINEMENTS = 4
#: Solves at the rounding floor (see TrussSolver.solve) are accepted on every lattice whose
#: unknowns all balance within RESIDUAL_RTOL of the load. Until session 12 only from 2,000
#: unknowns on: a seed-sized lattice over the 2-norm limit was taken for a nearly free part,
#: and the shear test left out the disks moving most. Those were the corner disks of a
#: lattice that had only lost its last digits (dense test, residuals 1.2e-6 to 1.6e-6), and
#: leaving them out cascaded until no disk reached the platen (bench/RESULTS.md).
FLOOR_MIN_UNKNOWNS = 0
#: At most this many bars may differ from the factorised ones: each costs one
#: back-substitution, about 1/50 of a factorisation at 10,000 disks (bench/RESULTS.md).
UPDATE_MAX_RANK = 40
#: Below this many unknowns the stiffness is factorised as a band (Cholesky, reverse
#: Cuthill-McKee order) instead of by SuperLU. The dense packing (576 unknowns): 0.36 ms
#: against 2.2 ms a factorisation; equal at about 2,500 unknowns (bench/RESULTS.md).
BANDED_MAX_UNKNOWNS = 2000
#: Diagonal shift, relative to the median diagonal entry, of the probe that finds the free
#: part of an exactly singular stiffness, and the share of the largest probe displacement
#: that counts as free (TrussSolver._disks_free_to_move).
SINGULAR_PROBE_SHIFT = 1e-12
SINGULAR_PROBE_SHARE = 1e-2


class SingularLatticeError(NumericalError):
    """The stiffness matrix is singular: part of the lattice can move freely.

    Attributes
    ----------
    disks : list of int
        Disk indices with the largest displacements in the failed solve, the likely
        floating part (Part I Fig. 3.15).
    """

    def __init__(self, message, disks):
        super().__init__(message)
        self.disks = list(disks)


def contact_tangents(lattice):
    """Unit tangent ``t = (-n_y, n_x)`` of each contact, from the first disk's outward normal."""
    n = lattice.contacts.normal
    return np.column_stack([-n[:, 1], n[:, 0]])


def bond_map(lattice):
    """The map T (2M x nq) from the unknowns to the nodal displacements.

    A contact's second node moves with its first (the seed's shared node) or, at the
    top wall, the disk's node with its platen node; bottom nodes are hinged; side-wall
    nodes are frictionless rollers (one unknown along the wall); platen nodes move
    in y only; every other node has its own two unknowns.
    """
    n_nodes = lattice.n_nodes
    contacts = lattice.contacts
    other = contacts.other
    pair = other >= 0
    top = other == WALL_CODES["top"]
    side = np.isin(other, (WALL_CODES["left"], WALL_CODES["right"]))
    # Nodes that follow another node (or a wall) rather than owning unknowns.
    follower = np.zeros(n_nodes, dtype=bool)
    follower[lattice.contact_nodes[pair, 1]] = True
    follower[lattice.contact_nodes[~pair, 0]] = True
    platen = np.zeros(n_nodes, dtype=bool)
    platen[lattice.platen_nodes] = True
    free = ~follower & ~platen

    dof_x = np.full(n_nodes, -1, dtype=np.int64)
    dof_y = np.full(n_nodes, -1, dtype=np.int64)
    free_nodes = np.flatnonzero(free)
    dof_x[free_nodes] = 2 * np.arange(len(free_nodes))
    dof_y[free_nodes] = 2 * np.arange(len(free_nodes)) + 1
    nq = 2 * len(free_nodes)
    platen_nodes = np.flatnonzero(platen)
    dof_y[platen_nodes] = nq + np.arange(len(platen_nodes))
    nq += len(platen_nodes)
    # Followers take their leader's unknowns.
    leader = np.zeros(n_nodes, dtype=np.int64) - 1
    leader[lattice.contact_nodes[pair, 1]] = lattice.contact_nodes[pair, 0]
    leader[lattice.contact_nodes[top, 0]] = lattice.contact_nodes[top, 1]
    led = np.flatnonzero(leader >= 0)
    dof_x[led] = dof_x[leader[led]]
    dof_y[led] = dof_y[leader[led]]
    rows = [2 * np.flatnonzero(dof_x >= 0), 2 * np.flatnonzero(dof_y >= 0) + 1]
    cols = [dof_x[dof_x >= 0], dof_y[dof_y >= 0]]
    vals = [np.ones(len(rows[0])), np.ones(len(rows[1]))]
    # Side-wall rollers: one unknown along the wall (the tangent).
    roller = lattice.contact_nodes[side, 0]
    tangents = contact_tangents(lattice)[side]
    roller_dofs = nq + np.arange(len(roller))
    nq += len(roller)
    rows += [2 * roller, 2 * roller + 1]
    cols += [roller_dofs, roller_dofs]
    vals += [tangents[:, 0], tangents[:, 1]]
    return sparse.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                             shape=(2 * n_nodes, nq))


#: The kernels :func:`matvec` calls, by sparse format (none without SciPy's private module).
_MATVEC_KERNELS = ({} if _sparsetools is None else
                   {"csr": _sparsetools.csr_matvec, "csc": _sparsetools.csc_matvec})


def matvec(matrix, x):
    """``matrix @ x`` for a CSR or CSC matrix and a float64 vector.

    The same SciPy kernel (``csr_matvec`` / ``csc_matvec``) that ``@`` calls, without the
    per-call dispatch and checks, which cost more than the product itself on these small
    lattices (about 20 us a call; the shear test makes millions). The result is bit for bit
    that of ``@`` (``tests/lattice/test_model.py``).
    """
    kernel = _MATVEC_KERNELS.get(matrix.format)
    if kernel is None:
        return matrix @ x
    rows, cols = matrix.shape
    out = np.zeros(rows)
    if not (type(x) is np.ndarray and x.dtype == np.float64 and x.flags.c_contiguous):
        x = np.ascontiguousarray(x, dtype=np.float64)
    kernel(rows, cols, matrix.indptr, matrix.indices, matrix.data, x, out)
    return out


_ExtendedMaps = collections.namedtuple("_ExtendedMaps", "T T_t G G_red_t")


class TrussGeometry:
    """What the stiffness of a lattice needs besides the bar areas (one per lattice).

    G (elongation = G u, one row ``g = (-c, -s, c, s)`` per bar, eq. 3.7), the bond map T
    (:func:`bond_map`) and the reduced elongation map ``G T``, with their transposes. The
    tension, friction and area iterations of one analysis change only the areas, so one
    geometry serves every factorisation of the lattice.
    """

    def __init__(self, lattice, bonds=None):
        self.lattice = lattice
        self.length, self.direction = lattice.bar_geometry()
        n_dof = 2 * lattice.n_nodes
        i, j = lattice.bar_nodes[:, 0], lattice.bar_nodes[:, 1]
        c, s = self.direction[:, 0], self.direction[:, 1]
        self.G = sparse.csr_matrix(
            (np.column_stack([-c, -s, c, s]).ravel(),
             (np.repeat(np.arange(lattice.n_bars), 4),
              np.column_stack([2 * i, 2 * i + 1, 2 * j, 2 * j + 1]).ravel())),
            shape=(lattice.n_bars, n_dof))
        self.T = bond_map(lattice) if bonds is None else bonds
        self.T_t = self.T.T.tocsr()
        # Reduced elongation map G T: K_red = (G T)^T diag(k) (G T) = T^T K T (eq. 3.2).
        self.G_red = (self.G @ self.T).tocsr()
        self.G_red_t = self.G_red.T.tocsr()
        self._band = None

    @functools.cached_property
    def extended(self):
        """T, T^T, G and (G T)^T with their entries in ``np.longdouble`` (built on request:
        only solves at the float64 rounding floor use them, TrussSolver._refine_extended)."""
        return _ExtendedMaps(*(m.astype(np.longdouble) for m in (self.T, self.T_t, self.G, self.G_red_t)))

    @functools.cached_property
    def _assembly(self):
        # Every factorisation of the lattice has the same pattern: built once.
        return _stiffness_map(self.G_red)

    def reduced_stiffness(self, stiffness):
        """``K_red = (G T)^T diag(k) (G T)`` (CSC) for bar stiffnesses ``k``.

        Through the map from the bar stiffnesses to the matrix entries (each entry a sum over
        the bars at it): one sparse product instead of two.
        """
        to_entries, indices, indptr, shape = self._assembly
        return sparse.csc_matrix((matvec(to_entries, stiffness), indices, indptr), shape=shape)

    def band_layout(self):
        """Reverse Cuthill-McKee order of ``K_red`` and where its lower entries go in the band."""
        if self._band is None:
            _, indices, indptr, shape = self._assembly
            pattern = sparse.csc_matrix((np.ones(len(indices)), indices, indptr), shape=shape)
            order = csgraph.reverse_cuthill_mckee(pattern.tocsr(), symmetric_mode=True)
            inverse = np.empty(shape[0], dtype=np.int64)
            inverse[order] = np.arange(shape[0])
            col = np.repeat(np.arange(shape[1]), np.diff(indptr))
            row_p, col_p = inverse[indices], inverse[col]
            lower = np.flatnonzero(row_p >= col_p)
            offset = row_p[lower] - col_p[lower]
            rows = int(offset.max(initial=0)) + 1
            # Places in the column-major band array (rows x n) of _BandedCholesky.
            self._band = order, lower, col_p[lower] * rows + offset, rows
        return self._band


def _stiffness_map(reduced_elongation):
    """The pattern of ``G^T diag(k) G`` (CSC, sorted) and the sparse map from k to its entries."""
    g = reduced_elongation.tocsr()
    g.sum_duplicates()
    n_bars, n = g.shape
    per_row = np.diff(g.indptr)
    bar_of = np.repeat(np.arange(n_bars), per_row)
    # Every pair (a, b) of nonzeros of one row: entry (col a, col b) gets g_a g_b k_row.
    partners = per_row[bar_of]
    first = np.repeat(np.arange(g.nnz), partners)
    start = np.repeat(np.cumsum(partners) - partners, partners)
    second = g.indptr[bar_of[first]] + (np.arange(len(first)) - start)
    rows, cols = g.indices[first], g.indices[second]
    # Entries keyed column-major: np.unique sorts them into CSC order (columns, then rows).
    keys, entry = np.unique(cols.astype(np.int64) * n + rows, return_inverse=True)
    to_entries = sparse.csr_matrix((g.data[first] * g.data[second], (entry, bar_of[first])),
                                   shape=(len(keys), n_bars))
    indptr = np.searchsorted(keys // n, np.arange(n + 1)).astype(np.int32)
    return to_entries, (keys % n).astype(np.int32), indptr, (n, n)


class TrussSolver:
    """Factorised stiffness of a lattice for given bar areas and contact bonds.

    Parameters
    ----------
    lattice : Lattice
    areas : (B,) array_like
        Bar cross-sections, m^2.
    youngs_modulus : float or (B,) array_like
        Bar moduli, Pa.
    bonds : scipy.sparse matrix, optional
        :func:`bond_map` of the lattice (pass it to avoid rebuilding it).
    geometry : TrussGeometry, optional
        The lattice's geometry (pass it when factorising the same lattice many times).
    """

    def __init__(self, lattice, areas, youngs_modulus, *, bonds=None, geometry=None):
        geometry = TrussGeometry(lattice, bonds) if geometry is None else geometry
        self._share_geometry(lattice, geometry, np.asarray(areas, dtype=np.float64) * youngs_modulus / geometry.length)
        self._factorise()

    @classmethod
    def _from_stiffness(cls, lattice, geometry, stiffness):
        solver = cls.__new__(cls)
        solver._share_geometry(lattice, geometry, stiffness)
        solver._factorise()
        return solver

    def _factorise(self):
        self.K_red = self.geometry.reduced_stiffness(self.stiffness)
        self.lu = None
        if self.K_red.shape[0] < BANDED_MAX_UNKNOWNS:
            try:
                self.lu = _BandedCholesky(self.K_red, self.geometry.band_layout())
            except linalg.LinAlgError:
                # Not positive definite to working precision (a nearly free part): SuperLU,
                # which either factorises it or reports it exactly singular, as before.
                pass
        if self.lu is None:
            try:
                # K_red is symmetric positive definite: symmetric ordering, no pivoting search.
                self.lu = _symmetric_lu(self.K_red)
            except RuntimeError as exc:   # "Factor is exactly singular"
                disks = self._disks_free_to_move()
                raise SingularLatticeError(
                    f"the lattice stiffness matrix is singular ({exc}); some disks are not held by "
                    f"any load path (disks {disks} move most freely, Part I Fig. 3.15): remove floating "
                    "disks or rattlers from the packing",
                    disks,
                ) from None
        # Whether the solves use another solver's factorisation through a low-rank update.
        self._base = None
        self.low_rank = False
        self._update_columns = {}

    def _disks_free_to_move(self):
        """The disks a free part of a singular stiffness moves most (none if not found).

        The exact factorisation fails without saying where. With every diagonal entry raised
        by SINGULAR_PROBE_SHIFT of the median one, a free mode answers a probe load with
        displacements about 1 / SINGULAR_PROBE_SHIFT times those of a typical node, and 1e4
        times those of a node that weak bars alone (AWBAR, 1e-8) hold. The disks with nodes
        that move more than SINGULAR_PROBE_SHARE of the largest displacement are named.
        """
        k = self.K_red
        diagonal = np.abs(k.diagonal())
        shift = SINGULAR_PROBE_SHIFT * float(np.median(diagonal[diagonal > 0])) if np.any(diagonal > 0) else 1.0
        try:
            lu = _symmetric_lu((k + shift * sparse.identity(k.shape[0], format="csc")).tocsc())
        except RuntimeError:
            return []
        # A fixed probe, so that the same lattice always names the same disks.
        probe = np.random.default_rng(0).standard_normal(k.shape[0])
        q = lu.solve(probe)
        if not np.all(np.isfinite(q)):
            return []
        u = np.abs(matvec(self.T, q))
        nodes = np.unique(np.flatnonzero(u >= SINGULAR_PROBE_SHARE * float(np.max(u))) // 2)
        return _disks_of_nodes(self.lattice, nodes)

    def _share_geometry(self, lattice, geometry, stiffness):
        self.lattice = lattice
        self.geometry = geometry
        self.length, self.direction = geometry.length, geometry.direction
        self.stiffness = stiffness
        self.G, self.T, self.T_t = geometry.G, geometry.T, geometry.T_t
        self.G_red, self.G_red_t = geometry.G_red, geometry.G_red_t
        self.last_residual = 0.0
        #: Whether the last solve was accepted at the rounding floor (see ``solve``).
        self.at_rounding_floor = False
        #: Whether the last solve was refined in extended precision (see ``_refine_extended``).
        self.extended_precision = False
        # The friction passes solve many times with the same loads and offsets: their parts
        # of the right-hand side are kept (the same arithmetic as recomputing them).
        self._loads_part = None
        self._offset_part = None

    @property
    def factorised(self):
        """The solver whose factorisation the solves use (this one unless low-rank)."""
        # Held as None rather than self: a reference cycle would leave each factorisation
        # to the cyclic garbage collector, which runs too seldom for their size.
        return self if self._base is None else self._base

    def with_areas(self, areas, youngs_modulus):
        """A solver for other areas of the same lattice.

        The tension passes (3.1.6) turn a few bars weak at a time. On a large lattice a
        new factorisation then costs far more than a low-rank update of the one in hand
        (Woodbury: one back-substitution per changed bar); below UPDATE_MIN_UNKNOWNS, or
        once more than UPDATE_MAX_RANK bars differ from the factorised ones, the lattice is
        factorised anew. Either way the solves meet the same residual check.
        """
        stiffness = np.asarray(areas, dtype=np.float64) * youngs_modulus / self.length
        base = self.factorised
        changed = np.flatnonzero(stiffness != base.stiffness)
        if base.n_unknowns >= UPDATE_MIN_UNKNOWNS and changed.size <= UPDATE_MAX_RANK:
            return base if changed.size == 0 else _LowRankUpdate(base, stiffness, changed)
        return TrussSolver._from_stiffness(self.lattice, self.geometry, stiffness)

    def _columns_for(self, bars):
        """``K^-1 U`` for the reduced elongation rows ``U^T = G_red[bars]``, kept per bar."""
        new = [b for b in bars.tolist() if b not in self._update_columns]
        if new:
            block = self.lu.solve(np.asfortranarray(self.G_red[new].T.toarray()))
            for k, b in enumerate(new):
                self._update_columns[b] = block[:, k]
        return np.column_stack([self._update_columns[b] for b in bars.tolist()])

    @property
    def n_unknowns(self):
        return self.K_red.shape[0]

    @property
    def K(self):
        """The full stiffness matrix (2M x 2M), eq. 3.2 (built on request)."""
        return (self.G.T @ sparse.diags(self.stiffness) @ self.G).tocsr()

    def initial_force_load(self, initial_forces):
        """Nodal loads of initial (compression-positive) bar forces, eqs. 3.10-3.11: ``G^T F0``."""
        return self.G.T @ initial_forces

    def solve(self, nodal_loads, *, initial_forces=None, offsets=None):
        """Displacements and compression-positive bar forces.

        Parameters
        ----------
        nodal_loads : (2M,) ndarray
            External loads, N.
        initial_forces : (B,) ndarray, optional
            Initial bar forces, compression positive (N).
        offsets : (2M,) ndarray, optional
            Prescribed displacements ``u0`` (supports moved, e.g. simple shear).

        Returns
        -------
        u : (2M,) ndarray
        bar_forces : (B,) ndarray
            ``-k (g . u) + F0``: compression positive.
        """
        f0 = np.zeros(self.lattice.n_bars) if initial_forces is None else initial_forces
        # T^T (R + G^T F0 - K u0), with K u0 = G^T k (G u0).
        if offsets is not None:
            u0 = np.asarray(offsets, dtype=np.float64)
            bar_load = f0 - self._cached("_offset_part", u0, lambda: self.stiffness * matvec(self.G, u0))
        else:
            bar_load = f0
        loads = np.asarray(nodal_loads, dtype=np.float64)
        loads_part, load_total = self._cached("_loads_part", loads,
                                              lambda: (matvec(self.T_t, loads), _total_load(loads)))
        rhs = loads_part + matvec(self.G_red_t, bar_load)
        norm = _norm(rhs)
        q, residual, residual_norm = self._solve_reduced(rhs, norm)
        rel = float(residual_norm / norm) if norm > 0 else 0.0
        # A non-finite entry of q makes its row of the residual non-finite (K_red's diagonal
        # is positive), and so the residual's norm: only then is q itself looked at.
        finite = bool(np.isfinite(residual_norm)) or bool(np.all(np.isfinite(q)))
        # Only the checks of a solve over the limit read the largest imbalance.
        imbalance = (_imbalance_over_load(residual, load_total) if not finite or rel > RESIDUAL_RTOL
                     else 0.0)
        self.at_rounding_floor = False
        self.extended_precision = False
        if (self.n_unknowns >= FLOOR_MIN_UNKNOWNS and finite and RESIDUAL_RTOL < rel < ROUNDING_RESIDUAL
                and imbalance <= RESIDUAL_RTOL):
            # Refinement could not take the 2-norm under the limit (it stops at the rounding
            # floor, which grows with the lattice: 1.1e-6 at 1e5 disks), yet every unknown's
            # imbalance is within RESIDUAL_RTOL of the applied load, the equilibrium target.
            # Accepted and flagged (FLOOR_MIN_UNKNOWNS); ``last_residual`` keeps the 2-norm
            # figure. (Only solves that would fail otherwise reach this.)
            self.at_rounding_floor = True
        elif finite and RESIDUAL_RTOL < rel < EXTENDED_MAX_RESIDUAL:
            # The float64 rounding floor is over the equilibrium target (30,000 disks, stiffer
            # platens, a lattice near singular): refined in extended precision, which only
            # solves that would fail reach, so every solve that passes above is unchanged bit
            # for bit.
            extended = self._refine_extended(q, loads, f0, offsets, norm, load_total)
            if extended is not None:
                self.extended_precision = True
                return extended
            rel, imbalance = self._extended_residual
        if not finite or (rel > RESIDUAL_RTOL and not self.at_rounding_floor):
            disks = _disks_moving_most(self.lattice, self.T @ np.where(np.isfinite(q), q, 1e300))
            if finite and rel < ROUNDING_RESIDUAL:
                # Just over the limit: not a free part (that gives residuals of order one) but
                # the last digits, lost to stiffnesses spanning 14 decades in a large system.
                why = (f"the solve lost its last digits on this lattice ({self.n_unknowns} unknowns; "
                       f"bar stiffnesses span about 14 decades; largest imbalance {imbalance:.2g} of the load, "
                       "also after refinement in extended precision): solve a smaller packing, or part of it")
            else:
                why = (f"the stiffness matrix is singular or nearly so; disks {disks} move most freely "
                       "(Part I Fig. 3.15): remove floating disks or rattlers")
            raise SingularLatticeError(
                f"the lattice solve failed (relative residual {rel:.2g}, limit {RESIDUAL_RTOL:g}): {why}",
                disks,
            )
        self.last_residual = rel
        u = matvec(self.T, q)
        if offsets is not None:
            u = u + u0
        return u, -self.stiffness * matvec(self.G, u) + f0

    def _inverse(self, r):
        """``K_red^-1 r`` through the factors (no refinement)."""
        return self.lu.solve(r)

    def _refine_extended(self, q, loads, initial_forces, offsets, rhs_norm, load_total):
        """Displacements and bar forces of a solve refined in extended precision, or None.

        At the float64 rounding floor the residual cannot fall further: it is about
        eps |K| |q| / |f|, and bar stiffnesses spanning 14 decades (the platen's 1e6 times the
        largest disk bar's against AWBAR's 1e-8) make that of the order of the target at
        30,000 disks (bench/RESULTS.md). Even the float64 rounding of the exact q sits on it.
        So q, the displacements u = T q + u0 and the bar forces F0 - k G u are kept in
        ``np.longdouble`` (x86's 80-bit format, eps 1.1e-19), the residual is the unknowns'
        force imbalance ``T^T (R + G^T F)`` computed from those bar forces, and each step
        corrects q by the float64 factors' solve of it (mixed-precision refinement). Only
        the results are rounded to float64: the forces, of the order of the load, lose
        nothing against the 1e-6 target by it. Where ``np.longdouble`` is float64 (Windows,
        macOS on ARM) nothing is won and the solve fails as before.

        Returns None (and keeps the best ``(rel, imbalance)`` in ``_extended_residual``)
        unless the result meets the residual check: the 2-norm within RESIDUAL_RTOL, or
        every unknown balanced within RESIDUAL_RTOL of the load (the rounding floor's rule).
        """
        ext = self.geometry.extended
        wide = np.longdouble
        q = np.asarray(q, dtype=wide)
        k = self.stiffness.astype(wide)
        f0 = np.asarray(initial_forces, dtype=wide)
        u0 = None if offsets is None else np.asarray(offsets, dtype=wide)
        loads_part = ext.T_t @ np.asarray(loads, dtype=wide)
        best = None
        for _ in range(EXTENDED_REFINEMENTS + 1):
            u = ext.T @ q
            if u0 is not None:
                u = u + u0
            forces = f0 - k * (ext.G @ u)
            unbalanced = loads_part + ext.G_red_t @ forces   # rhs - K_red q, from the bar forces
            rel = float(np.sqrt(np.sum(unbalanced * unbalanced)) / rhs_norm) if rhs_norm > 0 else 0.0
            if not np.isfinite(rel) or (best is not None and not rel < 0.5 * best[0]):
                break   # no longer converging: keep the best step
            best = (rel, u, forces, unbalanced)
            if rel <= REFINE_ABOVE:
                break
            q = q + self._inverse(unbalanced.astype(np.float64))
        if best is None:
            self._extended_residual = (np.inf, np.inf)
            return None
        rel, u, forces, unbalanced = best
        imbalance = _imbalance_over_load(unbalanced.astype(np.float64), load_total)
        self._extended_residual = (rel, imbalance)
        at_floor = self.n_unknowns >= FLOOR_MIN_UNKNOWNS and imbalance <= RESIDUAL_RTOL
        if not (rel <= RESIDUAL_RTOL or at_floor):
            return None
        self.at_rounding_floor = rel > RESIDUAL_RTOL
        self.last_residual = rel
        return u.astype(np.float64), forces.astype(np.float64)

    def _solve_reduced(self, rhs, rhs_norm):
        """``q`` with ``K_red q = rhs``, its residual ``K_red q - rhs`` and the residual's 2-norm
        (``rhs_norm``: the 2-norm of ``rhs``)."""
        q = self.lu.solve(rhs)
        residual = matvec(self.K_red, q) - rhs
        residual_norm = _norm(residual)
        if _norm_at_most(residual_norm, rhs_norm, REFINE_ABOVE):
            return q, residual, residual_norm
        # One step of iterative refinement: the areas span 14 decades, and it costs one
        # back-substitution to win back the digits the pivoting lost.
        q -= self.lu.solve(residual)
        residual = matvec(self.K_red, q) - rhs
        return _refined_further(q, residual, rhs, rhs_norm, self.lu.solve, lambda x: matvec(self.K_red, x))

    def _cached(self, name, key, compute):
        """``compute()``, reused while ``key`` (an input vector) is unchanged.

        A read-only array that owns its data (the loads and offsets of an analysis,
        :func:`.model.solve_vertical_load`) is kept as itself and known unchanged by identity;
        any other is kept as a copy and compared entry by entry (about 3 us a comparison, two a
        solve: 2-3 % of the dense shear test, which solves about 190,000 times).
        """
        kept = getattr(self, name)
        if kept is not None and (kept[0] is key and _unchangeable(key) or
                                 kept[0].shape == key.shape and np.array_equal(kept[0], key)):
            return kept[1]
        value = compute()
        setattr(self, name, (key if _unchangeable(key) else key.copy(), value))
        return value


class _BandedCholesky:
    """Cholesky factors of a symmetric positive definite matrix stored as a band.

    ``layout`` is :meth:`TrussGeometry.band_layout` (a reverse Cuthill-McKee order narrows the
    band); ``matrix`` must have the geometry's pattern. ``solve`` takes one right-hand side or
    a column block, as SuperLU's does. Raises LinAlgError if the matrix is
    not positive definite to working precision.
    """

    def __init__(self, matrix, layout):
        order, lower, place, rows = layout
        # LAPACK's band storage, column-major: entry (i, j), i >= j, at row i - j of column j.
        # Called directly: SciPy's cholesky_banded and cho_solve_banded wrappers cost more than
        # the factorisation itself at these sizes (the shear test makes tens of thousands).
        band = np.zeros((rows, matrix.shape[0]), order="F")
        band.ravel(order="F")[place] = matrix.data[lower]
        self.factor, info = lapack.dpbtrf(band, lower=1, overwrite_ab=1)
        if info > 0:
            raise linalg.LinAlgError(f"band Cholesky: leading minor {info} is not positive definite")
        if info < 0:   # pragma: no cover - a malformed call, not a property of the matrix
            raise ValueError(f"dpbtrf: argument {-info} is illegal")
        self.order = order

    def solve(self, rhs):
        rhs = np.asarray(rhs, dtype=np.float64)
        block = rhs[self.order].reshape(rhs.shape[0], -1)
        solution, info = lapack.dpbtrs(self.factor, block, lower=1)
        if info != 0:   # pragma: no cover - only an illegal argument gives one
            raise ValueError(f"dpbtrs: argument {-info} is illegal")
        x = np.empty_like(rhs)
        x[self.order] = solution.reshape(rhs.shape)
        return x


def _symmetric_lu(matrix):
    """SuperLU factors of a symmetric positive definite CSC matrix: symmetric ordering, no
    pivoting search. Raises RuntimeError if a pivot is exactly zero."""
    return splinalg.splu(matrix, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=PIVOT,
                         options={"SymmetricMode": True})


def _disks_of_nodes(lattice, nodes):
    """Disks (indices, sorted) that hold any of ``nodes``."""
    return sorted(set(np.flatnonzero(np.isin(lattice.disk_nodes, nodes).any(axis=1)).tolist()))


def _disks_moving_most(lattice, u):
    """Disks holding the nodes of the 8 largest displacement components of ``u``."""
    return _disks_of_nodes(lattice, np.unique(np.argsort(np.abs(u))[::-1][:8] // 2))


def _unchangeable(array):
    """Whether ``array`` is read-only and owns its data (nothing writes to it unless its
    owner sets it writeable again, which the analyses never do)."""
    return not array.flags.writeable and array.base is None


def _norm(x):
    """2-norm of a vector. ``np.linalg.norm`` goes through BLAS, whose threads cost more to
    wake than the sum itself at these sizes (0.26 ms against 0.06 ms at 44,000 unknowns;
    three per solve). The norms only feed the residual checks, never the solution."""
    return float(np.sqrt(np.einsum("i,i->", x, x)))


def _total_load(nodal_loads):
    """sum|R| of the applied nodal loads (what :func:`_imbalance_over_load` divides by)."""
    return float(np.sum(np.abs(nodal_loads)))


def _imbalance_over_load(residual, total_load):
    """The largest unknown's imbalance over the total applied load, max|r| / sum|R|.

    The equilibrium target's own measure (each disk balanced within 1e-6 of the load); inf
    without nodal loads (a purely prescribed-displacement solve has no load to compare with)
    or with a non-finite residual. ``total_load`` is :func:`_total_load` of the loads (kept
    across the friction passes, which solve for the same loads many times).
    """
    largest = float(np.max(np.abs(residual)))   # NaN or inf if any entry is not finite
    if not total_load > 0 or not np.isfinite(largest):
        return np.inf
    return largest / total_load


def _norm_at_most(residual_norm, rhs_norm, rtol):
    """Whether a solve's residual is finite and at most ``rtol`` relative, from the 2-norms of
    the residual and the right-hand side. A residual with a non-finite entry has a non-finite
    norm (as has one whose squares overflow, which is over any limit too)."""
    return bool(np.isfinite(residual_norm) and residual_norm <= rtol * rhs_norm)


def _refined_further(q, residual, rhs, rhs_norm, inverse, product):
    """More steps of iterative refinement while the residual is over the limit and falling.

    The seed-sized lattices never take one (their residuals are near 1e-11 after the first
    step), so their solves are unchanged bit for bit.
    """
    norm = _norm(residual)
    for _ in range(EXTRA_REFINEMENTS):
        if not np.isfinite(norm) or _norm_at_most(norm, rhs_norm, RESIDUAL_RTOL):
            break
        trial = q - inverse(residual)
        trial_residual = product(trial) - rhs
        trial_norm = _norm(trial_residual)
        if not trial_norm < 0.5 * norm:   # not converging: a free part, not rounding
            break
        q, residual, norm = trial, trial_residual, trial_norm
    return q, residual, norm


class _LowRankUpdate(TrussSolver):
    """A factorised stiffness K0 with the stiffness of a few bars changed (Woodbury).

    ``K = K0 + U D U^T`` with ``U^T = G_red[changed]`` and D the stiffness changes, so
    ``K^-1 r = y - Z (D^-1 + U^T Z)^-1 U^T y`` with ``y = K0^-1 r`` and ``Z = K0^-1 U``.
    The solve is refined once against K itself, as the direct one is; where its residual
    is over RESIDUAL_RTOL (a change that leaves the lattice nearly singular, say), the
    lattice is factorised anew and solved directly.
    """

    def __init__(self, base, stiffness, changed):
        self._share_geometry(base.lattice, base.geometry, stiffness)
        self._base = base
        self.low_rank = True
        self._rows = base.G_red[changed]
        self._Z = base._columns_for(changed)
        delta = stiffness[changed] - base.stiffness[changed]
        capacitance = np.diag(1.0 / delta) + self._rows @ self._Z
        self._capacitance = linalg.lu_factor(capacitance, check_finite=False)

    @property
    def n_unknowns(self):
        return self.factorised.n_unknowns

    @property
    def K_red(self):
        return self.geometry.reduced_stiffness(self.stiffness)

    def _inverse(self, r):
        if not self.low_rank:   # factorised anew (see _solve_reduced)
            return self.factorised.lu.solve(r)
        y = self.factorised.lu.solve(r)
        return y - self._Z @ linalg.lu_solve(self._capacitance, self._rows @ y, check_finite=False)

    def _product(self, q):
        return matvec(self.G_red_t, self.stiffness * matvec(self.G_red, q))

    def _solve_reduced(self, rhs, rhs_norm):
        if not self.low_rank:   # factorised anew below
            return TrussSolver._solve_reduced(self.factorised, rhs, rhs_norm)
        # As the direct solve: one step of iterative refinement against K itself, unless the
        # first solve is already within REFINE_ABOVE.
        q = self._inverse(rhs)
        residual = self._product(q) - rhs
        residual_norm = _norm(residual)
        if _norm_at_most(residual_norm, rhs_norm, REFINE_ABOVE):
            return q, residual, residual_norm
        q -= self._inverse(residual)
        q, residual, residual_norm = _refined_further(q, self._product(q) - rhs, rhs, rhs_norm, self._inverse,
                                                      self._product)
        if _norm_at_most(residual_norm, rhs_norm, RESIDUAL_RTOL):
            return q, residual, residual_norm
        fresh = TrussSolver._from_stiffness(self.lattice, self.geometry, self.stiffness)
        self._base, self.low_rank = fresh, False
        return TrussSolver._solve_reduced(fresh, rhs, rhs_norm)
