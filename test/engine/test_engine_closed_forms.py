"""Closed-form checks that do not share the engine's own equations (a test-suite audit found these
paths unguarded: the numpy oracle transcribes the same equations, and the NBDL runs are sagittal).

A mutation of each guarded line was run against these tests (recorded in the commit message)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from engine_models import Q, base, body, joint, tree
from scipy.spatial.transform import Rotation

from cspine_ros.model import Excitation, advance, compile_model, neutral_state
from cspine_ros.model.integrate import advance_to
from cspine_ros.model.outputs import section_load
from cspine_ros.model.stability import nice_floor, stability_report

G = 9.80665
IMAG_AXIS_BOUND = 2.0 * math.sqrt(2.0)  # RK4 is stable for h*omega <= 2*sqrt(2) on the imaginary axis


def _qwxyz(R: Rotation) -> np.ndarray:
    x, y, z, w = R.as_quat()
    return np.array([w, x, y, z])


def test_free_body_seen_from_a_base_spinning_up_about_an_oblique_axis():
    """Inertially a torque-free body with isotropic inertia moves straight and spins at a constant
    rate. Seen from a base turning about a fixed oblique axis n with Omega(t) = (Om0 + alpha t) n,
    its position and attitude are the inertial ones turned back by theta(t) = Om0 t + alpha t^2/2.
    Every rotating-frame term (Coriolis, centrifugal, Euler, and the w x R^T Omega of the rotational
    equation) enters; with w not parallel to Omega none of them vanishes."""
    m = compile_model(tree([base(), body("b", 2.0, [0.01, 0.01, 0.01], [0.2, -0.1, 0.3])], dt=1e-4))
    s = neutral_state(m)
    n = np.array([0.3, -0.5, 0.8])
    n /= np.linalg.norm(n)
    om0, alpha = 4.0, 30.0
    r0 = s.position(0).copy()
    v_inertial = np.array([0.5, 0.2, -0.3])
    w_inertial = np.array([2.0, -7.0, 5.0])  # world axes
    q0 = Rotation.from_rotvec([0.2, 0.4, -0.1])
    s.y[3:7] = _qwxyz(q0)
    s.y[7:10] = v_inertial - np.cross(om0 * n, r0)  # base frame coincides with the world at t = 0
    s.y[10:13] = q0.inv().apply(w_inertial - om0 * n)  # relative angular velocity, body axes
    T, step = 0.4, 1e-3
    for k in range(round(T / step)):
        t0, t1 = k * step, (k + 1) * step
        advance(m, s, Excitation(f=np.zeros(3), omega=(om0 + alpha * t0) * n, omega_dot=alpha * n),
                Excitation(f=np.zeros(3), omega=(om0 + alpha * t1) * n, omega_dot=alpha * n), step, dt=1e-4)
    back = Rotation.from_rotvec(-(om0 * T + 0.5 * alpha * T**2) * n)
    np.testing.assert_allclose(s.position(0), back.apply(r0 + v_inertial * T), atol=1e-9)
    expected = back * Rotation.from_rotvec(w_inertial * T) * q0
    q = s.quaternion(0)
    got = Rotation.from_quat([q[1], q[2], q[3], q[0]])
    assert (got.inv() * expected).magnitude() < 1e-9


def test_specific_force_linear_in_time_is_integrated_exactly():
    """With f linear over the interval, r(t) is a cubic, which RK4 reproduces at any step: this pins
    the excitation each RK4 stage sees (start, middle, middle, end)."""
    m = compile_model(tree([base(), body("b", 2.0, [0.01, 0.02, 0.03], [0.0, 0.0, 0.1])], dt=1e-3))
    s = neutral_state(m)
    f0, f1, T = np.array([1.0, -2.0, 9.8]), np.array([40.0, 5.0, -3.0]), 0.05
    advance(m, s, Excitation(f=f0), Excitation(f=f1), T, dt=1e-2)
    fd = (f1 - f0) / T
    np.testing.assert_allclose(s.position(0), [0, 0, 0.1] - f0 * T**2 / 2 - fd * T**3 / 6, atol=1e-13)


def test_advance_to_samples_the_excitation_at_both_ends_of_each_substep():
    m = compile_model(tree([base(), body("b", 2.0, [0.01, 0.02, 0.03], [0.0, 0.0, 0.1])], dt=1e-3))
    rate = np.array([300.0, -40.0, 80.0])  # df/dt [m/s^3]

    def exc(t: float) -> np.ndarray:
        return Excitation(f=rate * t).pack()

    T = 0.0137  # not a whole number of steps: the last substep is shorter
    s = advance_to(m, neutral_state(m), T, exc, dt=2e-3)
    assert s.t == np.float64(T) or abs(s.t - T) < 1e-12
    np.testing.assert_allclose(s.position(0), [0, 0, 0.1] - rate * T**3 / 6, atol=1e-13)


def test_substeps_are_never_longer_than_dt():
    m = compile_model(tree([base(), body("b", 1.0, [0.01, 0.01, 0.01], [0, 0, 0.1])], dt=1e-4))
    s = neutral_state(m)
    assert advance(m, s, np.zeros(9), np.zeros(9), 1.4e-4) == 2
    assert advance(m, s, np.zeros(9), np.zeros(9), 1.0e-4) == 1
    assert advance(m, s, np.zeros(9), np.zeros(9), 1e-3 * (1 + 1e-9)) == 10  # stamp jitter: no 11th


def _one_joint(kt=(1e5,) * 3, kr=(1.0,) * 3, kl=(0.0,) * 3, lo=(-3, -3, -3), hi=(3, 3, 3), I=0.01):
    """Body b with its CG on a base joint point: translation and rotation decouple."""
    return compile_model(tree([base({"p": [0, 0, 0.1]}), body("b", 1.0, [I, I, I], [0, 0, 0.1])], dt=1e-5,
                              joints=[joint("j", "base", "b", "base.p", kt=kt, kr=kr, kl=kl, lo=lo, hi=hi)]))


def test_section_moment_of_a_twisted_joint_is_minus_kr_phi_in_either_frame():
    kr = 7.0
    m = _one_joint(kr=(kr, 2 * kr, 3 * kr))
    s = neutral_state(m)
    s.y[3:7] = _qwxyz(Rotation.from_rotvec([0.0, 0.1, 0.0]))
    np.testing.assert_allclose(section_load(m, s, ("b",), "b.cg").moment, [0.0, -2 * kr * 0.1, 0.0], atol=1e-12)
    # about y the moment is the same vector in b's axes
    np.testing.assert_allclose(section_load(m, s, ("b",), "b.cg", frame="b").moment, [0.0, -2 * kr * 0.1, 0.0],
                               atol=1e-12)
    with pytest.raises(ValueError, match="the base cannot be in the cut"):
        section_load(m, s, ("base",), "b.cg")  # index -1 once marked the last moving body instead


def test_a_cut_on_the_joint_s_body_a_side_gets_the_reaction_and_an_internal_joint_nothing():
    """Chain base - a - b with b twisted at the a-b joint: the cut around {a} (the joint's body a)
    receives +kr*phi, the cut around {a, b} nothing from that internal joint."""
    kr = 5.0
    t = tree([base({"p": [0, 0, 0.1]}), body("a", 1.0, [0.01] * 3, [0, 0, 0.1], {"j": [0, 0, 0.2]}),
              body("b", 1.0, [0.01] * 3, [0, 0, 0.2])], dt=1e-5,
             joints=[joint("base_a", "base", "a", "base.p", kt=(1e5,) * 3, kr=(1.0,) * 3),
                     joint("a_b", "a", "b", "a.j", kt=(1e5,) * 3, kr=(kr, 2 * kr, 3 * kr))])
    m = compile_model(t)
    s = neutral_state(m)
    s.y[13 + 3:13 + 7] = _qwxyz(Rotation.from_rotvec([0.0, 0.1, 0.0]))  # b about its CG = the joint point
    np.testing.assert_allclose(section_load(m, s, ("a",), "a.cg").moment, [0.0, 2 * kr * 0.1, 0.0], atol=1e-12)
    np.testing.assert_allclose(section_load(m, s, ("b",), "a.j").moment, [0.0, -2 * kr * 0.1, 0.0], atol=1e-12)
    np.testing.assert_allclose(section_load(m, s, ("a", "b"), "a.cg").moment, 0.0, atol=1e-12)


def test_section_force_in_a_turned_body_frame_is_R_transpose_of_the_base_force():
    m = _one_joint(kt=(1e5, 1e5, 1e5))
    s = neutral_state(m)
    s.y[0] += 1e-3  # 1 mm along base x: -100 N on b, in base axes
    R = Rotation.from_rotvec([0.1, -0.2, 0.3])
    s.y[3:7] = _qwxyz(R)
    np.testing.assert_allclose(section_load(m, s, ("b",), "b.cg").force, [-100.0, 0.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(section_load(m, s, ("b",), "b.cg", frame="b").force, R.inv().apply([-100.0, 0, 0]),
                               atol=1e-9)


def test_stable_dt_of_undamped_oscillators_is_two_root_two_over_omega():
    """Undamped: eigenvalues +-i*omega; RK4's stability region meets the imaginary axis at 2*sqrt(2).
    Translation omega = sqrt(kt/m) = 10 1/s; rotation sqrt(kr/I) = 10 1/s within range and, with the
    range stops engaged, sqrt((kr + kl)/I) = 100 1/s."""
    m = _one_joint(kt=(100.0,) * 3, kr=(1.0,) * 3, kl=(99.0,) * 3, lo=(-0.1,) * 3, hi=(0.1,) * 3, I=0.01)
    rep = stability_report(m)
    assert math.isclose(rep.stable_dt_neutral, IMAG_AXIS_BOUND / 10.0, rel_tol=1e-4)
    assert math.isclose(rep.stable_dt_limits_engaged, IMAG_AXIS_BOUND / 100.0, rel_tol=1e-4)
    assert rep.stable_dt == rep.stable_dt_limits_engaged
    assert rep.recommended_dt == nice_floor(0.5 * rep.stable_dt)


def test_contact_step_bound_uses_the_lighter_body_and_its_own_spring_damper():
    """A stiff contact on a light body: its bound is the engaged spring-damper on that body's mass
    (not the heavier one's), which here is far below the joint's."""
    k, c, m_light = 1e6, 0.0, 0.01
    t = tree([base({"p": [0, 0, 0.1], "c": [0, 0, 0.2]}),
              body("heavy", 5.0, [0.05] * 3, [0, 0, 0.1], {"q": [0, 0, 0.2]}),
              body("light", m_light, [1e-5] * 3, [0, 0, 0.2], {"tip": [0, 0, 0.2]})], dt=1e-6,
             joints=[joint("j", "base", "heavy", "base.p", kt=(1e3,) * 3, kr=(1.0,) * 3),
                     joint("j2", "heavy", "light", "heavy.q", kt=(1e2,) * 3, kr=(1e-3,) * 3)])
    t["elements"]["contacts"] = [{"name": "tip_on_heavy", "point": "light.tip",
                                  "surface": {"kind": "plane", "at": "heavy.q", "normal": Q([0.0, 0.0, 1.0], "1")},
                                  "stiffness": Q(k, "N/m"), "damping": Q(c, "N s/m")}]
    rep = stability_report(compile_model(t))
    assert math.isclose(rep.stable_dt, IMAG_AXIS_BOUND / math.sqrt(k / m_light), rel_tol=1e-6)


def test_nice_floor_series():
    cases = {1.18e-4: 1e-4, 5.9e-5: 5e-5, 5e-5: 5e-5, 4.9e-5: 4e-5, 3.9e-5: 2.5e-5, 2.4e-5: 2e-5,
             1.99e-5: 1e-5, 9.9e-4: 5e-4, 2.5e-3: 2.5e-3}
    for x, want in cases.items():
        assert math.isclose(nice_floor(x), want, rel_tol=1e-12), (x, nice_floor(x), want)


def _dropped_body(damping: float):
    """A 1 kg body whose CG point meets a horizontal plane on the base; it starts 2 mm above it."""
    t = tree([base({"floor": [0, 0, 0.1]}), body("b", 1.0, [0.01] * 3, [0, 0, 0.1])], dt=1e-4)
    t["elements"] = {"contacts": [{"name": "b_on_floor", "point": "b.cg",
                                   "surface": {"kind": "plane", "at": "base.floor", "normal": Q([0.0, 0.0, 1.0], "1")},
                                   "stiffness": Q(1e5, "N/m"), "damping": Q(damping, "N s/m")}]}
    m = compile_model(t)
    s = neutral_state(m)
    s.y[2] += 2e-3
    return m, s


def _drop(m, s, seconds: float) -> np.ndarray:
    rest = Excitation.rest().pack()  # REP-145: +g up
    z = []
    for _ in range(round(seconds / 1e-3)):
        advance(m, s, rest, rest, 1e-3)
        z.append(s.y[2] - 0.1)
    return np.array(z)


def test_contact_holds_a_resting_body_at_mg_over_k_and_its_damping_removes_energy():
    m, s = _dropped_body(damping=40.0)
    z = _drop(m, s, 3.0)
    assert math.isclose(-z[-1], 1.0 * G / 1e5, rel_tol=1e-3)  # static penetration m g / k
    first_contact = int(np.argmax(z < 0))
    rebound = z[first_contact:][np.argmax(np.diff(np.sign(np.diff(z[first_contact:]))) < 0) + 1]
    assert 0.0 < rebound < 2e-3 * 0.9  # bounces, lower than it fell
    m0, s0 = _dropped_body(damping=0.0)
    z0 = _drop(m0, s0, 0.2)
    assert z0.max() > 1.99e-3  # without damping it bounces back to its drop height (energy kept)
