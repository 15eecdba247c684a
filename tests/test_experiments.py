import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from palop.cli import app
from palop.errors import ConfigError
from palop.experiments import load_config, plan_cells, run_experiment
from palop.experiments.protocol import ChangedCellsError

GRID_METHODS = """[experiment]
name = "grid-methods"
scenes = ["grid_1", "grid_2"]
methods = ["paper", "palop"]
detectors = ["gt"]
seeds = [0]
baseline = false
[run.env]
name = "grid"
"""


def _grid(tmp_path, detectors='["gt"]', baseline="false", run=""):
    p = tmp_path / "tiny.toml"
    p.write_text(f"""
[experiment]
name = "tiny"
scenes = ["grid_1"]
methods = ["paper"]
detectors = {detectors}
baseline = {baseline}
out = "{tmp_path / 'out'}"
[run.env]
name = "grid"
[run.domain]
pairs = "lamp:lit"
[run.agent.budget]
iterations = 120
[run.groundtruth]
poses = 30
{run}
""")
    return p


def test_config_errors_are_clear(tmp_path):
    pytest.importorskip("mujoco")
    p = tmp_path / "bad.toml"
    p.write_text("[experiment]\nscenes = ['bathroom_25']\nitrations = 5\n")
    with pytest.raises(ConfigError, match="itrations"):
        load_config(p)
    p.write_text("[experiment]\nscenes = ['bathrom_09']\n")
    with pytest.raises(ConfigError, match="bad.toml:2: .*bathrom_09.*did you mean"):
        load_config(p)
    p.write_text("[experiment\n")
    with pytest.raises(ConfigError, match="bad.toml"):
        load_config(p)
    cfg = load_config(Path("experiments/final.toml"))
    cells = plan_cells(cfg)  # 20 test scenes x 2 methods x (GTD, ND) x 3 seeds, and the offline baseline a scene
    assert len(cfg.scenes) == 20 and len(cells) == 260
    assert {c.variant for c in cells if c.kind == "agent"} == {"paper-gtd", "paper-nd", "palop-gtd", "palop-nd"}
    assert cfg.detectors["nd"].kind == "learned"


def test_a_grid_experiment_runs_every_method(tmp_path):
    """The grid experiment of the issue, as written (budget and G cut for the fast suite by --set)."""
    p = tmp_path / "grid.toml"
    p.write_text(GRID_METHODS)
    r = CliRunner().invoke(app, ["experiment", "run", str(p), "--out", str(tmp_path / "e"), "--workers", "1",
                                 "--set", "agent.budget.iterations=150", "--set", "groundtruth.poses=30"])
    assert r.exit_code == 0, r.output
    s = json.loads((tmp_path / "e" / "summary.json").read_text())
    assert set(s["variants"]) == {"paper-gtd", "palop-gtd"}
    cell = json.loads((tmp_path / "e" / "grid_1" / "palop-gtd-0" / "cell.json").read_text())
    assert cell["config"]["agent"]["observe"]["sufficient"] == 30 and cell["config"]["env"]["name"] == "grid"
    import palop

    code = cell["code"]  # the code that ran it: version, where from, and the commit of a git checkout
    assert code["version"] == palop.__version__ and code["path"] == str(Path(palop.__file__).resolve().parent)
    assert "commit" not in code or len(code["commit"]) == 40


def test_an_edited_experiment_is_refused_or_rerun_never_reused(tmp_path):
    cfg = load_config(_grid(tmp_path))
    agg = run_experiment(cfg, workers=1)
    assert agg["done"] == 1
    done = tmp_path / "out" / "grid_1" / "paper-gtd-0" / "done.json"
    first = done.read_text()
    run_experiment(load_config(_grid(tmp_path)), workers=1)  # unchanged: the cell is reused
    assert done.read_text() == first
    edited = load_config(_grid(tmp_path, run="[run.agent.observe]\nviews = 4\n"))
    with pytest.raises(ChangedCellsError, match=r"grid_1/paper-gtd-0: on disk \w+, now \w+; agent.observe.views: 8 -> 4"):
        run_experiment(edited, workers=1)
    assert done.read_text() == first  # nothing touched
    r = CliRunner().invoke(app, ["experiment", "run", str(_grid(tmp_path, run="[run.agent.observe]\nviews = 4\n"))])
    assert r.exit_code == 1 and "--rerun-changed" in r.output and "Traceback" not in r.output
    agg = run_experiment(edited, workers=1, rerun_changed=True)
    assert agg["done"] == 1 and done.read_text() != first
    assert json.loads(done.read_text())["config_hash"] != json.loads(first)["config_hash"]
    assert list((tmp_path / "out" / "grid_1").glob("paper-gtd-0.replaced-*"))  # the old cell kept aside


