"""One experiment cell end to end, stage by stage: G, the agent's episode, the final training, evaluation.

A cell of ``palop experiment run`` is what this runs (:func:`palop.pipeline.run_scene` on a scene's
G): the ground-truth set G collected, the agent's run (its Train actions inside it), the final
training (every pair retrained on all of T, or the pairs left untrained), and the evaluation on G.
For each scene it prints the seconds of each stage and of the whole cell, the scores (coverage of
the present pairs, F1 over all present pairs, precision), the frames rendered, the detector calls and
the classifier fits of each stage; ``--baseline`` adds the scene's offline baseline (G-train and its
training), which the protocol's estimate needs.

Run it on two checkouts one after the other to compare (the "before" with ``PYTHONPATH=OTHER/src``):
nothing here is newer than the pipeline's public functions.

    python benchmarks/cell.py [--quick] [--method palop] [--detector gt|learned] [--scenes a,b,c]
        [--seed 0] [--baseline] [--label NAME] [--out FILE]

Ends with ``RESULT cell_s=... agent_s=... train_s=... g_s=... f1_all=... coverage=...`` (medians
over the scenes of the seconds, means of the scores).

Two runs' JSON side by side, and the paper's protocol from the per-cell figures:

    python benchmarks/cell.py --compare BEFORE.json AFTER.json      # stage medians, ratios, scores by scene
    python benchmarks/cell.py --estimate GTD.json ND.json           # GTD.json made with --baseline

Or both checkouts in one command, each cell in a process of its own, in the order before, after,
after, before for each scene (``--rounds`` times): the machine's drift over minutes weighs on both
sides alike, and each adjacent pair of cells gives a ratio of its own:

    python benchmarks/cell.py --paired OTHER/src [--detector gt|learned] [--scenes a,b,c] [--rounds 1]

It ends with ``RESULT cell_ratio=... pair_ratio_min=... pair_ratio_max=... f1_delta=...``: the
ratio of the after cells' median to the before cells' (each side's median over its scenes of the
scene's median), the range of the pairs' ratios, and the mean change of F1 over all present pairs.

The estimate is the protocol of ``experiments/final.toml`` for one method (20 scenes, GTD and ND
3 seeds each, the baseline: 140 cells) on two workers: per scene G and G-train once, 3 GTD and
3 ND cells (agent, final training, evaluation) and the baseline's training, from the medians,
summed and halved. An experiment's worker keeps G's crop features from one cell to the next, so
each cell is charged the evaluation with G's features kept (``evaluate_warm``: the same evaluation
run again) and each scene G's features twice (once a worker); a JSON without ``evaluate_warm``
(older runs) charges every cell the whole evaluation. Two workers on two cores run each cell slower than one alone (memory, the
renderer's threads), so it is a lower bound; the same formula over a "before" and an "after" run
gives their ratio.
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from _common import machine, result_line, write_json  # noqa: E402

from palop.sim.gl import choose_backend  # noqa: E402

choose_backend()

SCENES = ["kitchen_20", "livingroom_20", "bedroom_20"]  # development scenes, one a room kind
STAGES = ("g", "agent", "train", "evaluate", "baseline")
COUNTS: Counter = Counter()  # (stage, what) -> calls, filled by the wrappers below
STAGE = ["-"]


def _count(cls, name: str, what: str) -> None:
    """Count the calls of ``cls.name`` under the current stage (works on any checkout of palop)."""
    fn = getattr(cls, name, None)
    if fn is None or getattr(fn, "_counted", False):
        return

    def wrapped(*a, **kw):
        COUNTS[(STAGE[0], what)] += 1
        return fn(*a, **kw)

    wrapped._counted = True  # type: ignore[attr-defined]
    setattr(cls, name, wrapped)


def _stage(module, name: str, stage: str) -> None:
    """Mark the stage ``module.name`` runs (looked up by name when the pipeline calls it)."""
    fn = getattr(module, name)

    def wrapped(*a, **kw):
        STAGE[0] = stage
        return fn(*a, **kw)

    setattr(module, name, wrapped)


def instrument() -> None:
    import palop.agent.run
    import palop.evaluate.evaluation
    import palop.pipeline
    from palop.learn.classifiers import PropertyClassifier
    from palop.perception.detector import GroundTruthDetector
    from palop.perception.learned import LearnedDetector
    from palop.sim.render import Offscreen

    _count(Offscreen, "render", "frames")
    _count(GroundTruthDetector, "detect", "detector_calls")
    _count(LearnedDetector, "detect", "detector_calls")
    _count(PropertyClassifier, "_fit_head", "fits")
    _count(PropertyClassifier, "_fit_net", "fits")
    _stage(palop.agent.run, "run_agent", "agent")
    _stage(palop.pipeline, "retrain_all", "train")
    _stage(palop.pipeline, "train_rest", "train")
    _stage(palop.evaluate.evaluation, "evaluate_run", "evaluate")


def run_cell(scene: str, args, work: Path) -> dict:
    from palop.config import resolve
    from palop.pipeline import ground_truth_set, run_scene

    sets = [f"env.scene={scene}", f"detector={args.detector}", f"agent.seed={args.seed}"]
    if args.iterations:
        sets.append(f"agent.budget.iterations={args.iterations}")
    cfg = resolve(args.method, sets=sets)
    out = work / scene
    t0 = time.perf_counter()
    STAGE[0] = "g"
    gt = ground_truth_set(cfg, out / "G")
    g_s = time.perf_counter() - t0
    STAGE[0] = "agent"
    t = time.perf_counter()
    r = run_scene(cfg, out, gt=gt)
    total = time.perf_counter() - t
    s = r["seconds"]
    seconds = {
        "g": g_s,
        "agent": float(s["agent"]),
        "agent_training": float(s.get("agent_training", 0.0)),
        "train": float(s["train_rest"]),
        "evaluate": float(s["evaluate"]),
    }
    seconds["cell"] = g_s + total
    # what a later cell of the scene pays to be scored in the same process (an experiment's worker
    # keeps G's crop features): the same evaluation again, with G's features kept
    from palop.evaluate.evaluation import evaluate_run

    t = time.perf_counter()
    evaluate_run(Path(r["run"]), gt, out=out / "evaluation-again.json")
    seconds["evaluate_warm"] = time.perf_counter() - t
    ev, summary = r["evaluation"], r["summary"]
    row = {
        "scene": scene,
        "method": args.method,
        "detector": args.detector,
        "seed": args.seed,
        "seconds": seconds,
        "iterations": summary.get("iterations"),
        "samples": summary.get("samples"),
        **scores(ev, scene),
    }
    if args.baseline:
        from palop.evaluate.evaluation import offline_baseline

        STAGE[0] = "baseline"
        t = time.perf_counter()
        train_gt = ground_truth_set(cfg, out / "G-train", seed=cfg.groundtruth.train_seed)
        seconds["g_train"] = time.perf_counter() - t
        t = time.perf_counter()
        b = offline_baseline(train_gt, gt, cfg.classifier)
        seconds["baseline_train"] = time.perf_counter() - t
        row["baseline"] = scores(b, scene)
    row["counts"] = {st: {w: n for (s2, w), n in COUNTS.items() if s2 == st} for st in STAGES}
    COUNTS.clear()
    return row


def scores(ev: dict, scene: str) -> dict:
    """Coverage of the present pairs (pairs of G with a model), F1 over all present pairs (a pair
    without a model scores 0), and precision and recall over the learned pairs (pair means)."""
    rows = ev["pairs"]
    present = [r for r in rows.values() if r.get("G_pos") and r["G_pos"] < r["G"]]
    learned = [r for r in present if r.get("f1") is not None]
    f1_all = sum(r["f1"] for r in learned) / max(len(present), 1)
    mean = (lambda k: sum(r[k] for r in learned) / len(learned)) if learned else (lambda k: None)
    return {
        "pairs_present": len(present),
        "pairs_learned": len(learned),
        "coverage": len(learned) / max(len(present), 1),
        "f1_all": f1_all,
        "precision": mean("precision"),
        "recall": mean("recall"),
    }


def _load(path: Path) -> dict:
    import json

    return json.loads(Path(path).read_text())


def compare(before: Path, after: Path) -> None:
    """Print two runs side by side: stage medians, their ratio, and each scene's cell and scores."""
    b, a = _load(before), _load(after)
    print(f"{'stage':16s} {'before s':>9s} {'after s':>8s} {'ratio':>6s}")
    for k, v in b["median_seconds"].items():
        w = a["median_seconds"].get(k)
        if w is not None:
            print(f"{k:16s} {v:9.1f} {w:8.1f} {w / v if v else float('nan'):6.2f}")
    by = {c["scene"]: c for c in a["cells"]}
    print(
        f"\n{'scene':14s} {'cell before':>11s} {'after':>6s} {'ratio':>6s} {'F1 before':>9s} {'after':>6s} {'cov':>9s}"
    )
    for c in b["cells"]:
        d = by.get(c["scene"])
        if d is not None:
            print(
                f"{c['scene']:14s} {c['seconds']['cell']:11.1f} {d['seconds']['cell']:6.1f} "
                f"{d['seconds']['cell'] / c['seconds']['cell']:6.2f} {c['f1_all']:9.3f} {d['f1_all']:6.3f} "
                f"{c['coverage']:4.2f}/{d['coverage']:.2f}"
            )
    ratio = a["median_seconds"]["cell"] / b["median_seconds"]["cell"]
    df1 = a["mean_scores"]["f1_all"] - b["mean_scores"]["f1_all"]
    print(
        result_line(
            cell_ratio=round(ratio, 3),
            f1_delta=round(df1, 4),
            before_cell_s=b["median_seconds"]["cell"],
            after_cell_s=a["median_seconds"]["cell"],
        )
    )


