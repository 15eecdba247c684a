"""The paper's Table 2 from palop's results: Markdown, LaTeX or CSV, optionally beside the paper's numbers."""

from __future__ import annotations

import json
from importlib import resources
from pathlib import Path

from ..errors import ConfigError
from ..rundir import RunDir
from .metrics import aggregate_scenes

__all__ = ["load_results", "build_table", "render_table", "paper_table"]

PROPS = ("dirty", "filled", "is_open", "toggled")
TITLE = {"dirty": "Dirty", "filled": "Filled", "is_open": "Is_Open", "toggled": "Toggled"}


def paper_table() -> dict:
    """The paper's Table 2 numbers (ND and GTD precision and recall per pair)."""
    return json.loads(resources.files("palop.evaluate").joinpath("paper_table2.json").read_text())


def load_results(paths: list[Path]) -> dict[str, list[dict]]:
    """Evaluation JSON files grouped by variant (``nd`` / ``gtd`` / ``offline``)."""
    out: dict[str, list[dict]] = {}
    for p in paths:
        p = Path(p)
        if not p.exists():
            raise ConfigError(f"{p} does not exist (give evaluation.json files or folders that hold them)")
        files = sorted(p.rglob(RunDir.EVALUATION)) if p.is_dir() else [p]
        if not files:
            raise ConfigError(f"no evaluation.json under {p}")
        for f in files:
            try:
                r = json.loads(f.read_text())
            except json.JSONDecodeError as e:
                raise ConfigError(f"{f}:{e.lineno}:{e.colno}: not JSON: {e.msg}") from e
            if "pairs" not in r or "variant" not in r:
                raise ConfigError(f"{f}: not a palop evaluation result (no 'pairs' / 'variant')")
            out.setdefault(r["variant"], []).append(r)
    return out


def build_table(results: dict[str, list[dict]]) -> dict:
    """Rows per property and type: G, T, precision, recall for each variant present."""
    variants = [v for v in ("nd", "gtd", "offline") if v in results] + sorted(set(results) - {"nd", "gtd", "offline"})
    agg = {v: aggregate_scenes(results[v]) for v in variants}
    pairs = sorted({k for a in agg.values() for k in a["pairs"]}, key=lambda k: (k.split(":")[1], k.split(":")[0]))
    return {"variants": variants, "aggregated": agg, "pairs": pairs}


def _f(x, nd=2) -> str:
    return "-" if x is None else (f"{x:.{nd}f}" if isinstance(x, float) else str(x))


def render_table(tab: dict, fmt: str = "md", with_paper: bool = False, f1: bool = False) -> str:
    """Render the table as Markdown, LaTeX or CSV, optionally beside the paper's numbers; ``f1`` adds
    each variant's F1 (the paper's table has precision and recall only). G is the support: |G[t,p]|."""
    scores = ("precision", "recall", "f1") if f1 else ("precision", "recall")
    if fmt not in ("md", "latex", "csv"):
        raise ConfigError(f"--format must be md, latex or csv, not {fmt!r}")
    vs, agg = tab["variants"], tab["aggregated"]
    paper = paper_table() if with_paper else None
    head = ["property", "type"]
    for col in ("G", "T", *scores):
        head += [f"{col} {v.upper()}" for v in vs]
        if paper and col in ("precision", "recall"):
            head += [f"{col} paper ND", f"{col} paper GTD"]
    rows = []
    present = {k.split(":")[1] for k in tab["pairs"]}
    # the paper's four properties in its order (all four, as its table has them), then any other domain's
    props = (list(PROPS) if present & set(PROPS) or not present else []) + sorted(present - set(PROPS))
    for prop in props:
        title = TITLE.get(prop, prop.capitalize())
        for k in [k for k in tab["pairs"] if k.split(":")[1] == prop]:
            t = k.split(":")[0]
            r = [title, t]
            for col in ("G", "T", *scores):
                for v in vs:
                    row = agg[v]["pairs"].get(k)
                    val = None if row is None else row.get(col)
                    if col == "G" and row is not None and row["precision"] is None:
                        val = None  # the paper leaves G out for pairs missing from T
                    r.append(_f(val))
                if paper and col in ("precision", "recall"):
                    pp = paper["pairs"].get(k, {})
                    r += [_f(pp.get(f"{col}_nd")), _f(pp.get(f"{col}_gtd"))]
            rows.append(r)
        r = [title, "Weighted avg"] + ["-"] * (2 * len(vs))
        for col in scores:
            r += [_f(agg[v]["weighted"].get(prop, {}).get(col)) for v in vs]
            if paper and col != "f1":
                w = paper["weighted"].get(prop, {})
                r += [_f(w.get(f"{col}_nd")), _f(w.get(f"{col}_gtd"))]
        rows.append(r)
    r = ["all", "Weighted avg"] + ["-"] * (2 * len(vs))
    for col in scores:
        r += [_f(agg[v]["weighted"]["all"].get(col)) for v in vs]
        if paper and col != "f1":
            r += ["-", "-"]
    rows.append(r)
    if fmt == "csv":
        import csv
        import io

        buf = io.StringIO()
        csv.writer(buf).writerows([head, *rows])
        return buf.getvalue()
    if fmt == "md":
        lines = ["| " + " | ".join(head) + " |", "|" + "|".join(["---"] * 2 + ["---:"] * (len(head) - 2)) + "|"]
        lines += ["| " + " | ".join(r) + " |" for r in rows]
        return "\n".join(lines) + "\n"
    esc = lambda s: s.replace("_", r"\_")  # noqa: E731
    lines = [
        r"\begin{tabular}{ll" + "r" * (len(head) - 2) + "}",
        r"\toprule",
        " & ".join(esc(h) for h in head) + r" \\",
        r"\midrule",
    ]
    prev = None
    for r in rows:
        if prev is not None and r[0] != prev:
            lines.append(r"\midrule")
        prev = r[0]
        lines.append(" & ".join(esc(c) for c in r) + r" \\")
    lines += [r"\bottomrule", r"\end{tabular}"]
    return "\n".join(lines) + "\n"