def test_a_cell_run_before_an_option_existed_is_reused_while_the_option_is_at_its_default(tmp_path):
    """A palop that added an option (its default: what the older one did) reuses the cells the older
    one ran; set to anything else, the option is a change like any other."""
    cfg = load_config(_grid(tmp_path))
    run_experiment(cfg, workers=1)
    rec_path = tmp_path / "out" / "grid_1" / "paper-gtd-0" / "cell.json"
    done = rec_path.with_name("done.json")
    first = done.read_text()
    rec = json.loads(rec_path.read_text())
    del rec["config"]["agent"]["refine"]["after_train"]  # as recorded by a palop without the option
    rec["hash"] = "0123456789abcdef"
    rec_path.write_text(json.dumps(rec))
    run_experiment(load_config(_grid(tmp_path)), workers=1)
    assert done.read_text() == first  # reused
    edited = load_config(_grid(tmp_path, run="[run.agent.refine]\nafter_train = 2\n"))
    with pytest.raises(ChangedCellsError, match=r"agent.refine.after_train: None -> 2"):
        run_experiment(edited, workers=1)


def test_tiny_experiment_on_ray_local_then_resume_and_a_failed_cell(tmp_path):
    pytest.importorskip("ray")
    pytest.importorskip("torch")
    from palop.perception.detector import DETECTORS

    # registered here, not in the workers: its cells fail there, and the others go on
    DETECTORS.register("broken", "palop.no_such_module:Detector", "a detector that cannot be made", replace=True)
    try:
        cfg = load_config(_grid(tmp_path, '{gtd = "gt", broken = "broken"}', "true"))
    finally:
        DETECTORS.unregister("broken")
    agg = run_experiment(cfg, executor="ray", workers=2)
    assert agg["cells"] == 3 and agg["done"] == 2, agg["failed"]
    assert [f["key"] for f in agg["failed"]] == ["grid_1/paper-broken-0"] and "broken" in agg["failed"][0]["error"]
    out = tmp_path / "out"
    data = json.loads((out / "aggregate.json").read_text())
    assert set(data["aggregated"]) == {"paper-gtd", "offline"}
    done = json.loads((out / "grid_1" / "paper-gtd-0" / "done.json").read_text())
    assert {"collect_gt", "agent", "evaluate", "total"} <= set(done["seconds"])
    # a rerun skips the finished cells and tries the failed one again
    before = (out / "grid_1" / "paper-gtd-0" / "done.json").stat().st_mtime
    agg2 = run_experiment(cfg, executor="local", workers=1)
    assert agg2["done"] == 2 and (out / "grid_1" / "paper-gtd-0" / "done.json").stat().st_mtime == before


