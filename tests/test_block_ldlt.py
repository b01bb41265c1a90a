"""The block LDL^T of the C++ core (``_core.SparseBlockLDLT``), the fit's step system that uses it
and the stability certificate of the FDM tangent, each against dense linear algebra."""

import numpy as np
import pytest
import scipy.sparse as sp
from compas.datastructures import Mesh
from scipy.sparse.linalg import splu

from compas_pneuform._core import SparseBlockLDLT
from compas_pneuform.fdm.equilibrium import FDMData
from compas_pneuform.fit.kkt import StepSystem


def saddle(nx, rng, interleave=True):
    """A grid's saddle point matrix [[H, K^T], [K, -C]] with H = one rank-1 3x3 block per node
    (singular H, as the fit's H along its target planes), K a nonsymmetric 3x3-block stiffness and
    C >= 0 of rank one per edge; in per-node order (dx_i, lam_i) with complete 6x6 blocks."""
    idx = np.arange(nx * nx).reshape(nx, nx)
    e = np.r_[np.c_[idx[:-1].ravel(), idx[1:].ravel()], np.c_[idx[:, :-1].ravel(), idx[:, 1:].ravel()]]
    n = nx * nx
    blocks = {}

    def add(i, j, M):
        blocks[(i, j)] = blocks.get((i, j), np.zeros((6, 6))) + M

    for i in range(n):
        nrm = rng.standard_normal(3)
        nrm /= np.linalg.norm(nrm)
        M = np.zeros((6, 6))
        M[:3, :3] = np.outer(nrm, nrm)
        M[3:, :3] = M[:3, 3:].T  # zeros, for the pattern
        add(i, i, M)
    for a, b in e:
        q = rng.uniform(1e3, 1e5)
        S = q * np.eye(3) + rng.standard_normal((3, 3)) * 0.05 * q  # nonsymmetric tangent part
        d = rng.standard_normal(3) * 1e3
        dd = np.outer(d, d) * 1e4
        for i, j, sk, sc in ((a, a, 1, 1), (b, b, 1, 1), (a, b, -1, -1), (b, a, -1, -1)):
            M = np.zeros((6, 6))
            Kij = sk * (S if i == a else S.T)
            M[3:, :3] = Kij  # K at (lam_i, dx_j)
            M[3:, 3:] = -sc * dd
            add(i, j, M)
            Mt = np.zeros((6, 6))
            Mt[:3, 3:] = Kij.T  # K^T at (dx_j, lam_i)
            add(j, i, Mt)
    rows, cols, vals = [], [], []
    for (i, j), M in blocks.items():
        r, c = np.meshgrid(6 * i + np.arange(6), 6 * j + np.arange(6), indexing="ij")
        rows.append(r.ravel())
        cols.append(c.ravel())
        vals.append(M.ravel())
    A = sp.csc_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(6 * n, 6 * n))
    A.sum_duplicates()
    return A


def test_saddle_solves_match_dense():
    rng = np.random.default_rng(3)
    A = saddle(7, rng)
    dense = A.toarray()
    assert np.allclose(dense, dense.T)
    assert np.linalg.matrix_rank(dense[:3, :3]) == 1  # H's own pivots are singular
    f = SparseBlockLDLT(A)
    assert f.factorize(A) and f.ok and f.n == A.shape[0]
    B = rng.standard_normal((A.shape[0], 2))
    X = f.solve(B)
    ref = np.linalg.solve(dense, B)
    assert np.linalg.norm(X - ref) <= 1e-8 * np.linalg.norm(ref)
    x = f.solve(B[:, 0])
    assert x.shape == (A.shape[0],)
    assert np.allclose(x, X[:, 0], rtol=0, atol=1e-12 * np.abs(X).max())


def test_a_singular_pivot_block_is_reported():
    A = sp.csc_matrix(np.array([[1.0, 2.0], [2.0, 4.0]]))  # one supernode, singular
    f = SparseBlockLDLT(A)
    assert not f.factorize(A)
    with pytest.raises(ValueError, match="no successful factorisation"):
        f.solve(np.ones(2))


def test_shared_analysis_and_pattern_check():
    rng = np.random.default_rng(4)
    A = saddle(5, rng)
    f = SparseBlockLDLT(A)
    A2 = A.copy()
    on_diagonal = A2.indices == np.repeat(np.arange(A2.shape[0]), np.diff(A2.indptr))
    A2.data[on_diagonal] += rng.uniform(0.0, 1.0, int(on_diagonal.sum()))  # new values, the same pattern
    g = SparseBlockLDLT(A2, like=f)
    assert g.factorize(A2) and f.factorize(A)
    b = rng.standard_normal(A.shape[0])
    for M, h in ((A, f), (A2, g)):
        ref = np.linalg.solve(M.toarray(), b)
        assert np.linalg.norm(h.solve(b) - ref) <= 1e-8 * np.linalg.norm(ref)
    with pytest.raises(ValueError, match="pattern"):
        f.factorize(sp.eye(A.shape[0], format="csc"))
    with pytest.raises(ValueError, match="pattern"):
        SparseBlockLDLT(sp.eye(A.shape[0], format="csc"), like=f)