def estimate(gtd: Path, nd: Path) -> float:
    """The 140-cell protocol's hours on two workers from two runs' medians (see the module's doc)."""
    g, n = _load(gtd)["median_seconds"], _load(nd)["median_seconds"]
    if "g_train" not in g:
        raise SystemExit(f"{gtd}: no baseline figures (run it with --baseline)")

    warm = "evaluate_warm" in g and "evaluate_warm" in n

    def cell(m: dict) -> float:
        return m["agent"] + m["train"] + (m["evaluate_warm"] if warm else m["evaluate"])

    # with G's features kept by each worker, each of the two workers scores its first cell of a scene
    # cold (G's crops through the backbone) and the others warm; without the warm figure, every cell cold
    cold = 2 * max(0.0, g["evaluate"] - g["evaluate_warm"]) if warm else 0.0
    scene = g["g"] + g["g_train"] + g["baseline_train"] + 3 * cell(g) + 3 * cell(n) + cold
    hours = 20 * scene / 2 / 3600
    print(
        f"a scene: G {g['g']:.1f} + G-train {g['g_train']:.1f} + baseline {g['baseline_train']:.1f} "
        f"+ 3 x GTD {cell(g):.1f} + 3 x ND {cell(n):.1f} + G's features twice {cold:.1f} = {scene:.0f} s; "
        f"20 scenes on two workers: {hours:.2f} h"
    )
    print(result_line(protocol_h=round(hours, 3), scene_s=round(scene, 1)))
    return hours


