"""Linearization (48), controllability, observability and LQR design."""

import math

import numpy as np
import pytest
import scipy.linalg

from glider_dynamics import (
    IX, PAPER_Q, PAPER_R, PAPER_STATE_NAMES, DimensionError, GlideController, GliderModel,
    GliderModel1DOF, Vehicle, c2d, ctrb_rank, design_integral_lqr, design_lqr, dlqr,
    integral_output_matrix, integral_outputs, linearize, linearize_1dof, linearize_full, lqr,
    obsv_rank, output_matrix, paper_glides, paper_state, rogue, steady_glide)
from glider_dynamics.linearization import PAPER_STATE_NAMES_1DOF, pbh_uncontrollable_modes

from test_dynamics_model import assert_close_relative, numerical_jacobian
from test_dynamics_vehicle import TEST_VEHICLE

GLIDES = (-30, -45, 30, 45)


def paper_rhs(vehicle, eq):
    """The nonlinear model in the paper's coordinates (z', theta, ..., mb), u = (u1, u3, u4)."""
    model = GliderModel(vehicle)
    c, s = math.cos(eq.xi), math.sin(eq.xi)

    def f(x, u):
        full = np.zeros(11)
        full[2:] = x[1:]
        full[IX['x']], full[IX['z']] = s * x[0], c * x[0]      # a point at distance z'
        d = model.derivatives(full, u)
        return np.concatenate([[s * d[IX['x']] + c * d[IX['z']]], d[2:]])
    return f


@pytest.mark.parametrize('glide', GLIDES)
def test_linearization_matches_numerical_differentiation(glide):
    v = rogue()
    eq = paper_glides(v)[glide]
    A, B = linearize(v, eq)
    f = paper_rhs(v, eq)
    x_d = paper_state(eq.state(), eq.xi)
    assert_close_relative(A, numerical_jacobian(lambda x: f(x, np.zeros(3)), x_d))
    assert_close_relative(B, numerical_jacobian(lambda u: f(x_d, u), np.zeros(3)))


def test_linearization_agrees_with_printed_formulas_except_b_signs():
    """The a_ij the paper writes out, evaluated independently; and the sign slip of (50)."""
    v = rogue()
    eq = paper_glides(v)[-30]
    A, B = linearize(v, eq)
    i = {n: k for k, n in enumerate(PAPER_STATE_NAMES)}
    m1, m3 = eq.mb + v.m_h + v.m_f1, eq.mb + v.m_h + v.m_f3
    gamma = eq.rp3 * math.cos(eq.theta) - eq.rp1 * math.sin(eq.theta)
    assert A[i['omega2'], i['theta']] == pytest.approx(-v.m_bar * v.g * gamma / v.J2)   # a32
    assert A[i['v1'], i['theta']] == pytest.approx(-eq.m0 / m1 * v.g * math.cos(eq.theta))
    assert A[i['v1'], i['omega2']] == pytest.approx(-(m3 + v.m_bar) / m1 * eq.v3)       # a43
    assert A[i['v3'], i['omega2']] == pytest.approx((m1 + v.m_bar) / m3 * eq.v1)        # a53
    assert A[i['v1'], i['mb']] == pytest.approx(-v.g * math.sin(eq.theta) / m1)         # a410
    assert A[i['v3'], i['mb']] == pytest.approx(v.g * math.cos(eq.theta) / m3)          # a510
    assert A[i['zp'], i['theta']] == pytest.approx(-eq.speed)
    assert A[i['zp'], i['v1']] == pytest.approx(-math.sin(eq.alpha))
    assert A[i['zp'], i['v3']] == pytest.approx(math.cos(eq.alpha))
    assert A[i['omega2'], i['rp1']] == pytest.approx(-v.m_bar * v.g * math.cos(eq.theta) / v.J2)
    # (50) prints +1/m1 and +1/m3; (23)-(24) have -u1/m1 and -u3/m3.
    assert B[i['v1'], 0] == pytest.approx(-1 / m1)
    assert B[i['v3'], 1] == pytest.approx(-1 / m3)
    assert B[i['omega2'], 0] == pytest.approx(-eq.rp3 / v.J2)
    assert B[i['omega2'], 1] == pytest.approx(eq.rp1 / v.J2)


