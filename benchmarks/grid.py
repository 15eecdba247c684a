"""The agent on the grid world: the command `palop run --env grid --domain grid --iterations 400` per scene.

For each scene: pairs learned (of the 4), label accuracy, iterations, wall time with the default
classifier trained by the Train action (and, beside it, the same run without training). The target
of the library work: at least 3 pairs learned with label accuracy 1.0 in under 30 s on 2 cores.

    python benchmarks/grid.py [--quick] [--scenes grid_0,grid_1] [--iterations 400]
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

from typer.testing import CliRunner  # noqa: E402

from palop.cli import app  # noqa: E402
from palop.rundir import RunDir  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="two scenes (about half a minute)")
    ap.add_argument("--scenes", default=None, help="comma-separated grid scenes (default grid_0 ... grid_9)")
    ap.add_argument("--iterations", type=int, default=400)
    ap.add_argument("--out", type=Path, default=Path(__file__).parent / "results" / "grid.json")
    a = ap.parse_args()
    scenes = a.scenes.split(",") if a.scenes else [f"grid_{i}" for i in range(2 if a.quick else 10)]
    runner = CliRunner()
    work = Path(tempfile.mkdtemp(prefix="palop-bench-grid-"))
    rows = []
    print(f"{'scene':8s} {'classifier':26s} {'iters':>5s} {'s':>6s} {'learned':>7s} {'samples':>7s} {'label acc':>9s}")
    try:
        for sc in scenes:
            for clf in ("efficientnet-lite0-linear", "none"):
                out = work / f"{sc}-{clf}"
                t = time.perf_counter()
                r = runner.invoke(app, ["run", "--env", "grid", "--domain", "grid", "--scene", sc, "--iterations",
                                        str(a.iterations), "--classifier", clf, "--out", str(out)])
                wall = time.perf_counter() - t
                if r.exit_code != 0:
                    raise SystemExit(f"{sc}: {r.output}")
                s = RunDir(out).read_json(RunDir(out).summary)
                trained = sum(bool(v.get("trained")) for v in s["trained"].values())
                row = {"scene": sc, "classifier": clf, "iterations": s["iterations"], "seconds": wall,
                       "learned": len(s["learned"]), "trained": trained, "samples": s["samples"],
                       "label_accuracy": s["label_accuracy"], "stop": s["stop"]}
                rows.append(row)
                print(f"{sc:8s} {clf:26s} {row['iterations']:5d} {wall:6.1f} {row['learned']:7d} {row['samples']:7d} "
                      f"{row['label_accuracy'] * 100:8.2f}%")
    finally:
        shutil.rmtree(work, ignore_errors=True)
    real = [r for r in rows if r["classifier"] != "none"]
    res = {"learned_min": min(r["learned"] for r in real), "trained_min": min(r["trained"] for r in real),
           "label_accuracy_min": min(r["label_accuracy"] for r in real),
           "seconds_median": statistics.median(r["seconds"] for r in real),
           "seconds_max": max(r["seconds"] for r in real)}
    print(f"with training: learned >= {res['learned_min']} of 4 in every scene, label accuracy >= "
          f"{res['label_accuracy_min']:.4f}, median {res['seconds_median']:.1f} s, max {res['seconds_max']:.1f} s")
    write_json(a.out if not a.quick else a.out.with_name("grid-quick.json"),
               {"machine": machine(), "quick": a.quick, "iterations": a.iterations, "rows": rows, **res})
    print(result_line(learned_min=res["learned_min"], label_accuracy_min=res["label_accuracy_min"],
                      seconds_median=res["seconds_median"], seconds_max=res["seconds_max"]))


if __name__ == "__main__":
    main()