def paired_order(scenes: list[str], rounds: int) -> list[tuple[str, str, int]]:
    """(scene, side, round) in the order a paired run takes them: before, after, after, before for
    each scene and round (a drift over the minutes of a scene weighs on both sides alike)."""
    return [(sc, side, k) for sc in scenes for k in range(rounds) for side in ("before", "after", "after", "before")]


def paired_summary(cells: list[dict]) -> dict:
    """A paired run's figures from its cells (each with ``side``, ``scene``, ``round`` and
    ``seconds``, in the order they ran): each side's stage medians (the median over the scenes of
    each scene's median), their ratio, each adjacent (before, after) pair's ratio, and the scores by
    scene and side."""
    by: dict[tuple[str, str], list[dict]] = {}
    for c in cells:
        by.setdefault((c["side"], c["scene"]), []).append(c)
    scenes = list(dict.fromkeys(c["scene"] for c in cells))
    stages = [k for k in cells[0]["seconds"] if all(k in c["seconds"] for c in cells)]

    def side_median(side: str, k: str) -> float:
        return statistics.median(statistics.median(c["seconds"][k] for c in by[(side, sc)]) for sc in scenes)

    med = {side: {k: side_median(side, k) for k in stages} for side in ("before", "after")}
    pairs = []
    for sc in scenes:
        for k in sorted({c["round"] for c in cells if c["scene"] == sc}):
            run = [c for c in cells if c["scene"] == sc and c["round"] == k]  # before, after, after, before
            for b, a in ((run[0], run[1]), (run[3], run[2])):
                pairs.append(
                    {
                        "scene": sc,
                        "round": k,
                        "before_s": b["seconds"]["cell"],
                        "after_s": a["seconds"]["cell"],
                        "ratio": a["seconds"]["cell"] / b["seconds"]["cell"],
                    }
                )
    score = {
        sc: {
            side: {k: statistics.fmean(c[k] for c in by[(side, sc)]) for k in ("f1_all", "coverage")}
            for side in ("before", "after")
        }
        for sc in scenes
    }
    f1 = {side: statistics.fmean(score[sc][side]["f1_all"] for sc in scenes) for side in ("before", "after")}
    same = all(
        len({round(c["f1_all"], 6) for c in by[(side, sc)]}) == 1 for side in ("before", "after") for sc in scenes
    )
    return {
        "median_seconds": med,
        "cell_ratio": med["after"]["cell"] / med["before"]["cell"],
        "pairs": pairs,
        "pair_ratios": [p["ratio"] for p in pairs],
        "scores": score,
        "f1_all": f1,
        "f1_delta": f1["after"] - f1["before"],
        "repeat_scores_equal": same,
    }


