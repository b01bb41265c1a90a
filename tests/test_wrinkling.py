"""Tension-field (wrinkling) membrane: the relaxed St. Venant-Kirchhoff law against closed-form
patch tests, its exact tangent and parameter sensitivities against central finite differences,
Newton's convergence with wrinkled regions, and unchanged taut results (Hencky disc, sphere)."""

import numpy as np
import pytest

from compas_pneuform.errors import InputError
from compas_pneuform.fem.membrane import MembraneModel, simulate_membrane
from test_membrane_meshes import disc, sphere_octant

E, NU, H = 1e6, 0.3, 1e-3
C = E / (1 - NU**2)


def rotation(axis, angle):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


# a generic rest triangle (no edge along the principal axes below), in the plane z = 0
X2 = np.array([[0.13, -0.07], [1.21, 0.31], [0.42, 1.17]])


def one_triangle(F2, rest_tilt=None, current_rotation=None):
    """Rest triangle and its image under the in-plane deformation gradient F2 (2x2); the rest
    plane and the current configuration may be rotated rigidly in 3D (frame-free check)."""
    X = np.c_[X2, np.zeros(3)]
    x = np.c_[X2 @ np.asarray(F2, float).T, np.zeros(3)]
    if rest_tilt is not None:
        X = X @ rest_tilt.T
    if current_rotation is not None:
        x = x @ current_rotation.T
    model = MembraneModel(rest_vertices=X, triangles=[[0, 1, 2]], fixed=[], E=E, nu=NU, wrinkling=True)
    return model, X, x


def pk2(model, X, x):
    """Cartesian PK2 stress (2x2, rest in-plane basis of X2) recovered from the element's nodal
    forces f_i = h A0 sum_l S^il e_l (i = 1, 2; e_l the current edges)."""
    r = model.gradient(x, thickness=H).reshape(-1, 3)
    e = np.stack([x[1] - x[0], x[2] - x[0]], axis=1)  # 3x2
    A0 = 0.5 * np.linalg.norm(np.cross(X[1] - X[0], X[2] - X[0]))
    s1 = np.linalg.lstsq(e, r[1] / (H * A0), rcond=None)[0]
    s2 = np.linalg.lstsq(e, r[2] / (H * A0), rcond=None)[0]
    S_edge = np.array([[s1[0], s1[1]], [s2[0], s2[1]]])
    Eb = np.stack([X2[1] - X2[0], X2[2] - X2[0]], axis=1)  # rest edges, 2x2
    return Eb @ S_edge @ Eb.T


def stretch(l1, l2, theta):
    """U = Q diag(l1, l2) Q^T, principal axes at angle theta to the x axis."""
    Q = np.array([[np.cos(theta), -np.sin(theta)], [np.sin(theta), np.cos(theta)]])
    return Q @ np.diag([l1, l2]) @ Q.T, Q


# -- patch tests, exact to round-off ------------------------------------------------------------


@pytest.mark.parametrize("l2", [0.6, 0.9, 0.98, 0.984])
@pytest.mark.parametrize("theta", [0.0, 0.37])
def test_uniaxial_stretch_with_lateral_compression_carries_no_lateral_stress(l2, theta):
    l1 = 1.05
    E1 = (l1**2 - 1) / 2
    assert (l2**2 - 1) / 2 <= -NU * E1  # wrinkled by the mixed criterion
    U, Q = stretch(l1, l2, theta)
    R = rotation([0.3, -0.5, 0.8], 0.9)  # the current configuration is rotated rigidly in 3D
    model, X, x = one_triangle(U, current_rotation=R)
    S = Q.T @ pk2(model, X, x) @ Q  # in the principal frame
    scale = E * E1
    assert abs(S[1, 1]) < 1e-13 * scale and abs(S[0, 1]) < 1e-13 * scale
    assert S[0, 0] == pytest.approx(E * E1, rel=1e-13)
    # first Piola-Kirchhoff P = F S: force per reference width along n1, whatever l2
    force = H * l1 * S[0, 0]
    assert force == pytest.approx(H * l1 * E * (l1**2 - 1) / 2, rel=1e-13)
    info = model.tension_state(x)
    assert info["state"].tolist() == [1] and info["wrinkled_area_ratio"] == 1.0
    n1 = R @ np.r_[Q[:, 0], 0.0]
    assert abs(abs(info["wrinkle_direction"][0] @ n1) - 1) < 1e-14
    # principal Cauchy-type stress (1/J) F S F^T: (l1^2 S11 / (l1 l2), 0)
    s = model._core.principal_stress(x)[0]
    assert s[0] == pytest.approx(l1 * E * E1 / l2, rel=1e-13) and s[1] == 0.0


