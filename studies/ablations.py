"""What each change of a method is worth: both ablations of an experiment, paired by scene.

Takes an experiment folder (or its cells.csv; ``--with CSV`` adds cells shipped from earlier shards)
that ran ``[ablations] palop = ["leave-one-out", "add-one"]`` (``experiments/development.toml``) and
prints, per change and detector, the leave-one-out effect (palop minus palop-without-it) and the
add-one effect (paper-plus-it minus paper) on F1 over all present pairs and on precision: the mean
over the scenes both variants finished, its 95% bootstrap interval over scenes, and in how many
scenes the change helped. Writes the figures as JSON (``--out``; default a scratch file), with the
protocol's rule applied (``decisions``, docs/results/final/protocol.md): a change stays in the method
only if leaving it out lowers GTD F1 over all present pairs, as the mean over the development scenes
of the paired difference; final once all 40 development scenes are in, provisional before.

    python studies/ablations.py runs/experiments/development [--with CSV ...] [--out FILE] [--save]
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from _common import result_line, write_json  # noqa: E402

from palop.experiments.summary import cell_scores, compare, load_cells, merge_cells, render_ablations  # noqa: E402


def effects(cells: list[dict], method: str = "palop", against: str = "paper") -> dict:
    """Per detector and change: the two ablations' paired differences (see the module's doc)."""
    for c in cells:
        if "scores" not in c:  # cells read from a per-cell file have their scores only
            c["scores"] = cell_scores(c["evaluation"])
    variants = {c["variant"] for c in cells}
    out: dict = {}
    for v in sorted(variants):
        m = re.fullmatch(rf"{method}-minus-(.+)-(\w+)", v)
        if m:
            change, det = m.groups()
            r = compare(cells, f"{method}-{det}", v)
            out.setdefault(det, {}).setdefault(change, {})["leave_one_out"] = r
        m = re.fullmatch(rf"{against}-plus-(.+)-(\w+)", v)
        if m:
            change, det = m.groups()
            r = compare(cells, v, f"{against}-{det}")
            out.setdefault(det, {}).setdefault(change, {})["add_one"] = r
    return out


#: the protocol's rule: the metric, the detector, and the scenes it is applied at
RULE = {"metric": "f1_all_present_pairs", "detector": "gtd", "scenes": 40}


def decisions(eff: dict, scenes: int, rule: dict = RULE) -> dict:
    """Per change: ``keep`` (leaving it out lowers the rule's metric: the mean paired difference
    above 0) or ``drop``, with that mean and whether the rule is final (all its scenes in)."""
    out = {}
    for ch, r in sorted(eff.get(rule["detector"], {}).items()):
        lo = r.get("leave_one_out") or {}
        x = lo.get(rule["metric"])
        if x is None:
            continue
        out[ch] = {"decision": "keep" if x > 0 else "drop", rule["metric"]: x, "scenes": lo.get("scenes")}
    return {"rule": rule, "final": scenes >= rule["scenes"], "changes": out}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folder", type=Path, help="an experiment folder, or a cells.csv")
    ap.add_argument("--with", dest="extra", type=Path, action="append", default=[], help="cells.csv of other shards")
    ap.add_argument(
        "--out", type=Path, default=Path(__file__).resolve().parents[1] / "benchmarks" / "results" / "ablations.json"
    )
    a, _ = ap.parse_known_args()
    cells = load_cells(a.folder)
    for extra in a.extra:
        cells, _n = merge_cells(cells, load_cells(extra))
    res = effects(cells)
    scenes = sorted({c["scene"] for c in cells})
    out = {"scenes": scenes, "cells": len(cells), "effects": res, "decisions": decisions(res, len(scenes))}
    print(render_ablations(out), end="")
    write_json(a.out, out)
    print(result_line(scenes=len(scenes), cells=len(cells)))


if __name__ == "__main__":
    main()
