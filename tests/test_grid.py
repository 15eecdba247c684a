"""The grid world and the domain-generic agent on it: seconds, no MuJoCo, no torch."""

import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from helpers import run_config
from palop.agent import Knowledge, run_agent
from palop.cli import app
from palop.domains import domain_path, pairs_path
from palop.envs import check_env, make
from palop.envs.gridworld import OBJECT_ACTIONS, generate_layout
from palop.errors import ConfigError, PalopError, UnknownNameError
from palop.pddl import compile_learning_domain, read_domain, read_pairs

ROOT = Path(__file__).resolve().parents[1]
runner = CliRunner()


def test_grid_passes_the_environment_checker():
    check_env(make("grid", scene="grid_3"))


def test_layouts_are_deterministic_for_any_index():
    a, b = generate_layout("grid_12345"), generate_layout("grid_12345")
    assert [(o.id, o.x, o.y, o.props) for o in a.objects] == [(o.id, o.x, o.y, o.props) for o in b.objects]
    assert {o.type for o in a.objects} == {"lamp", "crate", "vase"}
    with pytest.raises(UnknownNameError, match="grid scene"):
        generate_layout("kitchen_25")


def test_every_property_shows_in_the_pixels_and_comes_back():
    env = make("grid", scene="grid_0")
    env.reset(seed=0)
    for o in env.world.objects:
        for prop in o.props:
            env.world.pose[:] = (o.x - 1.0, o.y, 0.0, 30.0)
            if not env.world.free(o.x - 1.0, o.y):
                env.world.pose[:] = (o.x + 1.0, o.y, 180.0, 30.0)
            before = env.world.render()
            mask = before.instance == env.world.by_id[o.id]
            assert mask.sum() > 50, (o.id, prop)
            o.props[prop] = not o.props[prop]
            after = env.world.render()
            changed = (after.rgb != before.rgb).any(-1)
            assert changed.sum() > 20, (o.id, prop)
            o.props[prop] = not o.props[prop]
            assert (env.world.render().rgb == before.rgb).all()


def test_object_actions_fail_as_observations():
    env = make("grid", scene="grid_0")
    env.reset(seed=0)
    o = env.step({"action": "SwitchOn", "x": 0.5, "y": 0.5})
    assert o.success is False and o.error
    with pytest.raises(ConfigError, match="needs an objectId"):
        env.step("Paint")
    assert {b["action"] for b in env.binding.values()} == set(OBJECT_ACTIONS)


def test_the_same_agent_learns_the_grid_pairs_with_correct_labels(tmp_path):
    s = run_agent(run_config("grid_0", 400, env="grid"), tmp_path / "run")
    assert len(s["learned"]) >= 3, s["learned"]
    assert s["label_accuracy"] == 1.0 and s["labels_audited"] == s["samples"] > 50
    cfg = json.loads((tmp_path / "run" / "config.json").read_text())
    assert cfg["close_to"] == "near" and cfg["run"]["agent"]["observe"]["sufficient"] == 20  # the grid's recommendation
    acts = {json.loads(x).get("action", "").strip("()").split(" ")[0]
            for x in (tmp_path / "run" / "trace.jsonl").read_text().splitlines()}
    assert {"approach", "observe", "train"} <= acts and acts & {"switch_on", "unlatch", "paint"}


def test_no_household_name_in_the_agent():
    for f in (ROOT / "src" / "palop" / "agent").glob("*.py"):
        hits = re.findall(r"OpenObject|toggle_on|is_open|household", f.read_text(), flags=re.I)
        assert not hits, (f.name, hits)


def test_a_base_action_without_a_binding_is_a_clear_error(tmp_path):
    from palop.envs.grid import GridEnv

    class Unbound(GridEnv):
        binding = {"switch_on": {"action": "SwitchOn"}}

    with pytest.raises(PalopError, match="binding"):
        run_agent(run_config("grid_0", 300, "crate:opened", env="grid"), tmp_path / "run", env=Unbound("grid_0"))


