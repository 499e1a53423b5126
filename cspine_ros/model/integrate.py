"""Solvers: the compiled fixed-step RK4 (real time) and a scipy ``solve_ivp`` reference.

Both integrate the one derivative in :func:`cspine_ros.model.kernels.derivative`; for a model with
implicit joints the fixed-step solver takes their rotational damping linearly implicit in each RK4 stage
(:mod:`cspine_ros.model.implicit_damping`); the reference integrates the derivative as it is.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from cspine_ros.model import kernels as K
from cspine_ros.model.implicit_damping import rk4_advance_implicit
from cspine_ros.model.model import Model
from cspine_ros.model.state import Excitation, State


class Workspace:
    """Pre-allocated scratch arrays for one model (so the hot path allocates nothing)."""

    def __init__(self, model: Model) -> None:
        self.work = np.zeros((model.nb, 6))
        self.C = np.zeros((model.nb, K.N_FRAME))
        self.scratch = np.zeros((5, model.ny))
        self.ex = np.zeros(K.EXC_SIZE)
        self.out = np.zeros(model.ny)
        self.no_failures = np.zeros(len(model.line_names), np.bool_)
        n = model.n_implicit
        self.implicit = np.zeros((n + 1, n))  #: the implicit damping solve: W's factor, then the right side
        self.C0 = np.zeros((model.nb, K.N_FRAME))  #: the frames where the step starts (W's)

    def data(self, failed: np.ndarray | None = None) -> K.KData:
        """The kernels' mutable data with this ligament-failure history (default: none failed; the
        default array is shared, so pass a State's own ``failed`` wherever failures must persist)."""
        return K.KData(self.no_failures if failed is None else failed, self.work, self.C, self.scratch, self.ex)


_WS: dict[int, Workspace] = {}


def workspace(model: Model) -> Workspace:
    ws = _WS.get(id(model))
    if ws is None or ws.out.shape[0] != model.ny or ws.no_failures.shape[0] != len(model.line_names) \
            or ws.implicit.shape[1] != model.n_implicit:
        ws = Workspace(model)
        _WS[id(model)] = ws
    return ws


def _exc(e: Excitation | np.ndarray) -> np.ndarray:
    """Packed excitation (EXC_SIZE,); a base-motion-only vector (9,) gets zero reflex activation."""
    if isinstance(e, Excitation):
        return e.pack()
    a = np.ascontiguousarray(e, dtype=float)
    if a.shape == (K.EXC_REFLEX,):
        a = np.concatenate([a, np.zeros(K.N_REFLEX)])
    return a


def derivative(model: Model, y: np.ndarray, excitation: Excitation | np.ndarray,
               failed: np.ndarray | None = None) -> np.ndarray:
    """dy/dt at state vector y under the given excitation (a new array)."""
    ws = workspace(model)
    out = np.zeros(model.ny)
    K.derivative(model.k, ws.data(np.zeros(len(model.line_names), np.bool_) if failed is None else failed),
                 np.ascontiguousarray(y, dtype=float), _exc(excitation), out)
    return out


def substep_count(duration: float, h_max: float) -> int:
    """Equal RK4 substeps no longer than ``h_max`` [s] that :func:`advance` takes over ``duration`` [s] > 0."""
    # relative tolerance: nanosecond stamp jitter must not add a substep (a step 0.01 % over dt is harmless)
    return max(1, int(np.ceil(duration / h_max - 1e-4)))


def advance(model: Model, state: State, exc0: Excitation | np.ndarray, exc1: Excitation | np.ndarray,
            duration: float, dt: float | None = None) -> int:
    """Advance ``state`` in place over ``duration`` [s] in equal fixed RK4 substeps no longer than
    ``dt`` (default: the model's), the excitation going linearly from exc0 to exc1.
    Returns the number of substeps taken."""
    h_max = model.dt if dt is None else dt
    if duration <= 0.0:
        return 0
    n = substep_count(duration, h_max)
    ws = workspace(model)
    if model.has_implicit:
        rk4_advance_implicit(model.k, model.k_stage, model.k_implicit, ws.data(state.failed), state.y, n, duration / n,
                             _exc(exc0), _exc(exc1), ws.implicit, ws.C0)
    else:
        K.rk4_advance(model.k, ws.data(state.failed), state.y, n, duration / n, _exc(exc0), _exc(exc1))
    state.t += duration
    return n


