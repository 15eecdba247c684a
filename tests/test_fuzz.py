"""A table of bad invocations and damaged run files across the subcommands: each exits non-zero with
one ``error:`` line (or, for a trace line that a kill could have cut, reads past it), never a traceback,
and writes nothing where it was refused."""

import json
import shutil

import pytest
from typer.testing import CliRunner

from helpers import run_config
from palop.cli import app

runner = CliRunner()


@pytest.fixture(scope="module")
def made(tmp_path_factory):
    """A small grid run with a trained-looking model file and recorded frames, a G of its scene, an
    experiment folder with one finished cell."""
    from palop.agent import run_agent
    from palop.evaluate.groundtruth import collect_gt
    from palop.experiments import load_config, run_experiment

    root = tmp_path_factory.mktemp("fuzz")
    run_agent(run_config("grid_0", 60, "lamp:lit", env="grid"), root / "run")
    collect_gt("grid_0", root / "G", poses=10, env="grid")
    from helpers import grid_experiment

    run_experiment(load_config(grid_experiment(root / "x.toml", root / "e")), workers=1)
    return root


def _one_error_line(args, allow_ok=False):
    r = runner.invoke(app, args)
    assert "Traceback" not in r.output, (args, r.output)
    assert r.exception is None or isinstance(r.exception, SystemExit), (args, repr(r.exception))
    if allow_ok and r.exit_code == 0:
        return r
    assert r.exit_code != 0, (args, r.output)
    errors = [line for line in r.output.splitlines() if line.lower().startswith("error:")]
    assert len(errors) == 1, (args, r.output)
    return r


BAD = [
    # sizes and numbers out of range, with their caps
    ["extend", "grid", "-o", "{t}/o", "--problem", "1000000000"],
    ["demo", "--symbolic", "--objects", "1000000"],
    ["run", "--env", "grid", "--iterations", "5", "--seed", "-1", "--out", "{t}/r"],
    ["run", "--env", "grid", "--iterations", "5", "--set", "groundtruth.poses=1000000000000", "--out", "{t}/r"],
    ["run", "--env", "grid", "--iterations", "5", "--env-option", "gridSize=1e-9", "--out", "{t}/r"],
    ["run", "--env", "grid", "--iterations", "5", "--env-option", "cameraHeight=NaN", "--out", "{t}/r"],
    ["run", "--env", "household", "--iterations", "5", "--env-option", "cameraHeight=NaN", "--out", "{t}/r"],
    ["run", "--env", "household", "--iterations", "5", "--env-option", "nosuch=1", "--out", "{t}/r"],
    ["run", "--env", "grid", "--iterations", "5", "--env-option", "width=wide", "--out", "{t}/r"],
    ["run", "--env", "grid", "--iterations", "5", "--env-option", "notkeyvalue", "--out", "{t}/r"],
    ["run", "--env", "grid", "--iterations", "5", "--detector", "learned:/etc/passwd", "--out", "{t}/r"],
    ["run", "--env", "grid", "--iterations", "5", "--detector", "noisy:miss=2", "--out", "{t}/r"],
    ["run", "--env", "grid", "--iterations", "5", "--classifier", "resnet18:epochs=zero", "--out", "{t}/r"],
    ["run", "--env", "grid", "--iterations", "5", "--set", "agent.planning.timeout=nan", "--out", "{t}/r"],
    ["run", "--env", "grid", "--iterations", "5", "--set", "agent.nosuch=1", "--out", "{t}/r"],
    ["run", "--env", "grid", "--iterations", "5", "--method", "nosuch", "--out", "{t}/r"],
    ["run", "--env", "grid", "--iterations", "5", "--config", "{t}/missing.toml", "--out", "{t}/r"],
    ["config", "--set", "agent.observe.views=abc"],
    ["config", "--set", "agent.observe=3"],
    ["config", "--method", "{t}/missing.toml"],
    ["collect-gt", "--scene", "grid_0", "--env", "grid", "--seed", "-1", "--out", "{t}/g"],
    ["collect-gt", "--scene", "grid_0", "--env", "grid", "--poses", "0", "--out", "{t}/g"],
    ["sim", "render", "kitchen_00", "--seed", "-1", "-o", "{t}/k.png"],
    ["sim", "render", "kitchen_00", "-o", "{t}/k.txt"],
    ["detector", "collect", "--split", "val", "--seed", "-1", "--out", "{t}/d"],
    ["detector", "collect", "--split", "nosplit", "--out", "{t}/d"],
    ["train", "{t}/nothing-here", "--lr", "nan"],
    ["experiment", "run", "experiments/smoke.toml", "--seeds", "a,b", "--out", "{t}/e"],
    ["experiment", "run", "experiments/smoke.toml", "--variants", "nope-gtd", "--out", "{t}/e"],
    ["experiment", "run", "experiments/smoke.toml", "--method", "nosuch", "--out", "{t}/e"],
    ["experiment", "run", "experiments/smoke.toml", "--executor", "slurm", "--out", "{t}/e"],
    ["experiment", "compare", "{t}/nothing-here", "{t}/nothing-here"],
    ["experiment", "gap", "{t}/nothing-here"],
    ["experiment", "runs", "{t}/nothing-here"],
    ["experiment", "noise-sweep", "--levels", "0,2", "--out", "{t}/n"],
    ["experiment", "noise-sweep", "--levels", "a", "--out", "{t}/n"],
    ["plan", "{t}/empty.pddl", "{t}/empty.pddl"],
    ["extend", "{t}/latin1.pddl", "-o", "{t}/o"],
    ["extend", "grid", "--pairs", "{t}/latin1.txt", "-o", "{t}/o"],
    ["extend", "/dev/zero", "-o", "{t}/o"],
    ["view", "{t}/nothing-here"],
    ["report", "{t}/nothing-here"],
]


