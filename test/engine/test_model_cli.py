"""cspine-model: the model checker's report and exit codes."""

from __future__ import annotations

import json

import yaml
from engine_models import Q, three_body_chain

from cspine_ros.cli.model_info import main
from cspine_ros.model import compile_model
from cspine_ros.model.stability import stability_report


def _write(tmp_path, tree, name="m.yaml"):
    p = tmp_path / name
    p.write_text(yaml.safe_dump(tree, sort_keys=False))
    return p


def test_reports_the_stability_limit_and_accepts_a_dt_within_it(tmp_path, capsys):
    tree = three_body_chain()
    rep = stability_report(compile_model(tree, check_dt=False))
    tree["dt"] = Q(float(0.9 * rep.stable_dt), "s")
    assert main([str(_write(tmp_path, tree)), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["line_elements"] == {k: len(tree["elements"].get(k + "s") or []) for k in ("muscle", "ligament", "disc")}
    assert info["joints"] == [j["name"] for j in tree["elements"]["joints"]]
    assert info["stability"]["neutral"]["stable_dt"] == rep.stable_dt
    assert info["stability"]["neutral"]["recommended_dt"] == rep.recommended_dt
    assert info["dt_within_limit"] is True


def test_a_dt_beyond_the_limit_exits_1_and_says_the_limit(tmp_path, capsys):
    tree = three_body_chain()
    rep = stability_report(compile_model(tree, check_dt=False))
    tree["dt"] = Q(float(1.5 * rep.stable_dt), "s")
    assert main([str(_write(tmp_path, tree))]) == 1
    out = capsys.readouterr().out
    assert "BEYOND the RK4 stability limit" in out
    assert f"{rep.stable_dt * 1e6:.1f} us" in out


def test_an_invalid_file_exits_2_naming_the_key(tmp_path, capsys):
    tree = three_body_chain()
    tree["bodies"][1]["mass"] = Q(-1.0, "kg")
    assert main([str(_write(tmp_path, tree))]) == 2
    err = capsys.readouterr().err
    assert "bodies.c2.mass.value" in err and "allowed" in err
