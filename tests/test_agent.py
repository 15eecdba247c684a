import json
import os
import signal
import subprocess
import sys
import textwrap
import time

import pytest

from helpers import run_config
from palop.agent import run_agent
from palop.agent.executor import Executor
from palop.agent.run import RunExistsError
from palop.learn import Dataset
from palop.sim.gl import choose_backend

choose_backend()
pytest.importorskip("mujoco")

PAIRS = "faucet:toggled,toilet:is_open"


def test_agent_learns_pairs_with_correct_labels(tmp_path):
    out = tmp_path / "run"
    s = run_agent(run_config("bathroom_25", 500, PAIRS), out)
    assert s["iterations"] <= 500
    assert set(s["objects"].values()) >= {"faucet", "toilet"}
    for pair in ("(faucet, toggled)", "(toilet, is_open)"):
        c = s["pairs"][pair]
        assert c["positive"] > 0 and c["negative"] > 0, (pair, c)
    assert s["labels_audited"] == s["samples"] > 100
    assert s["label_accuracy"] >= 0.99
    assert "(faucet, toggled)" in s["learned"]
    lines = [json.loads(x) for x in (out / "trace.jsonl").read_text().splitlines()]
    assert lines[0]["event"] == "start" and lines[-1]["event"] == "end"
    acts = [x for x in lines if x["event"] == "action"]
    assert {a["action"].strip("()").split()[0] for a in acts} >= {"go_close_to", "observe", "train"}
    assert all(a["ops"] >= 0 and "outcome" in a for a in acts)
    with pytest.raises(RunExistsError):  # a run directory is never overwritten
        run_agent(run_config("bathroom_25", 10, PAIRS), out)


RUNNER = textwrap.dedent("""
    import sys
    from pathlib import Path
    from palop.agent import run_agent
    from palop.config import AgentConfig, DomainConfig, EnvConfig, RunConfig
    def progress(p):
        print(p["samples"], flush=True)   # reported after the samples were committed
    from dataclasses import replace
    agent = replace(AgentConfig.short(iterations=600), checkpoint_s=float(sys.argv[3]))
    cfg = RunConfig(env=EnvConfig("household", "bathroom_25"), domain=DomainConfig(pairs=sys.argv[2]),
                    agent=agent, classifier="none")
    run_agent(cfg, Path(sys.argv[1]), progress=progress)
""")


@pytest.mark.parametrize("every", [0.0, 10.0])
def test_kill_minus_nine_then_resume(tmp_path, every):
    """Killed after 60 reported samples, then resumed: nothing stored twice, and every reported sample
    is there at the end. With a checkpoint after every action (checkpoint_s 0) the first segment
    keeps them all; with one every 10 s the resume rolls back what came after the last checkpoint and
    takes the same samples again, at the same steps, as the second segment."""
    out = tmp_path / "run"
    script = tmp_path / "runner.py"
    script.write_text(RUNNER)
    p = subprocess.Popen([sys.executable, str(script), str(out), PAIRS, str(every)], stdout=subprocess.PIPE,
                         stderr=subprocess.DEVNULL, text=True)
    reported = 0
    t0 = time.time()
    while reported < 60 and time.time() - t0 < 120:
        line = p.stdout.readline()
        if not line:
            break
        reported = int(line)
    os.kill(p.pid, signal.SIGKILL)
    p.wait()
    assert reported >= 60, "the run did not get far enough to test a kill"
    ds = Dataset.open(out)
    before = {(s.segment, s.step, s.const, s.prop) for s in ds.samples()}
    ds.close()
    assert len(before) >= reported
    s = run_agent(run_config(), out, resume=True)
    ds = Dataset.open(out)
    rows = ds.samples()
    keys = [(r.segment, r.step, r.const, r.prop) for r in rows]
    assert len(keys) == len(set(keys))                 # none duplicated
    assert {k[1:] for k in before} <= {k[1:] for k in keys}  # none lost: each step's sample is there
    assert len({k[1:] for k in keys}) == len(keys)      # and once, in one segment or the other
    if every == 0:
        assert before <= set(keys)                      # the first segment kept every one
        assert {r.segment for r in rows} == {0, 1}
    assert 1 in {r.segment for r in rows} and len(rows) > len(before)
    assert all((out / r.file).exists() for r in rows)
    ds.close()
    assert s["iterations"] <= 600 and s["config"]["agent"]["budget"]["iterations"] == 600
    starts = [json.loads(x) for x in (out / "trace.jsonl").read_text().splitlines() if '"start"' in x]
    assert len(starts) == 2 and starts[1]["iteration"] > 0