def test_kill_9_of_the_parent_leaves_no_worker_and_a_rerun_finishes(tmp_path):
    """`palop experiment run --workers 2` killed with -9 mid-cell: its workers die with it (the parent-
    death signal), so nothing keeps running or holds a cell's lock, and the same command then finishes."""
    import os
    import signal
    import subprocess
    import sys
    import time

    p = tmp_path / "grid.toml"
    p.write_text(GRID_METHODS)
    cmd = [sys.executable, "-m", "palop.cli", "experiment", "run", str(p), "--out", str(tmp_path / "e"),
           "--workers", "2", "--set", "agent.budget.iterations=120", "--set", "groundtruth.poses=20"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    t0 = time.time()
    while len(list((tmp_path / "e").glob("*/*/cell.json"))) < 2 and time.time() - t0 < 120:
        time.sleep(0.2)
    assert len(list((tmp_path / "e").glob("*/*/cell.json"))) >= 2, "no cell started"

    def children(pid: int) -> set[int]:
        out: set[int] = set()
        for task in os.listdir(f"/proc/{pid}/task"):
            with open(f"/proc/{pid}/task/{task}/children") as fh:
                out |= {int(x) for x in fh.read().split()}
        return out | {g for c in list(out) if os.path.exists(f"/proc/{c}") for g in children(c)}

    workers = children(proc.pid)
    assert workers, "the pool has no worker processes"
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    time.sleep(5)

    def alive(pid: int) -> bool:
        try:
            with open(f"/proc/{pid}/stat") as fh:
                return fh.read().split(")")[-1].split()[0] != "Z"  # a zombie is dead, not yet reaped
        except FileNotFoundError:
            return False

    assert not [w for w in workers if alive(w)], "workers outlived their parent"
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    assert len(list((tmp_path / "e").glob("*/*/done.json"))) == 4


def test_the_baseline_takes_several_g_train_draws_and_the_development_split_is_val_and_test(tmp_path):
    """``baseline_seeds``: one baseline cell a scene and draw (``SCENE/offline``, ``SCENE/offline-K``),
    each on its own G-train (G's seed + 1000 + K); a bad list is refused with its line. ``development``
    names the 40 scenes of indices 20-29."""
    from palop.experiments import load_config
    from palop.experiments.protocol import expand_scenes, plan_cells

    p = tmp_path / "e.toml"
    p.write_text('[experiment]\nname = "b"\nscenes = ["grid_1"]\nbaseline_seeds = [0, 1, 2]\n[run.env]\nname = "grid"\n')
    cfg = load_config(p)
    base = [c for c in plan_cells(cfg) if c.kind == "baseline"]
    assert [c.key for c in base] == ["grid_1/offline", "grid_1/offline-1", "grid_1/offline-2"]
    assert [c.train_gt for c in base] == ["grid_1/G-train", "grid_1/G-train-1", "grid_1/G-train-2"]
    p.write_text('[experiment]\nname = "b"\nscenes = ["grid_1"]\nbaseline_seeds = [1, 1]\n[run.env]\nname = "grid"\n')
    with pytest.raises(ConfigError, match=r"e\.toml:4: \[experiment\] baseline_seeds must be distinct"):
        load_config(p)
    dev = expand_scenes(["development"])
    assert len(dev) == 40 and {int(s.rsplit("_", 1)[1]) for s in dev} == set(range(20, 30))


def test_a_frozen_run_takes_the_code_and_the_config_of_its_commit(tmp_path):
    """scripts/frozen_run.sh: a worktree of the commit, palop and the experiment file from it."""
    import os
    import subprocess
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    if not (root / ".git").exists() or not (root / ".venv" / "bin" / "palop").exists():
        pytest.skip("needs the repository's git history and its .venv")
    env = {**os.environ, "PALOP_FROZEN_DIR": str(tmp_path / "frozen")}
    head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True).stdout.strip()
    try:
        r = subprocess.run(
            ["sh", "scripts/frozen_run.sh", "HEAD", "experiments/grid-methods.toml", "--out", str(tmp_path / "e"),
             "--workers", "1", "--scenes", "grid_1", "--set", "agent.budget.iterations=60",
             "--set", "groundtruth.poses=10"],
            cwd=root, env=env, capture_output=True, text=True, timeout=300,
        )
        assert r.returncode == 0, r.stdout + r.stderr
        assert f"from {tmp_path / 'frozen' / head}" in r.stderr
        assert (tmp_path / "e" / "summary.json").exists()
        bad = subprocess.run(["sh", "scripts/frozen_run.sh", "HEAD", "experiments/nope.toml"], cwd=root, env=env,
                             capture_output=True, text=True)
        assert bad.returncode == 2 and "is not in commit" in bad.stderr
    finally:
        subprocess.run(["git", "worktree", "remove", "--force", str(tmp_path / "frozen" / head)], cwd=root,
                       capture_output=True)


