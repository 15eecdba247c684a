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
percentile interval from a bootstrap (10,000 resamples, ``RESAMPLES``): over scenes, and with
several seeds (or the baseline's G-train draws) over scenes and, within each drawn scene, over its
seeds (``_ci95``; the interval over scenes alone is then ``_ci95_scenes``). ``cells.csv`` beside ``summary.json`` holds every (scene, seed, variant, pair): |G|, |T|,
the |T| the scored model was trained on, and the counts on G that P, R and F1 are computed from.
"""

from __future__ import annotations

import csv
import gzip
import io
import json
from pathlib import Path
from typing import Any

import numpy as np

from ..evaluate.metrics import bootstrap_ci, nested_bootstrap_ci

__all__ = [
    "cell_scores",
    "summarize",
    "split_of",
    "common_pairs",
    "write_summary",
    "write_tables",
    "compare",
    "render_results",
    "variant_title",
    "load_cells",
    "read_cells_csv",
    "cells_csv",
    "merge_cells",
    "pair_gap",
    "pooled_by_property",
    "read_summaries",
    "render_compare",
    "render_gap",
    "render_ablations",
    "render_design_check",
    "render_options",
    "METRICS",
]

#: bootstrap resamples of every interval (the protocol's 10,000, docs/results/final/protocol.md)
RESAMPLES = 10_000

METRICS = ("coverage", "f1_learned_pairs", "f1_all_present_pairs", "recall_all_present_pairs", "precision", "recall")


def _weighted(rows: list[dict], key: str) -> float | None:
    w = sum(r["G"] for r in rows)
    if not rows or w == 0:
        return None
    return float(sum(r["G"] * (r.get(key) or 0.0) for r in rows) / w)


def _scores(present: list[dict]) -> dict:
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


def cell_scores(evaluation: dict) -> dict:
    """One cell's scores (see the module docstring) from its ``evaluation.json``; ``by_property`` holds
    the same scores over the pairs of each property (``dirty``, ``filled``, ...)."""
    pairs = {k: r for k, r in evaluation["pairs"].items() if r.get("G", 0) > 0}
    out = _scores(list(pairs.values()))
    props = sorted({k.split(":", 1)[1] for k in pairs})
    out["by_property"] = {q: _scores([r for k, r in pairs.items() if k.split(":", 1)[1] == q]) for q in props}
    return out


def _scene_means(cs: list[dict], scenes: list[str], get) -> list[float]:
    per_scene = []
    for sc in scenes:
        xs = [x for c in cs if c["scene"] == sc and (x := get(c)) is not None]
        if xs:
            per_scene.append(float(np.mean(xs)))
    return per_scene


def _scene_values(cs: list[dict], scenes: list[str], get) -> list[list[float]]:
    """Each scene's values (one a seed, or a G-train draw for the baseline), in ``scenes`` order."""
    return [[x for c in cs if c["scene"] == sc and (x := get(c)) is not None] for sc in scenes]


def _metric_row(cs: list[dict], scenes: list[str], get) -> dict:
    row: dict = {}
    for m in METRICS:
        per_scene = _scene_means(cs, scenes, lambda c, m=m: (get(c) or {}).get(m))
        row[m] = float(np.mean(per_scene)) if per_scene else None
        row[m + "_ci95"] = bootstrap_ci(per_scene, n=RESAMPLES)
        row[m + "_scenes"] = len(per_scene)
        if len({c["seed"] for c in cs}) > 1:  # scenes and, within each, its seeds (or G-train draws)
            row[m + "_ci95_scenes"] = row[m + "_ci95"]
            row[m + "_ci95"] = nested_bootstrap_ci(
                _scene_values(cs, scenes, lambda c, m=m: (get(c) or {}).get(m)), n=RESAMPLES
            )
    return row


def _seed_means(cs: list[dict]) -> dict:
    """Per seed: each metric's mean over the scenes that seed ran (the spread the seeds give)."""
    out: dict = {}
    for seed in sorted({c["seed"] for c in cs}):
        mine = [c for c in cs if c["seed"] == seed]
        vals = {m: [c["scores"][m] for c in mine if c["scores"].get(m) is not None] for m in METRICS}
        out[str(seed)] = {m: float(np.mean(v)) if v else None for m, v in vals.items()}
    return out


def split_of(scenes) -> str | None:
    """The split a set of household scenes is drawn from, as the protocol names them: ``train``
    (0-19), ``development`` (20-29), ``heldout`` (30 up); ``A+B`` for a mix; None for other
    environments' scenes."""
    from ..errors import PalopError
    from ..sim.scene import scene_split

    names = {"val": "development", "test": "development"}
    try:
        splits = {names.get(x, x) for x in (scene_split(sc) for sc in scenes)}
    except PalopError:
        return None
    return "+".join(sorted(splits)) if splits else None


def common_pairs(cells: list[dict]) -> dict[str, set[str]]:
    """Per scene, the pairs of its G that every cell of every variant of the scene learned: where
    precision and recall compare the variants on the same pairs."""
    out: dict[str, set[str]] = {}
    for c in cells:
        learned = {
            k for k, r in c["evaluation"]["pairs"].items() if r.get("G", 0) > 0 and r.get("precision") is not None
        }
        out[c["scene"]] = out[c["scene"]] & learned if c["scene"] in out else learned
    return out


def summarize(cells: list[dict]) -> dict:
    """Per variant: each metric's mean over scenes and its bootstrap interval; scenes, seeds, cells,
    and the ``split`` the scenes are of; ``by_property``: the same per property (over the scenes
    where the property has a present pair); ``common_pairs``: precision, recall and F1 over the pairs
    every variant learned (:func:`common_pairs`; when the cells have their evaluation).

    ``cells``: dicts with ``scene``, ``seed``, ``variant`` and ``scores`` (:func:`cell_scores`)."""
    out: dict[str, dict] = {}
    common = common_pairs(cells) if cells and all("evaluation" in c for c in cells) else None
    for v in sorted({c["variant"] for c in cells}):
        cs = [c for c in cells if c["variant"] == v]
        scenes = sorted({c["scene"] for c in cs})
        row: dict = {
            "split": split_of(scenes),
            "scenes": len(scenes),
            "seeds": len({c["seed"] for c in cs}),
            "cells": len(cs),
        }
        row.update(_metric_row(cs, scenes, lambda c: c["scores"]))
        if common is not None:
            shared = {
                id(c): _scores([r for k, r in c["evaluation"]["pairs"].items() if k in common[c["scene"]]]) for c in cs
            }
            mine = _metric_row(cs, scenes, lambda c, shared=shared: shared[id(c)])
            row["common_pairs"] = {
                "pairs": sum(len(common[sc]) for sc in scenes),
                **{
                    m + x: mine[m + x]
                    for m in ("precision", "recall", "f1_learned_pairs")
                    for x in ("", "_ci95", "_scenes", "_ci95_scenes")
                    if m + x in mine
                },
            }
        props = sorted({q for c in cs for q in c["scores"].get("by_property", {})})
        row["by_property"] = {
            q: _metric_row(cs, scenes, lambda c, q=q: c["scores"].get("by_property", {}).get(q)) for q in props
        }
        if row["seeds"] > 1:
            row["per_seed"] = _seed_means(cs)
        secs = [float(c["seconds"]) for c in cs if c.get("seconds") is not None]
        if secs:  # each cell's own are in cells.csv
            row["seconds"] = {"cells": len(secs), "median": float(np.median(secs)), "total": float(np.sum(secs))}
        out[v] = row
    return out


def compare(cells: list[dict], variant: str, against: str = "offline") -> dict | None:
    """Paired by scene: ``variant`` minus ``against`` for each metric (each scene's mean over its seeds),
    the mean difference over the scenes both have, its bootstrap interval, and in how many scenes
    ``variant`` is at least as good. None when no scene has both."""
    scenes = sorted(
        {c["scene"] for c in cells if c["variant"] == variant} & {c["scene"] for c in cells if c["variant"] == against}
    )
    if not scenes:
        return None
    out: dict = {"scenes": len(scenes)}
    for m in METRICS:
        diffs = []
        for sc in scenes:
            a = _scene_means([c for c in cells if c["variant"] == variant], [sc], lambda c, m=m: c["scores"][m])
            b = _scene_means([c for c in cells if c["variant"] == against], [sc], lambda c, m=m: c["scores"][m])
            if a and b:
                diffs.append(a[0] - b[0])
        out[m] = float(np.mean(diffs)) if diffs else None
        out[m + "_ci95"] = bootstrap_ci(diffs, n=RESAMPLES)
        out[m + "_at_least_as_good"] = sum(d >= 0 for d in diffs)
        mine = [c for c in cells if c["variant"] == variant]
        theirs = [c for c in cells if c["variant"] == against]
        if len({c["seed"] for c in mine}) > 1 or len({c["seed"] for c in theirs}) > 1:
            out[m + "_ci95_scenes"] = out[m + "_ci95"]
            out[m + "_ci95"] = nested_bootstrap_ci(
                _scene_values(mine, scenes, lambda c, m=m: c["scores"][m]),
                against=_scene_values(theirs, scenes, lambda c, m=m: c["scores"][m]),
                n=RESAMPLES,
            )
    return out


def pooled_by_property(cells: list[dict]) -> dict:
    """Per variant and property, as the paper's Table 2 pools: precision, recall and F1 over every
    (scene, seed, pair) entry of the property that was learned, weighted by |G|, and how many entries.
    (``summarize``'s ``by_property`` is the mean over scenes instead.) Cells need their evaluation."""
    out: dict = {}
    for c in cells:
        for k, r in c.get("evaluation", {}).get("pairs", {}).items():
            if r.get("G", 0) > 0 and r.get("precision") is not None:
                out.setdefault(c["variant"], {}).setdefault(k.split(":", 1)[1], []).append(r)
    return {
        v: {
            q: {"entries": len(rows), **{m: _weighted(rows, m) for m in ("precision", "recall", "f1")}}
            for q, rows in sorted(props.items())
        }
        for v, props in sorted(out.items())
    }


def write_tables(root: Path, cells: list[dict]) -> dict:
    """Write the paper's Table 2 layout over ``cells`` (every variant, each pair's |G|, |T| the scored
    models were trained on, precision and recall beside the paper's) as ``table.md`` (with the
    paper's numbers), ``table.tex`` and ``table.csv`` in ``root``; returns the table's data. The
    same tables as the runner's, but over every cell given, not only the cells one ``experiment
    run`` planned (a run with ``--variants`` or ``--seeds`` tabulates those alone)."""
    from ..evaluate.table import build_table, render_table

    root = Path(root)
    by_variant: dict[str, list[dict]] = {}
    for c in cells:
        by_variant.setdefault(c["variant"], []).append(c["evaluation"])
    tab = build_table(by_variant)
    from ..safeio import atomic_write

    atomic_write(root / "table.md", render_table(tab, "md", with_paper=True))
    atomic_write(root / "table.tex", render_table(tab, "latex"))
    atomic_write(root / "table.csv", render_table(tab, "csv"))
    return tab


def write_summary(root: Path, cells: list[dict]) -> dict:
    """Write ``summary.json`` and ``cells.csv`` in ``root``; ``cells`` as for :func:`summarize` plus
    ``evaluation`` (the cell's evaluation dict)."""
    root = Path(root)
    for c in cells:
        c.setdefault("scores", cell_scores(c["evaluation"]))
    variants = sorted({c["variant"] for c in cells})
    summary = {
        "how": "per cell, then the mean over seeds a scene, then over scenes; 95% intervals by bootstrap "
        f"({RESAMPLES} resamples) over scenes and, with several seeds or G-train draws, over the seeds "
        "within each drawn scene (_ci95; over scenes alone: _ci95_scenes); the per-cell scores are cells.csv's",
        "split": split_of({c["scene"] for c in cells}),
        "variants": summarize(cells),
        "against_offline": {
            v: r for v in variants if v != "offline" and (r := compare(cells, v, "offline")) is not None
        },
        "pooled_by_property": pooled_by_property(cells),
    }
    from ..safeio import atomic_write

    atomic_write(root / "summary.json", json.dumps(summary, indent=1))
    data = cells_csv(cells)
    if (root / "cells.csv.gz").is_file() and not (root / "cells.csv").exists():  # shipped compressed: kept so
        atomic_write(root / "cells.csv.gz", gzip.compress(data, 9, mtime=0))
    else:
        atomic_write(root / "cells.csv", data)
    return summary


def cells_csv(cells: list[dict]) -> bytes:
    """The text of ``cells.csv``: a row a (scene, seed, variant, pair). A pair's scores are kept as
    its counts on G, ``tp`` and ``fp`` (with ``G_pos``, everything precision, recall and F1 are made
    of: :func:`read_cells_csv` computes them with the evaluation's own formula, bit for bit); cells
    whose evaluations predate the counts are written with ``precision``, ``recall`` and ``f1``
    instead (the format of earlier palops, which reads the same)."""
    rows = [(c, pair, r) for c in cells for pair, r in sorted(c["evaluation"]["pairs"].items())]
    counts = all(
        r.get("tp") is not None and r.get("fp") is not None for _, _, r in rows if r.get("precision") is not None
    )
    scores = CELLS_CSV_COUNTS if counts else CELLS_CSV_SCORES
    out = io.StringIO(newline="")
    w = csv.writer(out)
    w.writerow(CELLS_CSV_COLUMNS + scores + CELLS_CSV_OPTIONAL + CELLS_CSV_CELL)
    for c, pair, r in rows:
        scored = r.get("precision") is not None
        w.writerow(
            [
                c["scene"],
                c["seed"],
                c["variant"],
                pair,
                *(r.get(k) for k in ("G", "G_pos", "T", "T_trained")),
                *(r.get(k) if scored else None for k in scores),
                *(r.get(k) for k in CELLS_CSV_OPTIONAL),
                *(c.get(k) for k in CELLS_CSV_CELL),
            ]
        )
    return out.getvalue().encode()


# the paper's overall weighted precision / recall (AAAI-23, section "Results"): ND and the offline
# baseline; its GTD has per-property averages only (Table 2)
PAPER_OVERALL = {"nd": (0.81, 0.71), "offline": (0.81, 0.84)}
VARIANT_TITLE = {"gtd": "GTD (ground-truth detector)", "nd": "ND (learned detector)", "offline": "offline baseline"}


def variant_title(v: str) -> str:
    """A variant's name in the tables: ``gtd`` -> GTD (ground-truth detector), ``palop-nd`` -> palop,
    ND (learned detector); a name of neither form as it is."""
    if v in VARIANT_TITLE:
        return VARIANT_TITLE[v]
    method, _, det = v.rpartition("-")
    return f"{method}, {VARIANT_TITLE[det]}" if method and det in ("gtd", "nd") else v


def _order(vs) -> list[str]:
    """gtd, nd, then METHOD-gtd, METHOD-nd (by method), offline, then any other variant."""
    first = [v for v in ("gtd", "nd") if v in vs]
    by_det = [v for det in ("gtd", "nd") for v in sorted(vs) if v.endswith("-" + det)]
    rest = sorted(set(vs) - set(first) - set(by_det) - {"offline"})
    return first + by_det + (["offline"] if "offline" in vs else []) + rest


def _ci(row: dict, m: str) -> str:
    x, ci = row.get(m), row.get(m + "_ci95")
    if x is None:
        return "-"
    return f"{x:.2f} [{ci[0]:.2f}, {ci[1]:.2f}]" if ci else f"{x:.2f}"


def render_results(summary: dict, paper: dict | None = None) -> str:
    """The results tables as Markdown from a ``summary.json``: every variant on every present pair (with
    95% intervals over scenes), the paired differences from the offline baseline, and precision /
    recall per property beside the paper's (``paper``: :func:`palop.evaluate.table.paper_table`)."""
    vs = summary["variants"]
    order = _order(vs)
    cols = ("coverage", "f1_all_present_pairs", "f1_learned_pairs", "precision", "recall")
    lines = [
        "| variant | scenes x seeds | coverage | F1, all present pairs | F1, learned pairs | precision | recall | paper P / R |",
        "|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for v in order:
        r = vs[v]
        pp = PAPER_OVERALL.get(v) or PAPER_OVERALL.get(v.rpartition("-")[2])
        lines.append(
            f"| {variant_title(v)} | {r['scenes']} x {r['seeds']} | "
            + " | ".join(_ci(r, m) for m in cols)
            + f" | {f'{pp[0]:.2f} / {pp[1]:.2f}' if pp else '-'} |"
        )
    comp = summary.get("against_offline", {})
    if comp:
        lines += [
            "",
            "Paired by scene, minus the offline baseline (mean over scenes, 95% interval; in how many scenes "
            "the variant is at least as good):",
            "",
            "| variant | coverage | F1, all present pairs | precision | recall |",
            "|---|---:|---:|---:|---:|",
        ]
        for v in order:
            if v in comp:
                c = comp[v]
                cells = []
                for m in ("coverage", "f1_all_present_pairs", "precision", "recall"):
                    x = c.get(m)
                    ci = c.get(m + "_ci95")
                    txt = "-" if x is None else f"{x:+.2f}" + (f" [{ci[0]:+.2f}, {ci[1]:+.2f}]" if ci else "")
                    cells.append(f"{txt} ({c.get(m + '_at_least_as_good', 0)}/{c['scenes']})")
                lines.append(f"| {variant_title(v)} | " + " | ".join(cells) + " |")
    common = [v for v in order if vs[v].get("common_pairs", {}).get("precision") is not None]
    if len(common) > 1:
        lines += [
            "",
            "Over the pairs every variant learned in each scene (the same pairs for all; mean over scenes, "
            "95% interval):",
            "",
            "| variant | pairs | precision | recall | F1 |",
            "|---|---:|---:|---:|---:|",
        ]
        for v in common:
            c = vs[v]["common_pairs"]
            lines.append(
                f"| {variant_title(v)} | {c['pairs']} | "
                + " | ".join(_ci(c, m) for m in ("precision", "recall", "f1_learned_pairs"))
                + " |"
            )
    props = sorted({q for v in order for q in vs[v].get("by_property", {})})
    if props:
        pw = (paper or {}).get("weighted", {})
        head = ["property"]
        for v in order:
            head += [f"{v}: P / R (learned)", f"{v}: F1, all present"]
        if pw:
            head += ["paper GTD P / R", "paper ND P / R"]
        lines += ["", "Per property (each a mean over the scenes that have one of its pairs):", ""]
        lines += ["| " + " | ".join(head) + " |", "|---|" + "---:|" * (len(head) - 1)]
        for q in props:
            row = [q]
            for v in order:
                b = vs[v].get("by_property", {}).get(q, {})
                p_, r_ = b.get("precision"), b.get("recall")
                row.append("-" if p_ is None else f"{p_:.2f} / {r_:.2f}")
                row.append(_ci(b, "f1_all_present_pairs") if b else "-")
            if pw:
                w = pw.get(q, {})
                row.append(f"{w['precision_gtd']:.2f} / {w['recall_gtd']:.2f}" if w else "-")
                row.append(f"{w['precision_nd']:.2f} / {w['recall_nd']:.2f}" if w else "-")
            lines.append("| " + " | ".join(row) + " |")
    pooled = summary.get("pooled_by_property", {})
    pooled_props = sorted({q for v in order for q in pooled.get(v, {})})
    if pooled_props:
        pw = (paper or {}).get("weighted", {})
        pvs = [v for v in order if v in pooled]
        head = ["property"] + [f"{v}: P / R (entries)" for v in pvs]
        if pw:
            head += ["paper GTD P / R", "paper ND P / R"]
        lines += [
            "",
            "Per property, pooled as the paper's Table 2 (precision and recall over every learned (scene, "
            "seed, pair) entry of the property, weighted by |G|; how many entries):",
            "",
        ]
        lines += ["| " + " | ".join(head) + " |", "|---|" + "---:|" * (len(head) - 1)]
        for q in pooled_props:
            row = [q]
            for v in pvs:
                b = pooled[v].get(q)
                row.append(f"{b['precision']:.2f} / {b['recall']:.2f} ({b['entries']})" if b else "-")
            if pw:
                w = pw.get(q, {})
                row.append(f"{w['precision_gtd']:.2f} / {w['recall_gtd']:.2f}" if w else "-")
                row.append(f"{w['precision_nd']:.2f} / {w['recall_nd']:.2f}" if w else "-")
            lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines) + "\n"


CELLS_CSV_COLUMNS = ("scene", "seed", "variant", "pair", "G", "G_pos", "T", "T_trained")
# a pair's scores: its counts on G (from which P, R and F1 are computed on reading), or, in files of
# earlier palops and of evaluations without the counts, the scores themselves
CELLS_CSV_COUNTS = ("tp", "fp")
CELLS_CSV_SCORES = ("precision", "recall", "f1")
# later columns (evaluations from before them leave them empty; a file without them still reads)
CELLS_CSV_OPTIONAL = ("G_objects", "T_objects")
# a cell's own figures, the same on each of its rows: its wall seconds (done.json's total)
CELLS_CSV_CELL = ("seconds",)


def read_cells_csv(path: Path) -> list[dict]:
    """The cells of a ``cells.csv`` or ``cells.csv.gz`` (:func:`write_summary`'s, e.g. one shipped
    under ``docs/results``) as :func:`load_cells` gives them: one dict per (scene, seed, variant) with
    the pairs' rows as its evaluation. A malformed row raises :class:`~palop.errors.ConfigError`
    naming the file and line."""
    from ..errors import ConfigError

    path = Path(path)
    try:  # a shipped one may be compressed (cells.csv.gz)
        fh = gzip.open(path, "rt", newline="") if path.suffix == ".gz" else open(path, newline="")
    except OSError as e:
        raise ConfigError(f"{path}: cannot read ({e.strerror})") from e
    try:
        return _read_cells(path, fh)
    except (OSError, EOFError) as e:  # a damaged .gz: gzip.BadGzipFile, or cut short
        raise ConfigError(f"{path}: not a readable cells.csv.gz ({e})") from e


def _read_cells(path: Path, fh) -> list[dict]:
    from ..errors import ConfigError

    cells: dict[tuple, dict] = {}
    with fh:
        reader = csv.DictReader(fh)
        names = reader.fieldnames or []
        counts = all(c in names for c in CELLS_CSV_COUNTS)
        missing = [c for c in CELLS_CSV_COLUMNS + (CELLS_CSV_COUNTS if counts else CELLS_CSV_SCORES) if c not in names]
        if missing:
            raise ConfigError(f"{path}:1: not a palop cells.csv (no column {', '.join(missing)})")
        ints = (
            CELLS_CSV_COLUMNS[4:]
            + (CELLS_CSV_COUNTS if counts else ())
            + tuple(c for c in CELLS_CSV_OPTIONAL if c in names)
        )
        for row in reader:
            line = reader.line_num
            try:
                seed = int(row["seed"])
                r: dict = {k: int(row[k]) if row[k] not in ("", None) else None for k in ints}
                if not counts:
                    r.update({k: float(row[k]) if row[k] not in ("", None) else None for k in CELLS_CSV_SCORES})
            except ValueError as e:
                raise ConfigError(f"{path}:{line}: {e}") from e
            if counts:
                r.update(_scores_of(r, path, line))
            if not row["scene"] or not row["variant"] or ":" not in row["pair"]:
                raise ConfigError(f"{path}:{line}: a row needs a scene, a variant and a pair TYPE:PROPERTY")
            key = (row["scene"], seed, row["variant"])
            cell = cells.setdefault(
                key, {"scene": key[0], "seed": seed, "variant": key[2], "evaluation": {"variant": key[2], "pairs": {}}}
            )
            if row.get("seconds") not in ("", None) and "seconds" not in cell:
                try:
                    cell["seconds"] = float(row["seconds"])
                except ValueError as e:
                    raise ConfigError(f"{path}:{line}: seconds: {e}") from e
            cell["evaluation"]["pairs"][row["pair"]] = r
    if not cells:
        raise ConfigError(f"{path}: no cell in it")
    return list(cells.values())


def _scores_of(r: dict, path: Path, line: int) -> dict:
    """A row's precision, recall and F1 from its counts (None for a pair without a model)."""
    from ..errors import ConfigError
    from ..evaluate.metrics import scores_from_counts

    tp, fp, pos = r.get("tp"), r.get("fp"), r.get("G_pos")
    if tp is None and fp is None:
        return dict.fromkeys(CELLS_CSV_SCORES)
    if tp is None or fp is None or pos is None or not 0 <= tp <= pos or fp < 0 or fp > (r.get("G") or 0) - pos:
        raise ConfigError(f"{path}:{line}: tp {tp} and fp {fp} do not fit G {r.get('G')} with G_pos {pos}")
    return dict(zip(CELLS_CSV_SCORES, scores_from_counts(tp, fp, pos - tp)))


def merge_cells(cells: list[dict], extra: list[dict]) -> tuple[list[dict], int]:
    """``cells`` and those of ``extra`` whose (scene, seed, variant) ``cells`` has not; and how many
    were added (a cell in both is ``cells``'s: a run's own results win over a copy's)."""
    have = {(c["scene"], c["seed"], c["variant"]) for c in cells}
    new = [c for c in extra if (c["scene"], c["seed"], c["variant"]) not in have]
    return cells + new, len(new)


def load_cells(root: Path) -> list[dict]:
    """Every finished cell under an experiment's folder (``SCENE/VARIANT-SEED/done.json`` and
    ``SCENE/offline/done.json``) with its evaluation, for :func:`write_summary`; the evaluation is
    read beside ``done.json`` when the recorded path no longer exists (a copied or moved folder).
    ``root`` may also be a ``cells.csv`` file, or a folder with one and no finished cell (results
    shipped without their runs): its rows are the cells (:func:`read_cells_csv`)."""
    from ..errors import ConfigError

    root = Path(root)
    if root.is_file() and root.name.endswith((".csv", ".csv.gz")):
        return read_cells_csv(root)
    if not root.is_dir():
        raise ConfigError(f"{root}: not an experiment folder (give the [experiment] out of a config) nor a cells.csv")
    if not any(root.glob("*/*/done.json")):
        for name in ("cells.csv", "cells.csv.gz"):
            if (root / name).is_file():
                return read_cells_csv(root / name)
    cells = []
    for done in sorted(root.glob("*/*/done.json")):
        try:
            d = json.loads(done.read_text())
            cell = d["cell"]
            ev_path = Path(d["evaluation"])
            if not ev_path.exists():
                ev_path = done.parent / ("run" if cell["kind"] == "agent" else "") / "evaluation.json"
            ev = json.loads(ev_path.read_text())
        except (json.JSONDecodeError, KeyError, OSError, TypeError, AttributeError) as e:
            raise ConfigError(f"{done}: not a finished palop cell ({type(e).__name__}: {e})") from e
        c = {"scene": cell["scene"], "seed": cell["seed"], "variant": ev["variant"], "evaluation": ev}
        total = d.get("seconds", {}).get("total") if isinstance(d.get("seconds"), dict) else None
        if isinstance(total, int | float):
            c["seconds"] = float(total)
        cells.append(c)
    if not cells:
        raise ConfigError(f"{root}: no finished cell (SCENE/VARIANT-SEED/done.json) under it")
    return cells


def _fig(row: dict | None, m: str, signed: bool = False) -> str:
    x = None if row is None else row.get(m)
    return "-" if x is None else (f"{x:+.2f}" if signed else f"{x:.2f}")


def read_summaries(paths: list[Path]) -> list[tuple[str, dict]]:
    """(name of the folder, summary) for each summary.json (or the folder that holds one)."""
    from ..errors import ConfigError

    named = []
    for p in map(Path, paths):
        if p.is_dir():
            p = p / "summary.json"
        if not p.is_file():
            raise ConfigError(f"{p}: no such file (give summary.json files, or the folders they are in)")
        try:
            named.append((p.parent.name, json.loads(p.read_text())))
        except ValueError as e:
            raise ConfigError(f"{p}: not JSON ({e})") from e
    return named


def render_runs(named: list[tuple[str, dict]]) -> str:
    """One Markdown row per protocol run (``(name, summary.json)``, in the order given): GTD's
    coverage, F1 over all present pairs, precision and recall, its F1 paired with the baseline's,
    ND's coverage and precision / recall over the pairs it learned, and the baseline's F1; so runs of
    the same protocol with different methods read side by side, each figure from its summary."""
    lines = [
        "| run | GTD scenes x seeds | GTD coverage | GTD F1, all present | GTD precision | GTD recall "
        "| GTD minus baseline, F1 all present | ND scenes x seeds | ND coverage | ND P / R (learned) | baseline F1 |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for name, summary in named:
        vs = summary.get("variants", {})
        g, n, o = vs.get("gtd"), vs.get("nd"), vs.get("offline")
        vs_o = summary.get("against_offline", {}).get("gtd")

        def cells(r: dict | None) -> str:
            return "-" if r is None else f"{r['scenes']} x {r['seeds']}"

        nd_pr = "-" if n is None else f"{_fig(n, 'precision')} / {_fig(n, 'recall')}"
        lines.append(
            f"| {name} | {cells(g)} | {_fig(g, 'coverage')} | {_fig(g, 'f1_all_present_pairs')} | "
            f"{_fig(g, 'precision')} | {_fig(g, 'recall')} | {_fig(vs_o, 'f1_all_present_pairs', True)} | "
            f"{cells(n)} | {_fig(n, 'coverage')} | {nd_pr} | {_fig(o, 'f1_all_present_pairs')} |"
        )
    return "\n".join(lines) + "\n"


def render_ablations(ablations: dict) -> str:
    """Both ablations of a method as Markdown, from ``studies/ablations.py``'s JSON (``effects``: per
    detector and change, ``leave_one_out`` = the method minus the method without the change, and
    ``add_one`` = the paper's method with it minus without): each change's mean paired difference in
    F1 over all present pairs and in precision, its 95% interval over scenes, and in how many scenes
    the change did at least as well."""

    def cell(r: dict | None, m: str) -> str:
        if not r or r.get(m) is None:
            return "-"
        ci = r.get(m + "_ci95")
        iv = f" [{ci[0]:+.3f}, {ci[1]:+.3f}]" if ci else ""
        return f"{r[m]:+.3f}{iv} ({r.get(m + '_at_least_as_good', '-')} / {r.get('scenes', '-')})"

    dec = ablations.get("decisions") or {}
    rule = dec.get("changes", {})
    lines = [
        "| detector | change | leave-one-out: F1, all present pairs | leave-one-out: precision "
        "| add-one: F1, all present pairs | add-one: precision |" + (" rule |" if rule else ""),
        "|---|---|---:|---:|---:|---:|" + ("---|" if rule else ""),
    ]
    for det, changes in sorted(ablations.get("effects", {}).items()):
        for ch, r in sorted(changes.items()):
            lo, ad = r.get("leave_one_out"), r.get("add_one")
            mark = ""
            if rule:
                d = rule.get(ch, {}).get("decision") if det == dec.get("rule", {}).get("detector") else None
                mark = f" {d + ('' if dec.get('final') else ' (so far)') if d else '-'} |"
            lines.append(
                f"| {det} | `{ch}` | {cell(lo, 'f1_all_present_pairs')} | {cell(lo, 'precision')} "
                f"| {cell(ad, 'f1_all_present_pairs')} | {cell(ad, 'precision')} |" + mark
            )
    return "\n".join(lines) + "\n"


def render_options(options: dict) -> str:
    """The candidate options against ``palop`` as Markdown, from a JSON of ``palop experiment compare
    --json`` results by option name, each with the ``metric`` and ``scenes_required`` its rule reads
    (``{"NAME": {"compare": {...}, "metric": "f1_all_present_pairs", "scenes_required": 40}}``): the
    scenes counted, the metric for the option and for palop, their mean paired difference, in how
    many scenes the option was higher / lower, and the rule's reading (it joins palop only if the mean
    difference is above 0; "so far" until all its scenes are in)."""
    lines = [
        "| option | against | scenes | F1, all present pairs: option | palop | mean difference | higher / lower | rule |",
        "|---|---|---:|---:|---:|---:|---:|---|",
    ]
    for name, o in sorted(options.items()):
        c = o["compare"]
        m = c["metrics"][o.get("metric", "f1_all_present_pairs")]
        n = int(c.get("pairs", 0))
        joins = "joins" if m["mean_diff"] > 0 else "stays out"
        final = n >= int(o.get("scenes_required", 40))
        a, _, b = c["variant"].partition(" against ")
        lines.append(
            f"| `{name}` ({a}) | {b} | {n} | {m['a']:.3f} | {m['b']:.3f} | {m['mean_diff']:+.3f} "
            f"| {m['higher']} / {m['lower']} | {joins}{'' if final else ' (so far)'} |"
        )
    return "\n".join(lines) + "\n"


def render_design_check(check: dict) -> str:
    """``studies/g_natural.py``'s JSON as Markdown: the main variants on G and on G-natural (F1 over
    all present pairs, precision), then each change's leave-one-out effect on F1 on either G."""
    vs = check.get("variants", {})
    lines = [
        f"{len(check.get('scenes', []))} scenes.",
        "",
        "| variant | F1, all present pairs: G | G-natural | precision: G | G-natural |",
        "|---|---:|---:|---:|---:|",
    ]
    main = [v for v in ("palop-gtd", "paper-gtd", "offline") if v in vs]
    for v in main:
        g, n = vs[v].get("G", {}), vs[v].get("G_natural", {})
        lines.append(
            f"| {v} | {_fig(g, 'f1_all_present_pairs')} | {_fig(n, 'f1_all_present_pairs')} "
            f"| {_fig(g, 'precision')} | {_fig(n, 'precision')} |"
        )
    lines += ["", "| change | leave-one-out on G: F1, all present pairs | on G-natural |", "|---|---:|---:|"]
    on_g = check.get("ablations", {}).get("G", {}).get("gtd", {})
    on_n = check.get("ablations", {}).get("G_natural", {}).get("gtd", {})
    for ch in sorted(set(on_g) | set(on_n)):
        row = []
        for src in (on_g, on_n):
            r = src.get(ch, {}).get("leave_one_out") or {}
            x, ci = r.get("f1_all_present_pairs"), r.get("f1_all_present_pairs_ci95")
            row.append("-" if x is None else f"{x:+.3f}" + (f" [{ci[0]:+.3f}, {ci[1]:+.3f}]" if ci else ""))
        lines.append(f"| `{ch}` | {row[0]} | {row[1]} |")
    return "\n".join(lines) + "\n"


def compare_experiments(a: list[dict], b: list[dict], variant: str = "gtd", against: str | None = None) -> dict:
    """Two experiments' cells (:func:`load_cells`) of one variant (``against``: ``b``'s variant, when it
    is named otherwise, e.g. a method file's variant against ``palop-gtd``), paired by (scene, seed):
    per metric, the median and mean of ``a - b``, in how many pairs ``a`` is higher, lower, equal,
    and both means."""
    against = against or variant
    ka = {(c["scene"], c["seed"]): c for c in a if c["variant"] == variant}
    kb = {(c["scene"], c["seed"]): c for c in b if c["variant"] == against}
    both = sorted(set(ka) & set(kb))
    out: dict = {
        "variant": variant if against == variant else f"{variant} against {against}",
        "pairs": len(both),
        "cells": [f"{s}/{variant}-{d}" for s, d in both],
        "metrics": {},
    }
    for m in METRICS:
        xs, ys = [], []
        for k in both:
            x = cell_scores(ka[k]["evaluation"])[m]
            y = cell_scores(kb[k]["evaluation"])[m]
            if x is not None and y is not None:
                xs.append(x)
                ys.append(y)
        d = np.subtract(xs, ys) if xs else np.zeros(0)
        out["metrics"][m] = {
            "a": float(np.mean(xs)) if xs else None,
            "b": float(np.mean(ys)) if ys else None,
            "median_diff": float(np.median(d)) if len(d) else None,
            "mean_diff": float(np.mean(d)) if len(d) else None,
            "higher": int((d > 1e-9).sum()),
            "lower": int((d < -1e-9).sum()),
            "equal": int((abs(d) <= 1e-9).sum()),
        }
    return out


def pair_gap(cells: list[dict], variant: str = "gtd", against: str = "offline") -> dict:
    """Where ``variant`` loses F1 to ``against`` (the offline baseline), pair by pair.

    Over every (scene, pair) present in both (a pair with crops in the scene's G), ``variant``'s F1
    is its mean over the scene's seeds (a seed that did not learn the pair counts 0), ``against``'s
    its mean too. The gap is ``sum |G| (F1_against - F1_variant) / sum |G|``, pooled over scenes
    (not the per-scene mean of :func:`compare`); each (scene, pair)'s ``share`` is its part of that
    sum. ``by_pair``, ``by_property`` and ``by_objects`` (how many objects of the type G's crops
    are of, where the evaluation says) add the shares up, beside their part of |G|; ``unlearned``
    is the part from seeds that did not learn the pair."""
    mine: dict[tuple[str, str], list[dict]] = {}
    ref: dict[tuple[str, str], list[dict]] = {}
    for c in cells:
        into = mine if c["variant"] == variant else ref if c["variant"] == against else None
        if into is None:
            continue
        for pair, r in c["evaluation"]["pairs"].items():
            if r.get("G", 0) > 0:
                into.setdefault((c["scene"], pair), []).append(r)
    keys = sorted(set(mine) & set(ref))
    rows: list[dict[str, Any]] = []
    for scene, pair in keys:
        a, b = mine[(scene, pair)], ref[(scene, pair)]
        f1 = float(np.mean([r.get("f1") or 0.0 for r in a]))
        f1_b = float(np.mean([r.get("f1") or 0.0 for r in b]))
        learned = [r for r in a if r.get("precision") is not None]
        objects = next((r["G_objects"] for r in a + b if r.get("G_objects")), None)
        rows.append(
            {
                "scene": scene,
                "pair": pair,
                "G": int(b[0]["G"]),
                "G_objects": objects,
                "seeds": len(a),
                "learned": len(learned),
                "f1": f1,
                "f1_against": f1_b,
                "precision": float(np.mean([r["precision"] for r in learned])) if learned else None,
                "precision_against": _weighted(b, "precision"),
            }
        )
    total_g = sum(r["G"] for r in rows)
    loss = sum(r["G"] * (r["f1_against"] - r["f1"]) for r in rows)
    for r in rows:
        r["share"] = r["G"] * (r["f1_against"] - r["f1"]) / loss if loss else 0.0
    rows.sort(key=lambda r: -r["share"])

    def group(key) -> dict:
        out: dict[str, dict] = {}
        for r in rows:
            g = out.setdefault(str(key(r)), {"share": 0.0, "G_share": 0.0, "rows": 0})
            g["share"] += r["share"]
            g["G_share"] += r["G"] / total_g
            g["rows"] += 1
        return dict(sorted(out.items(), key=lambda kv: -kv[1]["share"]))

    unlearned = sum(r["G"] * r["f1_against"] * (1 - r["learned"] / r["seeds"]) for r in rows)
    return {
        "variant": variant,
        "against": against,
        "how": "pooled over scenes: sum |G| (F1 against - F1) / sum |G|, each (scene, pair)'s F1 its mean over seeds",
        "scenes": len({r["scene"] for r in rows}),
        "pairs": len(rows),
        "gap": loss / total_g if total_g else None,
        "unlearned": unlearned / loss if loss else None,
        "by_pair": group(lambda r: r["pair"]),
        "by_property": group(lambda r: r["pair"].split(":", 1)[1]),
        "by_objects": group(lambda r: r["G_objects"] if r["G_objects"] is not None else "unknown"),
        "rows": rows,
    }


def render_compare(r: dict, a: str, b: str, variant: str) -> str:
    """The table of :func:`compare_experiments` (markdown): per metric A, B, the median A - B, counts."""
    lines = [
        f"{a} (A) against {b} (B), {variant}, {r['pairs']} (scene, seed) pairs",
        "| metric | A | B | median A - B | A higher / lower / equal |",
        "|---|---:|---:|---:|---:|",
    ]
    for m, x in r["metrics"].items():
        if x["a"] is not None:
            lines.append(
                f"| {m} | {x['a']:.3f} | {x['b']:.3f} | {x['median_diff']:+.3f} | "
                f"{x['higher']} / {x['lower']} / {x['equal']} |"
            )
    return "\n".join(lines) + "\n"


def render_gap(r: dict, variant: str, against: str, top: int) -> str:
    """The tables of :func:`pair_gap` (markdown): the gap by pair, property and object count, then rows."""
    out = [
        f"{variant} against {against}, {r['scenes']} scenes, {r['pairs']} (scene, pair): F1 gap {r['gap']:+.3f} "
        f"(pooled, |G|-weighted); {r['unlearned']:.0%} of it from seeds that did not learn the pair"
    ]
    for title, key in (("pair", "by_pair"), ("property", "by_property"), ("objects of the type", "by_objects")):
        out.append(f"\n| {title} | share of the gap | share of G | (scene, pair) |\n|---|---:|---:|---:|")
        rows = list(r[key].items())
        for k, g in rows[:top] if key == "by_pair" else rows:
            out.append(f"| {k} | {g['share']:.2f} | {g['G_share']:.2f} | {g['rows']} |")

    def _f(x: float | None) -> str:
        return "-" if x is None else f"{x:.3f}"

    out.append(
        f"\n| scene | pair | G | learned | F1 | F1 {against} | precision | precision {against} | share |"
        "\n|---|---|---:|---:|---:|---:|---:|---:|---:|"
    )
    for x in r["rows"][:top]:
        out.append(
            f"| {x['scene']} | {x['pair']} | {x['G']} | {x['learned']}/{x['seeds']} | {x['f1']:.3f} | "
            f"{x['f1_against']:.3f} | {_f(x['precision'])} | {_f(x['precision_against'])} | {x['share']:.2f} |"
        )
    return "\n".join(out) + "\n"
