"""The config tree: one typed tree, validated once with key paths; named methods; --set; experiments
over methods and environments; cells that refuse a changed config."""

import json
import tomllib
from pathlib import Path

import pytest
from typer.testing import CliRunner

from palop.cli import app
from palop.config import (
    AgentConfig,
    ConfigKeyError,
    RunConfig,
    ablations,
    changes,
    config_hash,
    from_dict,
    load_method,
    method_names,
    resolve,
    upgrade_legacy,
)
from palop.errors import ConfigError
from palop.experiments import load_config, plan_cells


def _toml(tmp_path, text, name="x.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_from_dict_names_bad_keys_and_types_by_key_path():
    cfg = from_dict(RunConfig, {"agent": {"budget": {"iterations": 300}, "navigate": {"close_distance": 1}}})
    assert cfg.agent.budget.iterations == 300 and cfg.agent.navigate.close_distance == 1.0
    with pytest.raises(ConfigKeyError, match=r"agent.budget.iteratons: unknown key \(did you mean 'iterations'\?\)"):
        from_dict(RunConfig, {"agent": {"budget": {"iteratons": 3}}})
    with pytest.raises(ConfigKeyError, match=r'agent.observe.views: expected an integer >= 1, got "abc"'):
        from_dict(RunConfig, {"agent": {"observe": {"views": "abc"}}})
    with pytest.raises(ConfigKeyError, match="agent.seed: expected an integer"):
        from_dict(AgentConfig, {"seed": True}, "agent")
    with pytest.raises(ConfigKeyError, match=r"agent.observe_views: unknown key \(now agent.observe.views\)"):
        from_dict(RunConfig, {"agent": {"observe_views": 3}})


@pytest.mark.parametrize("tree, message", [
    ({"agent": {"observe": {"views": 0}}}, r"agent.observe.views: expected an integer >= 1, got 0"),
    ({"agent": {"observe": {"near": 2.0}}}, r"agent.observe.near: expected below far"),
    ({"agent": {"observe": {"viewpoints": "random"}}}, r"agent.observe.viewpoints: expected one of 'spread', 'novel'"),
    ({"agent": {"refine": {"mode": "more"}}}, r"agent.refine.mode: expected one of 'none', 'unsure', 'cycle'"),
    ({"agent": {"refine": {"far": 0.2}}}, r"agent.refine.far: expected above observe.near"),
    ({"agent": {"label": {"rebalance": 0.5}}}, r"agent.label.rebalance: expected 0 \(off\) or a ratio >= 1"),
    ({"agent": {"planning": {"planner": "fastdown"}}}, r"agent.planning.planner: unknown planner"),
    ({"agent": {"planning": {"timeout": float("nan")}}}, r"agent.planning.timeout: expected a finite number"),
    ({"env": {"name": "gird"}}, r"env.name: unknown environment .* did you mean 'grid'"),
    ({"classifier": "resnet"}, r"classifier.kind: unknown classifier .*did you mean"),
    ({"classifier": {"input_size": 8}}, r"classifier.input_size: expected an integer >= 32 and <= 512, got 8"),
    ({"detector": "noisy:miss=2"}, r"detector.options.miss: expected a rate within \[0, 1\]"),
    ({"groundtruth": {"poses": 10**12}}, r"groundtruth.poses: expected an integer >= 1 and <= 1e\+06"),
])
def test_every_range_is_checked_once_by_key_path(tree, message):
    with pytest.raises(ConfigKeyError, match=message):
        from_dict(RunConfig, tree).validate()


def test_shorthand_specs_become_typed_tables():
    cfg = RunConfig(detector="noisy:0.2", classifier="efficientnet-lite0-linear:balance=none,augment=0")
    assert cfg.detector.kind == "noisy" and cfg.detector.options["miss"] == 0.2 and cfg.detector.spec.startswith("noisy:")
    assert cfg.classifier.balance == "none" and cfg.classifier.augment == 0
    assert RunConfig(detector="learned:w.pt").detector.options == {"weights": "w.pt"}
    assert not RunConfig(classifier="none").classifier.trains


def test_the_shipped_methods_and_what_palop_changes():
    assert {"paper", "palop"} <= set(method_names())
    paper, palop = load_method("paper"), load_method("palop")
    ch = changes(palop, paper)
    assert {"sufficient", "nearest", "refine", "mix_others", "rebalance", "retrain", "recipe", "stages"} <= set(ch)
    assert ch["sufficient"] == {"agent.observe.sufficient": (50, 30)}
    assert set(ch["recipe"]) == {"classifier.balance", "classifier.augment", "classifier.linear_weight_decay"}
    p = paper.config()
    assert p.agent.planning.pair_order == "plan" and p.agent.refine.mode == "none" and not p.train.retrain_final
    assert p.classifier.threshold == 0.5 and p.agent.budget.iterations == 2000 and p.domain.explored_for == "type"


def test_palop_is_the_reported_protocols_tree():
    """The method the README reports ran with these values (docs/results/paper: sufficient 30, the
    nearest pair first, refine cycle, mix_others, rebalance 2, retraining at the end, the recipe)."""
    c = load_method("palop").config()
    assert c.agent.observe.sufficient == 30 and c.agent.planning.pair_order == "nearest"
    assert c.agent.refine.mode == "cycle" and c.agent.observe.mix_others and c.agent.label.rebalance == 2.0
    assert c.train.retrain_final and c.domain.explored_for == "pair" and c.groundtruth.poses == 600
    k = c.classifier
    assert (k.kind, k.balance, k.augment, k.linear_weight_decay, k.layers) == (
        "efficientnet-lite0-linear", "objects", 1, 0.1, "stages")


def test_ablations_expand_into_one_variant_a_change():
    paper, palop = load_method("paper"), load_method("palop")
    loo = ablations(palop, paper, "leave-one-out")
    assert set(loo) == {f"palop-minus-{c}" for c in changes(palop, paper)}
    minus = loo["palop-minus-rebalance"]
    assert minus.agent.label.rebalance == 0.0 and minus.agent.observe.sufficient == 30
    add = ablations(palop, paper, "add-one")
    assert set(add) == {f"paper-plus-{c}" for c in changes(palop, paper)}
    plus = add["paper-plus-recipe"]
    assert plus.classifier.balance == "objects" and plus.classifier.layers == "head"
    with pytest.raises(ConfigError, match="leave-one-out"):
        ablations(palop, paper, "leave-two-out")


def test_an_ablation_block_in_an_experiment_lists_its_variants(tmp_path):
    p = _toml(tmp_path, """
[experiment]
scenes = ["grid_1"]
methods = ["paper", "palop"]
detectors = ["gt"]
baseline = false
[ablations]
palop = "leave-one-out"
[run.env]
name = "grid"
""")
    cfg = load_config(p)
    assert cfg.variants == ["paper-gtd", "palop-gtd"] + [
        f"palop-minus-{c}-gtd" for c in ("explored_for", "sufficient", "nearest", "refine", "mix_others",
                                          "rebalance", "retrain", "recipe", "stages")]
    assert all(rc.env.name == "grid" for rc in cfg.method_configs.values())
    assert len(plan_cells(cfg)) == len(cfg.variants)


def test_a_users_method_extends_palop(tmp_path):
    p = _toml(tmp_path, 'extends = "palop"\n[method]\nname = "mine"\n[agent.observe]\nviews = 4\n', "mine.toml")
    m = load_method(p)
    assert m.name == "mine" and m.config().agent.observe.views == 4 and m.config().agent.observe.sufficient == 30
    assert resolve(config=p).agent.observe.views == 4  # as a --config file: its extends replaces the method
    bad = _toml(tmp_path, 'extends = "palop"\n\n[agent.observe]\nviews = -1\n', "bad.toml")
    with pytest.raises(ConfigKeyError, match=rf"{bad}:4: agent.observe.views: expected an integer >= 1"):
        load_method(bad)
    loop = _toml(tmp_path, 'extends = "loop.toml"\n', "loop.toml")
    with pytest.raises(ConfigError, match="extends itself"):
        load_method(loop)


def test_errors_from_a_file_name_the_file_and_line(tmp_path):
    p = _toml(tmp_path, "# a config\n[agent.observe]\nviews = 8\nframes = \"three\"\n")
    with pytest.raises(ConfigKeyError, match=rf"{p}:4: agent.observe.frames: expected an integer >= 1"):
        resolve("paper", p)
    with pytest.raises(ConfigError, match=r"unknown table or key 'agnet'"):
        resolve("paper", _toml(tmp_path, "[agnet]\nseed = 1\n", "y.toml"))


def test_set_goes_last_and_names_itself():
    assert resolve("paper", sets=["agent.observe.views=4", "classifier=resnet18"]).agent.observe.views == 4
    with pytest.raises(ConfigKeyError, match=r"--set agent.nosuch=1: agent.nosuch: unknown key"):
        resolve(sets=["agent.nosuch=1"])
    with pytest.raises(ConfigKeyError, match=r'--set agent.observe.views=abc: agent.observe.views: expected an integer'):
        resolve(sets=["agent.observe.views=abc"])
    with pytest.raises(ConfigError, match="expected KEY=VALUE"):
        resolve(sets=["views"])


def test_cli_methods_config_and_set(tmp_path):
    runner = CliRunner()
    r = runner.invoke(app, ["methods"])
    assert r.exit_code == 0 and "palop (the default)" in r.output and "paper:" in r.output
    assert "rebalance" in r.output and "agent.label.rebalance 0.0 -> 2.0" in r.output
    r = runner.invoke(app, ["config", "--method", "palop"])
    assert r.exit_code == 0, r.output
    out = tmp_path / "palop.toml"
    out.write_text(r.output)
    again = runner.invoke(app, ["config", "--config", str(out)])
    assert again.exit_code == 0 and tomllib.loads(again.output) == tomllib.loads(r.output)
    assert resolve(config=out) == load_method("palop").config()
    for bad, where in ((["--set", "agent.nosuch=1"], "agent.nosuch"),
                       (["--set", "agent.observe.views=abc"], "agent.observe.views")):
        r = runner.invoke(app, ["config", *bad])
        assert r.exit_code == 1 and where in r.output and "Traceback" not in r.output


def test_palop_config_equals_what_final_toml_runs():
    """`palop config --method palop` prints the tree every palop cell of experiments/final.toml runs
    with, but for what the cell sets (scene, seed, detector)."""
    r = CliRunner().invoke(app, ["config", "--method", "palop"])
    printed = from_dict(RunConfig, tomllib.loads(r.output))
    cfg = load_config(Path("experiments/final.toml"))
    assert cfg.method_configs["palop"] == printed
    assert cfg.method_configs["paper"] == load_method("paper").config()
    assert cfg.variants == ["paper-gtd", "paper-nd", "palop-gtd", "palop-nd"]


def test_a_run_saves_its_resolved_config_and_old_configs_upgrade(tmp_path):
    from helpers import run_config

    from palop.agent import run_agent

    run_agent(run_config("grid_0", 30, "lamp:lit", env="grid"), tmp_path / "r")
    saved = json.loads((tmp_path / "r" / "config.json").read_text())
    back = from_dict(RunConfig, saved["run"])
    assert back.env.scene == "grid_0" and back.agent.observe.sufficient == 20 and saved["pairs"] == ["lamp:lit"]
    old = {"agent": {"iterations": 30, "observe_views": 4, "refine": "cycle"}, "detector": "gt", "classifier": "none"}
    up = from_dict(RunConfig, upgrade_legacy(old))
    assert up.agent.budget.iterations == 30 and up.agent.observe.views == 4 and up.agent.refine.mode == "cycle"


def test_the_hash_follows_the_tree():
    a, b = load_method("palop").config(), load_method("paper").config()
    assert config_hash(a) == config_hash(load_method("palop").config()) and config_hash(a) != config_hash(b)


@pytest.mark.parametrize("text, message", [
    ("[experment]\nname='x'\n", r"unknown table \[experment\]"),
    ("[experiment]\nscenes = 'bathroom_25'\n", "scenes must be a list"),
    ("[experiment]\nscenes = []\n", "scenes is empty"),
    ("[experiment]\nscenes = ['bathroom_25', 'bathroom_25']\n", "twice"),
    ("[experiment]\nscenes = ['bathroom_25']\nseeds = 0\n", "seeds must be a list"),
    ("[experiment]\nscenes = ['bathroom_25']\nseeds = [1e30]\n", "seeds must be distinct integers"),
    ("[experiment]\niterations = 100\n", r"x.toml:2: \[experiment\] iterations is no longer read"),
    ("[experiment]\nvariants = ['nd']\n", "detectors"),
    ("[experiment]\nscenes = ['grid_1']\nmethods = ['papr']\n", "did you mean 'paper'"),
    ("[experiment]\nscenes = ['bathroom_25']\n[run.agent.budget]\niterations = '5'\n",
     r"x.toml:4: run.agent.budget.iterations: expected an integer"),
    ("[experiment]\nscenes = ['grid_x']\n[run.env]\nname = 'grid'\n", "grid scenes are grid_K"),
    ("[experiment]\nscenes = ['grid_1']\n[ablations]\nother = 'leave-one-out'\n", "not one of"),
])
def test_experiment_configs_are_checked_before_anything_runs(tmp_path, text, message):
    with pytest.raises(ConfigError, match=message):
        load_config(_toml(tmp_path, text))
    assert not (tmp_path / "runs").exists()


def test_shipped_experiments_load():
    for f in sorted(Path("experiments").glob("*.toml")):
        assert plan_cells(load_config(f)), f


@pytest.mark.parametrize("method, order, explored", [("paper", "plan", "type"), ("palop", "nearest", "pair"), (None, "nearest", "pair")])
def test_palop_run_runs_the_named_method(tmp_path, method, order, explored):
    """`palop run --method NAME` saves (and so runs) that method's tree; no --method is palop."""
    args = ["run", "--env", "grid", "--scene", "grid_1", "--iterations", "20", "--set", "classifier=none",
            "--out", str(tmp_path / "r")] + (["--method", method] if method else [])
    r = CliRunner().invoke(app, args)
    assert r.exit_code == 0, r.output
    saved = from_dict(RunConfig, json.loads((tmp_path / "r" / "config.json").read_text())["run"])
    assert saved.agent.planning.pair_order == order and saved.domain.explored_for == explored
    assert saved.env.name == "grid" and saved.agent.budget.iterations == 20 and not saved.classifier.trains


def test_the_report_names_the_runs_scene(tmp_path):
    """The HTML report's first lines read the config through RunDir.run_config: the scene is named."""
    pytest.importorskip("matplotlib")
    from palop.agent import run_agent
    from palop.evaluate.report import write_report

    run_agent(resolve("paper", sets=["env.name=grid", "env.scene=grid_2", "agent.budget.iterations=40",
                                     "classifier=none"]), tmp_path / "r")
    page = write_report(tmp_path / "r").read_text()
    assert "<li>scene: grid_2</li>" in page and "<li>environment: grid</li>" in page and "scene: None" not in page
