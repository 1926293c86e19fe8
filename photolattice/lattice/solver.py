"""Sparse assembly and solution of K D = R for a lattice (Part I eqs. 3.1-3.11).

The element matrix of eq. 3.7 is ``(A E / L) g g^T`` with ``g = (-c, -s, c, s)``;
K is their sum (eq. 3.2), assembled at once from COO triplets. The three load
types of 3.1.3 enter as: nodal loads added to R; prescribed displacements moved
to the right-hand side (eq. 3.9) with their rows and columns removed, which is
eq. 3.9's "1 on the diagonal" without the extra unknowns; initial bar forces F0
(compression positive) as the end forces of eq. 3.10, ``R += G^T F0``.

One factorisation serves every right-hand side with the same areas: the friction
iterations only change initial forces, so they reuse it (PHYSICS.md section 6).
After every solve the relative residual ``||K u - f|| / ||f||`` is checked: the
areas span 1e-8 to 1e6 of the typical (condition numbers near 1e14), and a
singular lattice must be reported, never returned as NaN.
"""

import numpy as np
from scipy import sparse
from scipy.sparse import linalg as splinalg

from .._shared.errors import NumericalError

#: Largest acceptable relative residual of a solve.
RESIDUAL_RTOL = 1e-8


class SingularLatticeError(NumericalError):
    """The stiffness matrix is singular: part of the lattice can move freely.

    Attributes
    ----------
    disks : list of int
        Disk indices with the largest displacements in the failed solve (or all
        disks touching the zero pivot), the likely floating part (Part I Fig. 3.15).
    """

    def __init__(self, message, disks):
        super().__init__(message)
        self.disks = list(disks)


class TrussSolver:
    """Factorised stiffness of a lattice for given bar areas.

    Parameters
    ----------
    lattice : Lattice
    areas : (B,) array_like
        Bar cross-sections, m^2.
    youngs_modulus : float or (B,) array_like
        Bar moduli, Pa.
    """

    def __init__(self, lattice, areas, youngs_modulus):
        self.lattice = lattice
        self.length, self.direction = lattice.bar_geometry()
        self.stiffness = np.asarray(areas, dtype=np.float64) * youngs_modulus / self.length
        n_dof = 2 * lattice.n_nodes
        i, j = lattice.bar_nodes[:, 0], lattice.bar_nodes[:, 1]
        c, s = self.direction[:, 0], self.direction[:, 1]
        # g: elongation = g . (u_i, v_i, u_j, v_j)
        self.g_dofs = np.column_stack([2 * i, 2 * i + 1, 2 * j, 2 * j + 1])
        self.g_vals = np.column_stack([-c, -s, c, s])
        rows = np.repeat(self.g_dofs, 4, axis=1).ravel()
        cols = np.tile(self.g_dofs, (1, 4)).ravel()
        vals = (self.stiffness[:, None, None] * self.g_vals[:, :, None] * self.g_vals[:, None, :]).ravel()
        self.K = sparse.csr_matrix((vals, (rows, cols)), shape=(n_dof, n_dof))
        self.free = np.flatnonzero(~lattice.fixed)
        self.K_ff = self.K[self.free][:, self.free].tocsc()
        try:
            self.lu = splinalg.splu(self.K_ff, permc_spec="MMD_AT_PLUS_A")
        except RuntimeError as exc:   # "Factor is exactly singular"
            raise SingularLatticeError(
                f"the lattice stiffness matrix is singular ({exc}); some disks are not held by "
                "any load path: remove floating disks or rattlers from the packing",
                [],
            ) from None

    def initial_force_load(self, initial_forces):
        """Nodal loads of initial (compression-positive) bar forces, eq. 3.10-3.11."""
        load = np.zeros(2 * self.lattice.n_nodes)
        np.add.at(load, self.g_dofs.ravel(), (self.g_vals * initial_forces[:, None]).ravel())
        return load

    def solve(self, nodal_loads, *, initial_forces=None, prescribed=None):
        """Displacements and compression-positive bar forces.

        Parameters
        ----------
        nodal_loads : (2M,) ndarray
            External loads, N.
        initial_forces : (B,) ndarray, optional
            Initial bar forces, compression positive (N).
        prescribed : (2M,) ndarray, optional
            Displacements of the fixed dofs (zero by default).

        Returns
        -------
        u : (2M,) ndarray
        bar_forces : (B,) ndarray
            ``-k (g . u) + F0``: compression positive.
        """
        load = np.array(nodal_loads, dtype=np.float64)
        f0 = np.zeros(self.lattice.n_bars) if initial_forces is None else initial_forces
        load += self.initial_force_load(f0)
        u = np.zeros_like(load)
        if prescribed is not None:
            u[self.lattice.fixed] = prescribed[self.lattice.fixed]
            load = load - self.K @ u
        rhs = load[self.free]
        u_free = self.lu.solve(rhs)
        residual = self.K_ff @ u_free - rhs
        # One step of iterative refinement: the areas span 14 decades, and it costs one
        # back-substitution to win back the digits the pivoting lost.
        u_free -= self.lu.solve(residual)
        residual = self.K_ff @ u_free - rhs
        scale = max(np.linalg.norm(rhs), 1e-300)
        rel = float(np.linalg.norm(residual) / scale) if np.linalg.norm(rhs) > 0 else 0.0
        if not np.all(np.isfinite(u_free)) or rel > RESIDUAL_RTOL:
            u_bad = np.where(np.isfinite(u_free), np.abs(u_free), np.inf)
            worst_dofs = self.free[np.argsort(u_bad)[::-1][:8]]
            nodes = np.unique(worst_dofs // 2)
            disks = sorted(set(np.flatnonzero(np.isin(self.lattice.disk_nodes, nodes).any(axis=1)).tolist()))
            raise SingularLatticeError(
                f"the lattice solve failed (relative residual {rel:.2g}, limit {RESIDUAL_RTOL:g}): the "
                f"stiffness matrix is singular or nearly so; disks {disks} move most freely "
                "(Part I Fig. 3.15): remove floating disks or rattlers",
                disks,
            )
        self.last_residual = rel
        u[self.free] = u_free
        elongation = (self.g_vals * u[self.g_dofs]).sum(axis=1)
        return u, -self.stiffness * elongation + f0
