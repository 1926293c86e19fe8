"""The packing-level step of the full-field fit: Newton's third law across the disks' fits.

Each disk's fit (:func:`.fit.fit_disk_forces`) gives its contact forces ``y_d`` and their
covariance ``C_d`` (from the Jacobian at its optimum; singular in the three directions that
unbalance the disk, since its forces are fitted as balanced sets). A disk-disk contact is seen
from both disks. The step makes each contact one unknown ``x`` (the force on one side, minus
it on the other) and solves the generalised least squares

    minimise  sum_d (y_d - S_d x)^T C_d^+ (y_d - S_d x)
    subject to  E_d S_d x = 0  for every disk fitted well,

(``S_d`` picks disk d's contacts from x with their signs, ``E_d`` its force and torque balance,
``C_d^+`` the pseudo-inverse), the Gauss-Markov estimate of the contact forces from every fit at
once. It is what the issue's "fitted jointly (block-sparse least squares)" asks for, with the
fits' own covariances as the weights: a side whose fringes fix a force well counts for more along
that force than a side whose do not (below half a fringe the intensity fixes b F^2, and a fit's
covariance is long in the overall magnitude), and a side stuck in a wrong minimum, whose misfit
is large, counts for little (the covariance scales with the misfit). Balancing every well-fitted
disk in the joint solution carries what one disk's fringes say about a contact to its
neighbours' other contacts. Which fits count and which disks are held to balance is the
caller's choice (``blocks``): the pipeline takes only the disks fitted well, and holds each of
them to balance (pipeline.JOINT_RESIDUAL: a poor fit in a wrong basin can state a small
covariance, and balance would carry its error to its neighbours).
"""

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ..elastic import equilibrium_matrix

#: Relative cut-off of the covariances' pseudo-inverse: the three unbalancing directions of a
#: disk's covariance are zero to rounding (about 1e-16 of the largest eigenvalue).
PINV_RCOND = 1e-10
#: Added to the diagonal of the normal equations, relative to their mean diagonal: keeps the
#: system regular where a direction is informed by no fit, far below any fit's weight.
RIDGE = 1e-12
#: The constraint block's diagonal, -SOFTNESS / (the mean diagonal): a quasi-definite system,
#: regular even where balance equations repeat one another (the force balances of a set of
#: disks with no wall add up to zero), each disk's balance then held to about SOFTNESS of its
#: forces.
SOFTNESS = 1e-10


def contact_unknowns(disk, other):
    """Each contact row's unknown and its sign: the two rows of a disk-disk contact (disk d
    against e, and e against d) share one unknown, the force on the first row's disk."""
    disk = np.asarray(disk).astype(str)
    other = np.asarray(other).astype(str)
    row = {(d, o): k for k, (d, o) in enumerate(zip(disk, other))}
    unknown = np.full(len(disk), -1, dtype=int)
    sign = np.ones(len(disk))
    count = 0
    for k, (d, o) in enumerate(zip(disk, other)):
        if unknown[k] >= 0:
            continue
        unknown[k] = count
        mate = row.get((o, d))
        if mate is not None and mate != k:
            unknown[mate] = count
            sign[mate] = -1.0
        count += 1
    return unknown, sign, count


