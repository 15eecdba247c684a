"""Scoring a run's classifiers on a ground-truth set G, and the paper's offline baseline."""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from pathlib import Path

from ..errors import ConfigError
from ..learn.classifiers import ClassifierConfig, FeatureCache, load_classifier
from ..learn.datasets import Dataset
from ..learn.train import lazy_crops, model_path, train_run
from ..pddl import Pair
from ..rundir import RunDir
from .groundtruth import check_disjoint
from .metrics import pair_metrics, weighted_average

__all__ = ["evaluate_run", "offline_baseline", "variant_of"]


def variant_of(detector: str) -> str:
    """gt -> gtd (the paper's ground-truth detections); noisy:... -> noisy; a learned one -> nd."""
    name = (detector or "gt").split(":")[0]
    return {"gt": "gtd", "noisy": "noisy"}.get(name, "nd")


def _write(path: Path, data: dict) -> None:
    from ..safeio import atomic_write

    atomic_write(path, json.dumps(data, indent=1, sort_keys=True))


def evaluate_run(
    run_dir: Path,
    gt_dir: Path,
    variant: str | None = None,
    out: Path | None = None,
    progress: Callable[[str, dict], None] | None = None,
) -> dict:
    """Precision, recall, F1 and support of each trained rho[t,p] on G[t,p]; pairs of G without a model get '-'.

    Writes ``evaluation.json`` in the run directory (or ``out``) and returns it.
    """
    run_dir, gt_dir = Path(run_dir), Path(gt_dir)
    for d, what in ((run_dir, "run"), (gt_dir, "ground-truth")):
        if not RunDir(d).dataset.exists():
            raise ConfigError(f"no dataset in {d} (expected {RunDir(d).dataset}; is it a {what} directory?)")
    from .groundtruth import COMPLETE

    T, G = Dataset(run_dir), Dataset(gt_dir)
    try:
        g_scenes, g_sources = G.scenes_and_sources()
        if g_sources and g_sources != {"gt"}:
            raise ConfigError(
                f"{gt_dir} is not a ground-truth set (its samples come from {', '.join(sorted(g_sources))}); "
                "make one with palop collect-gt (--gt)"
            )
        if not (gt_dir / COMPLETE).exists():
            raise ConfigError(
                f"the ground-truth set {gt_dir} is not complete (no {COMPLETE!r} marker: its collection was "
                "stopped); collect it again into a new folder (palop collect-gt)"
            )
        t_scenes, _ = T.scenes_and_sources()
        if g_scenes and t_scenes and not (t_scenes <= g_scenes):
            raise ConfigError(
                f"the ground-truth set {gt_dir} is of scene {', '.join(sorted(g_scenes))}, the run "
                f"{run_dir} of {', '.join(sorted(t_scenes))}: give G of the same scene (--gt)"
            )
        near = check_disjoint(G, T)
        rd = RunDir(run_dir)
        detector = rd.detector()
        variant = variant or variant_of(detector)
        gcounts, tcounts = G.counts(), T.counts()
        pairs = sorted({(t, p) for t, p, _ in gcounts})
        rows: dict[str, dict] = {}
        kind = None
        for t, p in pairs:
            key = f"{t}:{p}"
            gs = G.samples(t, p)
            row: dict = {
                "G": len(gs),
                "G_pos": sum(s.positive for s in gs),
                "T": tcounts.get((t, p, True), 0) + tcounts.get((t, p, False), 0),
                "T_pos": tcounts.get((t, p, True), 0),
                # objects of the type the samples are of (distinct names): a pair learned from one of two
                "G_objects": len({s.const for s in gs}),
                "T_objects": len({s.const for s in T.samples(t, p)}),
                "precision": None,
                "recall": None,
                "f1": None,
            }
            mp = model_path(run_dir, Pair(t, p))
            meta_path = mp.with_suffix(".json")
            if meta_path.exists():  # what the scored model was trained on (T may have grown since)
                try:
                    meta = json.loads(meta_path.read_text())
                    row["T_trained"] = int(meta.get("positives", 0)) + int(meta.get("negatives", 0))
                except (json.JSONDecodeError, TypeError, ValueError):
                    pass
            if mp.exists():
                clf = load_classifier(mp)
                kind = clf.cfg.kind
                clf.cache = FeatureCache.shared(G.root, clf.cfg)  # G's features: once for every pair and cell
                files = [s.file for s in gs]
                # G's crops are read only when their features are not cached yet (the first pair, the first cell)
                prob = clf.predict_proba(lazy_crops(G, files), keys=[str(G.root / f) for f in files])
                row.update(pair_metrics([s.positive for s in gs], prob, clf.cfg.threshold))
                row["wrong"] = [f for f, s, q in zip(files, gs, prob) if (q > clf.cfg.threshold) != s.positive][:50]
                row["right"] = [f for f, s, q in zip(files, gs, prob) if (q > clf.cfg.threshold) == s.positive][:50]
            rows[key] = row
            if progress:
                progress(key, row)
        by_prop: dict[str, dict] = {}
        for k, r in rows.items():
            by_prop.setdefault(k.split(":")[1], {})[k] = r
        res = {
            "variant": variant,
            "scene": rd.scene() or (G.samples()[0].scene if len(G) else None),
            "run": str(run_dir),
            "gt": str(gt_dir),
            "classifier": kind,
            "detector": detector,
            "pairs": rows,
            "near_ground_truth_views": near,
            "weighted": {p: weighted_average(r) for p, r in sorted(by_prop.items())} | {"all": weighted_average(rows)},
        }
        target = Path(out) if out else RunDir(run_dir).evaluation
        if target.exists():  # an earlier evaluation is kept beside the new one, never overwritten
            n = 1
            while target.with_name(f"{target.stem}.{n}{target.suffix}").exists():
                n += 1
            os.replace(target, target.with_name(f"{target.stem}.{n}{target.suffix}"))
        _write(target, res)
        return res
    finally:
        T.close()
        G.close()


def offline_baseline(train_gt: Path, gt_dir: Path, config: ClassifierConfig | None = None, progress=None) -> dict:
    """The paper's offline baseline: rho[t,p] trained on a second ground-truth set of the scene
    (collected like G with another seed, so no frame is shared), evaluated on G. Models and
    ``evaluation.json`` (variant ``offline``) are written in ``train_gt``."""
    train_gt = Path(train_gt)
    train_run(train_gt, config, progress=progress)
    return evaluate_run(train_gt, gt_dir, variant="offline")