def test_knowledge_merges_reset_only_what_the_younger_anchor_knew():
    c = compile_learning_domain(read_domain(domain_path("grid")), read_pairs(pairs_path("grid")), close_to="near")
    k = Knowledge(c)
    k.add_object("crate_0", "crate")
    k.add_object("crate_1", "crate")
    k.set_by_action("crate_0", "opened", True)
    assert not k.merge("crate_0", "ghost_0", 10, keep_type="crate")  # a younger anchor it knew nothing of
    assert k.known_value("crate_0", "opened") is True
    k.state.add(("known", "crate_1", c.value("painted", True)))
    assert k.merge("crate_0", "crate_1", 11, keep_type="crate")  # one it knew something of
    assert k.known_value("crate_0", "opened") is None and "crate_1" not in k.objects
    k.set_near("crate_0")
    assert k.near("crate_0") and ("near", "crate_0") in k.state
    assert not k.believe("crate_0", "opened", True) or ("opened", "crate_0") in k.state


def test_extend_takes_the_proximity_predicate(tmp_path):
    dom = tmp_path / "lamps.pddl"
    dom.write_text(domain_path("grid").read_text().replace("(domain grid)", "(domain lamps)"))
    pairs = tmp_path / "pairs.txt"
    pairs.write_text("lamp lit\n")
    r = runner.invoke(app, ["extend", str(dom), "--pairs", str(pairs), "-o", str(tmp_path / "a")])
    assert r.exit_code == 1 and "--close-to" in r.output and "near" in r.output
    r = runner.invoke(app, ["extend", str(dom), "--pairs", str(pairs), "--close-to", "near", "-o", str(tmp_path / "b")])
    assert r.exit_code == 0, r.output
    assert "(near ?o)" in (tmp_path / "b" / "domain.pddl").read_text()
    r = runner.invoke(app, ["extend", "grid", "-o", str(tmp_path / "c")])  # shipped: its own predicate
    assert r.exit_code == 0, r.output


def test_cli_lists_parts_and_shows_brackets():
    r = runner.invoke(app, ["envs"])
    assert r.exit_code == 0 and "grid" in r.output and "household" in r.output
    r = runner.invoke(app, ["detectors"])
    assert r.exit_code == 0 and "noisy" in r.output
    r = runner.invoke(app, ["--version"])
    assert r.exit_code == 0 and re.match(r"palop \d+\.\d+", r.output)
    r = runner.invoke(app, ["collect-gt", "--help"])
    assert "G[t,p]" in r.output
    r = runner.invoke(app, ["run", "--env", "gird", "--iterations", "5"])
    assert r.exit_code == 1 and "did you mean 'grid'" in r.output and "Traceback" not in r.output


def test_registries_take_user_parts(tmp_path):
    from palop.envs.grid import GridEnv
    from palop.envs.registry import ENVIRONMENTS
    from palop.perception.detector import DETECTORS, GroundTruthDetector, make_detector

    class Picky(GroundTruthDetector):
        name = "picky"

        def __init__(self, arg="20"):
            super().__init__(min_pixels=int(arg))

    DETECTORS.register("picky", Picky, "ground truth, big objects only")
    ENVIRONMENTS.register("grid-small", lambda **kw: GridEnv(width=64, height=64, **kw), "64 px grid")
    try:
        assert make_detector("picky:80").min_pixels == 80
        s = run_agent(run_config("grid_2", 150, "lamp:lit", env="grid-small", detector="picky:30"), tmp_path / "r")
        assert s["iterations"] <= 150 and s["label_accuracy"] in (None, 1.0)
        with pytest.raises(ConfigError, match="registered already"):
            DETECTORS.register("picky", Picky)
    finally:
        DETECTORS.unregister("picky")
        ENVIRONMENTS.unregister("grid-small")