@pytest.mark.parametrize("l1, l2", [(0.95, 0.99), (0.8, 0.8), (0.9999, 0.9), (0.999, 0.3)])
def test_biaxial_slack_carries_no_stress(l1, l2):
    U, _ = stretch(l1, l2, 0.6)
    model, X, x = one_triangle(U, rest_tilt=rotation([1, 2, 3], 0.4))
    assert model.tension_state(x)["state"].tolist() == [2]
    assert np.all(model.gradient(x, thickness=H) == 0.0)
    assert model.energy(x, thickness=H) == 0.0
    assert np.all(model._core.principal_stress(x) == 0.0)
    assert model.hessian(x, thickness=H).nnz == 0 or np.all(model.hessian(x, thickness=H).data == 0.0)


@pytest.mark.parametrize("gamma", [0.05, 0.3, 0.8, 1.2, 1.27])
def test_simple_shear_is_wrinkled_below_the_critical_shear(gamma):
    crit = (1 - NU) / np.sqrt(NU)
    assert gamma < crit
    F = np.array([[1.0, gamma], [0.0, 1.0]])
    model, X, x = one_triangle(F)
    E1 = gamma / 4 * (gamma + np.sqrt(gamma**2 + 4))
    Eg = (F.T @ F - np.eye(2)) / 2
    w, V = np.linalg.eigh(Eg)
    assert w[1] == pytest.approx(E1, rel=1e-14)
    n1 = V[:, 1]
    assert abs(n1[0]) > 0.1 and abs(n1[1]) > 0.1  # principal axes off the mesh axes
    S = pk2(model, X, x)
    expected = E * E1 * np.outer(n1, n1)
    assert np.abs(S - expected).max() < 1e-13 * E * E1
    assert model.tension_state(x)["state"].tolist() == [1]


@pytest.mark.parametrize("gamma", [1.29, 1.6])
def test_simple_shear_is_taut_above_the_critical_shear(gamma):
    F = np.array([[1.0, gamma], [0.0, 1.0]])
    model, X, x = one_triangle(F)
    Eg = (F.T @ F - np.eye(2)) / 2
    svk = C * ((1 - NU) * Eg + NU * np.trace(Eg) * np.eye(2))
    assert np.abs(pk2(model, X, x) - svk).max() < 1e-13 * np.abs(svk).max()
    assert model.tension_state(x)["state"].tolist() == [0]


def test_state_boundaries_of_the_mixed_criterion():
    l1 = 1.04
    E1 = (l1**2 - 1) / 2
    for E2, state in ((-NU * E1 * (1 - 1e-9), 0), (-NU * E1 * (1 + 1e-9), 1)):
        model, X, x = one_triangle(stretch(l1, np.sqrt(1 + 2 * E2), 0.2)[0])
        assert model.tension_state(x)["state"].tolist() == [state]
    for E1, state in ((1e-9, 1), (-1e-9, 2)):
        model, X, x = one_triangle(stretch(np.sqrt(1 + 2 * E1), 0.97, 0.2)[0])
        assert model.tension_state(x)["state"].tolist() == [state]


def grid(n, a=1.0):
    s = np.linspace(-a / 2, a / 2, n + 1)
    Xg, Yg = np.meshgrid(s, s, indexing="ij")
    V = np.c_[Xg.ravel(), Yg.ravel(), np.zeros(Xg.size)]
    T = []
    for i in range(n):
        for j in range(n):
            p, q, r, t = i * (n + 1) + j, (i + 1) * (n + 1) + j, (i + 1) * (n + 1) + j + 1, i * (n + 1) + j + 1
            T += [[p, q, r], [p, r, t]] if (i + j) % 2 == 0 else [[p, q, t], [q, r, t]]
    return V, np.array(T)


