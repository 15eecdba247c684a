"""Where the agent's classifiers go wrong on G: by how far each G view lies from the views T holds.

For every finished cell of an experiment folder (``SCENE/VARIANT-SEED/run`` beside ``SCENE/G``),
each pair with both values in T is trained with palop's default recipe on cached features (as
``studies/recipes.py`` trains it, the same as ``fit``), every G crop of the pair is predicted, and
the crops are binned by

* the distance from the G view's position to the nearest position T saw the same object from
  (an object T never saw falls in the last bin), and
* the cosine similarity of the G crop's features to the nearest T crop's (quartiles), and
* the camera's horizon (degrees looking down) in the G view, and
* the crop's box: its share of the frame's area, and whether it touches the frame's edge (a
  partial view); T's share of each bin beside G's, and
* what T holds of the G crop's object: both values, only the crop's value, only the other value,
  or nothing (does the classifier learn the object rather than the property?), and
* how many other objects of the set (any type) lie mostly inside the crop's box in the same frame
  (half of the other's box or more; G's own and, for T, the objects T labelled in that frame: T
  holds only the objects whose value the agent knew, so its share of crops with others is a floor),
  and
* the light of the other lamps that were on in the G frame, at the crop's object (each lamp 1 /
  (1 + 0.3 d + 0.6 d^2) at d metres, as the simulator attenuates it): G draws every object's
  values again every 5 poses, so in G an object is lit by a random set of lamps (the frame's
  values are replayed from G's seed, ``palop.evaluate.groundtruth.replay_gt``).

Each bin reports its share of G, its positive rate, precision, recall and false positives. If the
G views near T's are predicted no better than the far ones, observing from new viewpoints cannot
close a precision gap; the ``ceiling`` line says what precision would be if every G view were
predicted as well as those within 25 cm of a T view of their object.

Use it on validation scenes only (a development tool).

    python studies/view_gap.py --runs runs/experiments/validation-too-far
    python studies/view_gap.py --quick     # one short run on kitchen_20 (minutes)
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from _common import machine, result_line, write_json  # noqa: E402
from recipes import BEFORE, augmented_features_of, cells_to_score, features_of, recipes  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
HORIZON_BINS = [(-30.0, 10.0), (10.0, 20.0), (20.0, 27.0), (27.0, 33.0), (33.0, 40.0), (40.0, 50.0), (50.0, 61.0)]
DIST_BINS = [(0.0, 0.25), (0.25, 0.5), (0.5, 1.0), (1.0, 2.0), (2.0, float("inf"))]
AREA_BINS = [(0.0, 0.01), (0.01, 0.03), (0.03, 0.1), (0.1, 0.3), (0.3, 1.01)]  # box area / frame area
FRAME = 224  # the embedded simulator's frame, pixels a side


def box_traits(box) -> tuple[float, bool]:
    """(share of the frame's area, touches the frame's edge) of a crop's box."""
    x0, y0, x1, y1 = box
    return (x1 - x0) * (y1 - y0) / FRAME**2, min(x0, y0) <= 0 or max(x1, y1) >= FRAME


OTHERS_BINS = [(0, 0), (1, 1), (2, 10**6)]  # other objects in a crop: none, one, two or more
LAMP_BINS = [(0.0, 0.0), (1e-9, 0.15), (0.15, 0.4), (0.4, float("inf"))]  # other lamps' light on the object
LIGHT_TYPES = ("candle", "desklamp", "floorlamp")  # the types with a light (palop/sim/models.py)


def g_lamp_light(g: Path, folder: Path) -> dict[int, float] | None:
    """G sample id -> the light of the other lamps on in its frame at its object, from G's replayed
    draws (the experiment's gt_seed and gt_poses in ``folder/config.json``); None when the replay
    does not give G's poses (G made otherwise)."""
    import json
    import math

    from palop.evaluate.groundtruth import replay_gt
    from palop.learn import Dataset

    cfg = json.loads((folder / "config.json").read_text()) if (folder / "config.json").exists() else {}
    G = Dataset(g)
    try:
        samples = G.samples()
        if not samples:
            return {}
        r = replay_gt(samples[0].scene, int(cfg.get("gt_poses", 600)), int(cfg.get("gt_seed", 7)))
        if any(s.step >= len(r["poses"]) or math.dist(s.pose[:2], r["poses"][s.step]) > 1e-3 for s in samples):
            return None
        pos = {o["objectId"]: o["position"] for o in r["objects"]}
        lamps = [o["objectId"] for o in r["objects"] if o["objectType"] in LIGHT_TYPES]
        out = {}
        for s in samples:
            on = [lp for lp in lamps if lp != s.const and r["values"][s.step][lp].get("toggled")]
            out[s.id] = sum(1 / (1 + 0.3 * d + 0.6 * d * d) for d in (math.dist(pos[lp], pos[s.const]) for lp in on))
        return out
    finally:
        G.close()