@pytest.mark.parametrize('glide', GLIDES)
def test_controllable_at_the_four_glides(glide):
    v = rogue()
    eq = paper_glides(v)[glide]
    A, B = linearize(v, eq)
    assert ctrb_rank(A, B) == 10
    assert pbh_uncontrollable_modes(A, B) == []
    # The 1-DOF moving mass (r_p3 fixed): its linear state has 8 entries, all controllable.
    A1, B1 = linearize_1dof(v, eq)
    assert A1.shape == (8, 8) and B1.shape == (8, 2)
    assert ctrb_rank(A1, B1) == 8
    assert pbh_uncontrollable_modes(A1, B1) == []


def test_rank_detects_an_uncontrollable_input_set():
    """ctrb_rank is no constant: the ballast pump alone cannot control the glider."""
    A, B = linearize(rogue(), paper_glides(rogue())[-30])
    assert ctrb_rank(A, B[:, 2:]) < 10
    assert pbh_uncontrollable_modes(A, B[:, 2:])      # PBH agrees that modes are lost


def test_one_dof_linearization_matches_numerical():
    v = rogue()
    eq = paper_glides(v)[-45]
    A1, B1 = linearize_1dof(v, eq)
    model = GliderModel1DOF(v, eq.rp3)
    c, s = math.cos(eq.xi), math.sin(eq.xi)
    names = ('x', 'z', 'theta', 'omega2', 'v1', 'v3', 'rp1', 'pp1', 'mb')

    def f(x, u):
        red = np.zeros(9)
        red[2:] = x[1:]
        red[0], red[1] = s * x[0], c * x[0]
        d = model.derivatives(red, u)
        return np.concatenate([[s * d[0] + c * d[1]], d[2:]])
    x_d = np.concatenate([[0.0], model.reduce(eq.state())[2:]])
    assert list(PAPER_STATE_NAMES_1DOF[1:]) == list(names[2:])
    assert_close_relative(A1, numerical_jacobian(lambda x: f(x, np.zeros(2)), x_d))
    assert_close_relative(B1, numerical_jacobian(lambda u: f(x_d, u), np.zeros(2)))


@pytest.mark.parametrize('glide', GLIDES)
def test_observability_of_the_nine_state_model(glide):
    v = rogue()
    A, _ = linearize(v, paper_glides(v)[glide])
    nine = PAPER_STATE_NAMES[1:]
    assert obsv_rank(A[1:, 1:], output_matrix(('rp1', 'rp3', 'mb'), nine)) == 9
    assert obsv_rank(A[1:, 1:], output_matrix(('theta', 'rp1', 'mb'), nine)) == 9
    assert obsv_rank(A[1:, 1:], output_matrix(('theta', 'rp3', 'mb'), nine)) == 9
    # The rank really can drop: the ballast alone does not see the moving mass.
    assert obsv_rank(A[1:, 1:], output_matrix(('mb',), nine)) < 9


@pytest.mark.parametrize('glide', GLIDES)
def test_x_is_not_observable_from_those_plus_depth(glide):
    v = rogue()
    A, _ = linearize_full(v, paper_glides(v)[glide])
    names = ('x', 'z', 'theta', 'omega2', 'v1', 'v3', 'rp1', 'rp3', 'pp1', 'pp3', 'mb')
    for measured in (('rp1', 'rp3', 'mb', 'z'), ('theta', 'rp1', 'mb', 'z')):
        C = output_matrix(measured, names)
        assert obsv_rank(A, C) == 10
        obs = np.vstack([C @ np.linalg.matrix_power(A, k) for k in range(11)])
        _, _, vt = np.linalg.svd(obs)
        null = vt[-1]
        assert abs(abs(null[IX['x']]) - 1.0) < 1e-9     # the unobservable direction is x


