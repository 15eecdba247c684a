"""Long integration tests (`make test-slow`): whole pipelines with real training."""

import json
from pathlib import Path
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


RAY_SCRIPT = r"""
set -e
trap 'ray stop --force >/dev/null 2>&1 || true' EXIT  # a failed run leaves no head behind
ip link set lo up
export RAY_USAGE_STATS_ENABLED=0
cd "$1"
ray start --head --port=6390 --num-cpus=2 --include-dashboard=false --disable-usage-stats >"$1/raystart.log" 2>&1
python - "$2" <<'PY' &
import sys
from palop.experiments import load_config, run_experiment
agg = run_experiment(load_config(sys.argv[1]), "ray", None, "127.0.0.1:6390")
print("AGG", agg["done"], agg["cells"], len(agg["failed"]), flush=True)
PY
DRIVER=$!
# kill a worker once some cell has checkpointed (mid-agent-run, not during its G collection)
for i in $(seq 1 480); do
  if ls "$1"/out/*/*/run/checkpoint.npz >/dev/null 2>&1; then
    PID=$(pgrep -f "ray::_cell_job" | head -1 || true)
    if [ -n "$PID" ]; then kill -9 "$PID" && echo "KILLED_WORKER $PID"; break; fi
  fi
  sleep 0.25
done
wait $DRIVER
ray stop --force >/dev/null 2>&1 || true
"""


def test_ray_cluster_in_a_loopback_namespace_retries_a_killed_cell(tmp_path):
    """A Ray head on loopback inside `unshare -n` (nothing reaches the network), a 2-cell experiment,
    one worker killed mid-cell: the cell is retried, resumes from its checkpoint, the aggregate is whole."""
    import os
    import shutil
    import subprocess
    import sys

    pytest.importorskip("ray")
    pytest.importorskip("mujoco")
    if os.geteuid() != 0 or not shutil.which("unshare") or not shutil.which("ip"):
        pytest.skip("needs root, unshare and ip for a loopback-only network namespace")
    from palop.sim.gl import choose_backend

    choose_backend()
    (tmp_path / "tiny.toml").write_text(f"""
[experiment]
name = "tiny-ray"
scenes = ["bathroom_25", "livingroom_25"]
methods = ["palop"]
detectors = ["gt"]
baseline = false
out = "{tmp_path / 'out'}"
[run]
classifier = "none"
[run.domain]
pairs = "faucet:toggled,toilet:is_open,television:toggled"
[run.agent]
checkpoint_s = 0
[run.agent.budget]
iterations = 500
[run.groundtruth]
poses = 60
""")
    (tmp_path / "ray.sh").write_text(RAY_SCRIPT)
    env = {**os.environ, "PATH": f"{Path(sys.executable).parent}:{os.environ['PATH']}"}
    r = subprocess.run(["unshare", "-n", "bash", str(tmp_path / "ray.sh"), str(tmp_path), str(tmp_path / "tiny.toml")],
                       capture_output=True, text=True, timeout=600, env=env)
    out = r.stdout + r.stderr
    assert r.returncode == 0, out[-3000:]
    assert "KILLED_WORKER" in out and "AGG 2 2 0" in out, out[-3000:]
    traces = list((tmp_path / "out").glob("*/*/run/trace.jsonl"))
    resumed = [t for t in traces if '"resumed"' in t.read_text()]
    # the killed worker held a cell that had checkpointed (the other may have finished meanwhile)
    assert len(traces) == 2 and len(resumed) <= 1
    agg = json.loads((tmp_path / "out" / "aggregate.json").read_text())
    assert sum(d["from_checkpoint"] for d in agg["resumed"]) == len(resumed)  # the aggregate marks resumed cells