def test_flat_square_pulled_in_x_and_pushed_in_y():
    # 1 m square, E = 1 MPa, nu = 0.3, 1 mm: 5 % pull in x, the y edges pushed in by 2 %.
    V, T = grid(12)
    rim = np.where((np.abs(V[:, 0]) > 0.4999) | (np.abs(V[:, 1]) > 0.4999))[0]
    target = V[rim] * [1.05, 0.98, 1.0]
    l1, l2 = 1.05, 0.98
    E1, E2 = (l1**2 - 1) / 2, (l2**2 - 1) / 2
    right = np.where(V[:, 0] > 0.4999)[0]
    svk = simulate_membrane(rest_vertices=V, triangles=T, fixed=rim, E=E, nu=NU, thickness=H, fixed_positions=target)
    # SVK plane stress: sigma_y = (l2 / l1) c (E2 + nu E1) = -4.5 kPa
    sigma_y = l2 / l1 * C * (E2 + NU * E1)
    assert sigma_y == pytest.approx(-4538.46, abs=0.01)
    assert np.allclose(svk.stress[:, 1], sigma_y, rtol=1e-8)
    res = simulate_membrane(
        rest_vertices=V, triangles=T, fixed=rim, E=E, nu=NU, thickness=H, fixed_positions=target, wrinkling=True
    )
    assert res.converged
    assert np.all(res.stress[:, 1] == 0.0)
    assert np.all(res.info["state"] == 1) and res.info["wrinkled_area_ratio"] == 1.0 and res.info["slack_area_ratio"] == 0.0
    assert np.allclose(np.abs(res.info["wrinkle_direction"][:, 0]), 1.0, rtol=0, atol=1e-12)
    # the force on the pulled edge (1 m reference width): h l1 Y (l1^2 - 1) / 2
    assert res.reactions[right, 0].sum() == pytest.approx(H * l1 * E * (l1**2 - 1) / 2, rel=1e-9)


# -- exact tangent and sensitivities -------------------------------------------------------------


def fd_hessian(model, x, step, **loads):
    n = x.size
    Hm = np.zeros((n, n))
    for j in range(n):
        xp, xm = x.copy().ravel(), x.copy().ravel()
        xp[j] += step
        xm[j] -= step
        Hm[:, j] = (model.gradient(xp, **loads) - model.gradient(xm, **loads)) / (2 * step)
    return Hm


# (E1, E2): inside each state, and on both sides of the state boundaries (taut | wrinkled at
# E2 = -nu E1, wrinkled | slack at E1 = 0), each at 1e-4 relative strain from the boundary
STATES = {
    "taut": (0.05, 0.01, 0),
    "wrinkled": (0.05, -0.03, 1),
    "slack": (-0.01, -0.03, 2),
    "taut near wrinkled": (0.05, -NU * 0.05 * (1 - 1e-4), 0),
    "wrinkled near taut": (0.05, -NU * 0.05 * (1 + 1e-4), 1),
    "wrinkled near slack": (1e-5, -0.02, 1),
    "slack near wrinkled": (-1e-5, -0.02, 2),
}


@pytest.mark.parametrize("name", list(STATES))
def test_tangent_against_central_differences(name):
    E1, E2, state = STATES[name]
    U, _ = stretch(np.sqrt(1 + 2 * E1), np.sqrt(1 + 2 * E2), 0.41)
    R = rotation([0.2, 1.0, -0.4], 0.7)
    model, X, x = one_triangle(U, rest_tilt=rotation([1, -1, 2], 0.3), current_rotation=R)
    assert model.tension_state(x)["state"].tolist() == [state]
    K = model.hessian(x, thickness=H).toarray()
    Kfd = fd_hessian(model, x, 1e-8, thickness=H)
    scale = E * H  # N/m, the in-plane stiffness scale of the unit triangle
    assert np.abs(K - Kfd).max() < 1e-6 * scale, np.abs(K - Kfd).max() / scale
    assert np.abs(K - K.T).max() < 1e-12 * scale
    # the gradient is the derivative of the energy
    g = model.gradient(x, thickness=H)
    gfd = np.zeros(9)
    for j in range(9):
        xp, xm = x.ravel().copy(), x.ravel().copy()
        xp[j] += 1e-7
        xm[j] -= 1e-7
        gfd[j] = (model.energy(xp.reshape(-1, 3), thickness=H) - model.energy(xm.reshape(-1, 3), thickness=H)) / 2e-7
    assert np.abs(g - gfd).max() < 1e-7 * max(np.abs(g).max(), E * H * 1e-5)


