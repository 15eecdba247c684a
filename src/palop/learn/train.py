"""Training rho[t,p] on a run's T[t,p] (positives) and T[t,not_p] (negatives), saved in the run directory."""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict
from functools import partial
from pathlib import Path

import numpy as np

from ..errors import ConfigError
from ..pddl import Pair
from ..rundir import RunDir, die_with_parent
from .classifiers import CLASSIFIERS, ClassifierConfig, FeatureCache, PropertyClassifier
from .datasets import Dataset

__all__ = ["TorchTrainer", "train_run", "load_crops", "lazy_crops", "readable_crops", "model_path"]


def model_path(run_dir: Path, pair: Pair) -> Path:
    """Where rho[t,p] of a run is saved (the run directory owns the name)."""
    return RunDir(run_dir).model(pair.type, pair.prop)


def readable_crops(ds: Dataset, files: list[str]) -> tuple[list[np.ndarray], list[int]]:
    """The crops that read, and the indices of those that do not (a truncated or missing PNG is
    skipped and counted, never the end of a training)."""
    from PIL import UnidentifiedImageError

    out, bad = [], []
    for i, f in enumerate(files):
        try:
            out.append(ds.read_crop(f))
        except (OSError, UnidentifiedImageError, SyntaxError):
            bad.append(i)
    return out, bad


def _read_crop(ds: Dataset, file: str) -> np.ndarray:
    return ds.read_crop(file)


def lazy_crops(ds: Dataset, files: list[str]) -> list[Callable[[], np.ndarray]]:
    """The crops of a dataset's files as functions that read each when called: a classifier whose
    features of a crop are cached never reads it (``PropertyClassifier.fit`` and ``predict_proba``)."""
    return [partial(_read_crop, ds, f) for f in files]


def load_crops(ds: Dataset, files: list[str]) -> list[np.ndarray]:
    """The crops of a dataset's files as RGB arrays."""
    return [ds.read_crop(f) for f in files]


class TorchTrainer:
    """The Train action for real: fit rho[t,p], save it as ``models/TYPE-PROP.pt`` with a JSON record."""

    name = "torch"

    def __init__(self, config: ClassifierConfig | None = None, min_per_value: int = 1) -> None:
        self.cfg = config or ClassifierConfig()
        self.cfg.validate()
        self.min_per_value = min_per_value
        self.models: dict[str, PropertyClassifier] = {}

    def restore(self, run_dir: Path) -> int:
        """Load the classifiers a run trained before it stopped (so a resumed run's beliefs use them)."""
        from .classifiers import load_classifier

        n = 0
        for pt in sorted(RunDir(run_dir).models.glob("*.pt")):
            t, _, p = pt.stem.partition("-")
            cache = FeatureCache.shared(run_dir, self.cfg)
            self.models[f"{t}:{p}"] = load_classifier(pt, cache)
            n += 1
        return n

    def train(
        self, pair: Pair, dataset: Dataset, run_dir: Path, progress: Callable[[dict], None] | None = None
    ) -> dict:
        samples = dataset.samples(pair.type, pair.prop)
        pos = sum(s.positive for s in samples)
        neg = len(samples) - pos
        rec = {"pair": str(pair), "positives": pos, "negatives": neg, "classifier": self.cfg.kind, "trained": False}
        if pos < self.min_per_value or neg < self.min_per_value:
            rec["reason"] = f"needs at least {self.min_per_value} of each value"
            return rec
        cache = FeatureCache.shared(dataset.root, self.cfg)  # features shared across properties and stages
        keys = [str(dataset.root / s.file) for s in samples]
        # the linear kind reads only the crops whose features (or whose copies' features) it lacks
        lazy = self.cfg.kind == "efficientnet-lite0-linear" and not self.cfg.distinct
        copies = range(self.cfg.augment)
        need = [
            i
            for i, k in enumerate(keys)
            if not (lazy and cache.has(k) and all(cache.has(f"{k}#aug{j}") for j in copies))
        ]
        got, bad_read = readable_crops(dataset, [samples[i].file for i in need])
        bad = [need[j] for j in bad_read]
        read = dict(zip([i for i in need if i not in set(bad)], got))
        crops = [read.get(i) for i in range(len(samples))]
        if bad:
            rec["skipped_unreadable"] = len(bad)
            rec["skipped_example"] = samples[bad[0]].file
            skip = set(bad)
            samples = [s for i, s in enumerate(samples) if i not in skip]
            crops = [c for i, c in enumerate(crops) if i not in skip]
            pos = sum(s.positive for s in samples)
            if pos < self.min_per_value or len(samples) - pos < self.min_per_value:
                rec["reason"] = f"{len(bad)} crops unreadable (e.g. {rec['skipped_example']}); too few of a value left"
                return rec
        files = [s.file for s in samples]
        clf = CLASSIFIERS.make(self.cfg.kind, config=self.cfg, pair=f"{pair.type}:{pair.prop}", features=cache)
        t0 = time.perf_counter()
        clf.fit(
            crops,
            [s.positive for s in samples],
            keys=[str(dataset.root / f) for f in files],
            progress=progress,
            groups=[s.const for s in samples],
        )
        seconds = time.perf_counter() - t0
        path = model_path(run_dir, pair)
        clf.save(path)
        self.models[f"{pair.type}:{pair.prop}"] = clf
        rec.update(
            {
                "trained": True,
                "seconds": round(seconds, 3),
                "model": str(path.relative_to(run_dir)),
                "history": clf.history,
                "pretrained": clf.pretrained,
                "config": asdict(self.cfg),
            }
        )
        from ..safeio import atomic_write

        atomic_write(path.with_suffix(".json"), json.dumps(rec, indent=1))
        return rec