def test_the_pre_registered_test_run_is_the_one_its_protocol_states():
    """experiments/heldout.toml is docs/results/final/protocol.md's test run: the 20 held-out layouts,
    both methods, both detectors, start seeds 0-2, 2000 iterations, the baseline with three G-train
    draws (240 agent cells and 60 baseline cells); no other experiment file names a held-out scene;
    and a shipped final summary comes after the protocol in git history."""
    import collections
    import re
    import subprocess

    from palop.experiments.summary import split_of
    from palop.sim import heldout_names

    root = Path(__file__).resolve().parents[1]
    cfg = load_config(root / "experiments/heldout.toml")
    assert cfg.scenes == heldout_names(5) and split_of(cfg.scenes) == "heldout"
    assert (cfg.methods, cfg.seeds) == (["paper", "palop"], [0, 1, 2])
    assert {k: d.kind for k, d in cfg.detectors.items()} == {"gtd": "gt", "nd": "learned"}
    assert cfg.baseline and cfg.baseline_method == "palop" and cfg.baseline_seeds == [0, 1, 2]
    assert all(rc.agent.budget.iterations == 2000 for rc in cfg.method_configs.values())
    cells = plan_cells(cfg)
    count = collections.Counter(c.variant for c in cells)
    assert count == {v: 60 for v in ("paper-gtd", "paper-nd", "palop-gtd", "palop-nd", "offline")}
    assert sum(c.kind == "agent" for c in cells) == 240
    for other in sorted((root / "experiments").rglob("*.toml")):
        if other.name != "heldout.toml":
            text = other.read_text()
            assert '"heldout"' not in text and not re.search(r"_3\d\b", text), f"{other.name} names a held-out scene"

    def first_commit(path: str) -> int | None:
        out = subprocess.run(
            ["git", "log", "--diff-filter=A", "--format=%ct", "--", path], cwd=root, capture_output=True, text=True
        ).stdout.split()
        return int(out[-1]) if out else None

    protocol = first_commit("docs/results/final/protocol.md")
    if protocol is None:
        pytest.skip("not a git checkout with history")
    final = first_commit("docs/results/final/summary.json")
    assert final is None or final > protocol, "the final summary was committed before its protocol"


def test_every_experiment_file_loads_and_every_cell_config_validates():
    """Each shipped experiment file loads, and every cell's tree passes the checks a run makes: a bad
    detector option (nd-threshold's `score` once was) fails when the file loads, not in each cell."""
    from palop.experiments.protocol import cell_config

    root = Path(__file__).resolve().parents[1]
    files = sorted((root / "experiments").glob("*.toml"))
    assert len(files) >= 6
    for f in files:
        cfg = load_config(f)
        for cell in plan_cells(cfg):
            cell_config(cfg, cell).validate()


def test_the_learned_detectors_threshold_is_an_option(tmp_path):
    """`learned` takes `score` (its threshold, within (0, 1)) beside `weights`; anything else, or a
    score out of range, is refused when the experiment file loads, naming the file and the key."""
    pytest.importorskip("torch")
    from palop.config import DetectorConfig, RunConfig
    from palop.perception.detector import make_detector

    rc = RunConfig(detector=DetectorConfig("learned", {"score": 0.3}))
    rc.validate()
    assert make_detector(rc.detector).score == 0.3
    default = make_detector(DetectorConfig("learned"))
    assert 0 < default.score < 1 and default.score != 0.3  # the threshold its weights record
    for options, message in (({"score": 1.5}, "within \\(0, 1\\)"), ({"score": True}, "within"), ({"nms": 0.5}, "takes weights")):
        p = tmp_path / "bad.toml"
        p.write_text(
            '[experiment]\nname = "bad"\nscenes = ["kitchen_20"]\nmethods = ["paper"]\nbaseline = false\n'
            f"[experiment.detectors]\nnd = {{ kind = \"learned\", options = {{ {', '.join(f'{k} = {str(v).lower()}' for k, v in options.items())} }} }}\n"
        )
        with pytest.raises(ConfigError, match=rf"bad\.toml.*experiment\.detectors\.nd\.options\.\w+.*{message}"):
            load_config(p)
    p.write_text('[experiment]\nname = "bad"\nscenes = ["kitchen_20"]\nmethods = ["paper"]\n[experiment.detectors]\nnd = 3\n')
    with pytest.raises(ConfigError, match="a spec or a table"):
        load_config(p)