def test_wrinkled_tangent_is_not_the_svk_tangent():
    # the finite-difference check above can fail: the SVK tangent at a wrinkled state is far off
    E1, E2, _ = STATES["wrinkled"]
    U, _ = stretch(np.sqrt(1 + 2 * E1), np.sqrt(1 + 2 * E2), 0.41)
    model, X, x = one_triangle(U)
    plain = MembraneModel(rest_vertices=X, triangles=[[0, 1, 2]], fixed=[], E=E, nu=NU)
    K = model.hessian(x, thickness=H).toarray()
    assert np.abs(K - plain.hessian(x, thickness=H).toarray()).max() > 0.1 * E * H


def mixed_state():
    """A small inflated, sheared square: taut, wrinkled and slack faces in one state x."""
    V, T = grid(5)
    rng = np.random.default_rng(3)
    x = V.copy()
    x[:, 0] += 0.12 * V[:, 1] + 0.04 * V[:, 0]
    x[:, 1] *= 1.0 - 0.15 * (V[:, 0] + 0.5)
    x[:, 2] = 0.05 * np.cos(np.pi * V[:, 0]) * np.cos(np.pi * V[:, 1])
    x += 0.004 * rng.standard_normal(x.shape)
    return V, T, x


def test_mixed_state_has_all_three_states():
    V, T, x = mixed_state()
    model = MembraneModel(rest_vertices=V, triangles=T, fixed=[0], E=E, nu=NU, wrinkling=True)
    info = model.tension_state(x)
    assert set(info["state"].tolist()) == {0, 1, 2}
    area = model.rest_areas()
    assert info["wrinkled_area_ratio"] == pytest.approx(area[info["state"] == 1].sum() / area.sum(), rel=1e-14)
    assert info["slack_area_ratio"] == pytest.approx(area[info["state"] == 2].sum() / area.sum(), rel=1e-14)
    d = info["wrinkle_direction"]
    assert np.allclose(np.linalg.norm(d[info["state"] == 1], axis=1), 1.0)
    assert np.all(d[info["state"] != 1] == 0.0)


def test_sensitivities_against_central_differences_with_wrinkling():
    V, T, x = mixed_state()
    rng = np.random.default_rng(5)
    t = H * (1 + 0.3 * rng.random(len(T)))
    loads = dict(thickness=t, pressure=40.0, membrane_density=900.0)
    model = MembraneModel(rest_vertices=V, triangles=T, fixed=[0], E=E, nu=NU, wrinkling=True)
    states = model.tension_state(x)["state"]
    assert set(states.tolist()) == {0, 1, 2}
    s = model.sensitivities(x, **loads)
    # thickness (the residual is linear in it)
    dt = 1e-3 * H
    for e in range(len(T)):
        tp, tm = t.copy(), t.copy()
        tp[e] += dt
        tm[e] -= dt
        fd = (model.gradient(x, **{**loads, "thickness": tp}) - model.gradient(x, **{**loads, "thickness": tm})) / (2 * dt)
        assert np.abs(s["thickness"][:, e].toarray().ravel() - fd).max() <= 1e-7 * np.abs(fd).max() + 1e-9
    # pressure
    dp = 1e-2
    fd = (model.gradient(x, **{**loads, "pressure": 40.0 + dp}) - model.gradient(x, **{**loads, "pressure": 40.0 - dp})) / (2 * dp)
    assert np.abs(s["pressure"] - fd).max() < 1e-8 * np.abs(fd).max()
    # rest vertices (forward-mode derivatives of the relaxed law)
    dX = s["rest_vertices"].toarray()
    h = 1e-7
    worst = 0.0
    for j in range(V.size):
        Vp, Vm = V.ravel().copy(), V.ravel().copy()
        Vp[j] += h
        Vm[j] -= h
        model.set_rest_vertices(Vp.reshape(-1, 3))
        assert np.array_equal(model.tension_state(x)["state"], states)  # no face changes state
        rp = model.gradient(x, **loads)
        model.set_rest_vertices(Vm.reshape(-1, 3))
        rm = model.gradient(x, **loads)
        worst = max(worst, np.abs(dX[:, j] - (rp - rm) / (2 * h)).max())
    model.set_rest_vertices(V)
    assert worst < 1e-6 * np.abs(dX).max(), worst / np.abs(dX).max()
    # rest scale r about the origin, at r = 1
    r = 1e-7
    model.set_rest_vertices(V * (1 + r))
    rp = model.gradient(x, **loads)
    model.set_rest_vertices(V * (1 - r))
    rm = model.gradient(x, **loads)
    model.set_rest_vertices(V)
    assert np.abs(s["rest_scale"] - (rp - rm) / (2 * r)).max() < 1e-6 * np.abs(s["rest_scale"]).max()


