"""Does the other property of a two-property type confound rho[t,p]? T's make-up, G split, B tied.

Six types have two properties (bowl, cup, mug, pot: dirty and filled; laptop, microwave: is_open
and toggled). G draws every property of every object at random, so in G the other property q is
independent of p. The agent's T need not be: it sets p on the few objects it knows, and q stays as
each object started. This benchmark takes finished runs (an experiment folder of
``SCENE/VARIANT-SEED/run`` cells beside ``SCENE/G``) and, for every two-property pair:

1. T's make-up: of T[t,p]'s crops whose q is known in the same frame (the agent labelled it too),
   how many have each (p, q); and phi, the correlation of p and q over them.
2. rho[t,p] trained on all of T (palop's default recipe), scored on G split by q's value.
3. With ``--baseline FOLDER`` (``FOLDER/SCENE``: a second ground-truth set of each scene, as the
   offline baseline trains on): the default recipe trained on B's crops where q equals p ("tied",
   the worst confound), on as many of B's crops drawn at random ("random"), and on the tied crops
   plus as many crops where q differs from p ("crossed", the same objects and size, q independent).
   Scored on G split by q: what a confound costs when everything else is G's kind of view.

Use it on validation scenes only.

    python studies/other_property.py --runs runs/experiments/validation-escape --baseline runs/B
    python studies/other_property.py --quick     # one short run on kitchen_20 (minutes)
"""

from __future__ import annotations

import argparse
import shutil
import sys
import time
from collections import defaultdict
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from _common import machine, result_line, write_json  # noqa: E402
from recipes import ROOT, augmented_features_of, cells_to_score, features_of  # noqa: E402


def frame_values(ds) -> dict[tuple, bool]:
    """(run, segment, step, const, prop) -> the label of that object's property in that frame."""
    return {(s.run, s.segment, s.step, s.const, s.prop): s.positive for s in ds.samples()}


def other_of(samples, values: dict, q: str) -> list[bool | None]:
    """q's label in the frame of each sample (None: not labelled in that frame)."""
    return [values.get((s.run, s.segment, s.step, s.const, q)) for s in samples]


def fit_default(samples, feats: dict, aug: dict, cfg, name: str):
    """palop's default recipe on these samples, as ``fit`` trains it (augmented copies weigh as their crops)."""
    from palop.learn.classifiers import PropertyClassifier, sample_weights

    y = [s.positive for s in samples]
    w = sample_weights(y, [s.const for s in samples], cfg.balance)
    x = np.stack([feats[s.file] for s in samples])
    for j in range(cfg.augment):
        x = np.concatenate([x, np.stack([aug[f"{s.file}#aug{j}"] for s in samples])])
    clf = PropertyClassifier(cfg, name)
    clf.fit_features(x, y * (cfg.augment + 1), weights=np.concatenate([w] * (cfg.augment + 1)))
    return clf


def split_counts(y_true, prob, qg, threshold: float) -> dict[str, list[int]]:
    """'q=False' / 'q=True' / 'all' -> [tp, fp, fn, tn] on G."""
    t = np.asarray(y_true, bool)
    p = np.asarray(prob, float) > threshold
    out = {}
    for k, m in (("q=False", np.array([v is False for v in qg])), ("q=True", np.array([v is True for v in qg])),
                 ("all", np.ones(len(t), bool))):
        out[k] = [int((t & p & m).sum()), int((~t & p & m).sum()), int((t & ~p & m).sum()), int((~t & ~p & m).sum())]
    return out


def add(acc: dict, counts: dict) -> None:
    for k, c in counts.items():
        acc[k] = [a + b for a, b in zip(acc.get(k, [0, 0, 0, 0]), c)]


def pr(c: list[int]) -> tuple[float | None, float | None]:
    tp, fp, fn, _ = c
    return (tp / (tp + fp) if tp + fp else None, tp / (tp + fn) if tp + fn else None)