def care_by_hamiltonian(A, B, Q, R):
    """Stabilising CARE solution from the stable invariant subspace of the Hamiltonian."""
    n = A.shape[0]
    H = np.block([[A, -B @ np.linalg.solve(R, B.T)], [-Q, -A.T]])
    w, V = np.linalg.eig(H)
    stable = V[:, w.real < 0]
    assert stable.shape[1] == n
    return np.real(stable[n:] @ np.linalg.inv(stable[:n]))


@pytest.mark.parametrize('glide', GLIDES)
def test_lqr_against_independent_riccati_solution(glide):
    v = rogue()
    A, B = linearize(v, paper_glides(v)[glide])
    K, S, E = lqr(A, B, PAPER_Q, PAPER_R)
    S_ham = care_by_hamiltonian(A, B, PAPER_Q, PAPER_R)
    assert np.allclose(S, S_ham, rtol=1e-6, atol=1e-8)
    residual = A.T @ S + S @ A - S @ B @ np.linalg.solve(PAPER_R, B.T) @ S + PAPER_Q
    assert np.max(np.abs(residual)) < 1e-8 * np.max(np.abs(S))
    assert np.allclose(K, np.linalg.solve(PAPER_R, B.T @ S))
    assert np.all(E.real < 0)
    assert np.allclose(np.sort_complex(E), np.sort_complex(np.linalg.eigvals(A - B @ K)))


def test_discrete_lqr_and_its_limit():
    v = rogue()
    eq = paper_glides(v)[-30]
    A, B = linearize(v, eq)
    K, _, _ = lqr(A, B, PAPER_Q, PAPER_R)
    F, G = c2d(A, B, 0.1)
    assert np.allclose(F, scipy.linalg.expm(A * 0.1))
    Kd, Sd, Ed = dlqr(F, G, PAPER_Q * 0.1, PAPER_R * 0.1)
    Rd = PAPER_R * 0.1
    res = F.T @ Sd @ F - Sd - F.T @ Sd @ G @ np.linalg.solve(Rd + G.T @ Sd @ G, G.T @ Sd @ F) \
        + PAPER_Q * 0.1
    assert np.max(np.abs(res)) < 1e-8 * np.max(np.abs(Sd))
    assert np.all(np.abs(Ed) < 1)
    Kd_design, _, _ = design_lqr(v, eq, period=0.1)
    assert np.allclose(Kd, Kd_design)
    gaps = [np.max(np.abs(design_lqr(v, eq, period=T)[0] - K)) for T in (0.2, 0.05, 0.0125)]
    assert gaps[0] > gaps[1] > gaps[2] and gaps[2] < 0.05 * np.max(np.abs(K))


@pytest.mark.parametrize('glide', GLIDES)
def test_integral_outputs_are_linearized_right(glide):
    """The analytic output matrix of the integral action against central differences of
    the nonlinear outputs (V - V_d, r_p3 - r_p3d) in the paper's coordinates."""
    eq = paper_glides(rogue())[glide]
    s0 = eq.state()
    assert np.allclose(integral_outputs(s0, eq), 0.0, atol=1e-12)
    full = [None] + [IX[name] for name in PAPER_STATE_NAMES[1:]]
    J = np.zeros((2, 10))
    for j, i in enumerate(full):
        if i is None:
            continue                    # z' does not enter the outputs
        h = 1e-6
        plus, minus = s0.copy(), s0.copy()
        plus[i] += h
        minus[i] -= h
        J[:, j] = (integral_outputs(plus, eq) - integral_outputs(minus, eq)) / (2 * h)
    assert np.allclose(integral_output_matrix(eq), J, atol=1e-8)


