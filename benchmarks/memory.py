"""Memory over many scenes in one process: RSS after each `palop.pipeline.run_scene` (G, agent, training, evaluation).

An experiment's worker runs cell after cell; its memory must not grow with them. Grid scenes with the
default classifier (torch and EfficientNet-Lite0 loaded, as in a household cell).

    python benchmarks/memory.py [--quick] [--cells 20]
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from _common import machine, result_line, write_json  # noqa: E402

from palop.config import AgentConfig, EnvConfig, RunConfig  # noqa: E402
from palop.pipeline import run_scene  # noqa: E402


def rss_mb() -> float:
    """This process's resident set size, MiB (Linux /proc)."""
    return int(Path("/proc/self/statm").read_text().split()[1]) * 4096 / 2**20


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="8 cells (about a minute)")
    ap.add_argument("--cells", type=int, default=None)
    ap.add_argument("--out", type=Path, default=Path(__file__).parent / "results" / "memory.json")
    a = ap.parse_args()
    n = a.cells or (8 if a.quick else 20)
    work = Path(tempfile.mkdtemp(prefix="palop-bench-mem-"))
    rows = []
    t0 = time.perf_counter()
    try:
        for i in range(n):
            cfg = RunConfig(env=EnvConfig("grid", f"grid_{i}"), agent=AgentConfig.short(iterations=400))
            cfg.groundtruth.poses = 60
            run_scene(cfg, work / f"cell{i}")
            rows.append({"cell": i + 1, "rss_mb": round(rss_mb(), 1), "seconds": round(time.perf_counter() - t0, 1)})
            print(f"cell {i + 1:3d}  RSS {rows[-1]['rss_mb']:8.1f} MiB  {rows[-1]['seconds']:6.1f} s", flush=True)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    at5, last = rows[min(4, n - 1)]["rss_mb"], rows[-1]["rss_mb"]
    res = {"cells": n, "rss_cell5_mb": at5, "rss_last_mb": last, "growth_after_cell5": last / at5 - 1}
    print(f"RSS after cell 5 {at5:.1f} MiB, after cell {n} {last:.1f} MiB ({res['growth_after_cell5'] * 100:+.1f}%)")
    write_json(a.out if not a.quick else a.out.with_name("memory-quick.json"), {"machine": machine(), "rows": rows, **res})
    print(result_line(cells=n, rss_cell5_mb=at5, rss_last_mb=last, growth_after_cell5=res["growth_after_cell5"]))


if __name__ == "__main__":
    main()