def phi(n: dict) -> float | None:
    """Correlation of p and q over crops with both labelled (n[(p, q)] counts)."""
    a, b, c, d = n.get((True, True), 0), n.get((True, False), 0), n.get((False, True), 0), n.get((False, False), 0)
    den = ((a + b) * (c + d) * (a + c) * (b + d)) ** 0.5
    return (a * d - b * c) / den if den else None


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=Path, help="an experiment folder of finished cells (validation scenes)")
    ap.add_argument("--baseline", type=Path, help="FOLDER/SCENE: a second ground-truth set of each scene")
    ap.add_argument("--quick", action="store_true", help="without --runs: one 400-iteration run of kitchen_20")
    ap.add_argument("--cache", type=Path, default=ROOT / "runs" / "cache" / "features")
    ap.add_argument("--seed", type=int, default=0, help="the random draws of the B subsets")
    ap.add_argument("--out", type=Path, default=Path(__file__).resolve().parents[1] / "benchmarks" / "results" / "other_property.json")
    a = ap.parse_args()
    from palop.learn import Dataset
    from palop.learn.classifiers import ClassifierConfig, FeatureCache
    from palop.sim.catalog import TYPE_PROPERTIES

    two = {t: ps for t, ps in TYPE_PROPERTIES.items() if len(ps) == 2}
    cfg = ClassifierConfig()
    folder, cells, work = cells_to_score(ap, a, "other-property")
    cache = a.cache if work is None else work / "features"
    fc = FeatureCache.for_config(cfg)
    make_up: dict[str, dict] = defaultdict(dict)  # pair -> (p, q) -> crops of T
    known: dict[str, list[int]] = defaultdict(lambda: [0, 0])  # pair -> [crops with q labelled, crops]
    on_g: dict[str, dict] = defaultdict(dict)  # pair -> split -> counts, T-trained
    on_b: dict[str, dict] = defaultdict(lambda: defaultdict(dict))  # subset -> pair -> split -> counts
    b_scenes: set[str] = set()
    t0 = time.perf_counter()
    try:
        for i, (name, run, g) in enumerate(cells, 1):
            scene = name.split("/")[0]
            T, G = Dataset(run), Dataset(g)
            ft, fg = features_of(T, cache, fc), features_of(G, cache, fc)
            fa = augmented_features_of(T, cache, fc, cfg.augment)
            vt, vg = frame_values(T), frame_values(G)
            tc, gc = T.counts(), G.counts()
            B = None
            if a.baseline is not None and scene not in b_scenes and (a.baseline / scene / "dataset.sqlite").exists():
                B = Dataset(a.baseline / scene)
                fb, fab, vb = features_of(B, cache, fc), augmented_features_of(B, cache, fc, cfg.augment), frame_values(B)
                b_scenes.add(scene)
            for t, (p1, p2) in two.items():
                for p, q in ((p1, p2), (p2, p1)):
                    key = f"{t}:{p}"
                    if not gc.get((t, p, True)) or not gc.get((t, p, False)):
                        continue
                    gs = G.samples(t, p)
                    xg = np.stack([fg[s.file] for s in gs])
                    qg = other_of(gs, vg, q)
                    yg = [s.positive for s in gs]
                    if tc.get((t, p, True)) and tc.get((t, p, False)):
                        ts = T.samples(t, p)
                        qt = other_of(ts, vt, q)
                        for s, v in zip(ts, qt):
                            known[key][1] += 1
                            if v is not None:
                                known[key][0] += 1
                                make_up[key][(s.positive, v)] = make_up[key].get((s.positive, v), 0) + 1
                        clf = fit_default(ts, ft, fa, cfg, key)
                        add(on_g[key], split_counts(yg, clf.predict_features(xg), qg, cfg.threshold))
                    if B is not None:
                        bs = B.samples(t, p)
                        qb = other_of(bs, vb, q)
                        rng = np.random.default_rng(a.seed)
                        tied = [s for s, v in zip(bs, qb) if v is s.positive]
                        cross = [s for s, v in zip(bs, qb) if v is not None and v is not s.positive]
                        n = min(len(tied), len(cross))
                        if n < 4:
                            continue
                        tied = [tied[j] for j in sorted(rng.choice(len(tied), n, replace=False))]
                        cross = [cross[j] for j in sorted(rng.choice(len(cross), n, replace=False))]
                        crossed = tied[: n // 2] + cross[: n - n // 2]
                        rand = [bs[j] for j in sorted(rng.choice(len(bs), n, replace=False))]
                        for sub, ss in (("tied", tied), ("crossed", crossed), ("random", rand)):
                            if len({s.positive for s in ss}) < 2:
                                continue
                            clf = fit_default(ss, fb, fab, cfg, key)
                            add(on_b[sub][key], split_counts(yg, clf.predict_features(xg), qg, cfg.threshold))
            T.close()
            G.close()
            if B is not None:
                B.close()
            print(f"[{i}/{len(cells)}] {name} ({time.perf_counter() - t0:.0f} s)", flush=True)
    finally:
        if work is not None:
            shutil.rmtree(work, ignore_errors=True)

    def pooled(acc: dict) -> dict:
        tot: dict = {}
        for counts in acc.values():
            add(tot, counts)
        return {k: dict(zip(("precision", "recall"), pr(c))) | {"counts": c} for k, c in tot.items()}

    pairs = sorted(set(on_g) | set(known))
    rows = []
    print(f"\n{len(cells)} cells of {folder}; T-trained rho[t,p] on G, split by the other property q\n")
    print(f"{'pair':22s} {'q known':>8s} {'phi(T)':>7s} {'P q=F':>6s} {'P q=T':>6s} {'R q=F':>6s} {'R q=T':>6s}")
    for k in pairs:
        ph = phi(make_up.get(k, {}))
        sp = {s: pr(c) for s, c in on_g.get(k, {}).items()}
        row = {"pair": k, "q_known_share": known[k][0] / known[k][1] if known[k][1] else None, "phi_T": ph,
               "make_up_T": {f"p={pp},q={qq}": n for (pp, qq), n in sorted(make_up.get(k, {}).items())},
               "on_G": {s: {"precision": v[0], "recall": v[1], "counts": on_g[k][s]} for s, v in sp.items()}}
        rows.append(row)

        def f(x):
            return f"{x:6.3f}" if x is not None else "     -"

        print(f"{k:22s} {f(row['q_known_share']):>8s} {f(ph):>7s} {f(sp.get('q=False', (None,))[0])} "
              f"{f(sp.get('q=True', (None,))[0])} {f(sp.get('q=False', (None, None))[1])} {f(sp.get('q=True', (None, None))[1])}")
    all_t = pooled(on_g) or {"all": {"precision": None, "recall": None, "counts": [0, 0, 0, 0]}}
    if on_g:
        print(f"\nall two-property pairs, T-trained: P {all_t['all']['precision']:.3f} R {all_t['all']['recall']:.3f}")
    else:
        print("\nno two-property pair has both values in T: nothing to score")
    b_out = {sub: pooled(acc) for sub, acc in on_b.items()}
    if b_out:
        print(f"\nB ({len(b_scenes)} scenes), the same number of crops a pair: pooled over pairs and scenes")
        print(f"{'subset':10s} {'P':>6s} {'R':>6s}")
        for sub, d in b_out.items():
            print(f"{sub:10s} {d['all']['precision']:6.3f} {d['all']['recall']:6.3f}")
    phis = [r["phi_T"] for r in rows if r["phi_T"] is not None]
    write_json(a.out, {"machine": machine(), "runs": str(folder), "cells": len(cells), "pairs": rows,
                       "T_trained_pooled": all_t, "baseline": str(a.baseline) if a.baseline else None,
                       "B_scenes": sorted(b_scenes), "B_subsets": b_out})
    res = {"cells": len(cells), "pairs": len(rows), "median_abs_phi_T": float(np.median(np.abs(phis))) if phis else None,
           "precision": all_t["all"]["precision"]}
    for sub in ("tied", "crossed", "random"):
        if sub in b_out:
            res[f"precision_B_{sub}"] = b_out[sub]["all"]["precision"]
    print(result_line(**res))


if __name__ == "__main__":
    main()