def test_residual_floor_bounds_the_rounding_with_wrinkling():
    V, T, x = mixed_state()
    model = MembraneModel(rest_vertices=V, triangles=T, fixed=[0], E=E, nu=NU, wrinkling=True)
    loads = model._loads(H)
    floor = model._core.residual_floor(x, loads)
    assert np.all(floor > 0) and np.all(np.isfinite(floor))
    # shifting the whole state rigidly changes the rounding, not the residual: the change stays
    # within twice the floor
    r0 = model.gradient(x, thickness=H)
    r1 = model.gradient(x + np.array([1e-3, -2e-3, 5e-4]), thickness=H)
    assert np.all(np.abs(r1 - r0) <= 2 * floor)


# -- Newton with wrinkled regions ----------------------------------------------------------------


def test_newton_converges_quadratically_with_a_wrinkled_region():
    # square pulled 5 % in x, pushed in 2 % in y and inflated: a taut centre, wrinkled bands
    V, T = grid(16)
    rim = np.where((np.abs(V[:, 0]) > 0.4999) | (np.abs(V[:, 1]) > 0.4999))[0]
    res = simulate_membrane(
        rest_vertices=V,
        triangles=T,
        fixed=rim,
        E=E,
        nu=NU,
        thickness=H,
        pressure=20.0,
        fixed_positions=V[rim] * [1.05, 0.98, 1.0],
        wrinkling=True,
    )
    assert res.converged and res.info["criterion"] == "tolerance"
    assert 0.1 < res.info["wrinkled_area_ratio"] < 0.9
    e = np.array(res.residual_history)
    k = int(np.argmax(e < 1e-3 * e[0]))  # the final, Newton phase
    order = [np.log(e[i + 2] / e[i + 1]) / np.log(e[i + 1] / e[i]) for i in range(k - 1, len(e) - 2)]
    assert max(order) > 1.8, e
    assert res.iterations <= 15
    # equilibrium at the free dofs of the exact relaxed residual; no compression anywhere
    model = MembraneModel(rest_vertices=V, triangles=T, fixed=rim, E=E, nu=NU, wrinkling=True)
    r = model.gradient(res.vertices, thickness=H, pressure=20.0).reshape(-1, 3)
    free = np.ones(len(V), bool)
    free[rim] = False
    assert np.abs(r[free]).max() <= 1e-10 * np.abs(res.reactions).max()
    assert res.stress[:, 1].min() >= 0.0


def test_a_regularised_step_far_longer_than_the_model_skips_decades_of_mu():
    # From the flat start the wrinkled square has no out-of-plane stiffness: at mu = 1e-4 the
    # regularised step is 10-100x longer than the model (|d| ~ 1/mu), so the solver goes on at
    # mu = 1e-2 without factorising at 1e-3, whose step would still be too long (a factorisation
    # that fails, not positive definite, is recorded as -mu - 1).
    V, T = grid(20)
    rim = np.where((np.abs(V[:, 0]) > 0.4999) | (np.abs(V[:, 1]) > 0.4999))[0]
    kw = dict(rest_vertices=V, triangles=T, fixed=rim, E=E, nu=NU, thickness=H, pressure=20.0, wrinkling=True)
    res = simulate_membrane(fixed_positions=V[rim] * [1.05, 0.98, 1.0], **kw)
    assert res.converged
    mu = res.info["mu_history"]
    assert mu[0] < 0 and mu[1:3] == pytest.approx([1e-4, 1e-2], rel=1e-12)
    assert res.info["factorizations"] == res.iterations + 2
    # its plain SVK twin (y edges held): the regularised factors are not positive definite below
    # 1e-2 (compression), so it climbs the decades one by one
    held = simulate_membrane(fixed_positions=V[rim] * [1.05, 1.0, 1.0], **dict(kw, wrinkling=False))
    assert held.converged and held.info["mu_history"][:4] == pytest.approx([-1.0, -1.0001, -1.001, 1e-2], rel=1e-12)


