"""Every subcommand against bad flags, bad configs and corrupted run directories: a non-zero exit,
one line saying what is wrong, no traceback, nothing changed outside the given directories."""

import pytest
from typer.testing import CliRunner

from helpers import run_config
from palop.cli import app

runner = CliRunner()


@pytest.fixture(scope="module")
def grid_run(tmp_path_factory):
    from palop.agent import run_agent

    root = tmp_path_factory.mktemp("nt")
    run_agent(run_config("grid_0", 60, "lamp:lit", env="grid"), root / "run")
    from palop.evaluate.groundtruth import collect_gt

    collect_gt("grid_0", root / "G", poses=10, env="grid")
    return root


def _check(args, cwd_files_before=None):
    r = runner.invoke(app, args)
    assert r.exit_code != 0, (args, r.output)
    assert r.exception is None or isinstance(r.exception, SystemExit), (args, repr(r.exception))
    assert "Traceback" not in r.output, (args, r.output)
    errors = [line for line in r.output.splitlines() if line.lower().startswith("error:")]  # ours or click's
    assert len(errors) == 1, (args, r.output)
    return r


@pytest.mark.parametrize("args", [
    ["extend", "nosuch.pddl", "-o", "{t}/o"],
    ["extend", "grid", "--encoding", "fancy", "-o", "{t}/o"],
    ["extend", "grid", "--pairs", "lamp:lit,lamp:lit", "-o", "{t}/o"],
    ["plan", "{t}/missing.pddl", "{t}/missing.pddl"],
    ["run", "--env", "grid", "--scene", "../../escaped", "--iterations", "5", "--out", "{t}/r"],
    ["run", "--env", "grid", "--pairs", "lamp:lit,lamp:lit", "--iterations", "5", "--out", "{t}/r"],
    ["run", "--env", "grid", "--iterations", "5", "--resume", "--out", "{t}/nothing-here"],
    ["run", "--env", "nope", "--out", "{t}/r"],
    ["run", "--env", "grid", "--domain", "{t}/missing.pddl", "--out", "{t}/r"],
    ["trace", "{t}/nothing-here"],
    ["dataset", "stats", "{t}/nothing-here"],
    ["dataset", "export", "{t}/nothing-here", "--imagefolder", "{t}/x"],
    ["train", "{t}/nothing-here"],
    ["train", "{t}/nothing-here", "--workers", "-3"],
    ["experiment", "run", "experiments/smoke.toml", "--workers", "-3", "--out", "{t}/e"],
    ["evaluate", "{t}/nothing-here", "--gt", "{t}/nothing-here"],
    ["report", "{t}/nothing-here"],
    ["table", "{t}/nothing-here"],
    ["collect-gt", "--scene", "grid_0", "--env", "nope", "--out", "{t}/g"],
    ["experiment", "run", "{t}/missing.toml"],
    ["sim", "render", "kitchn_00", "-o", "{t}/k.png"],
    ["detector", "eval", "--weights", "{t}/missing.pt", "--data", "{t}/nothing-here"],
])
def test_bad_flags_fail_in_one_line(tmp_path, args):
    before = set(tmp_path.iterdir())
    _check([a.format(t=tmp_path) for a in args])
    assert not (tmp_path.parent / "escaped").exists()
    new = set(tmp_path.iterdir()) - before
    assert not [p for p in new if p.name in ("r", "o", "g")], new  # a failed command leaves no output folder


@pytest.mark.parametrize("damage, args", [
    ("config", ["run", "--resume", "--out", "{run}"]),
    ("trace", ["trace", "{run}"]),
    ("sqlite", ["dataset", "stats", "{run}"]),
    ("sqlite", ["train", "{run}"]),
    ("sqlite", ["evaluate", "{run}", "--gt", "{G}"]),
    ("model", ["evaluate", "{run}", "--gt", "{G}"]),
    ("summary", ["report", "{run}"]),
])
def test_corrupted_run_directories_fail_in_one_line(grid_run, tmp_path, damage, args):
    import shutil

    run = tmp_path / "run"
    shutil.copytree(grid_run / "run", run)
    f = {"config": run / "config.json", "trace": run / "trace.jsonl", "sqlite": run / "dataset.sqlite",
         "summary": run / "summary.json", "model": run / "models" / "lamp-lit.pt"}[damage]
    f.parent.mkdir(parents=True, exist_ok=True)
    if damage == "trace":
        f.write_bytes(b"\x00\x01 not json at all")
    else:
        f.write_bytes(b"{ truncated")
    for extra in ("dataset.sqlite-wal", "dataset.sqlite-shm"):
        (run / extra).unlink(missing_ok=True)
    r = runner.invoke(app, [a.format(run=run, G=grid_run / "G") for a in args])
    if damage == "trace" and r.exit_code == 0:
        return  # a trace's unreadable lines are skipped by design (a kill can cut the last line)
    assert r.exit_code != 0 and "Traceback" not in r.output, (args, r.output)
    assert r.exception is None or isinstance(r.exception, SystemExit), (args, repr(r.exception))
    assert str(f.name) in r.output, (args, r.output)  # the message names the damaged file


def test_a_machine_failure_is_one_line_too(tmp_path):
    """The console entry point: a folder that cannot be made (here under /proc) is one line, no traceback."""
    import subprocess
    import sys

    r = subprocess.run([sys.executable, "-m", "palop.cli", "run", "--env", "grid", "--iterations", "5",
                        "--classifier", "none", "--out", "/proc/palop-cannot-be-here/run"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 1 and "Traceback" not in r.stderr, r.stderr
    assert [line for line in r.stderr.splitlines() if line.startswith("error:")], r.stderr


def test_report_escapes_names_from_the_index(grid_run, tmp_path):
    import shutil
    import sqlite3

    run = tmp_path / "run"
    shutil.copytree(grid_run / "run", run)
    con = sqlite3.connect(run / "dataset.sqlite")
    con.execute("UPDATE samples SET prop='<script>alert(1)</script>'")
    con.commit()
    con.close()
    r = runner.invoke(app, ["report", str(run)])
    assert r.exit_code == 0, r.output
    page = (run / "report.html").read_text()
    assert "<script>alert(1)</script>" not in page and "&lt;script&gt;" in page


def test_stale_temporary_ground_truth_folders_are_removed(tmp_path):
    from palop.config import EnvConfig, GroundTruthConfig, RunConfig
    from palop.pipeline import ground_truth_set

    stale = tmp_path / ".G-999999-1"  # a pid that does not run
    (stale / "images").mkdir(parents=True)
    (stale / "images" / "x.png").write_bytes(b"half")
    g = ground_truth_set(RunConfig(env=EnvConfig("grid", "grid_0"), groundtruth=GroundTruthConfig(poses=5)), tmp_path / "G", seed=1)
    assert g.is_dir() and not stale.exists()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".G-")]


def test_experiment_exits_non_zero_when_a_cell_failed(tmp_path):
    pytest.importorskip("mujoco")
    from palop.sim.gl import choose_backend

    choose_backend()
    from helpers import grid_experiment

    cfg = grid_experiment(tmp_path / "x.toml", tmp_path / "out", iterations=20, poses=5,
                          detectors='{broken = "learned:/no/such/weights.pt"}')
    r = runner.invoke(app, ["experiment", "run", str(cfg), "--workers", "1"])
    assert r.exit_code == 1 and "failed grid_1/paper-broken-0" in r.output, r.output