def test_ready_for_test_reads_each_step_of_the_protocols_freeze(tmp_path):
    """scripts/ready_for_test.py: development complete and final, the rule applied to palop's changes,
    each option read on its scenes and taken only if it wins, the freezing commit named and holding
    the same methods, no test run begun; each check fails on its own when its condition does not hold."""
    import importlib.util
    import shutil
    import subprocess

    from palop.experiments.protocol import expand_scenes

    root = Path(__file__).resolve().parents[1]
    if subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True).returncode:
        pytest.skip("not a git checkout")
    spec = importlib.util.spec_from_file_location("ready", root / "scripts/ready_for_test.py")
    ready = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(ready)
    shutil.copytree(root / "experiments", tmp_path / "experiments")
    dev = tmp_path / "docs/results/development"
    dev.mkdir(parents=True)
    (tmp_path / "docs/results/final").mkdir()
    changes = {"explored_for", "sufficient", "nearest", "refine", "mix_others", "rebalance", "retrain", "recipe", "stages"}

    def write(decisions=None, mean_diff=-0.01, pairs=40):
        decisions = decisions or {c: "keep" for c in changes}
        abl = {
            "scenes": expand_scenes(["development"]),
            "decisions": {
                "final": True,
                "rule": {},
                "changes": {c: {"decision": d, "f1_all_present_pairs": 0.01 if d == "keep" else -0.01} for c, d in decisions.items()},
            },
        }
        (dev / "ablations.json").write_text(json.dumps(abl))
        one = {"compare": {"pairs": pairs, "metrics": {"f1_all_present_pairs": {"mean_diff": mean_diff}}},
               "metric": "f1_all_present_pairs", "scenes_required": 40}
        (dev / "options.json").write_text(json.dumps({"observe-unsure": one, "nd-threshold": one}))
        head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True).stdout.strip()
        (tmp_path / ready.PROTOCOL).write_text(f"# Protocol\n\nFrozen at commit `{head}`.\n")

    def failing():
        return [what for ok, what in ready.checks(tmp_path) if not ok]

    write()
    base = failing()  # every check passes, but where the working tree's methods differ from HEAD's
    assert all("the same at" in f or "not those of" in f for f in base)
    write(decisions={**{c: "keep" for c in changes}, "explored_for": "drop"})
    assert [f for f in failing() if f not in base] == ["explored_for: the rule says drop (-0.0100); palop has it"]
    write(mean_diff=0.02)  # both options win and neither is taken
    assert [f for f in failing() if f not in base] == ["observe-unsure: wins; not taken", "nd-threshold: wins; not taken"]
    write(pairs=30)
    assert [f for f in failing() if f not in base] == [
        "observe-unsure: read on 30 of 40 scenes",
        "nd-threshold: read on 30 of 40 scenes",
    ]
    (tmp_path / ready.PROTOCOL).write_text("# Protocol\n")
    assert any("names no freezing commit" in f for f in failing())
    (tmp_path / "runs/experiments/heldout").mkdir(parents=True)
    write()
    assert [f for f in failing() if f not in base] == ["runs/experiments/heldout exists: the test run has begun"]


