"""Sparse supernodal Cholesky of the C++ core (``compas_pneuform._core.SparseCholesky``) against dense solves."""

import numpy as np
import pytest
import scipy.sparse as sp

from compas_pneuform.fdm import equilibrium as eq
from compas_pneuform._core import SparseCholesky


def grid_laplacian(nx, ny, rng, shift=0.0, dirichlet=True):
    """Weighted 5-point Laplacian of an nx x ny grid; ``dirichlet`` adds the pull of a fixed rim."""
    idx = np.arange(nx * ny).reshape(nx, ny)
    e = np.r_[np.c_[idx[:-1].ravel(), idx[1:].ravel()], np.c_[idx[:, :-1].ravel(), idx[:, 1:].ravel()]]
    w = rng.uniform(1.0, 5.0, len(e))
    n = nx * ny
    A = sp.coo_matrix((np.r_[w, w, -w, -w], (np.r_[e[:, 0], e[:, 1], e[:, 0], e[:, 1]],
                                             np.r_[e[:, 0], e[:, 1], e[:, 1], e[:, 0]])), shape=(n, n)).tocsc()
    if dirichlet:
        rim = np.zeros((nx, ny), bool)
        rim[[0, -1], :] = rim[:, [0, -1]] = True
        A = A + sp.diags(rim.ravel() * rng.uniform(1.0, 5.0, n))
    return (A + shift * sp.eye(n)).tocsc()


def fem_like(nx, rng, fixed_nodes=3):
    """3x3-block matrix of a triangulated grid: sum of random 9x9 SPD element matrices, the dofs of
    a few nodes removed (as supports)."""
    idx = np.arange(nx * nx).reshape(nx, nx)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    tris = np.r_[np.c_[a, b, c], np.c_[a, c, d]]
    dofs = (3 * tris[:, :, None] + np.arange(3)).reshape(len(tris), 9)
    R = rng.standard_normal((len(tris), 9, 9))
    Ke = R @ R.transpose(0, 2, 1)
    rows = np.repeat(dofs, 9, axis=1).ravel()
    cols = np.tile(dofs, (1, 9)).ravel()
    K = sp.coo_matrix((Ke.ravel(), (rows, cols)), shape=(3 * nx * nx,) * 2).tocsc()
    keep = np.setdiff1d(np.arange(3 * nx * nx), np.arange(3 * fixed_nodes))
    return K[keep][:, keep].tocsc()


def dense_row(n, rng):
    """Diagonally dominant matrix with a dense first row and column and a random sparse rest."""
    A = sp.random(n, n, density=3.0 / n, random_state=rng, data_rvs=lambda k: rng.uniform(-1, 1, k))
    A = sp.lil_matrix(A + A.T)
    A[0, 1:] = rng.uniform(-1, 1, n - 1)
    A[1:, 0] = A[0, 1:].T
    A = A.tocsc()
    return (A + sp.diags(np.abs(A).sum(axis=1).A1 + 1.0)).tocsc()


def check_solves(A, rng, k=3):
    n = A.shape[0]
    chol = SparseCholesky(A)
    assert chol.factorize(A) and chol.ok and chol.n == n
    dense = A.toarray()
    B = rng.standard_normal((n, k))
    X = chol.solve(B)
    ref = np.linalg.solve(dense, B)
    assert X.shape == (n, k)
    assert np.abs(X - ref).max() <= 1e-9 * np.abs(ref).max()
    x = chol.solve(B[:, 0])
    assert x.shape == (n,) and np.abs(x - ref[:, 0]).max() <= 1e-9 * np.abs(ref[:, 0]).max()
    assert np.count_nonzero(sp.tril(A).toarray()) <= chol.nnz_factor <= n * (n + 1) // 2
    return chol


@pytest.mark.parametrize("case", ["grid", "grid_rect", "fem", "dense_row", "disconnected"])
def test_solves_match_dense(case):
    rng = np.random.default_rng(hash(case) % 2**32)
    A = {
        "grid": lambda: grid_laplacian(20, 20, rng),
        "grid_rect": lambda: grid_laplacian(7, 41, rng),
        "fem": lambda: fem_like(9, rng),
        "dense_row": lambda: dense_row(300, rng),
        "disconnected": lambda: sp.block_diag([grid_laplacian(6, 5, rng), fem_like(4, rng, fixed_nodes=0) +
                                               sp.eye(48), sp.csc_matrix([[2.5]])]).tocsc(),
    }[case]()
    check_solves(A, rng)


@pytest.mark.parametrize("dense", [[[4.0]], [[4.0, 1.0], [1.0, 3.0]], [[1.0, 0.0], [0.0, 2.0]]])
def test_tiny(dense):
    A = sp.csc_matrix(np.array(dense))
    chol = check_solves(A, np.random.default_rng(1), k=2)
    assert chol.solve(np.zeros((len(dense), 0))).shape == (len(dense), 0)


def test_only_the_lower_triangle_is_read():
    rng = np.random.default_rng(2)
    A = fem_like(6, rng)
    L = sp.tril(A).tocsc()
    chol = SparseCholesky(L)
    assert chol.factorize(L)
    b = rng.standard_normal(A.shape[0])
    assert np.allclose(chol.solve(b), np.linalg.solve(A.toarray(), b), rtol=1e-10, atol=0)