def test_fully_slack_membrane_stays_at_rest():
    # the boundary pushed in on all sides: everything slack, the solver must not fail
    V, T = grid(6)
    rim = np.where((np.abs(V[:, 0]) > 0.4999) | (np.abs(V[:, 1]) > 0.4999))[0]
    res = simulate_membrane(
        rest_vertices=V, triangles=T, fixed=rim, E=E, nu=NU, thickness=H, fixed_positions=V[rim] * 0.97, wrinkling=True
    )
    assert res.converged
    # no face taut; what is left of stress is round-off (faces at the wrinkled | slack boundary)
    assert np.all(res.info["state"] != 0)
    assert res.info["wrinkled_area_ratio"] + res.info["slack_area_ratio"] == pytest.approx(1.0, abs=1e-14)
    assert res.info["slack_area_ratio"] > 0.5
    assert np.abs(res.stress).max() < 1e-12 * E and np.abs(res.reactions).max() < 1e-12 * E * H


def test_slack_start_inflates_to_a_taut_centre_and_radial_wrinkles():
    # a disc whose rim is drawn in by 1 %: slack at the start; inflated, its centre is taut and
    # an outer ring wrinkles with radial tension (the hoop direction carries no compression)
    V, T, rim = disc(1.0, 16)
    x0 = V * [0.99, 0.99, 1.0]
    model = MembraneModel(rest_vertices=V, triangles=T, fixed=rim, E=E, nu=NU, wrinkling=True)
    assert np.all(model.tension_state(x0)["state"] == 2)
    res = model.solve(thickness=H, pressure=1.0, x0=x0, fixed_positions=x0[rim])
    assert res.converged and res.info["criterion"] == "tolerance"
    r = model.gradient(res.vertices, thickness=H, pressure=1.0).reshape(-1, 3)
    free = np.ones(len(V), bool)
    free[rim] = False
    assert np.abs(r[free]).max() <= 1e-10 * np.abs(res.reactions).max()
    assert res.stress[:, 1].min() >= 0.0
    state, d = res.info["state"], res.info["wrinkle_direction"]
    c = res.vertices[T].mean(axis=1)
    radius = np.hypot(c[:, 0], c[:, 1])
    assert np.all(state[radius < 0.5] == 0) and 0.2 < res.info["wrinkled_area_ratio"] < 0.9
    wr = state == 1
    radial = np.abs(np.sum(d[wr, :2] * c[wr, :2], axis=1)) / (np.linalg.norm(d[wr, :2], axis=1) * radius[wr])
    assert radial.min() > 0.99


def test_adjoint_with_wrinkled_faces_solves_the_regularised_tangent():
    V, T = grid(8)
    rim = np.where((np.abs(V[:, 0]) > 0.4999) | (np.abs(V[:, 1]) > 0.4999))[0]
    model = MembraneModel(rest_vertices=V, triangles=T, fixed=rim, E=E, nu=NU, wrinkling=True)
    res = model.solve(thickness=H, pressure=20.0, fixed_positions=V[rim] * [1.05, 0.98, 1.0])
    assert res.info["wrinkled_area_ratio"] > 0
    rng = np.random.default_rng(1)
    free = ~model.fixed_mask.ravel()
    b = np.where(free, rng.standard_normal(3 * len(V)), 0.0)
    lam = model.adjoint(b).ravel()
    K = model.hessian(res.vertices, thickness=H, pressure=20.0).toarray()[np.ix_(free, free)]
    # K^T lam = b up to the regularisation 1e-8 E R (R ~ h A0 / l^2 per face, ~ h here)
    resid = K.T @ lam[free] - b[free]
    assert np.abs(resid).max() < 1e-6 * np.abs(b).max()


# -- taut results do not change -------------------------------------------------------------------


