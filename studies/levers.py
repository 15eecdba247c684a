"""What a speed lever costs: each lever's variant against ``palop-gtd``, paired by scene and seed.

Takes experiment folders that ran ``palop`` beside method files such as
``experiments/methods/palop-in64.toml`` (``experiments/input64.toml``, ``experiments/augment0.toml``,
``experiments/levers.toml``) and pools their cells. For each variant other than ``palop-gtd`` it
prints the cell time as a ratio to palop's cell of the same scene and seed (the median of the
ratios), and the paired difference of coverage, F1 over all present pairs, precision and recall:
the mean over the scenes, with a 95% interval by bootstrap over the scenes and the seeds within
each (:func:`palop.experiments.summary.compare`), and in how many scenes the variant is at least as
good. Where a folder holds palop cells of seeds another folder holds too, the first folder's are kept.

    python studies/levers.py runs/experiments/input64 runs/experiments/augment0 runs/experiments/levers [--out FILE]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from _common import result_line, write_json  # noqa: E402

from palop.experiments.summary import cell_scores, compare, load_cells  # noqa: E402

BASE = "palop-gtd"
METRICS = ("coverage", "f1_all_present_pairs", "precision", "recall")


def pooled(folders: list[Path]) -> list[dict]:
    """The folders' cells, each (scene, variant, seed) once: the first folder that has it wins."""
    seen: set[tuple] = set()
    cells = []
    for folder in folders:
        for c in load_cells(folder):
            key = (c["scene"], c["variant"], c["seed"])
            if key in seen or c["variant"] == "offline":
                continue
            seen.add(key)
            c["scores"] = cell_scores(c["evaluation"])
            cells.append(c)
    return cells


def levers(cells: list[dict]) -> dict:
    """Per variant: the median cell-time ratio to palop and the paired score differences."""
    base = {(c["scene"], c["seed"]): c for c in cells if c["variant"] == BASE}
    out: dict = {}
    for v in sorted({c["variant"] for c in cells} - {BASE}):
        mine = [c for c in cells if c["variant"] == v and (c["scene"], c["seed"]) in base]
        ratios = [
            c["seconds"] / base[(c["scene"], c["seed"])]["seconds"]
            for c in mine
            if c.get("seconds") and base[(c["scene"], c["seed"])].get("seconds")
        ]
        keys = {(c["scene"], c["seed"]) for c in mine}
        paired = mine + [c for k, c in base.items() if k in keys]
        r = compare(paired, v, BASE) or {}
        out[v] = {
            "cells": len(mine),
            "scenes": len({c["scene"] for c in mine}),
            "seeds": sorted({c["seed"] for c in mine}),
            "time_ratio_median": statistics.median(ratios) if ratios else None,
            **{m: {"diff": r.get(m), "ci95": r.get(m + "_ci95"), "at_least_as_good": r.get(m + "_at_least_as_good")}
               for m in METRICS},
        }
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folders", type=Path, nargs="+", help="experiment folders (or cells.csv files)")
    ap.add_argument("--out", type=Path, default=None, help="the JSON (default: a scratch file)")
    a = ap.parse_args()
    res = levers(pooled(a.folders))
    print(f"{'variant':18s} {'cells':>5s} {'seeds':>7s} {'time':>5s}  " + "  ".join(f"{m:>28s}" for m in METRICS))
    for v, r in res.items():
        cols = []
        for m in METRICS:
            d, ci, n = r[m]["diff"], r[m]["ci95"], r[m]["at_least_as_good"]
            cols.append(
                f"{d:+.3f} [{ci[0]:+.3f}, {ci[1]:+.3f}] {n}/{r['scenes']}".rjust(28) if d is not None else "-".rjust(28)
            )
        seeds = ",".join(map(str, r["seeds"]))
        ratio = r["time_ratio_median"]
        print(f"{v:18s} {r['cells']:5d} {seeds:>7s} {ratio:5.2f}  " + "  ".join(cols))
    write_json(a.out or Path(tempfile.gettempdir()) / "palop-benchmarks" / "levers.json", res)
    summary = {
        f"{v.removesuffix('-gtd')}_{k}": f"{x:.3f}"
        for v, r in res.items()
        for k, x in (("time", r["time_ratio_median"]), ("f1", r["f1_all_present_pairs"]["diff"]))
        if x is not None
    }
    print(result_line(**summary))


if __name__ == "__main__":
    main()
