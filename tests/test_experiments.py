import json

import pytest

from palop.errors import ConfigError, UnknownNameError
from palop.experiments import load_config, plan_cells, run_experiment

pytest.importorskip("mujoco")
pytest.importorskip("torch")


def _cfg(tmp_path, extra=""):
    p = tmp_path / "tiny.toml"
    p.write_text(f"""
[experiment]
name = "tiny"
scenes = ["bathroom_25"]
iterations = 120
pairs = "faucet:toggled"
gt_poses = 60
out = "{tmp_path / 'out'}"
{extra}
""")
    return load_config(p)


def test_config_errors_are_clear(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text("[experiment]\nscenes = ['bathroom_25']\nitrations = 5\n")
    with pytest.raises(ConfigError, match="itrations"):
        load_config(p)
    p.write_text("[experiment]\nscenes = ['bathrom_09']\n")
    with pytest.raises(UnknownNameError, match="bathrom_09"):
        load_config(p)
    p.write_text("[experiment\n")
    with pytest.raises(ConfigError, match="bad.toml"):
        load_config(p)
    cfg = load_config(__import__("pathlib").Path("experiments/paper.toml"))
    cells = plan_cells(cfg)  # 20 test scenes x (GTD, ND) x 3 seeds, and the offline baseline a scene
    assert len(cfg.scenes) == 20 and len(cells) == 140 and cfg.detectors == {"nd": "learned"}
    assert {c.variant for c in cells if c.kind == "agent"} == {"gtd", "nd"}


def test_every_shipped_experiment_config_loads_and_validates():
    from pathlib import Path

    from palop.experiments.protocol import load_config

    shipped = sorted(Path("experiments").glob("*.toml"))
    assert len(shipped) >= 5
    for f in shipped:
        cfg = load_config(f)
        cfg.run.validate()  # the classifier spec, the agent's options: what every cell would run
        assert plan_cells(cfg), f


def test_tiny_experiment_on_ray_local_then_resume_and_a_failed_cell(tmp_path):
    pytest.importorskip("ray")
    cfg = _cfg(tmp_path, 'variants = ["gtd", "broken"]\ndetectors = {broken = "no-such-detector"}\nbaseline = true')
    agg = run_experiment(cfg, executor="ray", workers=2)
    assert agg["cells"] == 3 and agg["done"] == 2, agg["failed"]
    assert [f["key"] for f in agg["failed"]] == ["bathroom_25/broken-0"] and "no-such-detector" in agg["failed"][0]["error"]
    out = tmp_path / "out"
    assert (out / "table.md").exists() and "faucet" in (out / "table.md").read_text()
    data = json.loads((out / "aggregate.json").read_text())
    assert set(data["aggregated"]) == {"gtd", "offline"}
    done = json.loads((out / "bathroom_25" / "gtd-0" / "done.json").read_text())
    assert {"collect_gt", "agent", "evaluate", "total"} <= set(done["seconds"])
    # a rerun skips the finished cells and tries the failed one again
    before = (out / "bathroom_25" / "gtd-0" / "done.json").stat().st_mtime
    agg2 = run_experiment(cfg, executor="local", workers=1)
    assert agg2["done"] == 2 and (out / "bathroom_25" / "gtd-0" / "done.json").stat().st_mtime == before