def test_readme_example_runs(tmp_path):
    """The README's "bring your own domain and environment" example, as a newcomer would run it."""
    text = (ROOT / "README.md").read_text()
    example = (ROOT / "docs" / "examples" / "my_lamps.py").read_text()
    assert example.strip() in text, "README must show docs/examples/my_lamps.py as it is"
    assert len(example.strip().splitlines()) < 40
    r = subprocess.run([sys.executable, str(ROOT / "docs" / "examples" / "my_lamps.py")], cwd=tmp_path,
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert "(lamp, glowing)" in r.stdout and "label accuracy 1.0" in r.stdout


BLOCK = """
import importlib.abc, sys
class Block(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path, target=None):
        if name.split(".")[0] in ("torch", "torchvision", "mujoco"):
            raise ImportError(f"{name} is blocked (core install)")
sys.meta_path.insert(0, Block())
"""


def test_the_core_needs_neither_torch_nor_mujoco(tmp_path):
    code = BLOCK + f"""
from typer.testing import CliRunner
from palop.cli import app
r = CliRunner().invoke(app, ["extend", "household", "-o", {str(tmp_path / 'x')!r}])
assert r.exit_code == 0, r.output
r = CliRunner().invoke(app, ["run", "--env", "grid", "--iterations", "120", "--classifier", "none",
                             "--out", {str(tmp_path / 'run')!r}])
assert r.exit_code == 0, r.output
r = CliRunner().invoke(app, ["run", "--env", "grid", "--iterations", "20", "--out", {str(tmp_path / 'run2')!r}])
assert r.exit_code == 1 and "palop[learn]" in r.output, r.output
r = CliRunner().invoke(app, ["run", "--iterations", "5", "--classifier", "none", "--out", {str(tmp_path / 'run3')!r}])
assert r.exit_code == 1 and "palop[sim]" in r.output, r.output
print("ok")
"""
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and "ok" in r.stdout, r.stdout + r.stderr


def test_grid_observations_have_the_household_layout():
    env = make("grid", scene="grid_1")
    o = env.reset(seed=1)
    assert o.rgb.shape == (128, 128, 3) and o.depth.dtype == np.float32 and (o.depth > 0).all()


def test_a_failed_start_leaves_nothing_behind(tmp_path):
    r = runner.invoke(app, ["run", "--env", "grid", "--scene", "kitchen_99", "--iterations", "5", "--out", str(tmp_path / "r")])
    assert r.exit_code == 1 and "grid scene" in r.output and "Traceback" not in r.output
    assert not (tmp_path / "r").exists()
    r = runner.invoke(app, ["run", "--env", "grid", "--scene", "grid_4", "--iterations", "5", "--classifier", "none",
                            "--out", str(tmp_path / "r")])
    assert r.exit_code == 0, r.output


def test_any_object_with_detect_is_a_detector(tmp_path):
    import palop
    from palop.perception.detector import DetectorLike, GroundTruthDetector

    class Duck:  # no palop base class
        name = "duck"

        def __init__(self):
            self.inner = GroundTruthDetector()

        def detect(self, obs):
            return self.inner.detect(obs)

    assert isinstance(Duck(), DetectorLike)
    s = palop.learn_properties("grid", "lamp:lit", env="grid", out=tmp_path / "r", detector=Duck(),
                               classifier="none", iterations=120, scene="grid_3")
    assert s["iterations"] <= 120 and s["samples"] > 0 and s["label_accuracy"] == 1.0


def test_evaluate_checks_its_ground_truth_set_and_keeps_earlier_results(tmp_path):
    from palop.evaluate.evaluation import evaluate_run
    from palop.evaluate.groundtruth import collect_gt

    run_agent(run_config("grid_0", 60, "lamp:lit", env="grid"), tmp_path / "run")
    collect_gt("grid_0", tmp_path / "g0", poses=20, env="grid")
    collect_gt("grid_1", tmp_path / "g1", poses=20, env="grid")
    with pytest.raises(ConfigError, match="same scene"):
        evaluate_run(tmp_path / "run", tmp_path / "g1")
    with pytest.raises(ConfigError, match="not a ground-truth set"):
        evaluate_run(tmp_path / "run", tmp_path / "run")
    evaluate_run(tmp_path / "run", tmp_path / "g0")
    evaluate_run(tmp_path / "run", tmp_path / "g0")
    assert (tmp_path / "run" / "evaluation.json").exists() and (tmp_path / "run" / "evaluation.1.json").exists()


def test_a_second_writer_is_refused_with_the_holders_pid(tmp_path):
    import os

    from palop.rundir import RunDir, RunLockedError

    run_agent(run_config("grid_0", 30, "lamp:lit", env="grid"), tmp_path / "run")
    rd = RunDir(tmp_path / "run")
    with rd.lock():
        with pytest.raises(RunLockedError, match=f"pid {os.getpid()}"):
            run_agent(run_config("grid_0", 60, env="grid"), tmp_path / "run", resume=True)
        r = runner.invoke(app, ["run", "--out", str(tmp_path / "run"), "--resume"])
        assert r.exit_code == 1 and "in use by another palop process" in r.output
    from palop.agent.run import RunExistsError

    with pytest.raises(RunExistsError, match="already spent"):  # released: the resume gets past the lock
        run_agent(run_config(), tmp_path / "run", resume=True)


RESUMER = """
import sys
from pathlib import Path
from palop.agent import run_agent
from palop.config import AgentConfig, EnvConfig, RunConfig
out = Path(sys.argv[1])
def progress(p):
    print(p["iteration"], flush=True)
from dataclasses import replace
agent = replace(AgentConfig.short(iterations=400), checkpoint_s=0)  # a checkpoint after every action
cfg = RunConfig(env=EnvConfig("grid", "grid_3"), agent=agent, classifier="none")
run_agent(cfg, out, progress=progress, resume=(out / "config.json").exists())
"""


def test_resume_after_kill_continues_the_episode(tmp_path):
    import os
    import signal
    import subprocess
    import sys

    script = tmp_path / "r.py"
    script.write_text(RESUMER)
    out = tmp_path / "run"
    for kill_at in (50, 150, None):
        p = subprocess.Popen([sys.executable, str(script), str(out)], stdout=subprocess.PIPE, text=True)
        for line in p.stdout:
            if kill_at is not None and int(line) >= kill_at:
                os.kill(p.pid, signal.SIGKILL)
                break
        p.wait()
    s = json.loads((out / "summary.json").read_text())
    events = [json.loads(x)["event"] for x in (out / "trace.jsonl").read_text().splitlines()]
    assert events.count("resumed") == 2  # both resumes continued from the checkpoint
    assert s["stop"] == "goal" and len(s["learned"]) == 4 and s["label_accuracy"] == 1.0
    uninterrupted = run_agent(run_config("grid_3", 400, env="grid"), tmp_path / "full")
    assert s["samples"] >= 0.9 * uninterrupted["samples"]
    assert s["iterations"] <= 400


def test_a_checkpoint_cannot_carry_code(tmp_path):
    """A checkpoint is data: a pickle where it should be (the old format, or a crafted one) is not
    read, and a crafted document can name only the state classes, never a callable."""
    import json
    import os
    import pickle

    import numpy as np

    from palop.agent.checkpoint import FORMAT, VERSION, load_checkpoint

    class Evil:
        def __reduce__(self):
            return (os.system, (f"touch {tmp_path / 'pwned'}",))

    bad = tmp_path / "checkpoint.npz"
    bad.write_bytes(pickle.dumps({"version": 1, "x": Evil()}))
    with pytest.raises(ConfigError, match="not a readable palop checkpoint"):
        load_checkpoint(bad)

    def crafted(state, version=VERSION):
        doc = json.dumps({"format": FORMAT, "version": version, "state": state}).encode()
        np.savez(bad, state=np.frombuffer(doc, np.uint8))  # writes checkpoint.npz itself

    for state, message in (
        ({"__obj__": "system", "fields": {}}, "not a class a checkpoint holds"),
        ({"__obj__": "os.system", "fields": {"cmd": "touch x"}}, "not a class a checkpoint holds"),
        ({"__obj__": "Lattice", "fields": {"__class__": "x"}}, "not a field name"),
        ({"__ref__": 3}, "before it holds it"),
        ({"__array__": "a9"}, "does not hold"),
        ({"__set__": [[1]]}, "not the agent's state"),
        ({"iteration": 1}, "lacks part of the agent's state"),
    ):
        crafted(state)
        with pytest.raises(ConfigError, match=message):
            load_checkpoint(bad)
    crafted({}, version=1)
    with pytest.raises(ConfigError, match="another palop version"):
        load_checkpoint(bad)
    np.savez(bad, state=np.array([object()], dtype=object), allow_pickle=True)
    with pytest.raises(ConfigError, match="not a readable palop checkpoint"):
        load_checkpoint(bad)
    assert not (tmp_path / "pwned").exists()


def test_a_checkpoint_holds_the_agents_state_as_data(tmp_path):
    """The state written and read back is the same state: objects, shared references, arrays, sets,
    tuples and dicts with tuple keys."""
    import numpy as np

    from palop.agent.checkpoint import load_checkpoint, save_checkpoint
    from palop.agent.mapping import Lattice
    from palop.agent.state import Counters
    from palop.perception.anchoring import Anchor, Sighting
    from palop.perception.detector import Detection

    a = Anchor("cup_0", "cup", np.array([1.0, 2.0, 0.5]), 0.1)
    sighting = Sighting(Detection("cup", (1, 2, 3, 4), np.eye(4, dtype=bool), 0.9, 3), a, np.zeros(3), 1.5)
    state = {
        "iteration": 7, "counters": Counters(iteration=7, actions={"observe": 2}), "nav": {"lattice": Lattice((0.5, 0.0), 30.0)},
        "knowledge": {"state": {("has_type", "cup_0", "cup")}, "merges": [("a", "b", 3)]},
        "agent": {"fail_count": {("cup_0", "open"): 2}, "beliefs": {"x": float("inf")}},
        "anchors": [a], "sightings": [sighting],
    }
    save_checkpoint(tmp_path / "c.npz", state)
    back = load_checkpoint(tmp_path / "c.npz")
    assert back["counters"] == state["counters"] and back["knowledge"] == state["knowledge"]
    assert back["agent"] == state["agent"] and back["nav"]["lattice"] == state["nav"]["lattice"]
    assert back["sightings"][0].anchor is back["anchors"][0]  # one object, referred to twice
    assert np.array_equal(back["sightings"][0].detection.mask, np.eye(4, dtype=bool))
    assert np.array_equal(back["anchors"][0].position, a.position) and back["anchors"][0].name == "cup_0"
    assert not list(tmp_path.glob(".*tmp"))  # the temporary file is gone


@pytest.mark.parametrize("flags, message", [
    (["--planner", "foo"], "unknown planner"),
    (["--detector", "noisy:abc"], "noisy"),
    (["--detector", "nosuch"], "unknown detector"),
    (["--classifier", "resnet"], "did you mean 'resnet18'"),
])
def test_bad_flags_fail_before_anything_is_written(tmp_path, flags, message):
    r = runner.invoke(app, ["run", "--env", "grid", "--iterations", "5", "--out", str(tmp_path / "r"), *flags])
    assert r.exit_code == 1 and message in r.output and "Traceback" not in r.output
    assert not (tmp_path / "r").exists()


def test_pair_order_nearest_plans_for_one_pair_at_a_time(tmp_path):
    s = run_agent(run_config("grid_0", 600, "all", env="grid", pair_order="nearest"), tmp_path / "r")
    assert s["stop"] == "goal" and s["pairs_done"] == 4
    lines = [json.loads(x) for x in (tmp_path / "r" / "trace.jsonl").read_text().splitlines()]
    focus = [x["pair"] for x in lines if x["event"] == "focus"]
    assert sorted(focus) == sorted({*focus}) and len(focus) == 4  # each pair once, kept until done
    # every plan after a focus is for that pair alone until it is done
    current = None
    for x in lines:
        if x["event"] == "focus":
            current = x["pair"].strip("()").split(", ")
        elif x["event"] == "action" and current and x["action"].startswith(("(observe", "(train")):
            assert current[0] in x["action"], (current, x["action"])
    with pytest.raises(ConfigError, match="agent.planning.pair_order: expected one of 'plan', 'nearest'"):
        run_agent(run_config("grid_0", 10, "all", env="grid", pair_order="alphabetical"), tmp_path / "bad")


def test_checkpoints_come_every_checkpoint_s_seconds_and_leave_the_run_as_it_is(tmp_path, monkeypatch):
    """checkpoint_s = 0: a checkpoint after every high-level action; a long interval: after the first
    action and at the end only. The episode is the same either way."""
    from dataclasses import replace

    import palop.agent.checkpoint as ck

    saved: list[int] = []
    real = ck.save_checkpoint
    monkeypatch.setattr(ck, "save_checkpoint", lambda path, state: saved.append(state["iteration"]) or real(path, state))
    runs = {}
    for every in (0, 1e9):
        saved.clear()
        cfg = run_config("grid_3", 200, env="grid")
        cfg = replace(cfg, agent=replace(cfg.agent, checkpoint_s=every))
        s = run_agent(cfg, tmp_path / f"run-{every}")
        runs[every] = (list(saved), s["iterations"], s["samples"], sorted(s["learned"]))
    every_action, rare = runs[0][0], runs[1e9][0]
    assert len(every_action) > 10 and len(rare) == 2
    assert rare == [every_action[0], every_action[-1]]  # the first action's and the end's
    assert runs[0][1:] == runs[1e9][1:]
    with pytest.raises(ConfigError, match="checkpoint_s"):
        replace(run_config(), agent=replace(run_config().agent, checkpoint_s=-1)).validate()