@pytest.mark.parametrize("rings", [8, 16])
def test_hencky_disc_is_taut_and_unchanged(rings):
    V, T, rim = disc(1.0, rings)
    p = 1e-3 * E * H
    plain = simulate_membrane(rest_vertices=V, triangles=T, fixed=rim, E=E, nu=NU, thickness=H, pressure=p)
    relaxed = simulate_membrane(rest_vertices=V, triangles=T, fixed=rim, E=E, nu=NU, thickness=H, pressure=p, wrinkling=True)
    assert relaxed.converged and np.all(relaxed.info["state"] == 0)
    assert relaxed.info["wrinkled_area_ratio"] == 0.0 and relaxed.info["slack_area_ratio"] == 0.0
    assert np.abs(relaxed.vertices - plain.vertices).max() < 1e-10
    assert np.abs(relaxed.stress - plain.stress).max() < 1e-9 * plain.stress.max()
    # Hencky's series solution, w0 = K a (p a / (E h))^(1/3), K = 0.6534 at nu = 0.3
    if rings == 16:
        assert abs(relaxed.vertices[0, 2] / (0.6534 * 1e-1) - 1) < 0.02


@pytest.mark.parametrize("pressure_model", ["volume", "follower"])
def test_pressurised_sphere_is_taut_and_unchanged(pressure_model):
    lam = 1.2
    p = E * H * (lam - 1 / lam) / (1 - NU)
    V, T = sphere_octant(1.0, 16)
    out = []
    for wrinkling in (False, True):
        model = MembraneModel(
            rest_vertices=V,
            triangles=T,
            fixed=[],
            E=E,
            nu=NU,
            fixed_dofs=np.abs(V) < 1e-12,
            pressure_model=pressure_model,
            wrinkling=wrinkling,
        )
        out.append(model.solve(thickness=H, pressure=p))
    plain, relaxed = out
    assert relaxed.converged and np.all(relaxed.info["state"] == 0)
    assert np.abs(relaxed.vertices - plain.vertices).max() < 1e-10
    assert np.allclose(relaxed.membrane_forces, p * lam / 2, rtol=0.02)


def test_wrinkling_flag_is_checked():
    V, T, rim = disc(1.0, 4)
    with pytest.raises(InputError, match="wrinkling"):
        MembraneModel(rest_vertices=V, triangles=T, fixed=rim, E=E, nu=NU, wrinkling="yes")
    plain = MembraneModel(rest_vertices=V, triangles=T, fixed=rim, E=E, nu=NU)
    assert plain.wrinkling is False and plain._core.wrinkling is False
    res = plain.solve(thickness=H, pressure=1.0)
    assert "state" not in res.info


def test_local_correction_of_the_front_reaches_the_same_equilibrium_in_fewer_factorisations():
    # the wrinkling square: with the local correction of the tension-field front (patch.cpp) the
    # solve must end at the equilibrium of the exact relaxed residual (recomputed here from
    # scratch, so an error in the correction's incremental update of the residual would show),
    # at the state the plain Newton iteration finds, with fewer factorisations
    V, T = grid(40)
    rim = np.where((np.abs(V[:, 0]) > 0.4999) | (np.abs(V[:, 1]) > 0.4999))[0]
    model = MembraneModel(rest_vertices=V, triangles=T, fixed=rim, E=E, nu=NU, wrinkling=True)
    kw = dict(thickness=H, pressure=20.0, fixed_positions=V[rim] * [1.05, 0.98, 1.0])
    on = model.solve(**kw)
    off = model.solve(local=False, **kw)
    assert on.converged and off.converged and on.info["criterion"] == "tolerance"
    assert on.info["local_steps"] > 0 and off.info["local_steps"] == 0
    assert on.info["factorizations"] < off.info["factorizations"]
    r = model.gradient(on.vertices, thickness=H, pressure=20.0).reshape(-1, 3)
    free = np.ones(len(V), bool)
    free[rim] = False
    assert np.abs(r[free]).max() <= 1e-10 * np.abs(on.reactions).max()
    assert np.abs(on.vertices - off.vertices).max() <= 1e-9
    assert np.array_equal(model.tension_state(on.vertices)["state"], model.tension_state(off.vertices)["state"])