@pytest.mark.parametrize("args", BAD, ids=lambda a: " ".join(a)[:60])
def test_bad_invocations_fail_in_one_line_and_write_nothing(tmp_path, args):
    (tmp_path / "empty.pddl").write_text("")
    (tmp_path / "latin1.pddl").write_bytes("(define (domain caf\xe9))".encode("latin-1"))
    (tmp_path / "latin1.txt").write_bytes("lamp lit\xe9\n".encode("latin-1"))
    before = set(tmp_path.iterdir())
    _one_error_line([a.format(t=tmp_path) for a in args])
    new = set(tmp_path.iterdir()) - before
    assert not [p for p in new if p.name in ("r", "o", "g", "d", "e", "n", "k.txt")], new


TRACE_LINES = [b"[1, 2]\n", b"3\n", b"null\n", b"Infinity\n", b'"a string"\n', b"\xff\xfe not utf-8\n",
               b'{"event": "action", "iteration": "many"}\n', b'{"event": "action", "action": 7}\n']


@pytest.mark.parametrize("line", TRACE_LINES, ids=lambda b: repr(b)[:20])
@pytest.mark.parametrize("cmd", ["trace", "view", "resume"])
def test_damaged_trace_lines_are_read_past_or_named(made, tmp_path, line, cmd):
    run = tmp_path / "run"
    shutil.copytree(made / "run", run)
    with open(run / "trace.jsonl", "ab") as fh:
        fh.write(line)
    args = {"trace": ["trace", str(run)], "view": ["view", str(run), "-o", str(tmp_path / "v.html")],
            "resume": ["run", "--resume", "--out", str(run)]}[cmd]
    _one_error_line(args, allow_ok=True)


@pytest.mark.parametrize("damage, args", [
    ("map", ["view", "{run}", "-o", "{t}/v.html"]),
    ("frames", ["view", "{run}", "-o", "{t}/v.html"]),
    ("config-list", ["view", "{run}", "-o", "{t}/v.html"]),
    ("config-list", ["report", "{run}", "-o", "{t}/r.html"]),
    ("config-list", ["run", "--resume", "--out", "{run}"]),
    ("model-no-config", ["evaluate", "{run}", "--gt", "{G}"]),
    ("checkpoint", ["run", "--resume", "--out", "{run}"]),
    ("sqlite", ["view", "{run}", "-o", "{t}/v.html"]),
    ("done", ["experiment", "summary", "{e}"]),
    ("cell-config", ["experiment", "summary", "{e}"]),
    ("table-list", ["table", "{t}/list.json"]),
])
def test_damaged_run_files_fail_in_one_line(made, tmp_path, damage, args):
    import numpy as np

    run, e = tmp_path / "run", tmp_path / "e"
    shutil.copytree(made / "run", run)
    shutil.copytree(made / "e", e)
    cell = e / "grid_1" / "paper-gtd-0"
    if damage == "map":
        next(run.glob("map-*.npz")).write_bytes(b"PK not a zip")
    elif damage == "frames":
        (run / "frames.sqlite").write_bytes(b"not sqlite at all" * 10)
    elif damage == "config-list":
        (run / "config.json").write_text("[1, 2, 3]")
    elif damage == "model-no-config":
        (run / "models").mkdir(exist_ok=True)
        import torch

        torch.save({"weights": torch.zeros(3)}, run / "models" / "lamp-lit.pt")
    elif damage == "checkpoint":
        np.savez(run / "checkpoint.npz", state=np.frombuffer(b'{"format": 3}', np.uint8))
    elif damage == "sqlite":
        (run / "dataset.sqlite").write_bytes(b"{ truncated")
        for extra in ("dataset.sqlite-wal", "dataset.sqlite-shm"):
            (run / extra).unlink(missing_ok=True)
    elif damage == "done":
        (cell / "done.json").write_text('{"cell": 3}')
    elif damage == "cell-config":
        (cell / "done.json").write_text("[]")
    elif damage == "table-list":
        (tmp_path / "list.json").write_text(json.dumps([1, 2]))
    _one_error_line([a.format(run=run, G=made / "G", e=e, t=tmp_path) for a in args])
