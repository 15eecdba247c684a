"""The frozen EfficientNet-Lite0's pooled features: the network as the package runs it against the
folded function palop uses (``palop.perception.backbone.pooled_features``), side by side.

Per input size: milliseconds a crop on one thread (the median of alternating repeats, batches of 64
random crops), the ratio, and the largest difference between the two outputs.

    python studies/features.py [--quick]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from _common import machine, result_line, write_json  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="96 px only, 3 repeats (seconds)")
    ap.add_argument("--repeats", type=int, default=None)
    ap.add_argument("--out", type=Path, default=Path(__file__).resolve().parents[1] / "benchmarks" / "results" / "features.json")
    a = ap.parse_args()
    from palop.perception.backbone import effnet_lite0, pooled_features, torch_module

    torch = torch_module()
    torch.set_num_threads(1)
    torch.manual_seed(0)
    net, folded = effnet_lite0(torch).eval(), pooled_features(torch)

    def reference(x):
        with torch.no_grad():
            return net.extract_features(x).mean(dim=(2, 3))

    sizes, repeats = ([96], a.repeats or 3) if a.quick else ([96, 128, 160], a.repeats or 7)
    rows = []
    for size in sizes:
        x = torch.rand(64, 3, size, size) * 4 - 2
        reference(x[:4]), folded(x[:4])  # warm up
        times: dict[str, list[float]] = {"reference": [], "folded": []}
        for _ in range(repeats):  # alternating, so load on the machine hits both alike
            for name, f in (("reference", reference), ("folded", folded)):
                t = time.perf_counter()
                f(x)
                times[name].append((time.perf_counter() - t) / len(x) * 1000)
        diff = float((reference(x) - folded(x)).abs().max())
        ref, fold = statistics.median(times["reference"]), statistics.median(times["folded"])
        rows.append({"input_size": size, "reference_ms": ref, "folded_ms": fold, "speedup": ref / fold,
                     "max_abs_diff": diff, "repeats": repeats})
    print("| input px | network as packaged, ms a crop | folded, ms a crop | speed-up | largest difference |")
    print("|---:|---:|---:|---:|---:|")
    for r in rows:
        print(f"| {r['input_size']} | {r['reference_ms']:.1f} | {r['folded_ms']:.1f} | {r['speedup']:.2f}x | {r['max_abs_diff']:.1e} |")
    write_json(a.out.with_name("features-quick.json") if a.quick else a.out, {"machine": machine(), "rows": rows})
    print(result_line(speedup_96=rows[0]["speedup"], folded_ms_96=rows[0]["folded_ms"],
                      reference_ms_96=rows[0]["reference_ms"], max_abs_diff=f"{max(r['max_abs_diff'] for r in rows):.1e}"))


if __name__ == "__main__":
    main()