def others_in_crops(samples) -> dict[int, int]:
    """sample id -> how many other objects (of the set's, any type) lie mostly inside its box in the
    same frame: at least half of the other object's box within this crop's box."""
    frames: dict[tuple, dict[str, tuple]] = {}
    for s in samples:
        frames.setdefault((s.segment, s.step, s.pose), {})[s.const] = s.box
    out = {}
    for s in samples:
        x0, y0, x1, y1 = s.box
        n = 0
        for const, (a0, b0, a1, b1) in frames[(s.segment, s.step, s.pose)].items():
            if const == s.const:
                continue
            inter = max(0, min(x1, a1) - max(x0, a0)) * max(0, min(y1, b1) - max(y0, b0))
            n += inter >= 0.5 * max(1, (a1 - a0) * (b1 - b0))
        out[s.id] = n
    return out


def t_views(run: Path) -> list[dict]:
    """The camera's horizon (degrees down), the box's traits and the other objects in the crop in
    every view of T."""
    from palop.learn import Dataset

    T = Dataset(run)
    try:
        out = []
        samples = T.samples()
        others = others_in_crops(samples)
        for s in samples:
            area, edge = box_traits(s.box)
            out.append({"horizon": float(s.pose[3]), "area": area, "edge": edge, "others": others[s.id]})
        return out
    finally:
        T.close()


def cell_rows(run: Path, g: Path, cfg, cache_dir: Path, fc, lamps: dict[int, float] | None = None) -> list[dict]:
    """One row a G crop: truth, prediction, distance to T's nearest view of the object, similarity."""
    from palop.learn import Dataset
    from palop.learn.classifiers import PropertyClassifier, sample_weights

    T, G = Dataset(run), Dataset(g)
    try:
        ft, fg = features_of(T, cache_dir, fc), features_of(G, cache_dir, fc)
        fa = augmented_features_of(T, cache_dir, fc, cfg.augment) if cfg.augment else {}
        tc, gc = T.counts(), G.counts()
        pairs = sorted({(t, p) for t, p, _ in gc if tc.get((t, p, True)) and tc.get((t, p, False))})
        out = []
        others = others_in_crops(G.samples())
        for t, p in pairs:
            ts, gs = T.samples(t, p), G.samples(t, p)
            xt = np.stack([ft[s.file] for s in ts])
            yt = [s.positive for s in ts]
            w = sample_weights(yt, [s.const for s in ts], cfg.balance)
            x, y = xt, list(yt)
            for j in range(cfg.augment):  # as fit makes them: each copy weighs as its crop
                x = np.concatenate([x, np.stack([fa[f"{s.file}#aug{j}"] for s in ts])])
            y, w = y * (cfg.augment + 1), np.concatenate([w] * (cfg.augment + 1))
            clf = PropertyClassifier(cfg, f"{t}:{p}")
            clf.fit_features(x, y, weights=w)
            xg = np.stack([fg[s.file] for s in gs])
            prob = clf.predict_features(xg)
            unit_t = xt / np.linalg.norm(xt, axis=1, keepdims=True)
            unit_g = xg / np.linalg.norm(xg, axis=1, keepdims=True)
            sim = (unit_g @ unit_t.T).max(1)
            where: dict[str, list[tuple[float, float]]] = {}
            values: dict[str, set[bool]] = {}
            for s in ts:
                where.setdefault(s.const, []).append((s.pose[0], s.pose[1]))
                values.setdefault(s.const, set()).add(bool(s.positive))
            for s, pr, sm in zip(gs, prob, sim):
                seen = np.asarray(where.get(s.const, []), float)
                d = float(np.hypot(seen[:, 0] - s.pose[0], seen[:, 1] - s.pose[1]).min()) if len(seen) else float("inf")
                area, edge = box_traits(s.box)
                out.append({"pair": f"{t}:{p}", "truth": bool(s.positive), "pred": bool(pr > cfg.threshold),
                            "dist": d, "sim": float(sm), "horizon": float(s.pose[3]), "area": area, "edge": edge,
                            "object_in_t": object_in_t(values.get(s.const, set()), bool(s.positive)),
                            "others": others[s.id], "lamp": None if lamps is None else lamps[s.id]})
        return out
    finally:
        T.close()
        G.close()


OBJECT_IN_T = ("both values", "only this value", "only the other value", "not in T")


def object_in_t(held: set[bool], value: bool) -> str:
    """What T holds of a G crop's object, given the crop's value."""
    if not held:
        return OBJECT_IN_T[3]
    if len(held) == 2:
        return OBJECT_IN_T[0]
    return OBJECT_IN_T[1] if value in held else OBJECT_IN_T[2]


