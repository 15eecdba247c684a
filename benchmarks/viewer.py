"""The run viewer on a long run: frames recorded (bytes per 1000 iterations, time it costs the run),
the page's size, and how long Chromium takes to open it and make it interactive.

Household scene kitchen_22 (validation), ground-truth detector, recording only (no training); the
run is made without and with frames in turn (two pairs; one with --quick) to measure what recording costs. The page
is opened in headless Chromium five times; the time is from navigation start to the end of the
viewer's start-up script (``performance.now()``, written to the page), median of five, plus the
browser process's wall time.

    python benchmarks/viewer.py [--quick] [--iterations 2000]
"""

from __future__ import annotations

import argparse
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from _common import machine, result_line, write_json  # noqa: E402

from palop.agent import run_agent  # noqa: E402
from palop.agent.frames import read_frames  # noqa: E402
from palop.config import AgentConfig, EnvConfig, RunConfig  # noqa: E402
from palop.evaluate.browser import dump_dom  # noqa: E402
from palop.evaluate.viewer import write_view  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="400 iterations, 3 page loads (about a minute)")
    ap.add_argument("--iterations", type=int, default=None)
    ap.add_argument("--scene", default="kitchen_22")
    ap.add_argument("--out", type=Path, default=Path(__file__).parent / "results" / "viewer.json")
    a = ap.parse_args()
    n = a.iterations or (400 if a.quick else 2000)
    loads = 3 if a.quick else 5
    if shutil.which("chromium") is None:
        sys.exit("no Chromium: apt install chromium (or, as root, bash scripts/setup-system.sh --browser)")
    work = Path(tempfile.mkdtemp(prefix="palop-bench-view-"))
    try:
        runs: dict[int, dict] = {0: {"seconds": []}, 1: {"seconds": []}}
        pairs = 1 if a.quick else 2
        for k in range(pairs):  # without and with frames, in turn: what recording costs
            for rf in (0, 1):
                cfg = RunConfig(
                    env=EnvConfig("household", a.scene),
                    agent=AgentConfig.short(iterations=n, record_frames=rf),
                    classifier="none",
                )
                t = time.perf_counter()
                s = run_agent(cfg, work / f"rf{rf}-{k}")
                runs[rf]["seconds"].append(time.perf_counter() - t)
                runs[rf]["iterations"] = s["iterations"]
                print(f"run with record_frames={rf}: {s['iterations']} iterations in {runs[rf]['seconds'][-1]:.1f} s",
                      flush=True)
        ratios = [w / wo for w, wo in zip(runs[1]["seconds"], runs[0]["seconds"])]
        run = work / "rf1-0"
        frames = read_frames(run / "frames.sqlite")
        frame_bytes = sum(len(f["jpeg"]) for f in frames)
        per_1000 = frame_bytes / max(runs[1]["iterations"], 1) * 1000
        t = time.perf_counter()
        page = write_view(run, work / "view.html")
        build_s = time.perf_counter() - t
        size_mb = page.stat().st_size / 1e6
        ready, walls = [], []
        for _ in range(loads):
            t = time.perf_counter()
            dom = dump_dom(page, f"it={n // 2}", budget_ms=3000)
            walls.append(time.perf_counter() - t)
            m = re.search(r'data-ready-ms="([0-9.]+)"', dom)
            errs = re.search(r'id="js-errors"[^>]*>(.*?)</pre>', dom, re.S)
            if not m or (errs and errs.group(1).strip()):
                sys.exit(f"the page did not become interactive: {errs.group(1) if errs else 'no ready mark'}")
            ready.append(float(m.group(1)))
        chrome = subprocess.run(["chromium", "--version"], capture_output=True, text=True).stdout.strip()
    finally:
        shutil.rmtree(work, ignore_errors=True)
    res = {
        "iterations": runs[1]["iterations"],
        "frames": len(frames),
        "frame_bytes_per_1000_iterations": round(per_1000),
        "record_overhead": statistics.median(ratios) - 1,
        "record_ratios": [round(r, 3) for r in ratios],
        "run_seconds_with_frames": [round(x, 1) for x in runs[1]["seconds"]],
        "run_seconds_without": [round(x, 1) for x in runs[0]["seconds"]],
        "view_build_seconds": round(build_s, 2),
        "file_mb": round(size_mb, 2),
        "ready_ms": [round(x, 1) for x in ready],
        "ready_ms_median": round(statistics.median(ready), 1),
        "browser_wall_s_median": round(statistics.median(walls), 2),
        "chromium": chrome,
    }
    print(f"{'iterations':30s} {res['iterations']}")
    print(f"{'frames recorded':30s} {res['frames']}")
    print(f"{'frame bytes / 1000 iterations':30s} {res['frame_bytes_per_1000_iterations']}")
    print(f"{'recording overhead':30s} {res['record_overhead'] * 100:+.1f}% (median of {len(ratios)} pairs of runs)")
    print(f"{'view built in':30s} {res['view_build_seconds']} s")
    print(f"{'view file':30s} {res['file_mb']} MB")
    print(f"{'interactive after (median)':30s} {res['ready_ms_median']} ms of {res['ready_ms']}")
    print(f"{'chromium process (median)':30s} {res['browser_wall_s_median']} s, start-up included")
    write_json(a.out if not a.quick else a.out.with_name("viewer-quick.json"), {"machine": machine(), **res})
    print(
        result_line(
            iterations=res["iterations"],
            load_ms=res["ready_ms_median"],
            file_mb=res["file_mb"],
            frame_bytes_per_1000=res["frame_bytes_per_1000_iterations"],
            record_overhead=round(res["record_overhead"], 3),
        )
    )


if __name__ == "__main__":
    main()