def paired(a) -> None:
    """Run each scene's cell with the other checkout (``--paired SRC``) and with this one, before,
    after, after, before, each in a process of its own; print and save the figures of both."""
    import json
    import os
    import subprocess

    other = Path(a.paired).resolve()
    if not (other / "palop" / "__init__.py").is_file():
        raise SystemExit(f"--paired {a.paired}: no palop package there (give the src folder of the other checkout)")
    here = Path(__file__).resolve().parents[1] / "src"
    scenes = [s for s in a.scenes.split(",") if s][: 1 if a.quick else None]
    work = Path(tempfile.mkdtemp(prefix="palop-bench-paired-"))
    order = paired_order(scenes, a.rounds)
    cells = []
    try:
        for i, (sc, side, k) in enumerate(order):
            out = work / f"{i:02d}-{side}-{sc}.json"
            cmd = [
                sys.executable,
                str(Path(__file__).resolve()),
                "--scenes",
                sc,
                "--method",
                a.method,
                "--detector",
                a.detector,
                "--seed",
                str(a.seed),
                "--label",
                side,
                "--out",
                str(out),
            ]
            if a.iterations:
                cmd += ["--iterations", str(a.iterations)]
            env = {**os.environ, "PYTHONPATH": str(other if side == "before" else here)}
            t = time.perf_counter()
            done = subprocess.run(cmd, env=env, capture_output=True, text=True)
            if done.returncode:
                raise SystemExit(f"the {side} cell of {sc} failed ({done.returncode}):\n{done.stderr[-3000:]}")
            c = json.loads(out.read_text())["cells"][0]
            cells.append({**c, "side": side, "round": k})
            print(
                f"[{i + 1}/{len(order)}] {sc:14s} {side:6s} cell {c['seconds']['cell']:6.1f} s, F1 all "
                f"{c['f1_all']:.3f} (process {time.perf_counter() - t:.0f} s)",
                flush=True,
            )
    finally:
        shutil.rmtree(work, ignore_errors=True)
    s = paired_summary(cells)
    med = s["median_seconds"]
    print(f"\n{'stage':16s} {'before s':>9s} {'after s':>8s} {'ratio':>6s}")
    for k, v in med["before"].items():
        w = med["after"][k]
        print(f"{k:16s} {v:9.1f} {w:8.1f} {w / v if v else float('nan'):6.2f}")
    print(f"\n{'scene':14s} {'pairs: before / after s (ratio)':40s} {'F1 before':>9s} {'after':>6s}")
    for sc in scenes:
        ps = "; ".join(
            f"{p['before_s']:.1f} / {p['after_s']:.1f} ({p['ratio']:.2f})" for p in s["pairs"] if p["scene"] == sc
        )
        print(f"{sc:14s} {ps:40s} {s['scores'][sc]['before']['f1_all']:9.3f} {s['scores'][sc]['after']['f1_all']:6.3f}")
    if not s["repeat_scores_equal"]:
        print("note: a side's repeated cells of a scene did not give the same F1 (see the JSON)")
    out = a.out or Path(__file__).parent / "results" / f"cell-{a.detector}-paired{'-quick' if a.quick else ''}.json"
    write_json(
        out,
        {
            "label": a.label,
            "mode": "paired",
            "machine": machine(),
            "method": a.method,
            "detector": a.detector,
            "seed": a.seed,
            "scenes": scenes,
            "rounds": a.rounds,
            "before_src": str(other),
            "after_src": str(here),
            "cells": cells,
            **s,
        },
    )
    r = s["pair_ratios"]
    print(
        result_line(
            cell_ratio=round(s["cell_ratio"], 3),
            pair_ratio_min=round(min(r), 3),
            pair_ratio_max=round(max(r), 3),
            f1_delta=round(s["f1_delta"], 4),
            before_cell_s=med["before"]["cell"],
            after_cell_s=med["after"]["cell"],
        )
    )


