"""Run folders are data: nothing palop writes goes through a link, or lands outside its folder."""

import json
import os

import pytest

from palop.errors import ConfigError
from palop.safeio import UnsafePathError, atomic_write, open_nofollow


def test_atomic_write_never_follows_a_link(tmp_path):
    outside = tmp_path / "outside.txt"
    outside.write_text("keep")
    run = tmp_path / "run"
    run.mkdir()
    (run / "summary.json").symlink_to(outside)
    for data in ("{}", b"{}"):  # text and bytes (a crop's way) alike
        with pytest.raises(UnsafePathError, match="symbolic link"):
            atomic_write(run / "summary.json", data)
    assert outside.read_text() == "keep" and not [p for p in run.iterdir() if p.name.endswith(".tmp")]
    atomic_write(run / "crop.png", b"\x89PNG", sync=False)
    assert (run / "crop.png").read_bytes() == b"\x89PNG"
    (run / "summary.json").unlink()
    # an old-style temporary name planted as a link is never opened: the temporary is a new name
    (run / "summary.json.tmp").symlink_to(outside)
    atomic_write(run / "summary.json", "{}")
    assert outside.read_text() == "keep" and json.loads((run / "summary.json").read_text()) == {}
    assert [p.name for p in run.iterdir() if p.name.endswith(".tmp") and not p.is_symlink()] == []
    with pytest.raises(UnsafePathError):
        open_nofollow(run / "summary.json.tmp")  # the lock file's way of opening: no link followed
    assert outside.read_text() == "keep"


def test_links_planted_at_every_file_of_a_run_and_an_experiment_touch_nothing_outside(tmp_path):
    """A grid experiment cell, then links planted at each file palop writes again there (the lock, the
    trace's companions, config, summary, map, checkpoint, evaluation, done, report, viewer, the tables):
    each write is refused or lands inside, and the file outside is never changed."""
    pytest.importorskip("matplotlib")
    from palop.evaluate.report import write_report
    from palop.evaluate.viewer import write_view
    from palop.experiments import load_config, run_experiment
    from palop.rundir import RunDir

    outside = tmp_path / "outside.txt"
    outside.write_text("keep")
    from helpers import grid_experiment

    cfg = load_config(grid_experiment(tmp_path / "x.toml", tmp_path / "e", iterations=60))
    run_experiment(cfg, workers=1)
    cell = tmp_path / "e" / "grid_1" / "paper-gtd-0"
    rd = RunDir(cell / "run")
    targets = [rd.summary, rd.evaluation, rd.checkpoint, rd.map(0), RunDir(cell).done, cell / "cell.json",
               rd.root / "report.html", rd.root / "view.html", tmp_path / "e" / "summary.json",
               tmp_path / "e" / "cells.csv", tmp_path / "e" / "table.md", tmp_path / "e" / "aggregate.json",
               rd.lockfile]
    for t in targets:
        if t.exists():
            t.unlink()
        t.symlink_to(outside)
        t.with_name(t.name + ".tmp").symlink_to(outside)  # the old temporary names, planted too
    with pytest.raises(ConfigError):
        write_report(rd.root)
    with pytest.raises(ConfigError):
        write_view(rd.root)
    with pytest.raises(ConfigError):
        from palop.experiments.protocol import aggregate

        aggregate(cfg)
    with pytest.raises(ConfigError):
        with rd.lock():
            pass
    assert outside.read_text() == "keep"
    assert all(t.is_symlink() for t in targets)  # refused, not replaced
    assert os.stat(outside).st_nlink == 1


@pytest.mark.parametrize("name", ["trace.jsonl", "dataset.sqlite", "frames.sqlite", "images", "models"])
def test_a_resume_refuses_a_run_whose_files_are_links(tmp_path, name):
    """The files a resumed run appends to or opens for writing (the trace, the SQLite indexes, the
    crop and model folders), planted as links, stop the resume before anything is written there."""
    import shutil

    from helpers import run_config

    from palop.agent import run_agent

    outside = tmp_path / "outside"
    run_agent(run_config("grid_0", 30, "lamp:lit", env="grid"), tmp_path / "run")
    cfg = json.loads((tmp_path / "run" / "config.json").read_text())
    cfg["run"]["agent"]["budget"]["iterations"] = 200  # budget left: the run can be resumed
    (tmp_path / "run" / "config.json").write_text(json.dumps(cfg))
    target = tmp_path / "run" / name
    if target.is_dir():
        shutil.move(target, outside)
    elif target.exists():
        shutil.move(target, outside)
    else:
        outside.write_text("keep")
    before = sorted(p.name for p in outside.iterdir()) if outside.is_dir() else outside.read_bytes()
    target.symlink_to(outside)
    try:  # refused, or (a run that never writes there: models without training) nothing written there
        run_agent(run_config("grid_0", 60, "lamp:lit", env="grid"), tmp_path / "run", resume=True)
        assert name == "models"
    except ConfigError as e:
        assert "symbolic link" in str(e)
    after = sorted(p.name for p in outside.iterdir()) if outside.is_dir() else outside.read_bytes()
    assert after == before