def test_integral_lqr_stabilizes_and_removes_steady_offsets():
    """The augmented design is stabilizing, continuous and sampled, and its integrals null
    the speed and r_p3 offsets that a constant disturbance leaves with the paper's LQR."""
    v = rogue()
    eq = paper_glides(v)[-30]
    K, S, E = design_integral_lqr(v, eq, Qi=(1.0, 1.0))
    assert K.shape == (3, 12) and np.all(E.real < 0)
    A, B = linearize(v, eq)
    C = integral_output_matrix(eq)
    Aa = np.block([[A, np.zeros((10, 2))], [C, np.zeros((2, 2))]])
    Ba = np.vstack([B, np.zeros((2, 3))])
    assert np.allclose(np.sort_complex(E), np.sort_complex(np.linalg.eigvals(Aa - Ba @ K)))
    T = 0.1
    Kd, _, Ed = design_integral_lqr(v, eq, Qi=(1.0, 1.0), period=T)
    assert np.all(np.abs(Ed) < 1)
    F, G = c2d(A, B, T)
    # A constant disturbance w of the sampled plant (a force on the hull: rates of v1, v3
    # and Omega2 off, as with a mismatched vehicle), and the steady state of each loop.
    w = np.zeros(10)
    w[[2, 3, 4]] = np.array([0.02, 0.01, -0.01]) * T
    Kp, _, _ = design_lqr(v, eq, period=T)
    x_p = np.linalg.solve(np.eye(10) - F + G @ Kp, w)
    M = np.block([[np.eye(10) - F + G @ Kd[:, :10], G @ Kd[:, 10:]],
                  [-T * C, np.zeros((2, 2))]])
    x_i = np.linalg.solve(M, np.concatenate([w, np.zeros(2)]))[:10]
    assert np.max(np.abs(C @ x_p)) > 1e-3                  # the paper's LQR: an offset
    assert np.max(np.abs(C @ x_i)) < 1e-12                 # integral action: none
    for bad in ((0.0, 1.0), (1.0, math.inf), (1.0,)):
        with pytest.raises(ValueError, match='Qi'):
            design_integral_lqr(v, eq, Qi=bad)


def test_dimension_errors():
    A, B = linearize(rogue(), paper_glides(rogue())[-30])
    with pytest.raises(DimensionError):
        lqr(A, B, np.eye(9), PAPER_R)
    with pytest.raises(DimensionError):
        lqr(A, B, PAPER_Q, np.eye(2))
    with pytest.raises(DimensionError):
        output_matrix(('depth',))


def test_controller_commands_for_an_array_of_states_are_those_of_each_state():
    """An (N, 11) array of states gave -K @ error, shape (3, N) for N = 10 (the rows of
    K times the states' columns: not the commands) and a matmul error for any other N."""
    v = rogue()
    glides = paper_glides(v)
    controller = GlideController.design(v, glides[-30])
    states = np.tile(glides[-45].state(), (10, 1))
    states[:, IX['z']] += np.arange(10.0)
    states[:, IX['theta']] += np.linspace(-0.1, 0.1, 10)
    each = np.array([controller.command(s) for s in states])
    for n in (10, 4):
        batch = controller.command(states[:n])
        assert batch.shape == (n, 3)
        assert np.allclose(batch, each[:n], rtol=1e-14, atol=1e-15)
    with pytest.raises(DimensionError):
        controller.command(states[0, :10])


def test_a_design_without_finite_solution_is_a_domain_error():
    """Weights hundreds of orders of magnitude apart (R = 1e300: a campaign's case) leave
    the Riccati solvers without a finite solution: a GliderError naming the design, not
    scipy's LinAlgError (which a campaign run took for a bug)."""
    from glider_dynamics import GliderError
    v = rogue()
    eq = paper_glides(v)[-30]
    for period, kind in ((None, 'continuous'), (0.1, 'discrete')):
        with pytest.raises(GliderError, match=f'the {kind} LQR design has no finite solution'):
            design_lqr(v, eq, R=np.diag([1e300] * 3), period=period)


def test_second_vehicle_is_controllable():
    v = Vehicle.from_yaml(TEST_VEHICLE)
    for deg in (-30, 30):
        A, B = linearize(v, steady_glide(v, math.radians(deg), speed=0.35))
        assert ctrb_rank(A, B) == 10