class Undone(Executor):
    """The loop seen with a learned detector: the state is undone between plans, the plan repeats."""

    def object_action(self, name, const):
        self.a.op("RotateLeft")  # one iteration, as a real action
        for prop, _ in self.effects[name].sets:
            self.a.k.revert(const, prop)
        return "already (on)"


def test_an_action_that_keeps_being_undone_is_given_up(tmp_path):
    cfg = run_config("bathroom_25", 400, "faucet:toggled")
    s = run_agent(cfg, tmp_path / "run", executor=Undone)
    acts = [json.loads(x) for x in (tmp_path / "run" / "trace.jsonl").read_text().splitlines()]
    acts = [a for a in acts if a["event"] == "action"]
    run, longest = 0, 0
    for a, b in zip(acts, acts[1:]):
        run = run + 1 if a["action"] == b["action"] and b["samples_added"] == 0 else 0
        longest = max(longest, run + 1)
    assert longest <= cfg.agent.planning.max_repeats
    assert s["failures"].get("loop", 0) >= 1
    assert any("gave up" in a["outcome"] for a in acts if a["action"].startswith("(toggle_on"))


def test_novel_viewpoints_run_and_label_right(tmp_path):
    s = run_agent(run_config("bathroom_20", 300, "faucet:toggled", observe_viewpoints="novel"), tmp_path / "r")
    assert s["config"]["agent"]["observe"]["viewpoints"] == "novel" and s["actions"].get("observe", 0) >= 1
    assert s["samples"] > 50 and s["label_accuracy"] == 1.0


def test_distinct_views_label_each_object_value_from_each_pose_once(tmp_path):
    s = run_agent(run_config("bathroom_20", 300, "faucet:toggled", distinct_views=True), tmp_path / "r")
    views = [(x.const, x.prop, x.positive, tuple(x.pose)) for x in Dataset(tmp_path / "r").samples()]
    assert len(views) == s["samples"] > 30 and s["label_accuracy"] == 1.0
    assert len(set(views)) == len(views)  # no object's value saved twice from one pose
    assert s["failures"].get("view repeated", 0) > 0  # the agent did come back to a pose it had labelled from
    assert s["config"]["agent"]["label"]["distinct_views"] is True


def test_mix_others_shows_each_value_beside_both_values_of_the_other_property(tmp_path):
    """bathroom_00's cup starts dirty and empty: without mixing, T[cup, filled] holds clean cups only."""
    s = run_agent(run_config("bathroom_00", 500, "cup:dirty,cup:filled", sufficient=20, mix_others=True),
                  tmp_path / "r")
    assert s["label_accuracy"] == 1.0 and s["failures"].get("mix others: set", 0) >= 2
    assert set(s["learned"]) == {"(cup, dirty)", "(cup, filled)"}
    samples = Dataset(tmp_path / "r").samples()
    other = {"dirty": "filled", "filled": "dirty"}
    frame = {(x.step, x.const, x.prop): x.positive for x in samples}
    for prop in other:  # both values of the property, each beside both values of the other (labelled in the same frame)
        seen = {(x.positive, frame.get((x.step, x.const, other[prop]))) for x in samples if x.prop == prop}
        assert seen >= {(True, True), (True, False), (False, True), (False, False)}, (prop, seen)


