"""Precision, recall, F1 and support per pair; weighted averages by |G| (the paper's "Weighted avg")."""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

__all__ = ["pair_metrics", "scores_from_counts", "weighted_average", "aggregate_scenes", "bootstrap_ci"]


def pair_metrics(y_true: Iterable[bool], y_prob: Iterable[float], threshold: float = 0.5) -> dict:
    """Counts and scores of one classifier on one G; precision is 0 when nothing is predicted positive."""
    t = np.asarray(list(y_true), bool)
    p = np.asarray(list(y_prob), float) > threshold
    tp, fp = int((t & p).sum()), int((~t & p).sum())
    fn, tn = int((t & ~p).sum()), int((~t & ~p).sum())
    prec, rec, f1 = scores_from_counts(tp, fp, fn)
    return {
        "tp": tp,
        "fp": fp,
        "fn": fn,
        "tn": tn,
        "precision": prec,
        "recall": rec,
        "f1": f1,
        "support": int(t.size),
        "accuracy": (tp + tn) / t.size if t.size else 0.0,
    }


def scores_from_counts(tp: int, fp: int, fn: int) -> tuple[float, float, float]:
    """Precision, recall and F1 from a classifier's counts on G, 0 where undefined: the one formula,
    so that scores kept as counts (``cells.csv``) give the same floats, bit for bit."""
    prec = tp / (tp + fp) if tp + fp else 0.0
    rec = tp / (tp + fn) if tp + fn else 0.0
    f1 = 2 * prec * rec / (prec + rec) if prec + rec else 0.0
    return prec, rec, f1


def weighted_average(rows: dict[str, dict], keys=("precision", "recall", "f1")) -> dict:
    """Average of each key over pairs with a score, weighted by ``G`` (pairs without one are left out)."""
    scored = [r for r in rows.values() if r.get("precision") is not None and r.get("G")]
    tot = sum(r["G"] for r in scored)
    if not tot:
        return {k: None for k in keys} | {"G": 0, "pairs": 0}
    return {k: sum(r[k] * r["G"] for r in scored) / tot for k in keys} | {"G": tot, "pairs": len(scored)}


def bootstrap_ci(values, n: int = 2000, seed: int = 0) -> list[float] | None:
    """The 95% percentile interval of the mean of ``values`` by bootstrap (``n`` resamples); None below 2."""
    if len(values) < 2:
        return None
    rng = np.random.default_rng(seed)
    a = np.asarray(values, float)
    means = a[rng.integers(0, len(a), (n, len(a)))].mean(axis=1)
    return [float(np.percentile(means, 2.5)), float(np.percentile(means, 97.5))]


def nested_bootstrap_ci(groups, n: int = 2000, seed: int = 0, against=None) -> list[float] | None:
    """The 95% percentile interval of a mean over groups of each group's mean (scenes of seeds), by a
    two-stage bootstrap: the groups drawn with replacement, then within each drawn group its values.

    ``against`` (groups paired with ``groups``, e.g. the baseline's G-train draws of each scene): the
    interval of the paired difference, each side's values redrawn within the same drawn group. None
    below 2 groups."""
    keep = [i for i, g in enumerate(groups) if len(g) and (against is None or len(against[i]))]
    if len(keep) < 2:
        return None
    rng = np.random.default_rng(seed)
    picks = rng.integers(0, len(keep), (n, len(keep)))

    def means(gs) -> np.ndarray:
        width = max(len(g) for g in gs)
        vals = np.zeros((len(gs), width))
        size = np.array([len(g) for g in gs], float)
        for i, g in enumerate(gs):
            vals[i, : len(g)] = g
        chosen = picks  # (n, k): which group stands at each place
        draws = np.floor(rng.random((n, len(gs), width)) * size[chosen][..., None]).astype(int)
        live = np.arange(width)[None, None, :] < size[chosen][..., None]
        picked = vals[chosen[..., None], draws] * live
        return (picked.sum(axis=2) / size[chosen]).mean(axis=1)

    m = means([np.asarray(groups[i], float) for i in keep])
    if against is not None:
        m = m - means([np.asarray(against[i], float) for i in keep])
    return [float(np.percentile(m, 2.5)), float(np.percentile(m, 97.5))]


def aggregate_scenes(results: list[dict]) -> dict:
    """Several scenes' results of one variant: |G| and |T| summed over the scenes where the pair was
    learned (|T|: what the scored models were trained on; ``T_final``: T at the runs' ends, every
    scene), scores averaged over those scenes (as the paper's Table 2), with the spread across scenes."""
    pairs: dict[str, list[dict]] = {}
    for r in results:
        for k, v in r["pairs"].items():
            pairs.setdefault(k, []).append(v)
    out = {}
    for k, vs in sorted(pairs.items()):
        scored = [v for v in vs if v.get("precision") is not None]
        row = {
            "G": sum(v["G"] for v in scored),
            # |T| the scored models were trained on (where a result records it), else T at the run's end
            "T": sum(v.get("T_trained", v.get("T", 0)) or 0 for v in scored),
            "T_final": sum(v.get("T", 0) for v in vs),
            "scenes": len(scored),
            "G_all": sum(v["G"] for v in vs),
        }
        for m in ("precision", "recall", "f1"):
            xs = [v[m] for v in scored]
            row[m] = float(np.mean(xs)) if xs else None
            if len(xs) > 1:  # a 95% percentile interval of the mean, by bootstrap over the scenes
                row[m + "_ci95"] = bootstrap_ci(xs)
        out[k] = row
    by_prop: dict[str, dict] = {}
    for k, row in out.items():
        by_prop.setdefault(k.split(":")[1], {})[k] = row
    return {
        "pairs": out,
        "weighted": {p: weighted_average(rows) for p, rows in sorted(by_prop.items())} | {"all": weighted_average(out)},
        "scenes": len(results),
    }
