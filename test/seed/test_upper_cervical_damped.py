"""The seed model with physiological joint damping (config/upper_cervical_damped.yaml, a labelled variant):
the seed's file but the joints' rotational damping, its implicit integration matches the explicit solution
at a step 125x larger, the equilibrium holds, and the NBDL scores are a regression."""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml

from cspine_ros.model import Excitation, advance, compile_model, load_model, neutral_state
from cspine_ros.model import integrate as I
from cspine_ros.model import kernels as K
from cspine_ros.model.equilibrium import static_equilibrium
from cspine_ros.model.stability import stability_report
from cspine_ros.paths import model_path, share_dir

G = 9.80665


@pytest.fixture(scope="module")
def damped():
    m = load_model(model_path("upper_cervical_damped"))
    mt, s, rep = static_equilibrium(m)
    return m, mt, s, rep


def test_it_is_the_seed_but_the_joints_rotational_damping():
    seed = yaml.safe_load(model_path("upper_cervical").read_text())
    var = yaml.safe_load(model_path("upper_cervical_damped").read_text())
    assert var["name"] == "upper_cervical_damped"
    for js, jv in zip(seed["elements"]["joints"], var["elements"]["joints"], strict=True):
        k = np.array(jv["rotational_stiffness"]["value"])
        assert np.allclose(jv["rotational_damping"]["value"], 0.1 * k, rtol=1e-3, atol=1e-5)  # the rule, c/k = 0.1 s
        assert "0.1 s" in jv["rotational_damping"]["source"]
        assert jv["rotational_damping_integration"] == "implicit"
        rest = {k_: v for k_, v in jv.items() if k_ not in ("rotational_damping", "rotational_damping_integration")}
        assert rest == {k_: v for k_, v in js.items() if k_ != "rotational_damping"}
    for key in ("bodies", "dt", "activation"):
        assert var.get(key) == seed.get(key)
    for kind in ("muscles", "ligaments", "discs", "contacts"):
        assert var["elements"][kind] == seed["elements"][kind]


def test_the_damping_needs_the_implicit_scheme(damped):
    """Explicitly this damping needs a step under 1 us (bone-only 13 g C1); the explicit part keeps the seed's."""
    m, _, _, _ = damped
    tree = yaml.safe_load(model_path("upper_cervical_damped").read_text())
    for j in tree["elements"]["joints"]:
        j.pop("rotational_damping_integration")
    explicit = compile_model(tree, check_dt=False)
    assert stability_report(explicit).stable_dt < 2e-6
    assert m.dt <= 0.5 * stability_report(m).stable_dt


def test_implicit_at_the_configured_step_matches_explicit_at_a_125x_smaller_one():
    """15 g oblique pulse from the neutral posture, 200 ms (3 ligaments fail in it): at 50 us the head CG is
    within 0.05 mm of explicit RK4 at 0.4 us (measured 0.0067 mm), with the same ligaments failed."""
    tree = yaml.safe_load(model_path("upper_cervical_damped").read_text())
    mi = compile_model(tree, check_dt=False)
    for j in tree["elements"]["joints"]:
        j.pop("rotational_damping_integration")
    me = compile_model(tree, check_dt=False)

    def exc(t):
        e = np.zeros(K.EXC_SIZE)
        p = 15 * G * np.sin(np.pi * (t - 0.01) / 0.1) ** 2 if 0.01 < t < 0.11 else 0.0
        e[0] = e[1] = p * np.sqrt(0.5)
        e[2] = G
        return e

    def run(m, dt):
        s = neutral_state(m)
        ys = [s.y.copy()]
        for t in np.linspace(0.0, 0.2, 41)[1:]:
            s = I.advance_to(m, s, t, exc, dt=dt)
            ys.append(s.y.copy())
        return np.array(ys), s.failed.copy()

    truth, f_truth = run(me, 0.4e-6)
    y, f = run(mi, mi.dt)
    assert f_truth.any() and np.array_equal(f, f_truth)
    assert np.max(np.abs(y[:, 0:3] - truth[:, 0:3])) < 5e-5


def test_equilibrium_holds_for_two_seconds(damped):
    _, mt, s, _ = damped
    st = s.copy()
    exc = Excitation.rest()
    for _ in range(20):
        advance(mt, st, exc, exc, 0.1)
    drift = max(np.linalg.norm(st.position(i) - s.position(i)) for i in range(mt.nb))
    assert drift < 0.5e-3, drift


def test_nbdl_run_reproduces_stored_scores(damped):
    """Regression: the five subjects give validation/upper_cervical_damped/scores.json (the README quotes it).
    After a deliberate model change: `make validate`."""
    from cspine_ros.validation import validate

    stored = json.loads((share_dir() / "validation" / "upper_cervical_damped" / "scores.json").read_text())
    _, mt, s, _ = damped
    res, _ = validate(mt, s, tuple(r["test_id"] for r in stored["subjects"]))
    for r, want in zip(res, stored["subjects"], strict=True):
        for got, w in zip(r.channels, want["channels"], strict=True):
            assert got.iso_vs_subject == pytest.approx(w["iso_vs_subject"], abs=1e-6)
            assert got.model_peak == pytest.approx(w["model_peak"], rel=1e-6)
        assert [f[0] for f in r.ligament_failures] == [f[0] for f in want["ligament_failures"]]
        assert r.hic15_model == pytest.approx(want["hic15_model"], rel=1e-6)


def test_fewer_failures_and_lower_accelerations_than_the_seed():
    """What the physiological damping changes, from the two stored validations (both computed by
    cspine-validate, regression-tested above and in test_upper_cervical.py)."""
    seed = json.loads((share_dir() / "validation" / "upper_cervical" / "scores.json").read_text())
    var = json.loads((share_dir() / "validation" / "upper_cervical_damped" / "scores.json").read_text())
    n_seed = sum(len(r["ligament_failures"]) for r in seed["subjects"])
    n_var = sum(len(r["ligament_failures"]) for r in var["subjects"])
    assert n_var < n_seed
    err = {c["channel"]: c["mean_abs_peak_error"] for c in var["channels"]}
    err_seed = {c["channel"]: c["mean_abs_peak_error"] for c in seed["channels"]}
    for ch in ("Head_XAccel", "Head_YrotAccel"):
        assert err[ch] < err_seed[ch]
