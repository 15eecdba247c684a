"""The pre-registered targets read from the test run: each of docs/results/final/protocol.md's "What
counts as met" rows for ``palop``, its figure, its 95% interval and whether it is met.

The protocol's rule: a target is met when its point estimate reaches the figure; the interval is
reported beside it, and a target whose interval straddles the figure is within noise. The figures
and intervals are summary.json's (the bootstrap over scenes and the seeds within each). The one
relative target, GTD F1 over all present pairs at least 0.95 x the baseline's, is read as the
paired margin ``palop - 0.95 x offline`` by scene (met at >= 0), its interval from the same nested
bootstrap as the baseline comparison (each side's seeds, the baseline's G-train draws, redrawn
within each drawn scene); the ratio of the two means is given beside it. The aim (F1 at least the
baseline's) is summary.json's difference from the baseline.

    python studies/targets.py docs/results/final [--out FILE]      # a line a target; JSON to FILE

Writes ``{"targets": [...], "aim": {...}, "met": K, "of": N}`` (``--out``; default a scratch file)
and ends with ``RESULT met=K of=N within_noise=W``.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

from palop.errors import ConfigError

#: (variant, metric, figure, what): the protocol's table; ``relative``: a share of the baseline's
TARGETS = (
    ("palop-gtd", "coverage", 0.95, "GTD coverage"),
    ("palop-gtd", "f1_all_present_pairs", 0.95, "GTD F1 over all present pairs (x the baseline's)"),
    ("palop-gtd", "precision", 0.90, "GTD precision"),
    ("palop-nd", "coverage", 0.90, "ND coverage"),
    ("palop-nd", "precision", 0.81, "ND precision over learned pairs"),
    ("palop-nd", "recall", 0.71, "ND recall over learned pairs"),
)
RELATIVE = {("palop-gtd", "f1_all_present_pairs")}
BASELINE = "offline"


def _verdict(x: float, figure: float, ci: list[float] | None) -> dict:
    return {
        "met": bool(x >= figure),
        "within_noise": bool(ci is not None and ci[0] < figure < ci[1]),  # the interval straddles it
    }


def relative_margin(cells: list[dict], variant: str, metric: str, share: float, against: str = BASELINE) -> dict:
    """``variant - share x against`` paired by scene (each scene's mean over its seeds or draws): the
    mean margin and its nested-bootstrap interval, and the ratio of the two means over those scenes."""
    import numpy as np

    from palop.evaluate.metrics import nested_bootstrap_ci
    from palop.experiments.summary import RESAMPLES, cell_scores

    def by_scene(v: str) -> dict[str, list[float]]:
        out: dict[str, list[float]] = {}
        for c in cells:
            if c["variant"] == v and (x := (c.get("scores") or cell_scores(c["evaluation"]))[metric]) is not None:
                out.setdefault(c["scene"], []).append(float(x))
        return out

    a, b = by_scene(variant), by_scene(against)
    scenes = sorted(set(a) & set(b))
    if not scenes:
        raise ConfigError(f"no scene has both {variant} and {against} cells scored on {metric}")
    ma = float(np.mean([np.mean(a[s]) for s in scenes]))
    mb = float(np.mean([np.mean(b[s]) for s in scenes]))
    ci = nested_bootstrap_ci([a[s] for s in scenes], against=[[share * x for x in b[s]] for s in scenes], n=RESAMPLES)
    return {"scenes": len(scenes), "margin": ma - share * mb, "margin_ci95": ci, "ratio": ma / mb if mb else None}


def read_targets(summary: dict, cells: list[dict]) -> dict:
    """Every target's entry (figure, value, interval, met, within noise) and the aim."""
    vs = summary.get("variants", {})
    rows = []
    for variant, metric, figure, what in TARGETS:
        r = vs.get(variant)
        if r is None or r.get(metric) is None:
            raise ConfigError(f"summary.json has no {metric} of {variant}: is it the test run's?")
        row = {"target": what, "variant": variant, "metric": metric, "figure": figure}
        if (variant, metric) in RELATIVE:
            m = relative_margin(cells, variant, metric, figure)
            row.update(value=m["ratio"], margin=m["margin"], ci95=m["margin_ci95"], reads="margin")
            row.update(_verdict(m["margin"], 0.0, m["margin_ci95"]))
        else:
            row.update(value=r[metric], ci95=r.get(metric + "_ci95"), reads="value")
            row.update(_verdict(r[metric], figure, row["ci95"]))
        rows.append(row)
    d = (summary.get("against_offline") or {}).get("palop-gtd") or {}
    aim = {
        "target": "GTD F1 over all present pairs >= the baseline's (the aim)",
        "difference": d.get("f1_all_present_pairs"),
        "ci95": d.get("f1_all_present_pairs_ci95"),
    }
    if aim["difference"] is not None:
        aim.update(_verdict(aim["difference"], 0.0, aim["ci95"]))
    return {
        "targets": rows,
        "aim": aim,
        "met": sum(r["met"] for r in rows),
        "of": len(rows),
        "within_noise": sum(r["within_noise"] for r in rows),
    }


def _ci(ci) -> str:
    return f"[{ci[0]:.3f}, {ci[1]:.3f}]" if ci else "[-]"


def render(result: dict) -> str:
    """The targets as a Markdown table: figure, value, interval, verdict."""
    lines = ["| target | figure | palop | 95% interval | verdict |", "|---|---:|---:|---|---|"]
    for r in result["targets"]:
        verdict = ("met" if r["met"] else "not met") + (", within noise" if r["within_noise"] else "")
        if r["reads"] == "margin":
            value = f"{r['value']:.3f} x (margin {r['margin']:+.3f})"
            fig = f">= {r['figure']:.2f} x baseline"
        else:
            value, fig = f"{r['value']:.3f}", f">= {r['figure']:.2f}"
        lines.append(f"| {r['target']} | {fig} | {value} | {_ci(r['ci95'])} | {verdict} |")
    a = result["aim"]
    if a.get("difference") is not None:
        verdict = ("reached" if a["met"] else "not reached") + (", within noise" if a["within_noise"] else "")
        lines.append(f"| {a['target']} | >= +0.000 | {a['difference']:+.3f} | {_ci(a['ci95'])} | {verdict} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "final", type=Path, help="the test run's folder: summary.json and cells.csv.gz (docs/results/final)"
    )
    ap.add_argument("--out", type=Path, default=Path(tempfile.gettempdir()) / "palop-targets.json")
    a = ap.parse_args(argv)
    from palop.experiments.summary import load_cells

    try:
        if not (a.final / "summary.json").exists():
            raise ConfigError(f"{a.final / 'summary.json'}: not there (the test run writes it once every scene is in)")
        summary = json.loads((a.final / "summary.json").read_text())
        result = read_targets(summary, load_cells(a.final))
    except ConfigError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    a.out.parent.mkdir(parents=True, exist_ok=True)
    a.out.write_text(json.dumps(result, indent=1, sort_keys=True) + "\n")
    print(render(result), end="")
    print(f"(JSON: {a.out})")
    print(f"RESULT met={result['met']} of={result['of']} within_noise={result['within_noise']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