def joint_forces(disk, other, blocks, *, with_covariance=False):
    """The contact forces of every row after the packing-level step.

    Parameters
    ----------
    disk, other : (n,) array_like
        Each contact row's disk and what it touches (a disk id or a wall's name).
    blocks : sequence of (rows, forces, covariance, centre, points, balanced)
        One per fitted disk: its contact rows (K,), fitted forces (K, 2) on it, their covariance
        (2K, 2K) in the order (F_1x, F_1y, F_2x, ...), its centre and contact points (px), and
        whether to hold it to balance in the joint solution.
    with_covariance : bool
        Also return each row's 2 x 2 covariance of its force (N^2): the Gauss-Markov estimate's,
        the top-left block of the inverse of the system (the constrained normal equations) at
        the unknown's two entries.

    Returns
    -------
    forces : (n, 2) ndarray or None
        The force on each row's disk; NaN where no block informs the contact. None where the
        system's solve fails (not finite, or a residual above 1e-8): the caller keeps what it
        had.
    covariance : (n, 2, 2) ndarray or None
        Only with ``with_covariance``, which returns the pair ``(forces, covariance)``: each
        row's covariance, NaN where no block informs the contact; ``(None, None)`` where the
        solve fails.
    """
    unknown, sign, count = contact_unknowns(disk, other)
    n_rows = len(unknown)
    m = 2 * count
    normal_rows, normal_cols, normal_vals = [], [], []
    rhs = np.zeros(m)
    informed = np.zeros(count, dtype=bool)
    constraints = []
    for rows, forces, covariance, centre, points, balanced in blocks:
        rows = np.asarray(rows, dtype=int)
        columns = np.column_stack([2 * unknown[rows], 2 * unknown[rows] + 1]).reshape(-1)
        signs = np.repeat(sign[rows], 2)
        weight = np.linalg.pinv(np.asarray(covariance, dtype=float), rcond=PINV_RCOND, hermitian=True)
        # S_d^T W S_d and S_d^T W y: S_d has one signed entry per row, so both are W's entries
        # scattered to the rows' unknowns.
        scaled = weight * signs[:, None] * signs[None, :]
        normal_rows.append(np.repeat(columns, len(columns)))
        normal_cols.append(np.tile(columns, len(columns)))
        normal_vals.append(scaled.reshape(-1))
        np.add.at(rhs, columns, signs * (weight @ np.asarray(forces, dtype=float).reshape(-1)))
        informed[unknown[rows]] = True
        if balanced:
            balance = equilibrium_matrix(centre, points) * signs[None, :]
            constraints.append((columns, balance))
    normal = sp.coo_matrix((np.concatenate(normal_vals) if normal_vals else [],
                            (np.concatenate(normal_rows) if normal_rows else [],
                             np.concatenate(normal_cols) if normal_cols else [])), shape=(m, m)).tocsr()
    diagonal = normal.diagonal()
    typical = float(np.mean(diagonal[diagonal > 0])) if np.any(diagonal > 0) else 1.0
    normal = normal + sp.identity(m, format="csr") * (RIDGE * typical)
    c_rows, c_cols, c_vals = [], [], []
    for j, (columns, balance) in enumerate(constraints):
        for r in range(3):
            c_rows.append(np.full(len(columns), 3 * j + r))
            c_cols.append(columns)
            c_vals.append(balance[r])
    n_c = 3 * len(constraints)
    if n_c:
        # The torque rows are in N px and the force rows in N: each row scaled to unit length,
        # which leaves the constraint as it is and the system better conditioned.
        balance = sp.coo_matrix((np.concatenate(c_vals), (np.concatenate(c_rows), np.concatenate(c_cols))),
                                shape=(n_c, m)).tocsr()
        lengths = np.sqrt(np.asarray(balance.multiply(balance).sum(axis=1)).ravel())
        balance = sp.diags(1.0 / np.maximum(lengths, 1e-300)) @ balance
        system = sp.bmat([[normal, balance.T], [balance, sp.identity(n_c) * (-SOFTNESS / typical)]], format="csc")
        right = np.concatenate([rhs, np.zeros(n_c)])
    else:
        system, right = normal.tocsc(), rhs
    solved = _solve(system, right)
    if solved is None:
        return (None, None) if with_covariance else None
    solution, factors = solved
    x = solution[:m].reshape(-1, 2)
    forces = np.full((n_rows, 2), np.nan)
    have = informed[unknown]
    forces[have] = sign[have, None] * x[unknown[have]]
    if not with_covariance:
        return forces
    blocks_2x2 = _inverse_diagonal_blocks(factors, system.shape[0], count)
    covariance = np.full((n_rows, 2, 2), np.nan)
    # A row's force is its unknown times +-1: the same covariance.
    covariance[have] = blocks_2x2[unknown[have]]
    return forces, covariance


#: Columns of the system's inverse computed at a time (:func:`_inverse_diagonal_blocks`); even,
#: so that an unknown's two columns fall in one chunk.
INVERSE_CHUNK = 256


def _inverse_diagonal_blocks(factors, size, count):
    """The 2 x 2 blocks of the system's inverse at each unknown's two entries, (count, 2, 2).

    In chunks of INVERSE_CHUNK columns, so that a frame of thousands of contacts never holds
    the whole inverse. The block is symmetrised (the LU solve leaves rounding asymmetry).
    """
    m = 2 * count
    out = np.empty((count, 2, 2))
    for start in range(0, m, INVERSE_CHUNK):
        stop = min(start + INVERSE_CHUNK, m)
        unit = np.zeros((size, stop - start))
        unit[np.arange(start, stop), np.arange(stop - start)] = 1.0
        columns = factors.solve(unit)
        for j in range(start // 2, stop // 2):
            block = columns[2 * j:2 * j + 2, 2 * j - start:2 * j - start + 2]
            out[j] = 0.5 * (block + block.T)
    return out


def _solve(system, right):
    """The system's solution and its LU factors by sparse LU, or None where it fails (not
    finite, or a residual above 1e-8 of the right-hand side)."""
    try:
        factors = spla.splu(system)
        solution = factors.solve(right)
    except RuntimeError:
        return None
    if not np.all(np.isfinite(solution)):
        return None
    residual = np.linalg.norm(system @ solution - right)
    if residual > 1e-8 * max(np.linalg.norm(right), 1e-300):
        return None
    return solution, factors
