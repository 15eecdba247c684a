"""Which classifier is palop's default: quality on G and training time, side by side.

Training data: a ground-truth set collected like G with another seed (as the paper's offline
baseline), so every kind sees the same crops; evaluation: a disjoint G of the same scene. Per kind:
weighted precision / recall / F1 over pairs (weighted by |G|), and seconds to train all pairs on
one thread. Then the thread question on 2 cores: two trainings side by side on one thread each
against the same two trainings one after the other on two threads.

    python benchmarks/classifiers.py [--quick]
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from _common import machine, result_line, write_json  # noqa: E402

KINDS = [("efficientnet-lite0-linear", 96), ("efficientnet-lite0", 96), ("resnet18", 64)]


def _fit_one(args):
    kind, size, threads, root, t, p = args
    import numpy as np

    from palop.learn import Dataset
    from palop.learn.classifiers import make_classifier
    from palop.learn.train import load_crops

    ds = Dataset(Path(root))
    ss = ds.samples(t, p)
    x = load_crops(ds, [s.file for s in ss])
    y = np.array([s.positive for s in ss])
    ds.close()
    t0 = time.perf_counter()
    make_classifier(kind, f"{t}:{p}", input_size=size, threads=threads).fit(x, y)
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="one scene, 300 poses, three pairs (a few minutes)")
    ap.add_argument("--out", type=Path, default=None, help="default benchmarks/results/classifiers[-quick].json")
    a = ap.parse_args()
    from palop.sim.gl import choose_backend

    choose_backend()
    from palop.evaluate.evaluation import evaluate_run
    from palop.evaluate.groundtruth import collect_gt
    from palop.learn.classifiers import ClassifierConfig
    from palop.learn.train import train_run
    from palop.pddl import Pair

    scenes = ["bathroom_25"] if a.quick else ["bathroom_25", "kitchen_25"]
    poses = 300 if a.quick else 600
    work = Path(tempfile.mkdtemp(prefix="palop-bench-cls-"))
    rows, results = [], {}
    try:
        for sc in scenes:
            collect_gt(sc, work / sc / "G", poses=poses, seed=7)
            collect_gt(sc, work / sc / "train", poses=poses, seed=8)
        for kind, size in KINDS:
            tot_s, evs = 0.0, []
            for sc in scenes:
                d = work / sc / "train"
                shutil.rmtree(d / "models", ignore_errors=True)
                pairs = None
                if a.quick:
                    pairs = [Pair("toilet", "is_open"), Pair("faucet", "toggled"), Pair("mirror", "dirty")]
                t0 = time.perf_counter()
                train_run(d, ClassifierConfig(kind=kind, input_size=size, threads=1), pairs=pairs, workers=1)
                tot_s += time.perf_counter() - t0
                evs.append(evaluate_run(d, work / sc / "G", variant="offline", out=work / sc / f"ev-{kind}.json"))
            from palop.evaluate.metrics import aggregate_scenes

            agg = aggregate_scenes(evs)["weighted"]["all"]
            n_pairs = sum(e["weighted"]["all"]["pairs"] for e in evs)
            row = {"kind": kind, "input": size, "precision": agg["precision"], "recall": agg["recall"], "f1": agg["f1"],
                   "pairs": n_pairs, "train_s": tot_s, "train_s_per_pair": tot_s / max(n_pairs, 1)}
            rows.append(row)
            results[kind] = evs
            print(f"{kind:28s} {size:4d}px  P {agg['precision']:.3f}  R {agg['recall']:.3f}  F1 {agg['f1']:.3f}  "
                  f"{n_pairs} pairs  train {tot_s:7.1f} s ({tot_s / max(n_pairs, 1):5.1f} s a pair)", flush=True)
        # threads: two trainings of the slowest kind, one thread each side by side, or in turn on two threads
        root = work / scenes[0] / "train"
        jobs = [("resnet18", 64, 1, str(root), "toilet", "is_open"), ("resnet18", 64, 1, str(root), "faucet", "toggled")]
        import multiprocessing as mp

        t0 = time.perf_counter()
        with ProcessPoolExecutor(2, mp_context=mp.get_context("spawn")) as ex:
            list(ex.map(_fit_one, jobs))
        par = time.perf_counter() - t0
        t0 = time.perf_counter()
        for j in jobs:
            _fit_one((*j[:2], 2, *j[3:]))
        seq = time.perf_counter() - t0
        print(f"two resnet18 trainings: side by side on 1 thread each {par:.1f} s, in turn on 2 threads {seq:.1f} s")
    finally:
        shutil.rmtree(work, ignore_errors=True)
    best = max(rows, key=lambda r: r["f1"])
    fast = min(rows, key=lambda r: r["train_s"])
    write_json(a.out or Path(__file__).parent / "results" / ("classifiers-quick.json" if a.quick else "classifiers.json"), {"machine": machine(), "quick": a.quick, "scenes": scenes, "rows": rows,
                       "threads": {"parallel_1_thread_s": par, "sequential_2_threads_s": seq}})
    print(result_line(best_f1_kind=best["kind"], best_f1=best["f1"], fastest_kind=fast["kind"],
                      linear_f1=rows[0]["f1"], linear_train_s=rows[0]["train_s"], parallel_vs_threads=seq / par))


if __name__ == "__main__":
    main()