def test_merge_cells_keeps_the_shipped_scenes_and_takes_the_complete_ones_from_the_runs(tmp_path):
    """scripts/merge_cells.py: a scene complete in the runs replaces its shipped rows, a scene still
    running is not shipped, every other shipped scene stays byte for byte; columns must agree."""
    import csv
    import gzip
    import importlib.util

    root = Path(__file__).resolve().parents[1]
    spec = importlib.util.spec_from_file_location("merge_cells", root / "scripts/merge_cells.py")
    mc = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mc)
    head = ["scene", "seed", "variant", "tp"]
    shipped = tmp_path / "ship" / "cells.csv.gz"
    assert mc.merge(tmp_path / "missing", 2, shipped) == [] and not shipped.exists()
    shipped.parent.mkdir()
    old = [head, ["a_20", "0", "v", "1"], ["b_20", "0", "v", "2"], ["b_20", "0", "w", "3"]]
    buf = "".join(",".join(r) + "\r\n" for r in old)
    shipped.write_bytes(gzip.compress(buf.encode(), 9, mtime=0))
    runs = tmp_path / "runs"
    for scene, n in (("b_20", 2), ("c_20", 2), ("d_20", 1)):
        for k in range(n):
            (runs / scene / f"v{k}-0").mkdir(parents=True)
            (runs / scene / f"v{k}-0" / "done.json").write_text("{}")
    with open(runs / "cells.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerows([head, ["b_20", "0", "v", "9"], ["c_20", "0", "v", "4"], ["d_20", "0", "v", "5"]])
    assert mc.merge(runs, 2, shipped) == ["b_20", "c_20"]
    with gzip.open(shipped, "rt", newline="") as fh:
        got = list(csv.reader(fh))
    # a_20 as shipped, b_20 from the runs (its two shipped rows gone), c_20 added, d_20 (1 of 2) not
    assert got == [head, ["a_20", "0", "v", "1"], ["b_20", "0", "v", "9"], ["c_20", "0", "v", "4"]]
    before = shipped.read_bytes()
    assert mc.merge(tmp_path / "missing", 2, shipped) == [] and shipped.read_bytes() == before
    with open(runs / "cells.csv", "w", newline="") as fh:
        csv.writer(fh).writerows([["scene", "seed", "variant", "P"], ["b_20", "0", "v", "0.5"]])
    with pytest.raises(ValueError, match="columns"):
        mc.merge(runs, 2, shipped)
    assert shipped.read_bytes() == before
    assert mc.main([str(runs), "2", str(shipped)]) == 2


def test_the_test_run_goes_on_from_the_scenes_shipped_and_checks_the_frozen_commit(tmp_path):
    """scripts/test_run.sh: the protocol's frozen commit or nothing runs; a held-out scene already in
    docs/results/final/cells.csv.gz is never run again, every other one is (--dry-run says which)."""
    import gzip
    import os
    import subprocess

    root = Path(__file__).resolve().parents[1]
    head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True)
    if head.returncode or not (root / ".venv/bin/python").exists():
        pytest.skip("needs a git checkout and the venv make setup makes")
    script = root / "scripts/test_run.sh"
    env = {**os.environ, "PALOP_FINAL": str(tmp_path)}
    (tmp_path / "protocol.md").write_text("# Protocol\n\nno freezing line yet\n")
    r = subprocess.run([script, "HEAD", "--dry-run"], cwd=root, env=env, capture_output=True, text=True)
    assert r.returncode == 2 and "names no frozen commit" in r.stderr, r.stderr
    (tmp_path / "protocol.md").write_text(f"# Protocol\n\nFrozen at commit `{head.stdout.strip()[:9]}`.\n")
    rows = "scene,seed,variant,pair\nkitchen_30,0,palop-gtd,mug:filled\nbathroom_34,0,offline,mug:filled\n"
    (tmp_path / "cells.csv.gz").write_bytes(gzip.compress(rows.encode()))
    r = subprocess.run([script, "HEAD", "--dry-run"], cwd=root, env=env, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    said = dict(line.split(": ", 1) for line in r.stdout.splitlines())
    assert len(said) == 20 and said["kitchen_30"] == "shipped" and said["bathroom_34"] == "shipped"
    assert [s for s, v in said.items() if v == "would run"] == [s for s in said if s not in ("kitchen_30", "bathroom_34")]
    r = subprocess.run([script, "HEAD~1", "--dry-run"], cwd=root, env=env, capture_output=True, text=True)
    assert r.returncode == 2  # not the frozen commit (or not one here)


def test_development_goes_on_from_the_shipped_scenes_of_each_part(tmp_path):
    """scripts/development_run.sh --dry-run: a job for each (part, scene) not yet shipped, the
    development scenes' 21-cell jobs and each option's, none for what the shipped files hold."""
    import gzip
    import os
    import subprocess

    root = Path(__file__).resolve().parents[1]
    if not (root / ".venv/bin/python").exists() or subprocess.run(["git", "rev-parse"], cwd=root).returncode:
        pytest.skip("needs a git checkout and the venv make setup makes")
    (tmp_path / "options").mkdir()
    (tmp_path / "cells.csv.gz").write_bytes(gzip.compress(b"scene,seed,variant\nkitchen_20,0,palop-gtd\nbedroom_29,0,offline\n"))
    (tmp_path / "options/nd-threshold.csv.gz").write_bytes(gzip.compress(b"scene,seed,variant\nkitchen_20,0,palop-nd\n"))
    env = {**os.environ, "PALOP_DEVELOPMENT": str(tmp_path)}
    r = subprocess.run([root / "scripts/development_run.sh", "--dry-run"], cwd=root, env=env, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    jobs = r.stdout.split()
    kinds = {k: {j.split(":")[1] for j in jobs if j.startswith(k + ":")} for k in ("dev", "unsure", "nd")}
    assert len(kinds["dev"]) == 38 and {"kitchen_20", "bedroom_29"}.isdisjoint(kinds["dev"])
    assert len(kinds["unsure"]) == 40 and len(kinds["nd"]) == 39 and "kitchen_20" not in kinds["nd"]
    assert len(jobs) == 38 + 40 + 39 and jobs[:2] == ["unsure:kitchen_20", "dev:kitchen_21"]