def test_rebalance_sets_a_done_pair_within_reach_to_the_value_t_lacks(tmp_path):
    """bathroom_20: the plans leave the bottle and the houseplant empty, so passive labels pile up
    empty views; with ``rebalance = 2`` the agent, passing within reach, fills one, and the labels
    that follow are of the value T lacked (and right)."""
    out = tmp_path / "r"
    s = run_agent(run_config("bathroom_20", 450, "all", sufficient=30, pair_order="nearest", rebalance=2.0), out)
    assert s["label_accuracy"] == 1.0 and s["failures"].get("rebalance: set", 0) >= 1
    lines = [json.loads(x) for x in (out / "trace.jsonl").read_text().splitlines()]
    done = [x for x in lines if x["event"] == "action" and "rebalanced" in x["outcome"]]
    assert done
    samples = Dataset(out).samples()
    for x in done:
        action, const = x["outcome"].split("rebalanced (", 1)[1].rstrip(")").split()
        prop = {"fill": "filled", "empty": "filled", "dirty": "dirty", "clean": "dirty"}.get(action)
        if prop is None:
            continue
        positive = action in ("fill", "dirty")
        before = [y for y in samples if y.const == const and y.prop == prop and y.step <= x["iteration"]]
        after = [y for y in samples if y.const == const and y.prop == prop and y.step > x["iteration"]]
        assert before and after and {y.positive for y in after[:5]} == {positive}
        t = before[0].type
        counts = [sum(1 for y in samples if y.type == t and y.prop == prop and y.positive == v and y.step <= x["iteration"])
                  for v in (positive, not positive)]
        assert counts[1] >= 2 * max(1, counts[0])  # it was the lopsided value that was left
    assert s["config"]["agent"]["label"]["rebalance"] == 2.0


def test_other_objects_sets_a_second_object_of_a_done_pair_so_t_holds_both(tmp_path):
    """kitchen_24 has two mugs: the plans learn the mug's pairs from one of them, and passive labels
    never label the other (its value unknown); with ``other_objects`` the agent, passing within reach
    of the second, sets it by acting, and its views enter T with the right labels."""
    out = tmp_path / "o"
    s = run_agent(run_config("kitchen_24", 600, "all", sufficient=30, pair_order="nearest", other_objects=True), out)
    assert s["label_accuracy"] == 1.0 and s["failures"].get("other objects: set", 0) >= 1
    lines = [json.loads(x) for x in (out / "trace.jsonl").read_text().splitlines()]
    done = [x for x in lines if x["event"] == "action" and "set another object (" in x["outcome"]]
    assert done
    samples = Dataset(out).samples()
    setters = {"fill": ("filled", True), "empty": ("filled", False), "dirty": ("dirty", True),
               "clean": ("dirty", False), "toggle_on": ("toggled", True), "toggle_off": ("toggled", False),
               "open": ("is_open", True), "close": ("is_open", False)}
    for x in done:
        action, const = x["outcome"].split("set another object (", 1)[1].rstrip(")").split()
        prop, positive = setters[action]
        mine = [y for y in samples if y.const == const and y.prop == prop]
        assert mine and all(y.step > x["iteration"] - x["ops"] for y in mine)  # unknown before: no label
        assert mine[0].positive == positive
        t = mine[0].type
        assert len({y.const for y in samples if y.type == t and y.prop == prop}) >= 2  # T holds both objects
    assert s["config"]["agent"]["label"]["other_objects"] is True


def test_refine_spends_the_rest_of_the_budget_where_the_classifier_is_unsure(tmp_path):
    out = tmp_path / "r"
    cfg = run_config("bathroom_20", 400, "faucet:toggled", classifier="efficientnet-lite0-linear", sufficient=10,
                     refine="unsure")
    s = run_agent(cfg, out)
    assert s["stop"] == "goal" and s["iterations"] == 400  # the goal held; refining spent the rest
    r = s["refined"]
    assert r["visits"] >= 2 and r["samples"] > 0 and r["retrained"] >= 1
    lines = [json.loads(x) for x in (out / "trace.jsonl").read_text().splitlines()]
    first = min(x["iteration"] for x in lines if x["event"] == "refine")
    trained = [x for x in lines if x["event"] == "action" and x["action"].startswith("(train")]
    assert trained and all(x["iteration"] < first for x in trained)  # it starts after the goal
    ev = [x for x in lines if x["event"] == "refine"]
    assert any(x["held_out_loss"] is not None and x["held_out_loss"] >= 0 for x in ev)
    ds = Dataset.open(out)
    start = min(x["iteration"] - x["ops"] for x in ev)
    refined = [x for x in ds.samples() if x.step > start]  # passive labels save most frames first
    assert refined and all(x.truth == x.positive for x in refined)  # labels right, as observe's
    rec = json.loads((out / "models" / "faucet-toggled.json").read_text())
    n = sum(x["samples_added"] for x in ev if x["samples_added"])
    assert rec["positives"] + rec["negatives"] > len(ds) - n  # the saved model saw the refine crops
    from palop.agent import trace_summary
    from palop.evaluate.viewer import view_data

    assert sum(trace_summary(out)["actions"]["refine"].values()) == len(ev)
    shown = [a for a in view_data(out)["actions"] if a["kind"] == "refine"]
    assert len(shown) == len(ev) and all(a["i1"] - a["i0"] == x["ops"] for a, x in zip(shown, ev))
    # a run without refine stops at the goal with budget left
    s0 = run_agent(run_config("bathroom_20", 400, "faucet:toggled", sufficient=10), tmp_path / "r0")
    assert s0["stop"] == "goal" and s0["iterations"] < 400 and s0["refined"]["visits"] == 0


