"""Engine benchmark: numba derivative and RK4 step vs the plain-numpy derivative.

Prints the numba first-call compile/cache-load time, then per model: µs per derivative, µs per RK4
step (many steps in one ``rk4_advance`` call, and per call of 5 substeps as the live estimator
does), the real-time factor at the model's recommended dt, and the numpy derivative for
comparison. Every figure is the median of several repeats (time.perf_counter). Models:
(a) a synthetic 3-body / 100-line-element chain built here, (b) ``config/upper_cervical.yaml``
when it exists and loads. Figures, not a test: nothing here asserts.

    NUMBA_CACHE_DIR=.numba_cache .venv/bin/python benchmarks/bench_engine.py [--cold] [--model FILE]
        [--kernels ALT_KERNELS.py]   # compare a prototype kernels module (same signatures)
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import platform
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from cspine_ros.model import integrate  # noqa: E402
from cspine_ros.model import kernels as K  # noqa: E402
from cspine_ros.model.loader import compile_model, load_model  # noqa: E402
from cspine_ros.model.model import Model  # noqa: E402
from cspine_ros.model.numpy_reference import derivative_numpy  # noqa: E402
from cspine_ros.model.stability import stability_report  # noqa: E402
from cspine_ros.model.state import Excitation, neutral_state  # noqa: E402
from cspine_ros.model.units import ModelFileError  # noqa: E402

SEED_MODEL = ROOT / "config" / "upper_cervical.yaml"
TARGET_US_PER_STEP = 10.0
TARGET_SPEEDUP = 20.0
LIVE_SUBSTEPS = 5


# ---------------------------------------------------------------------------------------------
# synthetic model: base - c2 - c1 - head with 3 joints and N line elements between random points


def _q(value, unit):
    return {"value": value, "unit": unit, "source": "benchmark (synthetic)"}


def synthetic_tree(n_lines: int = 100, seed: int = 0) -> dict:
    """A head-like 3-body chain (masses and inertias as in test/engine/engine_models.py) with
    ``n_lines`` muscle bands, ligaments and disc segments between random point pairs on different
    bodies (base included), plus the three joints."""
    rng = np.random.default_rng(seed)
    cg = {"base": np.zeros(3), "c2": np.array([0.0, 0.0, 0.09]), "c1": np.array([0.0, 0.0, 0.105]),
          "head": np.array([0.017, 0.0, 0.17])}
    spread = {"base": 0.05, "c2": 0.02, "c1": 0.025, "head": 0.06}
    centre = {"base": np.array([0.0, 0.0, 0.06]), "c2": cg["c2"], "c1": cg["c1"], "head": cg["head"]}
    pts: dict[str, dict[str, list[float]]] = {b: {} for b in cg}
    names = list(cg)
    pairs = []
    for k in range(n_lines):
        a, b = rng.choice(len(names), 2, replace=False)
        ba, bb = names[a], names[b]
        pa = centre[ba] + rng.uniform(-spread[ba], spread[ba], 3)
        pb = centre[bb] + rng.uniform(-spread[bb], spread[bb], 3)
        if np.linalg.norm(pb - pa) < 0.01:  # keep every element a few mm long at least
            pb = pa + 0.01 * (pb - pa) / max(np.linalg.norm(pb - pa), 1e-9) + [0, 0, 0.01]
        pts[ba][f"p{k}"] = pa.tolist()
        pts[bb][f"q{k}"] = pb.tolist()
        pairs.append((f"{ba}.p{k}", f"{bb}.q{k}"))
    inertia = {"c2": [2.16e-6, 2.67e-6, 2.97e-6], "c1": [1.06e-6, 3.23e-6, 3.86e-6], "head": [1.78e-2, 1.9e-2, 2.14e-2]}
    mass = {"c2": 0.021, "c1": 0.013, "head": 4.2}
    pts["base"]["c2j"] = [0.0, 0.0, 0.08]
    pts["c2"]["j"] = [0.0, 0.0, 0.1]
    pts["c1"]["j"] = [0.0, 0.0, 0.11]
    bodies = [{"name": "base", "base": True, "points": {k: _q(v, "m") for k, v in pts["base"].items()}}]
    for b in ("c2", "c1", "head"):
        bodies.append({"name": b, "mass": _q(mass[b], "kg"), "inertia": _q(inertia[b], "kg m^2"),
                       "cg": _q(cg[b].tolist(), "m"), "points": {k: _q(v, "m") for k, v in pts[b].items()}})

    def joint(name, a, b, at, kt, kr):
        return {"name": name, "body_a": a, "body_b": b, "at": at,
                "translational_stiffness": _q(kt, "N/m"), "translational_damping": _q([20.0] * 3, "N s/m"),
                "rotational_stiffness": _q(kr, "N m/rad"), "rotational_damping": _q([0.005] * 3, "N m s/rad"),
                "range_min": _q([-0.3, -0.5, -0.3], "rad"), "range_max": _q([0.3, 0.8, 0.3], "rad"),
                "limit_stiffness": _q([30.0] * 3, "N m/rad"), "limit_damping": _q([0.005] * 3, "N m s/rad")}

    joints = [joint("c2_base", "base", "c2", "base.c2j", [2e5, 2e5, 5e5], [30.0, 20.0, 30.0]),
              joint("c1_c2", "c2", "c1", "c2.j", [3e5, 3e5, 6e5], [5.0, 3.0, 2.0]),
              joint("c0_c1", "c1", "head", "c1.j", [3e5, 3e5, 6e5], [3.0, 3.0, 3.0])]
    muscles, ligaments, discs = [], [], []
    for k, (a, b) in enumerate(pairs):
        r = k % 10
        if r < 6:
            muscles.append({"name": f"m{k}", "from": a, "to": b, "F_active": _q(float(rng.uniform(2, 20)), "N"),
                            "F_max": _q(200.0, "N"), "k1": _q(60.0, "1/m"), "k2": _q(0.5, "N"),
                            "k3": _q(1.0, "N s/m"), "l0_ratio": _q(float(rng.uniform(0.97, 1.0)), "1")})
        elif r < 9:
            ligaments.append({"name": f"l{k}", "from": a, "to": b, "stiffness": _q(float(rng.uniform(5e2, 3e3)), "N/m"),
                              "slack_length_ratio": _q(float(rng.uniform(0.99, 1.01)), "1"),
                              "toe_elongation": _q(1e-3, "m"), "damping": _q(1.0, "N s/m"),
                              "failure_elongation": _q(0.02, "m")})
        else:
            discs.append({"name": f"d{k}", "from": a, "to": b, "stiffness": _q(2e3, "N/m"),
                          "rest_length_ratio": _q(float(rng.uniform(1.0, 1.01)), "1"), "damping": _q(1.0, "N s/m")})
    return {"name": f"synthetic_3b_{n_lines}e", "dt": _q(1e-5, "s"), "bodies": bodies,
            "elements": {"joints": joints, "muscles": muscles, "ligaments": ligaments, "discs": discs}}


# ---------------------------------------------------------------------------------------------
# timing helpers


def timings(fn, n_inner: int, repeats: int) -> np.ndarray:
    """Wall time per call of fn [s], one value per repeat of ``n_inner`` calls."""
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(n_inner):
            fn()
        ts.append((time.perf_counter() - t0) / n_inner)
    return np.array(ts)


def median_time(fn, n_inner: int, repeats: int) -> float:
    """Median over ``repeats`` of the wall time of ``n_inner`` calls of fn, per call [s]."""
    return float(np.median(timings(fn, n_inner, repeats)))


def _derivative_loop_factory(kern):
    """A numba loop that calls kern.derivative n times: the kernel cost without the
    Python->numba dispatch of every call (which is what rk4_advance sees)."""
    from numba import njit

    deriv = kern.derivative

    @njit(cache=False)
    def loop(n, m, d, y, exc, out):
        for _ in range(n):
            deriv(m, d, y, exc, out)
        return out[0]

    return loop


def _load_kernels(path: Path | None):
    """The engine's kernels module, or an alternative one with the same derivative/rk4_advance
    signatures (e.g. a prototype under /tmp) for comparison."""
    if path is None:
        return K
    spec = importlib.util.spec_from_file_location(f"alt_kernels_{path.stem}", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@dataclass
class Result:
    name: str
    nb: int
    ne: int
    nj: int
    nc: int
    dt: float
    deriv_call_us: float  # one derivative call from Python (dispatch included)
    deriv_loop_us: float  # derivative inside a compiled loop
    step_us: float  # per RK4 step, many steps in one rk4_advance call
    step_min_us: float  # fastest repeat of the same
    live_kernel_us: float  # one rk4_advance call of LIVE_SUBSTEPS steps, from Python
    live_call_us: float  # integrate.advance over LIVE_SUBSTEPS*dt (what the estimator calls per IMU sample)
    numpy_us: float

    @property
    def rtf(self) -> float:
        return self.dt / (self.step_us * 1e-6)

    @property
    def rtf_live(self) -> float:
        return LIVE_SUBSTEPS * self.dt / (self.live_call_us * 1e-6)

    @property
    def speedup(self) -> float:
        return self.numpy_us / self.deriv_loop_us

    @property
    def speedup_call(self) -> float:
        return self.numpy_us / self.deriv_call_us


def bench_model(m: Model, repeats: int, loop, kern) -> Result:
    """Time one model (kern: the kernels module; integrate.advance always uses the package's)."""
    rep = stability_report(m)
    dt = rep.recommended_dt
    st = neutral_state(m)
    rng = np.random.default_rng(1)
    # a representative state: slightly off neutral and moving, so that most elements carry load
    y0 = st.y.copy()
    for i in range(m.nb):
        o = i * K.BODY_STRIDE
        y0[o:o + 3] += rng.uniform(-2e-4, 2e-4, 3)
        y0[o + 7:o + 10] = rng.uniform(-0.05, 0.05, 3)
        y0[o + 10:o + 13] = rng.uniform(-0.5, 0.5, 3)
    exc = Excitation(f=np.array([30.0, 0.0, 9.81]), omega=np.array([0.0, 2.0, 0.0]),
                     omega_dot=np.array([0.0, 20.0, 0.0])).pack()
    ne = len(m.line_names)
    failed = np.zeros(ne, np.bool_)
    out = np.zeros(m.ny)
    d = kern.KData(failed, np.zeros((m.nb, 6)), np.zeros((m.nb, kern.N_FRAME)), np.zeros((5, m.ny)),
                   np.zeros(kern.EXC_SIZE))
    mk = m.k
    active = np.count_nonzero(integrate.derivative(m, y0, exc) != 0)

    def one_derivative():
        kern.derivative(mk, d, y0, exc, out)

    loop(1, mk, d, y0, exc, out)  # compile
    n_loop = 20000

    def loop_derivatives():
        loop(n_loop, mk, d, y0, exc, out)

    # many steps in one call, always from the same state (2000 steps: 0.1 s at 50 us)
    n_steps = 2000
    y = y0.copy()

    if m.has_implicit:  # the kernel integrate.advance runs for it: the stages linearly implicit in its damping
        from cspine_ros.model.implicit_damping import rk4_advance_implicit

        ws = integrate.Workspace(m)

        def rk4(n, h):
            rk4_advance_implicit(mk, m.k_stage, m.k_implicit, d, y, n, h, exc, exc, ws.implicit, ws.C0)
    else:
        def rk4(n, h):
            kern.rk4_advance(mk, d, y, n, h, exc, exc)

    def many_steps():
        y[:] = y0
        failed[:] = False
        rk4(n_steps, dt)

    def live_kernel():
        y[:] = y0
        rk4(LIVE_SUBSTEPS, dt)

    st_live = st.copy()

    def live_call():  # as the estimator: integrate.advance over one IMU interval of LIVE_SUBSTEPS*dt
        st_live.y[:] = y0
        integrate.advance(m, st_live, exc, exc, LIVE_SUBSTEPS * dt, dt=dt)

    many_steps()  # warm caches
    t_steps = timings(many_steps, 5, repeats) / n_steps
    res = Result(
        name=m.name, nb=m.nb, ne=ne, nj=len(m.joint_names), nc=len(m.contact_names), dt=dt,
        deriv_call_us=1e6 * median_time(one_derivative, 20000, repeats),
        deriv_loop_us=1e6 * median_time(loop_derivatives, 1, repeats) / n_loop,
        step_us=1e6 * float(np.median(t_steps)),
        step_min_us=1e6 * float(np.min(t_steps)),
        live_kernel_us=1e6 * median_time(live_kernel, 5000, repeats),
        live_call_us=1e6 * median_time(live_call if kern is K else live_kernel, 5000, repeats),
        numpy_us=1e6 * median_time(lambda: derivative_numpy(m, y0, exc, failed), 500, repeats),
    )
    # the numpy and numba derivatives agree at the benchmark state (sanity, not a test)
    ref = np.zeros(m.ny)
    kern.derivative(mk, d, y0, exc, ref)
    got = derivative_numpy(m, y0, exc, failed)
    nz = ref != 0
    err = float(np.max(np.abs(got - ref)[nz] / np.abs(ref[nz]))) if np.any(nz) else 0.0
    print(f"  {m.name}: nb={m.nb} lines={ne} joints={res.nj} contacts={res.nc}; {active}/{m.ny} derivative "
          f"entries nonzero; numpy vs numba max rel. diff {err:.1e}")
    print(f"  {rep.text()}")
    print(f"  numba derivative {res.deriv_loop_us:.2f} us in a compiled loop, {res.deriv_call_us:.2f} us per "
          f"Python call; RK4 step {res.step_us:.2f} us (median; fastest repeat {res.step_min_us:.2f} us); "
          f"{LIVE_SUBSTEPS}-substep call {res.live_kernel_us:.1f} us (kernel) / {res.live_call_us:.1f} us "
          f"(integrate.advance); numpy derivative {res.numpy_us:.0f} us")
    return res


def cold_compile_time() -> float | None:
    """First-call time with an empty numba cache (a fresh process compiling every kernel)."""
    with tempfile.TemporaryDirectory() as d:
        env = dict(os.environ, NUMBA_CACHE_DIR=d)
        code = "from cspine_ros.model.integrate import compile_time; print(compile_time())"
        r = subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=env, capture_output=True, text=True)
        if r.returncode != 0:
            print(r.stderr)
            return None
        return float(r.stdout.strip().splitlines()[-1])


