"""The agent on a split's scenes with the ground-truth detector: coverage, label accuracy, speed.

Development uses the validation scenes (the default); the test scenes are for final figures only
(`--split test`).

For each scene: the pairs whose objects exist there, how many got samples of both values, how
many were learned (trained), the label audit (each sample's label against the simulator's value at
that moment), iterations and wall time.

    python benchmarks/agent.py [--quick] [--split val|test|heldout] [--scenes a,b,...] [--iterations N]
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from _common import machine, result_line, write_json  # noqa: E402

from palop.sim.gl import choose_backend  # noqa: E402

choose_backend()

from palop.agent import run_agent  # noqa: E402
from palop.config import AgentConfig, EnvConfig, RunConfig  # noqa: E402
from palop.agent.run import load_pairs  # noqa: E402
from palop.sim import generate_scene, scene_names, scene_split  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="one scene, 600 iterations (about a minute)")
    ap.add_argument("--split", default="val", choices=["val", "test", "heldout"],
                    help="the scenes (default val: develop on validation scenes; test only for final figures)")
    ap.add_argument("--scenes", default=None, help="comma-separated scenes instead of --split's")
    ap.add_argument("--iterations", type=int, default=None)
    ap.add_argument("--out", type=Path, default=None, help="default benchmarks/results/agent[-quick].json")
    a = ap.parse_args()
    from palop.sim import heldout_names

    split = heldout_names(5) if a.split == "heldout" else [n for n in scene_names() if scene_split(n) == a.split]
    scenes = a.scenes.split(",") if a.scenes else (split[-1:] if a.quick else split)
    iterations = a.iterations or (600 if a.quick else 2000)
    pairs = load_pairs("all", "household")
    rows = []
    work = Path(tempfile.mkdtemp(prefix="palop-bench-agent-"))
    print(f"{'scene':15s} {'iters':>5s} {'s':>6s} {'present':>7s} {'both':>5s} {'learned':>7s} {'samples':>7s} {'label acc':>9s}")
    try:
        for sc in scenes:
            present = {o.type for o in generate_scene(sc).objects}
            ps = [p for p in pairs if p.type in present]
            t = time.perf_counter()
            s = run_agent(RunConfig(env=EnvConfig("household", sc), agent=AgentConfig.short(iterations=iterations),
                                    classifier="none"), work / sc, pairs)
            wall = time.perf_counter() - t
            both = [k for k, c in s["pairs"].items() if c["positive"] and c["negative"]]
            ok = round(s["label_accuracy"] * s["labels_audited"]) if s["label_accuracy"] is not None else 0
            row = {"scene": sc, "iterations": s["iterations"], "seconds": wall, "pairs_present": len(ps),
                   "pairs_both_values": len(both), "pairs_any": len(s["pairs"]), "learned": len(s["learned"]),
                   "samples": s["samples"], "labels_ok": ok, "labels_audited": s["labels_audited"],
                   "stop": s["stop"], "plan_seconds": s["plan_seconds"], "objects": len(s["objects"])}
            rows.append(row)
            acc = ok / max(1, s["labels_audited"])
            print(f"{sc:15s} {s['iterations']:5d} {wall:6.1f} {len(ps):7d} {len(both):5d} {len(s['learned']):7d} "
                  f"{s['samples']:7d} {acc * 100:8.2f}%", flush=True)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    ok = sum(r["labels_ok"] for r in rows)
    n = sum(r["labels_audited"] for r in rows)
    present = sum(r["pairs_present"] for r in rows)
    both = sum(r["pairs_both_values"] for r in rows)
    learned = sum(r["learned"] for r in rows)
    acc = ok / max(n, 1)
    print(f"total: label accuracy {acc * 100:.2f}% of {n} samples; pairs with both values {both}/{present} present "
          f"({both / max(present, 1) * 100:.0f}%), learned {learned}; median {statistics.median(r['seconds'] for r in rows):.1f} s a scene")
    write_json(a.out or Path(__file__).parent / "results" / ("agent-quick.json" if a.quick else "agent.json"), {"machine": machine(), "quick": a.quick, "iterations": iterations, "rows": rows,
                       "label_accuracy": acc, "pairs_present": present, "pairs_both_values": both, "learned": learned})
    print(result_line(label_accuracy=acc, pairs_both_frac=both / max(present, 1), learned=learned,
                      median_scene_s=statistics.median(r["seconds"] for r in rows)))


if __name__ == "__main__":
    main()