def step(model: Model, state: State, excitation: Excitation | np.ndarray, dt: float | None = None) -> State:
    """One RK4 step of ``dt`` (default model.dt) under constant excitation; returns a new State."""
    new = state.copy()
    advance(model, new, excitation, excitation, model.dt if dt is None else dt,
            dt=model.dt if dt is None else dt)
    return new


def advance_to(model: Model, state: State, t_end: float, excitation: Callable[[float], np.ndarray],
               dt: float | None = None) -> State:
    """Advance to t_end in fixed substeps of at most dt; ``excitation(t)`` gives the packed
    excitation, evaluated at the ends of each substep (linear in between)."""
    h = model.dt if dt is None else dt
    new = state.copy()
    while new.t < t_end - 1e-12:
        d = min(h, t_end - new.t)
        advance(model, new, excitation(new.t), excitation(new.t + d), d, dt=d)
    return new


def compile_time() -> float:
    """Compile (or load from the on-disk numba cache) every kernel; returns the seconds it took."""
    t0 = time.perf_counter()
    from cspine_ros.model import warmup

    warmup.run()
    return time.perf_counter() - t0


@dataclass
class ReferenceSolution:
    t: np.ndarray
    y: np.ndarray  #: (len(t), ny)
    nfev: int
    success: bool
    message: str


def reference_solve(model: Model, state: State, t_eval: np.ndarray,
                    excitation: Callable[[float], np.ndarray], method: str = "DOP853",
                    rtol: float = 1e-10, atol: float = 1e-12, max_step: float = np.inf) -> ReferenceSolution:
    """Adaptive reference (the analogue of the seed's MATLAB RK45 with step correction).

    Uses the same compiled derivative; quaternions are normalised inside the derivative, so the
    unconstrained ODE stays on the unit sphere to within the tolerance.
    """
    d = workspace(model).data(state.failed.copy())

    def f(t: float, y: np.ndarray) -> np.ndarray:
        out = np.empty_like(y)
        K.derivative(model.k, d, y, _exc(excitation(t)), out)
        return out

    sol = solve_ivp(f, (state.t, float(t_eval[-1])), state.y.copy(), method=method, t_eval=t_eval,
                    rtol=rtol, atol=atol, max_step=max_step)
    return ReferenceSolution(sol.t, sol.y.T, sol.nfev, bool(sol.success), str(sol.message))


def excitation_samples(t: np.ndarray, f: np.ndarray, w: np.ndarray, reflex: np.ndarray | None = None) -> np.ndarray:
    """Packed excitation per IMU sample (n, EXC_SIZE) in the base frame: [f, Omega, Omega_dot, rho].

    Omega_dot[k] is the slope of Omega over the interval (t[k-1], t[k]) (0 for the first sample):
    with Omega linear between samples that is its exact rate there, which is how
    :func:`drive` and the estimator use it. ``reflex``: (n, N_REFLEX) channel activations (default 0)."""
    t = np.asarray(t, dtype=float)
    w = np.asarray(w, dtype=float)
    wd = np.zeros_like(w)
    wd[1:] = np.diff(w, axis=0) / np.diff(t)[:, None]
    rho = np.zeros((t.size, K.N_REFLEX)) if reflex is None else np.asarray(reflex, dtype=float)
    return np.hstack([np.asarray(f, dtype=float), w, wd, rho])


def drive(model: Model, state: State, t: np.ndarray, exc: np.ndarray,
          on_sample: Callable[[int, State], None] | None = None) -> State:
    """Advance ``state`` in place through the samples (t [s], exc from :func:`excitation_samples`),
    in fixed substeps between consecutive samples; ``on_sample(k, state)`` after each sample."""
    if on_sample is not None:
        on_sample(0, state)
    for k in range(1, len(t)):
        e0 = exc[k - 1].copy()
        e0[6:9] = exc[k, 6:9]  # Omega_dot is constant over the interval
        advance(model, state, e0, exc[k], float(t[k] - t[k - 1]))
        if on_sample is not None:
            on_sample(k, state)
    return state
