"""The config tree: TOML and dicts load into it, bad keys and value types are named, runs save it."""

import json

import pytest

from palop.config import AgentConfig, RunConfig, from_dict
from palop.errors import ConfigError, UnknownNameError
from palop.experiments import load_config


def _toml(tmp_path, text):
    p = tmp_path / "x.toml"
    p.write_text(text)
    return p


def test_from_dict_names_bad_keys_and_types():
    cfg = from_dict(RunConfig, {"agent": {"iterations": 300, "close_distance": 1}, "env": {"name": "grid"}})
    assert cfg.agent.iterations == 300 and cfg.agent.close_distance == 1.0 and cfg.env.name == "grid"
    with pytest.raises(ConfigError, match=r"unknown key 'iteratons' \(did you mean 'iterations'\?\)"):
        from_dict(RunConfig, {"agent": {"iteratons": 3}}, "run")
    with pytest.raises(ConfigError, match="run.agent: iterations must be an integer, got '100'"):
        from_dict(RunConfig, {"agent": {"iterations": "100"}}, "run")
    with pytest.raises(ConfigError, match="must be an integer"):
        from_dict(AgentConfig, {"seed": True})
    with pytest.raises(ConfigError, match="observe_views must be at least 1"):
        AgentConfig(observe_views=0).validate()
    with pytest.raises(UnknownNameError, match="did you mean 'grid'"):
        from_dict(RunConfig, {"env": {"name": "gird"}}).validate()


@pytest.mark.parametrize("text, message", [
    ("[experment]\nname='x'\n", r"unknown table \[experment\]"),
    ("[experiment]\nscenes = 'bathroom_25'\n", "scenes must be a list"),
    ("[experiment]\nscenes = []\n", "scenes is empty"),
    ("[experiment]\nscenes = ['bathroom_25', 'bathroom_25']\n", "twice"),
    ("[experiment]\nseeds = 0\n", "seeds must be a list"),
    ("[experiment]\niterations = '100'\n", "iterations must be an integer"),
    ("[experiment]\ngt_poses = 0\n", "gt_poses must be at least 1"),
    ("[experiment]\nvariants = ['nd']\n", 'detectors = {nd = "NAME"}'),
    ("[experiment]\niterations = 5\n[run.agent]\niterations = 6\n", "both given"),
    ("[experiment]\n[run]\nclassifier = 'resnet'\n", "did you mean"),
    ("[experiment]\n[run.agent]\nthreshold = 0.5\n", "unknown key 'threshold'"),
])
def test_experiment_configs_are_checked_before_anything_runs(tmp_path, text, message):
    with pytest.raises(ConfigError, match=message):
        load_config(_toml(tmp_path, text))
    assert not (tmp_path / "runs").exists()


def test_shortcuts_and_nested_tables_load_into_one_tree(tmp_path):
    cfg = load_config(_toml(tmp_path, "[experiment]\nscenes=['val']\niterations = 300\n[run.agent]\nsufficient = 30\n"))
    assert len(cfg.scenes) == 20 and cfg.run.agent.iterations == 300 and cfg.run.agent.sufficient == 30
    for f in ("smoke", "paper", "nd-check", "nd-vs-gtd"):
        load_config(f"experiments/{f}.toml")


def test_a_run_saves_its_resolved_config(tmp_path):
    from helpers import run_config
    from palop.agent import run_agent

    run_agent(run_config("grid_0", 30, "lamp:lit", env="grid"), tmp_path / "r")
    saved = json.loads((tmp_path / "r" / "config.json").read_text())
    back = from_dict(RunConfig, saved["run"])
    assert back.env.scene == "grid_0" and back.agent.sufficient == 20 and saved["pairs"] == ["lamp:lit"]


def test_observe_viewpoints_names_its_choices():
    from palop.config import AgentConfig
    from palop.errors import ConfigError

    AgentConfig(observe_viewpoints="novel").validate()
    with pytest.raises(ConfigError, match="observe_viewpoints must be 'spread' or 'novel', got 'random'"):
        AgentConfig(observe_viewpoints="random").validate()


def test_refine_names_its_choices():
    from palop.config import AgentConfig
    from palop.errors import ConfigError

    AgentConfig(refine="unsure").validate()
    AgentConfig(refine="cycle").validate()
    with pytest.raises(ConfigError, match="refine must be 'none', 'unsure' or 'cycle', got 'more'"):
        AgentConfig(refine="more").validate()
    with pytest.raises(ConfigError, match="refine_far above observe_near"):
        AgentConfig(refine_far=0.2).validate()


def test_rebalance_is_off_or_a_ratio_of_at_least_one():
    from palop.config import AgentConfig
    from palop.errors import ConfigError

    AgentConfig(rebalance=0).validate()
    AgentConfig(rebalance=2.5).validate()
    with pytest.raises(ConfigError, match=r"rebalance must be 0 \(off\) or at least 1 \(a ratio of views\), got 0.5"):
        AgentConfig(rebalance=0.5).validate()
