"""An experiment's summary: every variant scored on one pair set, with intervals from the scenes.

The paper's Table 2 averages each variant over the pairs *it* learned, so a variant that learns fewer
pairs is not penalised. Besides those averages, palop scores every pair present in a scene (a pair
with crops in the scene's ground-truth set) for every variant: a pair the variant did not learn
counts recall 0 and F1 0. Per cell (scene x seed x variant):

- ``coverage``: learned pairs / present pairs;
- ``precision``, ``recall``, ``f1_learned_pairs``: averages over the learned pairs weighted by |G|
  (the paper's "Weighted avg");
- ``f1_all_present_pairs`` (and ``recall_all_present_pairs``): over every present pair, weighted by |G|.

A scene's value is the mean over its seeds; a variant's value the mean over scenes, with a 95%
interval from a bootstrap over scenes (scenes drawn with replacement, 2000 times; percentile
interval). ``cells.csv`` beside ``summary.json`` holds every (scene, seed, variant, pair): |G|, |T|,
the |T| the scored model was trained on, P, R, F1.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np

from ..evaluate.metrics import bootstrap_ci

__all__ = ["cell_scores", "summarize", "write_summary", "METRICS"]

METRICS = ("coverage", "f1_learned_pairs", "f1_all_present_pairs", "recall_all_present_pairs", "precision", "recall")


def _weighted(rows: list[dict], key: str) -> float | None:
    w = sum(r["G"] for r in rows)
    if not rows or w == 0:
        return None
    return float(sum(r["G"] * (r.get(key) or 0.0) for r in rows) / w)


def cell_scores(evaluation: dict) -> dict:
    """One cell's scores (see the module docstring) from its ``evaluation.json``."""
    present = [r for r in evaluation["pairs"].values() if r.get("G", 0) > 0]
    learned = [r for r in present if r.get("precision") is not None]
    return {
        "present": len(present),
        "learned": len(learned),
        "coverage": len(learned) / len(present) if present else None,
        "precision": _weighted(learned, "precision"),
        "recall": _weighted(learned, "recall"),
        "f1_learned_pairs": _weighted(learned, "f1"),
        "f1_all_present_pairs": _weighted(present, "f1"),
        "recall_all_present_pairs": _weighted(present, "recall"),
    }


def summarize(cells: list[dict]) -> dict:
    """Per variant: each metric's mean over scenes and its bootstrap interval; scenes, seeds, cells.

    ``cells``: dicts with ``scene``, ``seed``, ``variant`` and ``scores`` (:func:`cell_scores`)."""
    out: dict[str, dict] = {}
    for v in sorted({c["variant"] for c in cells}):
        cs = [c for c in cells if c["variant"] == v]
        scenes = sorted({c["scene"] for c in cs})
        row: dict = {"scenes": len(scenes), "seeds": len({c["seed"] for c in cs}), "cells": len(cs)}
        for m in METRICS:
            per_scene = []
            for sc in scenes:
                xs = [c["scores"][m] for c in cs if c["scene"] == sc and c["scores"][m] is not None]
                if xs:
                    per_scene.append(float(np.mean(xs)))
            row[m] = float(np.mean(per_scene)) if per_scene else None
            row[m + "_ci95"] = bootstrap_ci(per_scene)
            row[m + "_scenes"] = len(per_scene)
        out[v] = row
    return out


def write_summary(root: Path, cells: list[dict]) -> dict:
    """Write ``summary.json`` and ``cells.csv`` in ``root``; ``cells`` as for :func:`summarize` plus
    ``evaluation`` (the cell's evaluation dict)."""
    root = Path(root)
    for c in cells:
        c.setdefault("scores", cell_scores(c["evaluation"]))
    summary = {
        "how": "per cell, then the mean over seeds a scene, then over scenes; 95% intervals by bootstrap over scenes",
        "variants": summarize(cells),
        "per_cell": [{k: c[k] for k in ("scene", "seed", "variant", "scores")} for c in cells],
    }
    tmp = root / "summary.json.tmp"
    tmp.write_text(json.dumps(summary, indent=1))
    tmp.replace(root / "summary.json")
    with open(root / "cells.csv.tmp", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["scene", "seed", "variant", "pair", "G", "G_pos", "T", "T_trained", "precision", "recall", "f1"])
        for c in cells:
            for pair, r in sorted(c["evaluation"]["pairs"].items()):
                w.writerow(
                    [
                        c["scene"],
                        c["seed"],
                        c["variant"],
                        pair,
                        r.get("G"),
                        r.get("G_pos"),
                        r.get("T"),
                        r.get("T_trained"),
                        r.get("precision"),
                        r.get("recall"),
                        r.get("f1"),
                    ]
                )
    (root / "cells.csv.tmp").replace(root / "cells.csv")
    return summary
