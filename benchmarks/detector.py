"""The learned detector: mAP@0.5 on the validation scenes and frames a second on the CPU.

Quality: VOC-style all-point AP@0.5 per type over the validation split's COCO folder (the 20
validation scenes, never trained on), and its mean over the types present (mAP@0.5), with recall.
Speed: the median time of one 224 px frame through the whole model (resize, backbone, FPN, heads,
box decoding and NMS), on 1 and on 2 threads, the two measured in alternation so a busy machine
slows both alike. Weights: ``models/detector/detector.pt`` (``palop detector train``, see the README),
else the packaged ones.

    python benchmarks/detector.py [--quick] [--weights W] [--data D]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from _common import machine, result_line, write_json  # noqa: E402


def speed(weights: Path, data: Path, frames: int) -> dict:
    """Median milliseconds a frame on 1 and 2 threads, alternating between the two."""
    import torch

    from palop.perception.learned import CocoDataset, load_detector

    model, _, _ = load_detector(weights)
    ds = CocoDataset(data)
    xs = [ds[i % len(ds)][0] for i in range(frames)]
    ms: dict[int, list[float]] = {1: [], 2: []}
    with torch.no_grad():
        model([xs[0]])
        for x in xs:
            for th in (1, 2):
                torch.set_num_threads(th)
                t0 = time.perf_counter()
                model([x])
                ms[th].append((time.perf_counter() - t0) * 1000)
    return {f"threads_{th}": {"median_ms": statistics.median(v), "fps": 1000 / statistics.median(v), "frames": len(v)}
            for th, v in ms.items()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="100 validation images, 40 timed frames (about a minute)")
    ap.add_argument("--weights", type=Path, default=None,
                    help="default models/detector/detector.pt, else palop's packaged weights")
    ap.add_argument("--data", type=Path, default=Path("data/detection/val"))
    ap.add_argument("--out", type=Path, default=Path(__file__).parent / "results" / "detector.json")
    a = ap.parse_args()
    from palop.errors import PalopError
    from palop.perception.learned import default_weights, evaluate_detector

    a.weights = a.weights or default_weights()
    try:
        r = evaluate_detector(a.weights, a.data, 100 if a.quick else None, threads=2)
        sp = speed(a.weights, a.data, 40 if a.quick else 200)
    except PalopError as e:
        sys.exit(f"error: {e}\n(make the validation data with `palop detector collect --split val --frames 10` "
                 "and the weights with `palop detector train`)")
    print(f"{'type':14s} {'AP50':>6s} {'recall':>7s} {'boxes':>6s}")
    for t, v in sorted(r["per_type"].items(), key=lambda kv: -kv[1]["ap50"]):
        print(f"{t:14s} {v['ap50']:6.3f} {v['recall']:7.3f} {v['instances']:6d}")
    print(f"mAP@0.5 {r['map50']:.3f} over {len(r['per_type'])} types, {r['images']} images")
    for k, v in sp.items():
        print(f"{k}: {v['median_ms']:.1f} ms a frame (median of {v['frames']}), {v['fps']:.1f} frames/s")
    meta = {}
    js = a.weights.with_suffix(".json")
    if js.exists():
        import json

        meta = {k: v for k, v in json.loads(js.read_text()).items() if k != "history"}
    write_json(a.out.with_name("detector-quick.json") if a.quick else a.out,
               {"machine": machine(), "quick": a.quick, "weights": str(a.weights), "training": meta,
                "map50": r["map50"], "images": r["images"], "per_type": r["per_type"], "speed": sp})
    print(result_line(map50=f"{r['map50']:.3f}", detector_fps=f"{sp['threads_2']['fps']:.1f}",
                      detector_fps_1thread=f"{sp['threads_1']['fps']:.1f}"))


if __name__ == "__main__":
    main()