def test_duplicate_entries_are_summed():
    rng = np.random.default_rng(3)
    A = grid_laplacian(5, 5, rng)
    # every entry stored twice with half its value, in reversed (unsorted) order within each column
    order = np.concatenate([np.arange(A.indptr[j + 1] - 1, A.indptr[j] - 1, -1) for j in range(A.shape[1])])
    D = sp.csc_matrix((np.repeat(0.5 * A.data[order], 2), np.repeat(A.indices[order], 2), 2 * A.indptr), shape=A.shape)
    assert D.nnz == 2 * A.nnz and not D.has_canonical_format
    chol = SparseCholesky(D)
    assert chol.factorize(D)
    b = rng.standard_normal(A.shape[0])
    assert np.allclose(chol.solve(b), np.linalg.solve(A.toarray(), b), rtol=1e-10, atol=0)


def test_refactorisation_with_new_values_and_shared_analysis():
    rng = np.random.default_rng(4)
    A = fem_like(8, rng)
    chol = SparseCholesky(A)
    assert chol.factorize(A)
    b = rng.standard_normal((A.shape[0], 2))
    A2 = A.copy()
    A2.data = A.data * rng.uniform(0.5, 2.0) + 0.1 * np.where(A.indices == np.repeat(np.arange(A.shape[1]),
                                                                                      np.diff(A.indptr)), 1.0, 0.0)
    other = SparseCholesky(A2, like=chol)  # analysis shared, own values
    assert other.factorize(A2)
    assert np.allclose(other.solve(b), np.linalg.solve(A2.toarray(), b), rtol=1e-9, atol=0)
    assert np.allclose(chol.solve(b), np.linalg.solve(A.toarray(), b), rtol=1e-9, atol=0)  # still A's factor
    assert chol.factorize(A2)  # in place, same pattern
    assert np.allclose(chol.solve(b), np.linalg.solve(A2.toarray(), b), rtol=1e-9, atol=0)


def test_not_positive_definite_is_reported():
    rng = np.random.default_rng(5)
    A = grid_laplacian(10, 10, rng)
    chol = SparseCholesky(A)
    lmin = np.linalg.eigvalsh(A.toarray())[0]
    indefinite = (A - 1.5 * lmin * sp.eye(100)).tocsc()
    assert not chol.factorize(indefinite) and not chol.ok
    with pytest.raises(ValueError, match="no successful factorisation"):
        chol.solve(np.ones(100))
    assert chol.factorize(A)  # recovers on the same pattern
    # singular: a Laplacian without supports (constant null vector), and one with a zero row
    for seed in range(5):
        free = grid_laplacian(12, 9, np.random.default_rng(seed), dirichlet=False)
        assert not SparseCholesky(free).factorize(free)
    Z = A.tolil()
    Z[7, :] = 0.0
    Z[:, 7] = 0.0
    Z = Z.tocsc()
    assert not SparseCholesky(Z).factorize(Z)
    bad = A.tolil()
    bad[4, 3] = bad[3, 4] = np.nan
    bad = bad.tocsc()
    assert not SparseCholesky(bad).factorize(bad)
    neg = sp.csc_matrix(np.array([[1.0, 2.0], [2.0, 1.0]]))
    assert not SparseCholesky(neg).factorize(neg)


def test_pattern_change_is_detected():
    rng = np.random.default_rng(6)
    A = grid_laplacian(6, 6, rng)
    chol = SparseCholesky(A)
    B = (A + sp.csc_matrix(([0.1, 0.1], ([0, 20], [20, 0])), shape=A.shape)).tocsc()
    with pytest.raises(ValueError, match="pattern"):
        chol.factorize(B)
    with pytest.raises(ValueError, match="pattern"):
        SparseCholesky(B, like=chol)
    with pytest.raises(ValueError, match="square"):
        SparseCholesky(sp.csc_matrix(np.ones((2, 3))))
    assert chol.factorize(A)
    with pytest.raises(ValueError, match="rows"):
        chol.solve(np.ones(5))


def test_fdm_factor_of_d():
    """equilibrium._factor_spd: Cholesky for q > 0 (analysis shared per FDMData), SuperLU with the
    right determinant sign for q of mixed sign."""
    rng = np.random.default_rng(7)
    nx = 6
    t = np.linspace(0.0, 1.0, nx + 1)
    X, Y = np.meshgrid(t, t, indexing="ij")
    xyz = np.c_[X.ravel(), Y.ravel(), np.zeros(X.size)]
    idx = np.arange(X.size).reshape(nx + 1, nx + 1)
    edges = np.r_[np.c_[idx[:-1].ravel(), idx[1:].ravel()], np.c_[idx[:, :-1].ravel(), idx[:, 1:].ravel()]]
    fixed = np.unique(np.r_[idx[0], idx[-1], idx[:, 0], idx[:, -1]])
    data = eq.FDMData.from_params(vertices=xyz, edges=edges, fixed=fixed, forcedensities=rng.uniform(1, 2, len(edges)))
    D1 = data.D
    f1 = eq._factor_spd(D1, data)
    assert isinstance(f1, SparseCholesky) and eq._det_sign(f1) == 1
    data.update_forcedensities(rng.uniform(1, 2, len(edges)))
    D2 = data.D
    f2 = eq._factor_spd(D2, data)
    b = rng.standard_normal((D1.shape[0], 3))
    assert np.allclose(f1.solve(b), np.linalg.solve(D1.toarray(), b), rtol=1e-10, atol=0)  # f1 unaffected by f2
    assert np.allclose(f2.solve(b), np.linalg.solve(D2.toarray(), b), rtol=1e-10, atol=0)
    q = rng.uniform(1, 2, len(edges))
    q[::3] *= -1.0
    data.update_forcedensities(q)
    D3 = data.D
    f3 = eq._factor_spd(D3, data)
    assert not isinstance(f3, SparseCholesky)
    assert eq._det_sign(f3) == np.sign(np.linalg.det(D3.toarray()))
    assert np.allclose(f3.solve(b), np.linalg.solve(D3.toarray(), b), rtol=1e-8, atol=0)
