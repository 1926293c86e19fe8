"""The 2 x 2 eigen-decompositions of the node stiffnesses: LAPACK's bits, vectorised."""

import numpy as np
import pytest

from photolattice.lattice import dense_packing, deposited_packing, loose_packing, solve_vertical_load
from photolattice.lattice.eigen2x2 import eigenvalues_2x2, eigh_2x2
from photolattice.lattice.model import DiskMaterial, _node_stiffness, _ShearTransfer

QUARTZ = DiskMaterial(50e9, 0.2, 0.5, 2.54e-3, "quartz")


def _bits(x):
    return np.ascontiguousarray(x).view(np.int64)


def _same_bits(x, y):
    return x.shape == y.shape and np.array_equal(_bits(x), _bits(y))


def _awkward_stack(seed=7, n=20000):
    """Symmetric 2 x 2 matrices of every kind a node stiffness can be, and some it cannot."""
    rng = np.random.default_rng(seed)
    m = rng.standard_normal((n, 2, 2))
    m = m @ m.transpose(0, 2, 1)                       # positive semi-definite
    k = n // 10
    m[:k, 1, 0] = m[:k, 0, 1] = 0.0                     # diagonal
    m[k:2 * k] = 0.0                                    # an unused slot
    m[2 * k:3 * k, 1, :] = m[2 * k:3 * k, :, 1] = 0.0   # one bar along x: singular
    m[3 * k:4 * k, 0, :] = m[3 * k:4 * k, :, 0] = 0.0   # along y
    m[4 * k:5 * k, 1, 0] *= 1e-9                        # nearly diagonal
    m[4 * k:5 * k, 0, 1] = m[4 * k:5 * k, 1, 0]
    m[5 * k:6 * k] *= np.array([1.0, 1e-8])[:, None] * np.array([1.0, 1e-8])[None, :]   # badly scaled
    m[6 * k:7 * k, 0, 0] = m[6 * k:7 * k, 1, 1]         # equal diagonal (dlaev2's tie)
    m[7 * k:7 * k + 50, 1, 0] = m[7 * k:7 * k + 50, 0, 1] = -0.0
    m[8 * k:9 * k] *= -1.0                              # negative definite (not a stiffness)
    return m


def test_eigh_2x2_gives_lapacks_bits_on_awkward_matrices():
    m = _awkward_stack()
    values, vectors = np.linalg.eigh(m)
    ours_values, ours_vectors = eigh_2x2(m)
    assert _same_bits(ours_values, values)
    assert _same_bits(ours_vectors, vectors)


def test_eigh_2x2_reads_the_lower_triangle_as_eigh_does():
    m = _awkward_stack(seed=3, n=2000)
    m[:, 0, 1] += 1e-12 * np.abs(m[:, 0, 1])   # not quite symmetric, as summed node stiffnesses are
    values, vectors = np.linalg.eigh(m)
    ours = eigh_2x2(m)
    assert _same_bits(ours[0], values) and _same_bits(ours[1], vectors)


@pytest.mark.parametrize("scale", [1e-130, 1e150])
def test_eigh_2x2_leaves_matrices_lapack_would_scale_to_lapack(scale):
    m = _awkward_stack(seed=5, n=500) * scale
    values, vectors = np.linalg.eigh(m)
    ours = eigh_2x2(m)
    assert _same_bits(ours[0], values) and _same_bits(ours[1], vectors)


def test_the_lattices_node_stiffnesses_decompose_to_lapacks_bits():
    rng = np.random.default_rng(1)
    for packing, load in ((loose_packing(), 268.0), (dense_packing(), 268.0),
                          (deposited_packing(300, rng=0), 268.0 * np.sqrt(300) / 12)):
        state = solve_vertical_load(packing, QUARTZ, load, warn=False)
        lattice = state.lattice
        _, direction = lattice.bar_geometry()
        bars = np.flatnonzero(lattice.bar_disk >= 0)
        stiffness = state.areas * QUARTZ.youngs_modulus_Pa
        for weak_share in (0.0, 0.3, 0.6):
            k = stiffness * np.where(rng.random(len(stiffness)) < weak_share, 1e-8, 1.0)
            local = _node_stiffness(lattice, k, direction, bars)
            values, vectors = np.linalg.eigh(local)
            ours = eigh_2x2(local)
            assert _same_bits(ours[0], values) and _same_bits(ours[1], vectors)
            # The friction transfer's pseudo-inverses: what np.einsum over LAPACK's vectors gave.
            keep = values > 1e-3 * values[:, 1:2]
            inv_values = np.where(keep, 1.0 / np.where(keep, values, 1.0), 0.0)
            reference = np.einsum("nij,nj,nkj->nik", vectors, inv_values, vectors)
            assert _same_bits(_ShearTransfer._inverses(local), reference)


def test_eigh_2x2_closed_forms():
    values, vectors = eigh_2x2(np.array([[[2.0, 1.0], [1.0, 2.0]], [[3.0, 0.0], [0.0, 1.0]]]))
    assert np.allclose(values, [[1.0, 3.0], [1.0, 3.0]], rtol=0, atol=1e-15)
    assert np.allclose(np.abs(vectors[0]), np.sqrt(0.5), rtol=0, atol=1e-15)
    assert np.array_equal(np.abs(vectors[1]), [[0.0, 1.0], [1.0, 0.0]])


def test_eigenvalues_2x2_to_eps_of_the_larger():
    # Positive semi-definite matrices only (node stiffnesses): the first 8 / 10 of the stack.
    m = _awkward_stack(seed=11, n=5000)[:4000]
    ours, lapack = eigenvalues_2x2(m), np.linalg.eigvalsh(m)
    assert np.all(np.abs(ours - lapack) <= 2 * np.finfo(float).eps * np.abs(lapack).max(axis=1, keepdims=True))