def test_after_train_visits_the_unsure_pair_in_the_main_loop_until_it_is_sure(tmp_path):
    """refine.after_train: right after the Train action, visits of the pair's most unsure object and
    value (each one retraining it), before the goal is checked again; none when it is sure already."""
    from dataclasses import replace

    def run(confident, out):
        cfg = run_config("bathroom_20", 500, "faucet:toggled", classifier="efficientnet-lite0-linear", sufficient=10)
        cfg = replace(cfg, agent=replace(cfg.agent, refine=replace(cfg.agent.refine, after_train=2, confident=confident)))
        s = run_agent(cfg, out)
        return s, [json.loads(x) for x in (out / "trace.jsonl").read_text().splitlines()]

    s, lines = run(1e-6, tmp_path / "unsure")  # never sure: both visits
    ev = [x for x in lines if x["event"] == "after_train"]
    trained = [x for x in lines if x["event"] == "action" and x["action"].startswith("(train")]
    assert len(ev) == 2 and trained and min(x["iteration"] for x in ev) >= trained[0]["iteration"]
    end = next(x for x in lines if x["event"] == "end")
    assert all(x["iteration"] <= end["iterations"] for x in ev) and s["refined"]["visits"] == 2
    assert sum(x["samples_added"] for x in ev) > 0 and s["refined"]["retrained"] >= 1
    rec = json.loads((tmp_path / "unsure" / "models" / "faucet-toggled.json").read_text())
    assert rec["positives"] + rec["negatives"] > 20  # retrained on what the visits added
    from palop.agent import trace_summary

    assert sum(trace_summary(tmp_path / "unsure")["actions"]["after_train"].values()) == 2
    s, lines = run(10.0, tmp_path / "sure")  # any loss is below 10: sure at once, no visit
    assert not [x for x in lines if x["event"] == "after_train"] and s["refined"]["visits"] == 0
    assert [x for x in lines if x["event"] == "sure"]


def test_after_train_leaves_the_budget_the_open_pairs_need():
    """spare(): the budget left minus the open pairs of the types seen, at the done pairs' mean cost."""
    from types import SimpleNamespace

    from palop.agent.refine import Refiner
    from palop.pddl import Pair

    pairs = [Pair("cup", "dirty"), Pair("cup", "filled"), Pair("mug", "dirty"), Pair("mug", "filled")]
    done = {"cup:dirty", "cup:filled"}
    pairs.append(Pair("kettle", "filled"))  # a type not seen: not counted
    a = SimpleNamespace(budget_end=2000, cfg=SimpleNamespace(budget=SimpleNamespace(iterations=2000)),
                        k=SimpleNamespace(pair_done=lambda t, p: f"{t}:{p}" in done,
                                          objects={"cup_0": "cup", "mug_0": "mug"}), pairs=pairs,
                        iteration=600, refined=None)
    r = Refiner(a)
    assert r.spare() == (2000 - 600) - 2 * 300  # two open pairs at 300 iterations each
    a.iteration = 1400
    assert r.spare() < 0  # 600 left, two pairs at 700 each: nothing to spare