def scores(rows: list[dict]) -> dict:
    tp = sum(r["pred"] and r["truth"] for r in rows)
    fp = sum(r["pred"] and not r["truth"] for r in rows)
    fn = sum(r["truth"] and not r["pred"] for r in rows)
    return {"crops": len(rows), "positive_rate": sum(r["truth"] for r in rows) / max(1, len(rows)),
            "precision": tp / max(1, tp + fp), "recall": tp / max(1, tp + fn), "false_positives": fp}


def print_bins(title: str, bins: list[dict], label, with_t: bool = False) -> None:
    """One markdown table: a row a bin, its share of G (and of T), positive rate, precision, recall, FP."""
    t_col = " share of T |" if with_t else ""
    print(f"\n| {title} | share of G |{t_col} positive rate | precision | recall | FP |")
    print("|---|---:|" + ("---:|" if with_t else "") + "---:|---:|---:|---:|")
    for b in bins:
        t_val = f" {b['t_share']:.2f} |" if with_t else ""
        if not b["crops"]:  # an empty bin: no rate to give
            print(f"| {label(b)} | 0.00 |{t_val} - | - | - | 0 |")
            continue
        print(f"| {label(b)} | {b['share']:.2f} |{t_val} {b['positive_rate']:.2f} | {b['precision']:.3f} | "
              f"{b['recall']:.3f} | {b['false_positives']} |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=Path, help="an experiment folder of finished cells (validation scenes)")
    ap.add_argument("--quick", action="store_true", help="without --runs: one 400-iteration run of kitchen_20")
    ap.add_argument("--cache", type=Path, default=ROOT / "runs" / "cache" / "features")
    ap.add_argument("--layers", choices=("stages", "head"), default="stages",
                    help="the classifier's features: stages (palop's default) or head (the last layer's only, before)")
    ap.add_argument("--out", type=Path, default=Path(__file__).resolve().parents[1] / "benchmarks" / "results" / "view_gap.json")
    a = ap.parse_args()
    from palop.learn.classifiers import ClassifierConfig, FeatureCache

    cfg = ClassifierConfig(**(BEFORE | recipes()["default"]), layers=a.layers)
    folder, cells, work = cells_to_score(ap, a, "viewgap")
    fc = FeatureCache.for_config(cfg)
    rows: list[dict] = []
    tviews: list[dict] = []
    t0 = time.perf_counter()
    lamps: dict[Path, dict[int, float] | None] = {}
    for i, (name, run, g) in enumerate(cells, 1):
        if g not in lamps:
            lamps[g] = g_lamp_light(g, folder)
        got = cell_rows(run, g, cfg, a.cache if work is None else work / "features", fc, lamps[g])
        rows += got
        tviews += t_views(run)
        print(f"[{i}/{len(cells)}] {name}: {len(got)} G crops ({time.perf_counter() - t0:.0f} s)", flush=True)
    by_dist = []
    for lo, hi in DIST_BINS:
        b = scores([r for r in rows if lo <= r["dist"] < hi or r["dist"] == hi == float("inf")])  # unseen: last
        by_dist.append({"from_m": lo, "to_m": hi, **b, "share": b["crops"] / max(1, len(rows))})
    edges = np.quantile([r["sim"] for r in rows], [0.25, 0.5, 0.75]) if rows else np.zeros(3)
    by_sim = []
    for k in range(4):
        lo = -1.0 if k == 0 else float(edges[k - 1])
        hi = 2.0 if k == 3 else float(edges[k])
        by_sim.append({"quartile": k + 1, "from": lo, "to": hi, **scores([r for r in rows if lo <= r["sim"] < hi])})
    by_horizon = []
    for lo, hi in HORIZON_BINS:
        b = scores([r for r in rows if lo <= r["horizon"] < hi])
        by_horizon.append({"from_deg": lo, "to_deg": hi, **b, "share": b["crops"] / max(1, len(rows))})
    by_area = []
    for lo, hi in AREA_BINS:
        b = scores([r for r in rows if lo <= r["area"] < hi])
        t_share = sum(lo <= v["area"] < hi for v in tviews) / max(1, len(tviews))
        by_area.append({"from": lo, "to": hi, **b, "share": b["crops"] / max(1, len(rows)), "t_share": t_share})
    by_edge = []
    for edge in (False, True):
        b = scores([r for r in rows if r["edge"] == edge])
        t_share = sum(v["edge"] == edge for v in tviews) / max(1, len(tviews))
        by_edge.append({"touches_edge": edge, **b, "share": b["crops"] / max(1, len(rows)), "t_share": t_share})
    by_others = []
    for lo, hi in OTHERS_BINS:
        b = scores([r for r in rows if lo <= r["others"] <= hi])
        t_share = sum(lo <= v["others"] <= hi for v in tviews) / max(1, len(tviews))
        by_others.append({"from": lo, "to": hi, **b, "share": b["crops"] / max(1, len(rows)), "t_share": t_share})
    lit = [r for r in rows if r["lamp"] is not None]
    by_lamp = []
    for lo, hi in LAMP_BINS:
        b = scores([r for r in lit if lo <= r["lamp"] <= hi])
        by_lamp.append({"from": lo, "to": hi, **b, "share": b["crops"] / max(1, len(rows))})
    by_object = []
    for kind in OBJECT_IN_T:
        b = scores([r for r in rows if r["object_in_t"] == kind])
        wrong = sum(r["pred"] != r["truth"] for r in rows if r["object_in_t"] == kind)
        by_object.append({"object_in_t": kind, **b, "share": b["crops"] / max(1, len(rows)),
                          "accuracy": 1 - wrong / max(1, b["crops"])})
    whole = scores(rows)
    near = by_dist[0]
    # what observing from new viewpoints could reach at most: every G view as well predicted as the near ones
    ceiling = near["precision"]
    print(f"\n{len(cells)} cells of {folder}: {whole['crops']} G crops, precision {whole['precision']:.3f}, "
          f"recall {whole['recall']:.3f}\n")
    print("| G view's distance to T's nearest view of the object | share of G | positive rate | precision | recall | FP |")
    print("|---|---:|---:|---:|---:|---:|")
    for b in by_dist:
        span = f"{b['from_m']:.2f}-{b['to_m']:.2f} m" if np.isfinite(b["to_m"]) else f">= {b['from_m']:.2f} m (or unseen)"
        print(f"| {span} | {b['share']:.2f} | {b['positive_rate']:.2f} | {b['precision']:.3f} | {b['recall']:.3f} | {b['false_positives']} |")
    print("\n| similarity to T's nearest crop (quartile) | positive rate | precision | recall | FP |")
    print("|---|---:|---:|---:|---:|")
    for b in by_sim:
        print(f"| {b['quartile']} ({b['from']:.2f}-{b['to']:.2f}) | {b['positive_rate']:.2f} | {b['precision']:.3f} | {b['recall']:.3f} | {b['false_positives']} |")
    print_bins("G view's horizon (degrees down)", by_horizon, lambda b: f"{b['from_deg']:.0f}-{b['to_deg']:.0f}")
    print_bins("box's share of the frame", by_area, lambda b: f"{b['from']:.2f}-{min(b['to'], 1.0):.2f}", with_t=True)
    print_bins("box touches the frame's edge", by_edge, lambda b: "yes" if b["touches_edge"] else "no", with_t=True)
    print_bins("what T holds of the crop's object", by_object, lambda b: b["object_in_t"])
    print_bins("other objects mostly inside the crop", by_others,
               lambda b: str(b["from"]) if b["from"] == b["to"] else f"{b['from']}+", with_t=True)
    if lit:
        print_bins("other lamps' light on the object in the G frame", by_lamp,
                   lambda b: "none" if b["to"] == 0 else f"{b['from']:.2f}-{b['to']:.2f}".replace("-inf", " and up"))
    print("accuracy: " + ", ".join(f"{b['object_in_t']} {b['accuracy']:.3f}" for b in by_object))
    horizons = [v["horizon"] for v in tviews]
    t_h = [h for h in horizons if h is not None]
    if t_h:
        print(f"\nT's views at a horizon of 27-33 degrees: {np.mean([(27 <= h < 33) for h in t_h]):.2f} of {len(t_h)}")
    print(f"\nceiling: precision {ceiling:.3f} if every G view were predicted as the views within 25 cm are "
          f"(now {whole['precision']:.3f})")
    out = a.out.with_name("view_gap-quick.json") if a.quick and a.runs is None else a.out
    write_json(out, {"machine": machine(), "runs": str(folder), "cells": len(cells), "recipe": recipes()["default"],
                     "whole": whole, "by_distance": by_dist, "by_similarity": by_sim, "by_horizon": by_horizon, "by_area": by_area, "by_edge": by_edge, "by_object_in_t": by_object, "by_others_in_crop": by_others, "by_lamp_light": by_lamp,
                     "t_share_horizon_27_33": float(np.mean([(27 <= h < 33) for h in horizons])) if horizons else None, "ceiling_precision": ceiling})
    print(result_line(cells=len(cells), precision=whole["precision"], precision_near=near["precision"],
                      share_near=near["share"], precision_far=by_dist[3]["precision"],
                      precision_least_similar=by_sim[0]["precision"], precision_most_similar=by_sim[3]["precision"],
                      precision_edge=by_edge[1]["precision"], precision_inside=by_edge[0]["precision"],
                      precision_no_others=by_others[0]["precision"], precision_others=scores([r for r in rows if r["others"]])["precision"]))
    if work is not None:
        import shutil

        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