def load_seed(path: Path) -> tuple[Model | None, str]:
    """The seed model, or None and why not. A model whose configured dt is beyond its own RK4
    stability limit is loaded without that check: the benchmark runs at the recommended dt."""
    if not path.exists():
        return None, f"skipped: {path} does not exist"
    try:
        return load_model(path), ""
    except ModelFileError as exc:
        if exc.key != "dt":
            return None, f"skipped: {path} does not load: {exc}"
        try:
            return load_model(path, check_dt=False), f"NOTE: {exc} -- loaded without the dt check; benchmarked at " \
                "the recommended dt"
        except Exception as exc2:  # report and go on: the benchmark informs, it does not gate
            return None, f"skipped: {path} does not load: {exc2}"
    except Exception as exc:
        return None, f"skipped: {path} does not load: {exc}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=9, help="repeats per figure (median reported)")
    ap.add_argument("--cold", action="store_true", help="also measure a cold-cache compile in a subprocess")
    ap.add_argument("--model", type=Path, default=SEED_MODEL, help="model file for (b)")
    ap.add_argument("--lines", type=int, default=100, help="line elements of the synthetic model")
    ap.add_argument("--kernels", type=Path, default=None,
                    help="benchmark an alternative kernels module (same KModel/KData kernel signatures)")
    a = ap.parse_args()

    print(f"# engine benchmark -- {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, "
          f"python {platform.python_version()}, numpy {np.__version__}, numba {__import__('numba').__version__}; "
          f"load average {os.getloadavg()[0]:.2f} (other processes on these CPUs inflate wall times)")
    t_first = integrate.compile_time()
    print(f"numba first call of every kernel (compile, or load from the cache "
          f"{os.environ.get('NUMBA_CACHE_DIR', '<default>')}): {t_first:.2f} s")
    if a.cold:
        tc = cold_compile_time()
        print(f"numba first call with an empty cache (full compile, fresh process): "
              f"{'failed' if tc is None else f'{tc:.2f} s'}")
    kern = _load_kernels(a.kernels)
    t0 = time.perf_counter()
    if a.kernels is not None:
        print(f"alternative kernels {a.kernels} (compiled on first use below)")
    loop = _derivative_loop_factory(kern)

    results = []
    print("\n(a) synthetic model")
    results.append(("(a) synthetic", bench_model(compile_model(synthetic_tree(a.lines)), a.repeats, loop, kern)))
    print(f"\n(b) seed model {a.model}")
    mb, why = load_seed(a.model)
    if why:
        print(f"  {why}")
    if mb is not None:
        results.append((f"(b) {a.model.name}", bench_model(mb, a.repeats, loop, kern)))
    if a.kernels is not None:
        print(f"\n(total time with the alternative kernels, compile included: {time.perf_counter() - t0:.1f} s)")

    print("\n| model | bodies / lines / joints / contacts | recommended dt | derivative, numba | "
          "derivative, numpy | numpy / numba | RK4 step | 5-substep call | real-time factor |")
    print("|---|---|---|---|---|---|---|---|---|")
    for label, r in results:
        print(f"| {label} | {r.nb} / {r.ne} / {r.nj} / {r.nc} | {r.dt * 1e6:g} µs | "
              f"{r.deriv_loop_us:.2f} µs ({r.deriv_call_us:.2f} µs per Python call) | {r.numpy_us:.0f} µs | "
              f"{r.speedup:.0f}× ({r.speedup_call:.0f}× per call) | {r.step_us:.2f} µs | "
              f"{r.live_call_us:.1f} µs | {r.rtf:.2f} ({r.rtf_live:.2f} live) |")
    extra = f" --kernels {a.kernels}" if a.kernels is not None else ""
    print(f"\nCommand: `NUMBA_CACHE_DIR=.numba_cache .venv/bin/python benchmarks/bench_engine.py{extra}`; "
          f"medians of {a.repeats} runs (time.perf_counter). RK4 step: 2000 steps per rk4_advance call. "
          f"5-substep call: integrate.advance over {LIVE_SUBSTEPS} recommended steps, as the live estimator "
          "calls it per IMU sample. Real-time factor = simulated s per wall s at the recommended dt "
          "(live: including that call's overhead).")
    for label, r in results:
        ok_step = r.step_us <= TARGET_US_PER_STEP
        ok_fast = r.speedup >= TARGET_SPEEDUP
        note = "" if label.startswith("(a)") else " (the targets are stated for (a))"
        print(f"{label}: RK4 step {r.step_us:.2f} µs vs target ≤ {TARGET_US_PER_STEP:g} µs: "
              f"{'met' if ok_step else 'MISSED'}; numpy/numba {r.speedup:.0f}× vs target ≥ {TARGET_SPEEDUP:g}×: "
              f"{'met' if ok_fast else 'MISSED'}{note}")


if __name__ == "__main__":
    main()