def main() -> None:
    if "--compare" in sys.argv[1:2] or "--estimate" in sys.argv[1:2]:
        if len(sys.argv) != 4:
            raise SystemExit("usage: cell.py --compare BEFORE.json AFTER.json | --estimate GTD.json ND.json")
        (compare if sys.argv[1] == "--compare" else estimate)(Path(sys.argv[2]), Path(sys.argv[3]))
        return
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="one scene (the first of --scenes)")
    ap.add_argument("--method", default="palop", help="a named method or a method file (default palop)")
    ap.add_argument("--detector", default="gt", help="gt (GTD, the default) or learned (ND)")
    ap.add_argument("--scenes", default=",".join(SCENES), help="comma-separated scenes (default: %(default)s)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--iterations", type=int, default=None, help="the agent's budget (default: the method's)")
    ap.add_argument("--baseline", action="store_true", help="also the scene's offline baseline (G-train, training)")
    ap.add_argument("--label", default="", help="a name for this run in the JSON (before, after, ...)")
    ap.add_argument("--out", type=Path, default=None, help="default benchmarks/results/cell-DETECTOR[-quick].json")
    ap.add_argument("--keep", type=Path, default=None, help="keep the cells' folders here (default: a scratch folder)")
    ap.add_argument(
        "--paired",
        default=None,
        metavar="SRC",
        help="also run the checkout whose src folder this is: before, after, after, before a scene",
    )
    ap.add_argument("--rounds", type=int, default=1, help="--paired: rounds of four cells a scene (default 1)")
    a = ap.parse_args()
    if a.paired:
        if a.rounds < 1:
            raise SystemExit("--rounds must be at least 1")
        paired(a)
        return
    import torch

    import palop

    torch.set_num_threads(1)  # as an experiment's worker runs
    instrument()
    scenes = [s for s in a.scenes.split(",") if s][: 1 if a.quick else None]
    work = a.keep or Path(tempfile.mkdtemp(prefix="palop-bench-cell-"))
    rows = []
    head = f"{'scene':14s} {'G s':>6s} {'agent s':>8s} {'(train)':>8s} {'train s':>8s} {'eval s':>7s} {'cell s':>7s}"
    print(f"{head} {'cov':>5s} {'F1 all':>6s} {'P':>5s} {'frames':>7s} {'dets':>6s} {'fits':>5s}", flush=True)
    try:
        for sc in scenes:
            r = run_cell(sc, a, work)
            rows.append(r)
            s, c = r["seconds"], r["counts"]
            tot = Counter()
            for st in c.values():
                tot.update(st)
            p = r["precision"]
            print(
                f"{sc:14s} {s['g']:6.1f} {s['agent']:8.1f} {s['agent_training']:8.1f} {s['train']:8.1f} "
                f"{s['evaluate']:7.1f} {s['cell']:7.1f} {r['coverage']:5.2f} {r['f1_all']:6.3f} "
                f"{p if p is not None else float('nan'):5.3f} {tot['frames']:7d} {tot['detector_calls']:6d} "
                f"{tot['fits']:5d}",
                flush=True,
            )
            if a.baseline:
                print(
                    f"{'':14s} baseline: G-train {s['g_train']:.1f} s, training and evaluation "
                    f"{s['baseline_train']:.1f} s, F1 all {r['baseline']['f1_all']:.3f}",
                    flush=True,
                )
    finally:
        if a.keep is None:
            shutil.rmtree(work, ignore_errors=True)
    med = {k: statistics.median(r["seconds"][k] for r in rows) for k in rows[0]["seconds"]}
    mean = {k: statistics.fmean(r[k] for r in rows) for k in ("coverage", "f1_all")}
    print("stage medians (s): " + ", ".join(f"{k} {v:.1f}" for k, v in med.items()))
    out = a.out or Path(__file__).parent / "results" / f"cell-{a.detector}{'-quick' if a.quick else ''}.json"
    write_json(
        out,
        {
            "label": a.label,
            "version": getattr(palop, "__version__", "?"),
            "machine": machine(),
            "method": a.method,
            "detector": a.detector,
            "seed": a.seed,
            "scenes": scenes,
            "median_seconds": med,
            "mean_scores": mean,
            "cells": rows,
        },
    )
    print(
        result_line(
            cell_s=med["cell"],
            agent_s=med["agent"],
            train_s=med["train"],
            g_s=med["g"],
            f1_all=round(mean["f1_all"], 4),
            coverage=round(mean["coverage"], 4),
        )
    )


if __name__ == "__main__":
    main()