def test_refine_cycle_takes_the_least_visited_then_the_nearest_and_its_state_survives_a_checkpoint(tmp_path):
    from types import SimpleNamespace

    from palop.agent.checkpoint import decode, encode
    from palop.agent.refine import Refiner, RefineState
    from palop.pddl import Pair

    pos = {"a": (3.0, 0.0, 0.0), "b": (1.0, 0.0, 0.0)}
    agent = SimpleNamespace(
        cfg=SimpleNamespace(refine=SimpleNamespace(mode="cycle"), label=SimpleNamespace(other_objects=False)),
        refined=RefineState(),
        anchorer=SimpleNamespace(by_name=lambda c: SimpleNamespace(position=pos[c])),
        obs=SimpleNamespace(pose=(0.0, 0.0, 0.0, 0.0)),
        k=SimpleNamespace(known_value=lambda c, prop: None if c == "a" else True, objects={"a": "cup", "b": "cup"},
                          ignored=set(), learned=lambda t, prop: True),
        pairs=[Pair("cup", "dirty")],
        trainer=SimpleNamespace(models={"cup:dirty": None}),
    )
    r = Refiner(agent)
    p = Pair("cup", "dirty")
    cands = [(f"{p}|{o}|{v}", p, o, v) for o in ("a", "b") for v in (True, False)]
    assert r.pick(cands)[0] == f"{p}|b|True"  # none visited: the nearest
    assert {c[2] for c in r.candidates()} == {"b"}  # a's value is unknown: no candidate
    agent.cfg.label.other_objects = True
    assert sorted(c[0] for c in r.candidates()) == sorted(c[0] for c in cands)
    assert r.pick(cands)[0] == f"{p}|a|True"  # other_objects: a, whose value is unknown, first
    agent.cfg.label.other_objects = False
    agent.refined.visits = {f"{p}|b|True": 1, f"{p}|b|False": 1}
    assert r.pick(cands)[2] == "a"  # b visited: a, farther
    agent.refined.loss[f"{p}|a|True"] = 2.5
    agent.refined.unreachable.add(f"{p}|a|False")
    arrays: dict = {}
    back = decode(json.loads(json.dumps(encode({"refined": agent.refined}, arrays, {}))), arrays, {})["refined"]
    assert back == agent.refined and back.report()["visits"] == 0


def test_an_object_action_out_of_reach_goes_nearer_once_and_tries_again():
    """The environment answers "too far" (a bed's centre lies farther than its side): the executor
    approaches to 0.3-0.8 m and sends the action once more, instead of failing it three times."""
    import types

    import numpy as np

    from palop.agent.executor import Executor
    from palop.pddl.compiler import BaseEffects

    calls: list = []
    mask = np.zeros((8, 8), bool)
    mask[2:5, 3:6] = True
    sighting = types.SimpleNamespace(detection=types.SimpleNamespace(mask=mask))
    answers = [types.SimpleNamespace(success=False, error="bed_0 is too far (1.62 m > 1.5 m)")]
    answers.append(types.SimpleNamespace(success=True, error=""))

    def op(action):
        calls.append(action)
        return answers.pop(0)

    known: dict = {}
    k = types.SimpleNamespace(set_by_action=lambda c, p, v: known.update({(c, p): v}))
    def approach(c, rmin=0.5, rmax=1.1):
        calls.append((rmin, rmax))
        return True

    nav = types.SimpleNamespace(face=lambda c: True, approach=approach)
    agent = types.SimpleNamespace(k=k, nav=nav, sensed=lambda c: sighting, op=op)
    ex = Executor.__new__(Executor)
    ex.a, ex.fail_count, ex.tentative = agent, {}, None
    ex.effects = {"dirty": BaseEffects(name="dirty", sets=(("dirty", True),), proximity=False)}
    ex.binding = {"dirty": {"action": "DirtyObject"}}
    assert ex.object_action("dirty", "bed_0") == "done, after going nearer"  # counted by `palop trace`
    assert calls[1] == (0.3, 0.8) and calls[0]["action"] == calls[2]["action"] == "DirtyObject"
    assert 0 < calls[0]["x"] < 1 and known == {("bed_0", "dirty"): True} and ex.fail_count == {}


