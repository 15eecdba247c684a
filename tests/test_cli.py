from pathlib import Path

import numpy as np
import pytest

from typer.testing import CliRunner

from palop.cli import app
from palop.pddl import Pair, write_problem

from helpers import compiled

runner = CliRunner()


def test_domains_and_planners():
    r = runner.invoke(app, ["domains"])
    assert r.exit_code == 0 and "household" in r.output
    r = runner.invoke(app, ["planners"])
    assert r.exit_code == 0 and "fd-translate" in r.output


def test_extend_then_plan(tmp_path: Path):
    pairs = tmp_path / "pairs.txt"
    pairs.write_text("television toggled\n")
    r = runner.invoke(app, ["extend", "household", "--pairs", str(pairs), "-o", str(tmp_path / "out")])
    assert r.exit_code == 0, r.output
    dom = tmp_path / "out" / "domain.pddl"
    assert dom.exists() and "(:action observe" in dom.read_text()
    c = compiled("fast", [Pair("television", "toggled")])
    prob = tmp_path / "p.pddl"
    prob.write_text(write_problem(c.problem({"tv0": "television"}, {("has_type", "tv0", "t_television")})))
    for planner in ("palop", "fd"):
        r = runner.invoke(app, ["plan", str(dom), str(prob), "--planner", planner, "--timeout", "30"])
        assert r.exit_code == 0, r.output
        assert "(go_close_to tv0)" in r.output and "valid" in r.output


def test_errors_are_one_line_without_traceback(tmp_path: Path):
    bad = tmp_path / "bad.pddl"
    bad.write_text("(define (domain d)\n  (:predicates (p ?x))\n  (:action a :parameters (?x) :effect (q ?x)))\n")
    r = runner.invoke(app, ["extend", str(bad), "--pairs", str(bad), "-o", str(tmp_path / "o")])
    assert r.exit_code == 1
    assert "bad.pddl:3:" in r.output and "Traceback" not in r.output
    pairs = tmp_path / "pairs.txt"
    pairs.write_text("spaceship dirty\n")
    r = runner.invoke(app, ["extend", "household", "--pairs", str(pairs), "-o", str(tmp_path / "o")])
    assert r.exit_code == 1 and "spaceship" in r.output
    r = runner.invoke(app, ["plan", str(bad), str(bad), "--planner", "nope"])
    assert r.exit_code != 0 and "Traceback" not in r.output


def test_symbolic_demo():
    r = runner.invoke(app, ["demo", "--symbolic"])
    assert r.exit_code == 0, r.output
    assert "(train television toggled not_toggled)" in r.output


def test_sim_cli_scenes_and_render(tmp_path):
    from palop.sim.gl import choose_backend

    choose_backend()
    pytest.importorskip("mujoco")
    r = runner.invoke(app, ["sim", "scenes", "--split", "test"])
    assert r.exit_code == 0, r.output
    lines = r.output.strip().splitlines()
    assert len(lines) == 20 and all(" test " in ln for ln in lines)
    r = runner.invoke(app, ["sim", "scenes", "--split", "nope"])
    assert r.exit_code == 1 and "--split" in r.output
    out = tmp_path / "k.png"
    r = runner.invoke(app, ["sim", "render", "kitchen_25", "-o", str(out), "--width", "96", "--height", "64"])
    assert r.exit_code == 0, r.output
    from PIL import Image

    im = Image.open(out)
    assert im.size == (96, 64) and len(np.unique(np.asarray(im).reshape(-1, 3), axis=0)) > 20  # a real picture, not a blank
    r = runner.invoke(app, ["sim", "render", "kitchn_00", "-o", str(out)])
    assert r.exit_code == 1 and "kitchn_00" in r.output and "did you mean" in r.output, r.output


def test_run_trace_dataset_cli(tmp_path):
    from palop.sim.gl import choose_backend

    choose_backend()
    pytest.importorskip("mujoco")
    out = tmp_path / "run"
    args = ["run", "--scene", "bathroom_25", "--pairs", "faucet:toggled", "--iterations", "200", "--out", str(out)]
    r = runner.invoke(app, args)
    assert r.exit_code == 0, r.output
    assert "samples saved" in r.output and "(faucet, toggled)" in r.output
    r = runner.invoke(app, args)
    assert r.exit_code == 1 and "--resume" in r.output
    r = runner.invoke(app, ["trace", str(out)])
    assert r.exit_code == 0 and "go_close_to" in r.output, r.output
    r = runner.invoke(app, ["dataset", "stats", str(out)])
    assert r.exit_code == 0 and "faucet" in r.output
    r = runner.invoke(app, ["dataset", "export", str(out), "--imagefolder", str(tmp_path / "ex")])
    assert r.exit_code == 0 and list((tmp_path / "ex" / "faucet-toggled").glob("*/*.png"))
    r = runner.invoke(app, ["run", "--pairs", "faucet:flying", "--out", str(tmp_path / "x")])
    assert r.exit_code == 1 and "faucet:flying" in r.output
    r = runner.invoke(app, ["trace", str(tmp_path / "nowhere")])
    assert r.exit_code == 1 and "no trace" in r.output