def _train_group(args) -> list[dict]:
    run_dir, pairs, cfg = args
    import torch

    torch.set_num_threads(cfg.threads)
    ds = Dataset(Path(run_dir))
    try:
        tr = TorchTrainer(cfg)
        return [tr.train(p, ds, Path(run_dir)) for p in pairs]
    finally:
        ds.close()


def train_run(
    run_dir: Path,
    config: ClassifierConfig | None = None,
    pairs: list[Pair] | None = None,
    workers: int | None = None,
    progress: Callable[[dict], None] | None = None,
) -> list[dict]:
    """Train every pair of a run that has both values in T; pairs of one type share a worker (and its features).

    It holds the run's lock while it writes ``models/``: a live run, or a second training, stops it
    with the holder's pid."""
    run_dir = Path(run_dir)
    if not RunDir(run_dir).dataset.exists():
        raise ConfigError(f"no dataset in {run_dir} (expected {RunDir(run_dir).dataset})")
    with RunDir(run_dir).lock():
        return _train_run(run_dir, config, pairs, workers, progress)


def _train_run(run_dir: Path, config, pairs, workers, progress) -> list[dict]:
    cfg = config or ClassifierConfig()
    cfg.validate()
    ds = Dataset(run_dir)
    counts = ds.counts()
    ds.close()
    have = sorted({(t, p) for t, p, _ in counts if counts.get((t, p, True)) and counts.get((t, p, False))})
    chosen = [Pair(t, p) for t, p in have if pairs is None or Pair(t, p) in pairs]
    out: list[dict] = []
    for p in list(chosen):  # a pair whose names cannot name a file is reported and skipped, not fatal
        try:
            RunDir(run_dir).model(p.type, p.prop)
        except ConfigError as e:
            chosen.remove(p)
            out.append({"pair": str(p), "trained": False, "reason": str(e), "positives": 0, "negatives": 0})
    groups: dict[str, list[Pair]] = {}
    for p in chosen:
        groups.setdefault(p.type, []).append(p)
    workers = workers or min(2, os.cpu_count() or 1)
    jobs = [(str(run_dir), ps, cfg) for ps in groups.values()]
    if workers <= 1 or len(jobs) <= 1:
        for j in jobs:
            for r in _train_group(j):
                out.append(r)
                if progress:
                    progress(r)
        return out
    import multiprocessing as mp

    with ProcessPoolExecutor(workers, mp_context=mp.get_context("spawn"), initializer=die_with_parent) as ex:
        for rs in ex.map(_train_group, jobs):
            for r in rs:
                out.append(r)
                if progress:
                    progress(r)
    return out
