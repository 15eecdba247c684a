"""The embedded simulator's speed: agent steps a second with RGB + depth + instance mask.

One step = one action and one rendered observation (what the agent does every iteration). Runs on
one test scene of each room kind, side by side at each resolution, and with shadow maps on for the
ratio that made palop turn them off.

    python benchmarks/sim.py [--quick]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from _common import machine, result_line, write_json  # noqa: E402

from palop.sim.gl import choose_backend  # noqa: E402

BACKEND = choose_backend()

from palop.sim.house import HouseSim, SimConfig  # noqa: E402

ACTS = ("MoveAhead", "RotateLeft", "MoveAhead", "RotateRight", "LookDown", "LookUp", "MoveBack", "RotateRight")


def steps_per_s(scene: str, res: int, steps: int, shadows: bool = False) -> tuple[float, float]:
    t0 = time.perf_counter()
    sim = HouseSim(scene, SimConfig(width=res, height=res, shadows=shadows))
    sim.reset(0)
    build = time.perf_counter() - t0
    for _ in range(5):  # warm up the renderer (shader compilation, caches)
        f = sim.render()
    t = time.perf_counter()
    for k in range(steps):
        sim.act(ACTS[k % len(ACTS)], f)
        f = sim.render()
    dt = time.perf_counter() - t
    sim.close()
    return steps / dt, build


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer steps and scenes (under a minute)")
    ap.add_argument("--out", type=Path, default=Path(__file__).parent / "results" / "sim.json")
    a = ap.parse_args()
    scenes = ["kitchen_25", "livingroom_25"] if a.quick else ["kitchen_25", "livingroom_25", "bedroom_25", "bathroom_25"]
    steps = 40 if a.quick else 150
    rows = []
    print(f"{'scene':16s} {'px':>5s} {'shadows':>8s} {'steps/s':>9s} {'build s':>8s}")
    for scene in scenes:
        for res, shadows in ((224, False), (128, False), (224, True)):
            if shadows and a.quick and scene != scenes[0]:
                continue
            sps, build = steps_per_s(scene, res, steps // (3 if shadows else 1), shadows)
            rows.append({"scene": scene, "px": res, "shadows": shadows, "steps_per_s": sps, "build_s": build})
            print(f"{scene:16s} {res:5d} {str(shadows):>8s} {sps:9.1f} {build:8.2f}")

    def med(px, sh):
        v = [r["steps_per_s"] for r in rows if r["px"] == px and r["shadows"] == sh]
        return statistics.median(v) if v else float("nan")

    s224, s128, sh = med(224, False), med(128, False), med(224, True)
    print(f"median steps/s: 224 px {s224:.1f}, 128 px {s128:.1f}; shadows on at 224 px {sh:.1f} ({s224 / sh:.1f}x slower)")
    write_json(a.out if not a.quick else a.out.with_name("sim-quick.json"), {"machine": machine(), "gl": BACKEND, "quick": a.quick, "steps": steps, "rows": rows,
                       "median_steps_per_s_224": s224, "median_steps_per_s_128": s128,
                       "median_steps_per_s_224_shadows": sh})
    print(result_line(steps_per_s_224=s224, steps_per_s_128=s128))


if __name__ == "__main__":
    main()