def pressurised_net(n=6, pressure=200.0, q=100.0):
    mesh = Mesh.from_meshgrid(dx=1.0, nx=n)
    key = {k: i for i, k in enumerate(mesh.vertices())}
    xyz = [mesh.vertex_coordinates(k) for k in mesh.vertices()]
    edges = [(key[u], key[v]) for u, v in mesh.edges()]
    fixed = [key[k] for k in mesh.vertices_on_boundary()]
    faces = [[key[k] for k in mesh.face_vertices(f)] for f in mesh.faces()]
    rng = np.random.default_rng(5)
    data = FDMData.from_params(vertices=xyz, edges=edges, fixed=fixed, forcedensities=q * rng.uniform(0.5, 2.0, len(edges)),
                               faces=faces)
    res, state = data.solve(pressure=pressure, area_load=50.0, return_state=True)
    assert res.converged
    return data, res, pressure


def test_step_system_matches_a_dense_solve():
    data, res, p = pressurised_net()
    nf = len(data.free)
    x = res.vertices
    K = data._tangent(x, p, 50.0)
    u, v = data.edges[:, 0], data.edges[:, 1]
    d = data.q[:, None] * (x[u] - x[v])
    rng = np.random.default_rng(6)
    nrm = rng.standard_normal((nf, 3))
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    H = sp.block_diag([np.outer(a, a) for a in nrm]).tocsr() + sp.eye(3 * nf) * 1e-9
    weights = (rng.uniform(size=len(u)) > 0.2).astype(float)
    mu = 1e-5
    # B: dR/ds_e = d_e at the free end u, -d_e at the free end v; the held edges' columns zeroed
    fu, fv = data.fidx[u], data.fidx[v]
    B = np.zeros((3 * nf, len(u)))
    for e in range(len(u)):
        if fu[e] >= 0:
            B[3 * fu[e]:3 * fu[e] + 3, e] += d[e] * weights[e]
        if fv[e] >= 0:
            B[3 * fv[e]:3 * fv[e] + 3, e] -= d[e] * weights[e]
    A = np.block([[H.toarray(), K.toarray().T], [K.toarray(), -(B @ B.T) / mu]])
    rhs = rng.standard_normal(6 * nf)
    ref = np.linalg.solve(A, rhs)
    sol = StepSystem(data).solve(H, K, d, weights, mu, rhs)
    assert sol is not None
    assert np.linalg.norm(sol - ref) <= 1e-8 * np.linalg.norm(ref)


def test_definite_part_certifies_only_stable_tangents():
    data, res, p = pressurised_net()
    K = data._tangent(res.vertices, p, 50.0)
    ev = np.linalg.eigvals(K.toarray())
    assert data._definite_part(K)
    assert ev.real.min() > 0  # what the certificate claims, by a dense eigensolve
    sym = 0.5 * (K.toarray() + K.toarray().T)
    Kneg = K.copy()
    Kneg.data = Kneg.data - 1.01 * np.linalg.eigvalsh(sym).max() * (K.indices == np.repeat(
        np.arange(K.shape[0]), np.diff(K.indptr)))  # K - s I with s above every eigenvalue of the symmetric part
    assert not data._definite_part(Kneg)


def test_superlu_in_symmetric_mode_is_what_the_step_system_replaces():
    """The reason for the block LDL^T: SuperLU taking H's diagonal pivots loses the solution of a
    saddle point system with a singular H, the block factor does not."""
    rng = np.random.default_rng(7)
    A = saddle(9, rng)
    b = rng.standard_normal(A.shape[0])
    ref = np.linalg.solve(A.toarray(), b)
    x = splu(A, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options={"SymmetricMode": True}).solve(b)
    f = SparseBlockLDLT(A)
    assert f.factorize(A)
    err_block = np.linalg.norm(f.solve(b) - ref) / np.linalg.norm(ref)
    err_superlu = np.linalg.norm(x - ref) / np.linalg.norm(ref) if np.isfinite(x).all() else np.inf
    assert err_block <= 1e-8
    assert err_superlu > 1e3 * err_block


def test_superlu_fallback_of_the_step_matches_a_dense_solve():
    from compas_pneuform.fit.methods import _step_lu

    rng = np.random.default_rng(8)
    n = 12
    H = sp.csr_matrix(np.diag(np.r_[np.ones(4), np.full(n - 4, 1e-9)]))
    K = sp.csr_matrix(np.eye(n) * 10.0 + rng.standard_normal((n, n)))
    B = sp.csr_matrix(rng.standard_normal((n, 5)))
    rhs = rng.standard_normal(2 * n)
    A = np.block([[H.toarray(), K.toarray().T], [K.toarray(), -(B @ B.T).toarray() / 1e-3]])
    sol = _step_lu(H, K, B, 1e-3, rhs)
    ref = np.linalg.solve(A, rhs)
    assert sol is not None and np.linalg.norm(sol - ref) <= 1e-8 * np.linalg.norm(ref)