def _fake_looker(frames: int, look: str, horizon: float = 30.0, tilt: float = 15.0):
    """An executor over a body whose operations move a pose as the simulator does (palop.sim.motion)."""
    import types

    import numpy as np

    from palop.sim.motion import move

    pose = np.array([0.5, -1.0, 60.0, horizon])
    ops: list = []
    grid = types.SimpleNamespace(gridSize=0.25, rotateStepDegrees=30.0, horizonStepDegrees=30.0)

    def op(action):
        name, kw = (action, {}) if isinstance(action, str) else (action["action"], action)
        ok, _ = move(pose, name, kw, grid, lambda x, y: True)
        assert ok, (name, kw, pose)
        ops.append(name)
        agent.obs = types.SimpleNamespace(pose=tuple(pose))

    from palop.config import AgentConfig

    cfg = AgentConfig.short(observe_frames=frames, observe_look=look, observe_tilt=tilt, seed=3)
    agent = types.SimpleNamespace(cfg=cfg, iteration=17, op=op, sensed=lambda c: tuple(pose))
    agent.obs = types.SimpleNamespace(pose=tuple(pose))
    ex = Executor.__new__(Executor)
    ex.a = agent
    return ex, pose, ops


def test_observe_jitter_turns_and_tilts_at_random_and_comes_back_to_the_centred_pose_exactly():
    ex, pose, ops = _fake_looker(5, "jitter")
    seen = list(ex.look("faucet_0"))
    assert len(seen) == 5 and seen[0] == (0.5, -1.0, 60.0, 30.0)
    turns = [((s[2] - 60.0 + 180) % 360) - 180 for s in seen[1:]]
    assert all(10 <= abs(t) <= 30 for t in turns) and [t > 0 for t in turns] == [True, False, True, False]
    assert all(15 <= s[3] <= 45 for s in seen) and len({s[3] for s in seen}) > 2  # tilted, not all alike
    assert tuple(pose) == (0.5, -1.0, 60.0, 30.0)  # exactly: the lattice's heading, so moves stay on it
    again, _, _ = _fake_looker(5, "jitter")
    assert list(again.look("faucet_0")) == seen  # seeded by the run's seed and the iteration
    ex, pose, ops = _fake_looker(3, "jitter", horizon=55.0)
    assert all(-30 <= s[3] <= 60 for s in ex.look("x"))  # tilts kept within the camera's range
    ex, pose, ops = _fake_looker(3, "jitter")
    assert len(list(ex.look("x", stop=lambda: len(ops) >= 1))) == 2 and tuple(pose) == (0.5, -1.0, 60.0, 30.0)
    ex, pose, ops = _fake_looker(3, "turn")  # the paper's rule: 30 degrees left, then right, no tilt
    assert [s[2] for s in ex.look("x")] == [60.0, 90.0, 30.0] and ops == ["RotateLeft", "RotateRight", "RotateRight"]


def test_observe_goes_to_its_viewpoints_on_the_lattice_of_the_moment():
    """An escape on the way to one viewpoint lays a new lattice (another origin): the viewpoints left
    are the same places on the new lattice, not the old lattice's node numbers (which lie elsewhere)."""
    import types

    from palop.agent.mapping import Lattice

    old = Lattice((0.0, 0.0), 0.0)
    nav = types.SimpleNamespace(lattice=old, went=[])
    picks = [(2, 0), (0, 3), (-2, 1)]
    nav.viewpoints = lambda const, k, near, far: picks

    def navigate(goals, budget, stop=None):
        (node,) = goals
        nav.went.append(nav.lattice.world(node))
        nav.lattice = Lattice((0.4, -0.3), 0.0)  # an escape moved the agent off the old lattice
        return False

    nav.navigate = navigate
    from palop.config import AgentConfig

    cfg = AgentConfig.short(observe_budget=100, observe_viewpoints="spread", observe_views=3, observe_near=0.45,
                            observe_far=1.4, mix_others=False, nav_budget=80)
    ds = types.SimpleNamespace(count=lambda *a: 0)
    k = types.SimpleNamespace(clear_near=lambda: None, resolve=lambda c: c, objects={})
    agent = types.SimpleNamespace(cfg=cfg, k=k, nav=nav, ds=ds, iteration=0, sufficient=30)
    ex = Executor.__new__(Executor)
    ex.a = agent
    assert ex.observe("faucet_0", "faucet", "toggled") == "0 views"
    want = [old.world(p) for p in picks]
    assert len(nav.went) == 3  # each the new lattice's node nearest the place: within half a step
    assert all(max(abs(a - b) for a, b in zip(w, g)) <= 0.125 + 1e-9 for w, g in zip(want, nav.went)), nav.went
