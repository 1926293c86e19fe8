"""Eigen-decompositions of stacks of symmetric 2 x 2 matrices: the lattice's node stiffnesses.

Every area iteration asks, at every disk node, for the eigen-decomposition of the node's
stiffness ``sum k e e^T`` (a 2 x 2 matrix): the floppy-node test (which nodes hang by one
direction) and the pseudo-inverses of the friction transfer (Part I 3.1.7, Fig. 3.8). NumPy
loops over them one LAPACK call at a time, which costs ten times the arithmetic on the dense
packing's 832 nodes, and the dense shear test makes tens of thousands of such calls.

:func:`eigh_2x2` is LAPACK's own arithmetic for a 2 x 2 matrix, vectorised: ``dsyevd`` reduces
nothing (a 2 x 2 matrix is tridiagonal; its Householder scalar is 0), and ``dsteqr`` either
finds the off-diagonal entry negligible or takes the eigenvalues and the rotation of ``dlaev2``
and turns the identity by it (``dlasr``), then sorts. The same operations in the same order
give the same bits as ``np.linalg.eigh`` (tests: random, singular, diagonal, badly scaled and
zero matrices, signed zeros, and the node stiffnesses of the seed's and a 300-disk lattice).
So the lattice's paths, which hang on the last digits (bench/RESULTS.md), do not move. Outside
the range where LAPACK scales a matrix first (its largest entry below 1.2e-122 or above 6.7e145)
it hands the stack to ``np.linalg.eigh``.

:func:`eigenvalues_2x2` is a plain closed form, for where only a ratio of the two against a
threshold is read (the floppy-node test): to about eps of the larger, as LAPACK's.
"""

import numpy as np

_EPS = np.finfo(np.float64).eps / 2          # LAPACK's dlamch('E')
_SAFMIN = np.finfo(np.float64).tiny          # dlamch('S')
#: The range of a matrix's largest entry (absolute) in which neither dsyevd (1.5e-146 to
#: 6.7e145) nor dsteqr (1.2e-122 to 2.2e153) scales it first.
_UNSCALED = (1.2e-122, 6.7e145)


def eigenvalues_2x2(local):
    """Eigenvalues (ascending) of a stack of symmetric 2 x 2 matrices (their lower triangles,
    as ``np.linalg.eigvalsh`` reads them), in closed form.

    The larger is ``(a + c) / 2 + hypot((a - c) / 2, b)``; the smaller is the determinant over
    it, which keeps its accuracy (about eps times the larger, as LAPACK's) where the two are
    far apart.
    """
    a, b, c = local[:, 0, 0], local[:, 1, 0], local[:, 1, 1]
    high = 0.5 * (a + c) + np.hypot(0.5 * (a - c), b)
    positive = high > 0
    low = np.where(positive, (a * c - b * b) / np.where(positive, high, 1.0), 0.0)
    return np.column_stack([low, high])


def eigh_2x2(local):
    """``np.linalg.eigh(local)`` for a stack (n, 2, 2) of symmetric matrices, bit for bit.

    Reads the lower triangles, as ``eigh`` does by default. Returns ``(values, vectors)``:
    values ascending (n, 2), eigenvectors as columns (n, 2, 2).
    """
    local = np.asarray(local, dtype=np.float64)
    a, b, c = local[:, 0, 0], local[:, 1, 0], local[:, 1, 1]
    # Each matrix's largest entry (LAPACK's norm): where one would be scaled first, or is not
    # finite, LAPACK itself does the whole stack.
    size = np.maximum(np.maximum(np.abs(a), np.abs(b)), np.abs(c))
    if not np.all((size == 0) | ((size >= _UNSCALED[0]) & (size <= _UNSCALED[1]))):
        return np.linalg.eigh(local)
    # dlaev2(a, b, c): the eigenvalue larger in magnitude (rt1), the other (rt2), and the
    # rotation (cs1, sn1) whose first column is rt1's eigenvector.
    sm = a + c
    df = a - c
    adf = np.abs(df)
    tb = b + b
    ab = np.abs(tb)
    a_larger = np.abs(a) > np.abs(c)
    acmx = np.where(a_larger, a, c)
    acmn = np.where(a_larger, c, a)
    # max(adf, ab) sqrt(1 + (min / max)^2): dlaev2's three branches (equal: ab sqrt(2) = ab sqrt(1 + 1)).
    big = np.maximum(adf, ab)
    with np.errstate(divide="ignore", invalid="ignore"):
        rt = np.where(big > 0, big * np.sqrt(1.0 + np.square(np.minimum(adf, ab) / big)), 0.0)
        negative = sm < 0
        rt1 = np.where(negative, 0.5 * (sm - rt), np.where(sm > 0, 0.5 * (sm + rt), 0.5 * rt))
        rt2 = np.where(sm != 0, (acmx / rt1) * acmn - (b / rt1) * b, -0.5 * rt)
        down = df < 0
        cs = np.where(down, df - rt, df + rt)
        by_ct = np.abs(cs) > ab
        ct = -tb / cs
        sn_ct = 1.0 / np.sqrt(1.0 + ct * ct)
        tn = -cs / tb
        cs_tn = 1.0 / np.sqrt(1.0 + tn * tn)
        cs1 = np.where(by_ct, ct * sn_ct, np.where(ab == 0, 1.0, cs_tn))
        sn1 = np.where(by_ct, sn_ct, np.where(ab == 0, 0.0, tn * cs_tn))
    # sgn1 == sgn2: the rotation is turned by a quarter.
    turned = negative == down
    cs1, sn1 = np.where(turned, -sn1, cs1), np.where(turned, cs1, sn1)
    # dsteqr's two tests for a negligible off-diagonal entry: the split test, then the QL (or,
    # where |c| < |a|, QR) iteration's. Either leaves the diagonal as the eigenvalues.
    ql = ~(np.abs(c) < np.abs(a))
    negligible = ((b == 0) | (np.abs(b) <= (np.sqrt(np.abs(a)) * np.sqrt(np.abs(c))) * _EPS)
                  | (np.square(np.abs(b)) <= (_EPS * _EPS * np.abs(np.where(ql, a, c))) * np.abs(np.where(ql, c, a))
                     + _SAFMIN))
    d1 = np.where(negligible, a, rt1)
    d2 = np.where(negligible, c, rt2)
    cz = np.where(negligible, 1.0, cs1)
    sz = np.where(negligible, 0.0, sn1)
    # dlasr turning the identity by (cz, sz), as it computes it (the signed zeros included).
    z00 = sz * 0.0 + cz * 1.0
    z01 = cz * 0.0 - sz * 1.0
    z10 = sz * 1.0 + cz * 0.0
    z11 = cz * 1.0 - sz * 0.0
    # dsteqr's selection sort: ascending.
    swap = d2 < d1
    values = np.empty((len(a), 2))
    values[:, 0] = np.where(swap, d2, d1)
    values[:, 1] = np.where(swap, d1, d2)
    vectors = np.empty((len(a), 2, 2))
    vectors[:, 0, 0] = np.where(swap, z01, z00)
    vectors[:, 0, 1] = np.where(swap, z00, z01)
    vectors[:, 1, 0] = np.where(swap, z11, z10)
    vectors[:, 1, 1] = np.where(swap, z10, z11)
    return values, vectors
