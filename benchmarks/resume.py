"""Resume as a continuation: one run uninterrupted against the same run killed with ``kill -9`` k times.

Each run is a subprocess (`palop.agent.run_agent`, the default config but for the scene and the
budget); the killed one is stopped at k random iterations (seeded) and resumed each time until it
ends. Reported: samples lost (samples the killed process had reported saved that the index does not
hold after the kill), samples stored twice (a step's view of an object and property held by two
segments: what a resume took again without rolling the first back), samples and pairs learned of
both, their ratios, label accuracy of both.

    python benchmarks/resume.py [--quick] [--scenes grid_3,bathroom_25] [--kills 4]
"""

from __future__ import annotations

import argparse
import json
import os
import random
import shutil
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from _common import machine, result_line, write_json  # noqa: E402

RUNNER = """
import sys
from pathlib import Path
from palop.agent import run_agent
from palop.config import AgentConfig, EnvConfig, RunConfig
env, scene, iterations, out = sys.argv[1], sys.argv[2], int(sys.argv[3]), Path(sys.argv[4])
def progress(p):
    print(p["iteration"], p["samples"], flush=True)   # reported after the samples were committed
cfg = RunConfig(env=EnvConfig(env, scene), agent=AgentConfig.short(iterations=iterations), classifier="none")
run_agent(cfg, out, progress=progress, resume=(out / "config.json").exists())
"""


def _twice(out: Path) -> int:
    """Samples whose step, object and property another segment holds too: stored again by a resume."""
    import sqlite3

    con = sqlite3.connect(f"file:{out / 'dataset.sqlite'}?mode=ro", uri=True)
    try:
        q = ("SELECT COUNT(*) FROM samples a JOIN samples b ON a.step = b.step AND a.const = b.const "
             "AND a.prop = b.prop AND a.segment > b.segment")
        return int(con.execute(q).fetchone()[0])
    finally:
        con.close()


def _count(out: Path) -> int:
    import sqlite3

    con = sqlite3.connect(f"file:{out / 'dataset.sqlite'}?mode=ro", uri=True)
    try:
        return int(con.execute("SELECT COUNT(*) FROM samples").fetchone()[0])
    finally:
        con.close()


def run(script: Path, env: str, scene: str, iterations: int, out: Path, kill_at: list[int]) -> dict:
    lost, kills = 0, 0
    for k in [*kill_at, None]:
        p = subprocess.Popen([sys.executable, str(script), env, scene, str(iterations), str(out)],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        reported = 0
        killed = False
        assert p.stdout is not None
        for line in p.stdout:
            it, samples = (int(x) for x in line.split())
            reported = samples
            if k is not None and it >= k:
                os.kill(p.pid, signal.SIGKILL)
                killed = True
                break
        p.wait()
        if killed:
            kills += 1
            lost += max(0, reported - _count(out))
        elif p.returncode != 0:
            err = p.stderr.read() if p.stderr else ""
            if "already spent" not in err:
                raise SystemExit(f"{scene}: the run failed:\n{err[-2000:]}")
        if not killed:
            break
    s = json.loads((out / "summary.json").read_text())
    return {"kills": kills, "samples_lost": lost, "samples_twice": _twice(out), "samples": s["samples"],
            "learned": len(s["learned"]),
            "iterations": s["iterations"], "label_accuracy": s["label_accuracy"], "stop": s["stop"]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="grid_3, 400 iterations (about 20 s)")
    ap.add_argument("--scenes", default=None, help="env:scene,... (default grid:grid_3,grid:grid_7,household:bathroom_25)")
    ap.add_argument("--iterations", type=int, default=None)
    ap.add_argument("--kills", type=int, default=4)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=Path(__file__).parent / "results" / "resume.json")
    a = ap.parse_args()
    specs = a.scenes.split(",") if a.scenes else (["grid:grid_3"] if a.quick else
                                                 ["grid:grid_3", "grid:grid_7", "household:bathroom_25"])
    work = Path(tempfile.mkdtemp(prefix="palop-bench-resume-"))
    script = work / "runner.py"
    script.write_text(RUNNER)
    rng = random.Random(a.seed)
    rows = []
    print(f"{'scene':14s} {'run':13s} {'kills':>5s} {'lost':>4s} {'iters':>5s} {'samples':>7s} {'learned':>7s} {'labels':>7s}")
    try:
        for spec in specs:
            env, scene = spec.split(":")
            iterations = a.iterations or (400 if env == "grid" else 1000)
            full = run(script, env, scene, iterations, work / f"{scene}-full", [])
            kill_at = sorted(rng.sample(range(20, int(0.8 * full["iterations"])), a.kills))
            killed = run(script, env, scene, iterations, work / f"{scene}-killed", kill_at)
            for name, r in (("uninterrupted", full), (f"killed {kill_at}", killed)):
                print(f"{scene:14s} {name[:13]:13s} {r['kills']:5d} {r['samples_lost']:4d} {r['iterations']:5d} "
                      f"{r['samples']:7d} {r['learned']:7d} {r['label_accuracy'] * 100:6.2f}%")
            rows.append({"env": env, "scene": scene, "iterations": iterations, "kill_at": kill_at,
                         "uninterrupted": full, "killed": killed,
                         "sample_ratio": killed["samples"] / max(full["samples"], 1),
                         "learned_ratio": killed["learned"] / max(full["learned"], 1)})
    finally:
        shutil.rmtree(work, ignore_errors=True)
    res = {"kills": sum(r["killed"]["kills"] for r in rows), "samples_lost": sum(r["killed"]["samples_lost"] for r in rows),
           "samples_twice": sum(r["killed"]["samples_twice"] for r in rows),
           "resume_sample_ratio": min(r["sample_ratio"] for r in rows),
           "resume_learned_ratio": min(r["learned_ratio"] for r in rows)}
    print(f"kills {res['kills']}, samples lost {res['samples_lost']}, stored twice {res['samples_twice']}, worst sample ratio {res['resume_sample_ratio']:.2f}, "
          f"worst learned ratio {res['resume_learned_ratio']:.2f}")
    write_json(a.out if not a.quick else a.out.with_name("resume-quick.json"),
               {"machine": machine(), "quick": a.quick, "rows": rows, **res})
    print(result_line(kills=res["kills"], samples_lost=res["samples_lost"], samples_twice=res["samples_twice"],
                      resume_sample_ratio=res["resume_sample_ratio"], resume_learned_ratio=res["resume_learned_ratio"]))


if __name__ == "__main__":
    main()
