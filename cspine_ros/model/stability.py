"""Stable fixed step of RK4 from the linearised system.

The Jacobian of the derivative is taken numerically (central differences) at a state; its
eigenvalues λ must satisfy |R(hλ)| ≤ 1 with R(z) = 1 + z + z²/2 + z³/6 + z⁴/24 (RK4's stability
function). The largest such h is found by bisection on the actual region, not the real-axis bound.
Joint range limits act only beyond their range, so the model is also linearised with every limit
engaged (their stiffness and damping added to the joint's) and the smaller step is the limit.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cspine_ros.model import kernels as K
from cspine_ros.model.integrate import derivative
from cspine_ros.model.model import Model
from cspine_ros.model.state import Excitation, State, neutral_state

#: Recommended dt = this fraction of the stable dt, rounded down to a 1-2-2.5-4-5 value: a margin for
#: stiffening beyond the linearisation point (exponential muscle passive force, contacts).
SAFETY = 0.5


def jacobian(model: Model, state: State, excitation: Excitation | None = None, eps: float = 1e-7) -> np.ndarray:
    exc = (excitation or Excitation.rest()).pack()
    y0 = state.y.copy()
    n = y0.size
    J = np.zeros((n, n))
    for k in range(n):
        h = eps * max(1.0, abs(y0[k]))
        yp = y0.copy()
        ym = y0.copy()
        yp[k] += h
        ym[k] -= h
        J[:, k] = (derivative(model, yp, exc, state.failed) - derivative(model, ym, exc, state.failed)) / (2 * h)
    return J


def rk4_stable(z: np.ndarray) -> np.ndarray:
    return np.abs(1 + z + z**2 / 2 + z**3 / 6 + z**4 / 24) <= 1.0 + 1e-12


def max_stable_dt(eigs: np.ndarray) -> float:
    """Largest h with every h*λ inside RK4's stability region (λ with Re>0.0 are ignored: they are
    physical instabilities or round-off, not a step limit)."""
    lam = eigs[(np.abs(eigs) > 1e-9) & (eigs.real <= 1e-6 * np.abs(eigs))]
    if lam.size == 0:
        return np.inf
    hi = 3.0 / np.max(np.abs(lam))
    lo = 0.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if np.all(rk4_stable(mid * lam)):
            lo = mid
        else:
            hi = mid
    return lo


def nice_floor(x: float) -> float:
    """Largest value of the series 1, 2, 2.5, 4, 5 × 10^k that is ≤ x (dt that divide common IMU
    periods: 1 ms / 500 µs / 250 µs / 100 µs are whole multiples of them)."""
    e = np.floor(np.log10(x))
    for m in (5.0, 4.0, 2.5, 2.0, 1.0):
        if m * 10**e <= x * (1 + 1e-12):
            return float(m * 10**e)
    return float(10 ** (e - 1) * 5)


@dataclass
class StabilityReport:
    max_abs_eig: float  #: [1/s]
    stable_dt: float  #: largest RK4-stable step [s]
    recommended_dt: float  #: [s]
    stable_dt_neutral: float  #: linearised with the joint range limits not engaged [s]
    stable_dt_limits_engaged: float  #: with every joint limit (and contact) engaged [s]

    def text(self) -> str:
        return (f"largest |eigenvalue| {self.max_abs_eig:.4g} 1/s; RK4-stable dt {self.stable_dt * 1e6:.1f} us "
                f"(joint limits free {self.stable_dt_neutral * 1e6:.1f} us, engaged "
                f"{self.stable_dt_limits_engaged * 1e6:.1f} us); recommended dt {self.recommended_dt * 1e6:g} us")


def _steepest_stop(kl: np.ndarray, scale: np.ndarray, cap: np.ndarray) -> np.ndarray:
    """Steepest slope of a range stop (kernels._stop_exp): kl exp(cap/scale) at its cap, kl for a linear stop
    (scale 0)."""
    return np.where(scale > 0.0, kl * np.exp(cap / np.where(scale > 0.0, scale, 1.0)), kl)


def _limits_engaged(model: Model) -> Model:
    """The model with every joint stiffened as at the end of its range: the range stops engaged and each
    exponential characteristic at its steepest (its slope at the cap), on both sides."""
    jf = model.joint_f.copy()
    steep = np.zeros((len(model.joint_names), 3))
    for ja, jb, jm, jo in ((K.J_EAP, K.J_EBP, K.J_EMP, K.J_EOP), (K.J_EAN, K.J_EBN, K.J_EMN, K.J_EON)):
        A, ib, xm, x0 = jf[:, ja:ja + 3], jf[:, jb:jb + 3], jf[:, jm:jm + 3], jf[:, jo:jo + 3]
        steep = np.maximum(steep, A * ib * np.exp((xm - x0) * ib))
        jf[:, ja:ja + 3] = 0.0
    stop = _steepest_stop(jf[:, K.J_KL:K.J_KL + 3], jf[:, K.J_LS:K.J_LS + 3], jf[:, K.J_LM:K.J_LM + 3])
    for kcol in (K.J_KR, K.J_KRN):
        jf[:, kcol:kcol + 3] += stop + steep
    jf[:, K.J_CR:K.J_CR + 3] += jf[:, K.J_CL:K.J_CL + 3]
    # translation stops: at their steepest in the linear stiffness (an axis without a stop has slope 0)
    jf[:, K.J_KT:K.J_KT + 3] += _steepest_stop(jf[:, K.J_TKL:K.J_TKL + 3], jf[:, K.J_TLS:K.J_TLS + 3],
                                               jf[:, K.J_TLM:K.J_TLM + 3])
    jf[:, K.J_TKL:K.J_TKL + 3] = 0.0
    return model.replace(joint_f=jf)


def stability_report(model: Model, state: State | None = None) -> StabilityReport:
    """RK4 stability of what the RK4 stages integrate: the whole derivative, or without the rotational
    damping of implicit joints (:meth:`Model.stage_model`; backward Euler is stable for any step)."""
    st = state or neutral_state(model)
    model = model.stage_model()
    e1 = np.linalg.eigvals(jacobian(model, st))
    e2 = np.linalg.eigvals(jacobian(_limits_engaged(model), st)) if len(model.joint_names) else e1
    h1, h2 = max_stable_dt(e1), max_stable_dt(e2)
    # contacts: linear spring-damper on the lighter body of the pair, engaged
    h3 = np.inf
    for c in range(len(model.contact_names)):
        ms = [model.mass[b] for b in model.contact_i[c, 1:] if b >= 0]
        m = min(ms)
        k = model.contact_f[c, K.C_K]
        d = model.contact_f[c, K.C_D]
        lam = np.roots([m, d, k])
        h3 = min(h3, max_stable_dt(lam))
    h = min(h1, h2, h3)
    mx = float(max(np.max(np.abs(e1)), np.max(np.abs(e2))))
    return StabilityReport(mx, h, nice_floor(SAFETY * h) if np.isfinite(h) else model.dt, h1, min(h2, h3))


def trajectory_stable_dt(model: Model, states: list[State], excitations: list[Excitation]) -> np.ndarray:
    """RK4-stable step [s] linearised at each (state, excitation) of a trajectory. The linearisation
    at equilibrium misses stiffening along a crash (stretched exponential muscles, engaged stops),
    so the recommended dt is checked against this along real runs (test/seed). Implicit joint damping is
    left out, as in :func:`stability_report`."""
    model = model.stage_model()
    return np.array([max_stable_dt(np.linalg.eigvals(jacobian(model, s, e)))
                     for s, e in zip(states, excitations, strict=True)])
