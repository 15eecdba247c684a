"""The HTML report of a run: one self-contained file (images inline), plots with matplotlib.

Sections: what the run did; the paper's table for this run (when evaluated); sample crops per pair
(positives and negatives of T; right and wrong predictions on G); labels collected over iterations;
training curves; the map and the agent's path.
"""

from __future__ import annotations

import base64
import html
import io
import json
from pathlib import Path

import numpy as np

from ..errors import ConfigError
from ..rundir import RunDir

__all__ = ["write_report", "screenshot"]


def _png(fig) -> str:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90, bbox_inches="tight")
    import matplotlib.pyplot as plt

    plt.close(fig)
    return "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode()


def _inside(root: Path, rel: str) -> Path:
    """A crop file named by a result file, refused when it lies outside ``root/images``."""
    p = (Path(root) / rel).resolve()
    if not p.is_relative_to((Path(root) / "images").resolve()):
        raise ConfigError(f"evaluation names a crop outside {root}/images: {rel!r}")
    return p


def _img(path: Path, size: int = 72) -> str:
    from PIL import Image

    im = Image.open(path).convert("RGB")
    im.thumbnail((size, size))
    sq = Image.new("RGB", (size, size), (255, 255, 255))  # every crop in the same square
    sq.paste(im, ((size - im.width) // 2, (size - im.height) // 2))
    im = sq
    buf = io.BytesIO()
    im.save(buf, format="PNG")
    return (
        f'<img src="data:image/png;base64,{base64.b64encode(buf.getvalue()).decode()}" width="{size}" height="{size}">'
    )


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def write_report(run_dir: Path, out: Path | None = None, max_crops: int = 8) -> Path:
    """Write the run's self-contained HTML report (table, crops, label curves, training curves, map)."""
    from ..learn.datasets import Dataset

    run_dir = Path(run_dir)
    rd = RunDir(run_dir)
    if not rd.dataset.exists():
        raise ConfigError(f"{run_dir} is not a run directory (no dataset.sqlite)")
    out = Path(out) if out else rd.report
    summary = rd.read_json(rd.summary) if rd.summary.exists() else {}
    ev = rd.read_json(rd.evaluation) if rd.evaluation.exists() else None
    plt = _plt()
    T = Dataset(run_dir)
    parts = [f"<h1>palop run {html.escape(run_dir.name)}</h1>"]
    try:
        cfg = rd.run_config()
        acc = summary.get("label_accuracy")
        parts.append(
            "<h2>The run</h2><ul>"
            + "".join(
                f"<li>{html.escape(str(k))}: {html.escape(str(v))}</li>"
                for k, v in [
                    ("scene", cfg.env.scene if cfg else "-"),
                    ("environment", cfg.env.name if cfg else "-"),
                    ("detector", cfg.detector.spec if cfg else "-"),
                    ("stopped on", summary.get("stop")),
                    ("iterations", summary.get("iterations")),
                    ("wall time (s)", summary.get("seconds")),
                    ("plans", summary.get("plans")),
                    ("objects anchored", len(summary.get("objects", {}))),
                    ("samples", len(T)),
                    ("label audit", f"{acc * 100:.2f}% of {summary.get('labels_audited')}" if acc is not None else "-"),
                    ("pairs learned", ", ".join(summary.get("learned", [])) or "-"),
                ]
            )
            + "</ul>"
        )
        # --- the table -----------------------------------------------------------------------
        if ev:
            from .table import build_table, render_table

            md = render_table(build_table({ev["variant"]: [ev]}), "csv").strip().splitlines()
            rows = [r.split(",") for r in md]
            parts.append(
                f"<h2>Precision and recall on G ({html.escape(ev['variant'].upper())}, {html.escape(str(ev.get('classifier')))})</h2>"
                "<table><tr>"
                + "".join(f"<th>{html.escape(c)}</th>" for c in rows[0])
                + "</tr>"
                + "".join("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in r) + "</tr>" for r in rows[1:])
                + "</table>"
            )
        else:
            parts.append(
                "<p>Not evaluated yet: <code>palop evaluate RUN --gt DIR</code> adds precision and recall.</p>"
            )
        # --- crops -----------------------------------------------------------------------------
        G = None
        if ev and RunDir(ev["gt"]).dataset.exists():
            G = Path(ev["gt"])
        parts.append("<h2>Crops per pair</h2>")
        counts = T.counts()
        for t, p in sorted({(t, p) for t, p, _ in counts}):
            ss = T.samples(t, p)
            pos = [s for s in ss if s.positive][:: max(1, sum(s.positive for s in ss) // max_crops)][:max_crops]
            neg = [s for s in ss if not s.positive][:: max(1, sum(not s.positive for s in ss) // max_crops)][:max_crops]
            parts.append(
                f"<h3>{html.escape(t)} {html.escape(p)}</h3><div>T, {html.escape(p)}: "
                + "".join(_img(T.file_path(s.file)) for s in pos)
                + "</div>"
                f"<div>T, not {html.escape(p)}: " + "".join(_img(T.file_path(s.file)) for s in neg) + "</div>"
            )
            if ev and G is not None and f"{t}:{p}" in ev["pairs"]:
                r = ev["pairs"][f"{t}:{p}"]
                if r.get("right") is not None:
                    parts.append(
                        "<div>G, right: " + "".join(_img(_inside(G, f)) for f in r["right"][:max_crops]) + "</div>"
                        "<div>G, wrong: " + "".join(_img(_inside(G, f)) for f in r["wrong"][:max_crops]) + "</div>"
                    )
        # --- labels over iterations -------------------------------------------------------------
        rows = T.db.execute("SELECT segment, step, type, prop, positive FROM samples ORDER BY segment, step").fetchall()
        if rows:
            fig, ax = plt.subplots(figsize=(9, 4))
            series: dict[str, list] = {}
            for _seg, step, t, p, _pos in rows:
                series.setdefault(f"{t} {p}", []).append(step)
            for k, steps in sorted(series.items(), key=lambda kv: -len(kv[1]))[:12]:
                ax.plot(steps, np.arange(1, len(steps) + 1), label=k)
            ax.set_xlabel("iteration")
            ax.set_ylabel("samples in T")
            ax.legend(fontsize=7, ncol=2)
            ax.set_title("labels collected over iterations (12 largest pairs)")
            parts.append(f'<h2>Labels over iterations</h2><img src="{_png(fig)}">')
        # --- training curves --------------------------------------------------------------------
        hist = sorted(rd.models.glob("*.json")) if rd.models.exists() else []
        if hist:
            fig, ax = plt.subplots(figsize=(9, 4))
            for h in hist:
                rec = json.loads(h.read_text())
                hh = rec.get("history", [])
                if hh:
                    ax.plot([x["epoch"] for x in hh], [x["loss"] for x in hh], label=rec["pair"])
            ax.set_xlabel("epoch")
            ax.set_ylabel("training loss")
            ax.legend(fontsize=7, ncol=2)
            parts.append(f'<h2>Training curves</h2><img src="{_png(fig)}">')
        # --- the map and the path ---------------------------------------------------------------
        maps = rd.maps()
        if maps:
            m = rd.load_map(maps[-1])
            g = m["grid"]
            ii, jj = np.nonzero(g)
            if len(ii):
                i0, i1, j0, j1 = max(ii.min() - 5, 0), ii.max() + 5, max(jj.min() - 5, 0), jj.max() + 5
                sub = g[i0:i1, j0:j1].T
                fig, ax = plt.subplots(figsize=(6, 6))
                cmap = plt.matplotlib.colors.ListedColormap(["#dddddd", "#ffffff", "#333333"])
                res, x0, y0 = float(m["res"]), float(m["x0"]), float(m["y0"])
                ext = [x0 + i0 * res, x0 + i1 * res, y0 + j0 * res, y0 + j1 * res]
                ax.imshow(sub, origin="lower", cmap=cmap, vmin=0, vmax=2, extent=ext)
                path = m["path"]
                ax.plot(path[:, 0], path[:, 1], "-", color="tab:blue", lw=0.8, alpha=0.7)
                ax.plot(path[0, 0], path[0, 1], "go", label="start")
                ax.plot(path[-1, 0], path[-1, 1], "rs", label="end")
                for name, pos in zip(m["anchor_names"], m["anchor_pos"]):
                    ax.plot(pos[0], pos[1], "x", color="tab:orange")
                    ax.annotate(str(name), pos[:2], fontsize=6)
                ax.set_title("occupancy map (white free, dark occupied), the path, the anchors")
                ax.legend(fontsize=7)
                parts.append(f'<h2>Map and path</h2><img src="{_png(fig)}">')
    finally:
        T.close()
    style = (
        "body{font-family:sans-serif;max-width:1100px;margin:auto}table{border-collapse:collapse;font-size:12px}"
        "td,th{border:1px solid #ccc;padding:2px 6px}img{margin:1px}"
    )
    from ..safeio import atomic_write

    return atomic_write(
        out,
        f"<!doctype html><html><head><meta charset='utf-8'><title>palop {html.escape(run_dir.name)}</title>"
        f"<style>{style}</style></head><body>{''.join(parts)}</body></html>",
    )


def screenshot(page: Path, out: Path, width: int = 1200, height: int | None = None, fragment: str = "") -> Path:
    """Render a page with headless Chromium (Debian's ``chromium``) and save a PNG (the whole page when ``height`` is None)."""
    from .browser import screenshot as shot

    return shot(page, out, width, height, fragment)
