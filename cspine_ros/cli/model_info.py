"""cspine-model: check a model file and report its RK4 stability limit and recommended step.

Loads and validates the file (an invalid entry is reported with its key path and allowed range, exit
2), prints what it contains, linearises it at the neutral posture (and, with --equilibrium, at the
model's own 1 g equilibrium, which is where the estimator starts) and reports the largest RK4-stable
step and the recommended one (cspine_ros.model.stability). Exit 1 when the configured dt exceeds the
limit, 0 otherwise.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from cspine_ros.paths import default_model_path


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="cspine-model", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("model", type=Path, nargs="?", default=default_model_path(),
                    help="model YAML (default: the seed model)")
    ap.add_argument("--equilibrium", action="store_true",
                    help="also linearise at the 1 g equilibrium (muscle tone solve; a few seconds)")
    ap.add_argument("--json", action="store_true", help="print one JSON object instead of text")
    a = ap.parse_args(argv)

    from cspine_ros.model import ModelFileError, load_model
    from cspine_ros.model.model import KIND_NAMES
    from cspine_ros.model.stability import stability_report

    try:
        model = load_model(a.model, check_dt=False)
    except ModelFileError as exc:
        print(f"cspine-model: {exc}", file=sys.stderr)
        return 2
    kinds = [KIND_NAMES[int(k)] for k in model.line_i[:, 0]]
    reports = {"neutral": stability_report(model)}
    if a.equilibrium:
        from cspine_ros.model.equilibrium import static_equilibrium

        mt, state, _ = static_equilibrium(model)
        reports["equilibrium"] = stability_report(mt, state)
    limit = min(r.stable_dt for r in reports.values())
    ok = bool(model.dt <= limit)
    implicit = [n for n, f in zip(model.joint_names, model.joint_implicit, strict=True) if f] \
        if model.joint_implicit.size else []
    info = {
        "file": str(a.model),
        "name": model.name,
        "bodies": {n: float(m) for n, m in zip(model.body_names, model.mass, strict=True)},
        "line_elements": {k: kinds.count(k) for k in ("muscle", "ligament", "disc")},
        "joints": list(model.joint_names),
        "contacts": list(model.contact_names),
        "dt": model.dt,
        "stability": {where: {"max_abs_eigenvalue": float(r.max_abs_eig), "stable_dt": float(r.stable_dt),
                              "recommended_dt": float(r.recommended_dt)} for where, r in reports.items()},
        "dt_within_limit": ok,
        "implicit_damping_joints": implicit,
    }
    if a.json:
        print(json.dumps(info, indent=1))
        return 0 if ok else 1
    masses = ", ".join(f"{n} {m * 1e3:.4g} g" for n, m in info["bodies"].items())
    counts = ", ".join(f"{v} {k}{'s' if v != 1 else ''}" for k, v in info["line_elements"].items())
    print(f"{a.model}: model {model.name!r}")
    print(f"  bodies: {masses}")
    print(f"  line elements: {counts}; joints: {len(model.joint_names)}; contacts: {len(model.contact_names)}")
    if implicit:
        print(f"  rotational damping integrated implicitly (not in the stable step below) at {len(implicit)} joints: "
              + ", ".join(implicit))
    for where, r in reports.items():
        print(f"  at the {where} state: {r.text()}")
    verdict = "within" if ok else "BEYOND"
    print(f"  configured dt {model.dt * 1e6:g} us: {verdict} the RK4 stability limit {limit * 1e6:.1f} us"
          + ("" if ok else f"; use dt <= {np.floor(limit * 1e7) / 10:.1f} us (recommended "
                            f"{min(r.recommended_dt for r in reports.values()) * 1e6:g} us)"))
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
