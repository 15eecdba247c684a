"""Long integration tests (`make test-slow`): whole pipelines with real training."""

import json
import time

import pytest
from typer.testing import CliRunner

from palop.cli import app

pytestmark = pytest.mark.slow
runner = CliRunner()


def test_run_on_grid_with_the_default_classifier_learns_the_pairs(tmp_path):
    """The issue's command: `palop run --env grid --domain grid --iterations 400`."""
    pytest.importorskip("torch")
    t0 = time.perf_counter()
    r = runner.invoke(app, ["run", "--env", "grid", "--domain", "grid", "--iterations", "400",
                            "--out", str(tmp_path / "run")])
    assert r.exit_code == 0, r.output
    s = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert len(s["learned"]) >= 3 and s["label_accuracy"] == 1.0
    assert all(v["trained"] for v in s["trained"].values())
    assert (tmp_path / "run" / "models").is_dir()
    print(f"grid run: {time.perf_counter() - t0:.1f} s, learned {s['learned']}")


def test_demo_on_grid_end_to_end(tmp_path):
    pytest.importorskip("torch")
    r = runner.invoke(app, ["demo", "--env", "grid", "--iterations", "400", "--out", str(tmp_path / "d")])
    assert r.exit_code == 0, r.output
    ev = json.loads((tmp_path / "d" / "run" / "evaluation.json").read_text())
    assert ev["weighted"]["all"]["pairs"] >= 3
    assert (tmp_path / "d" / "report.html").exists() and "| Painted | vase |" in r.output


def test_smoke_experiment_on_the_household(tmp_path):
    pytest.importorskip("mujoco")
    pytest.importorskip("torch")
    from palop.sim.gl import choose_backend

    choose_backend()
    r = runner.invoke(app, ["experiment", "run", "experiments/smoke.toml", "--out", str(tmp_path / "e"), "--workers", "2"])
    assert r.exit_code == 0, r.output
    agg = json.loads((tmp_path / "e" / "aggregate.json").read_text())
    assert agg["done"] == agg["cells"] == 4 and not agg["failed"]
