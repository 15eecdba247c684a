"""Detector-noise sweep: weighted precision and recall of the learned classifiers against detector noise.

For each noise level x, the agent runs with ``noisy:x`` (misses, false positives and type confusions
at rate x, box jitter x/2) on the same scene and seed, its classifiers are trained and scored on the
same G. Results as JSON, then a plot.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

from ..config import RunConfig

__all__ = ["noise_sweep", "plot_sweep"]


def noise_sweep(
    scene: str,
    levels: list[float],
    out: Path,
    base: RunConfig | None = None,
    progress: Callable[[str], None] | None = None,
) -> dict:
    """Run one scene at each noise level (same seed, same G) and score it; JSON, then a plot.

    ``base`` is every run's config (a method resolved with its settings; default: the ``palop``
    method); each level sets the scene and the detector on it."""
    from dataclasses import replace

    from ..config import DetectorConfig, resolve
    from ..pipeline import run_scene
    from ..rundir import RunDir

    base = base or resolve()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for x in levels:
        spec = "gt" if x == 0 else f"noisy:{x:g}"
        rc = replace(base, env=replace(base.env, scene=scene), detector=DetectorConfig.from_spec(spec))
        rd = RunDir(out / f"noise-{x:g}" / "run")
        if not rd.evaluation.exists():
            run_scene(rc, out / f"noise-{x:g}", gt=out / "G", variant=f"noise-{x:g}")
        ev, s = rd.read_json(rd.evaluation), rd.read_json(rd.summary)
        w = ev["weighted"]["all"]
        rows.append(
            {
                "noise": x,
                "detector": spec,
                "precision": w["precision"],
                "recall": w["recall"],
                "f1": w["f1"],
                "pairs_scored": w["pairs"],
                "samples": s["samples"],
                "label_accuracy": s["label_accuracy"],
                "objects": len(s["objects"]),
            }
        )
        if progress:
            progress(f"noise {x:g}: P {w['precision']} R {w['recall']} over {w['pairs']} pairs")
    res = {"scene": scene, "iterations": base.agent.budget.iterations, "seed": base.agent.seed, "rows": rows}
    (out / "sweep.json").write_text(json.dumps(res, indent=1))
    plot_sweep(res, out / "sweep.png")
    return res


def plot_sweep(res: dict, path: Path) -> Path:
    """Plot weighted precision and recall against the noise level."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    xs = [r["noise"] for r in res["rows"]]
    fig, ax = plt.subplots(figsize=(6, 4))
    for k in ("precision", "recall", "f1"):
        ax.plot(xs, [r[k] if r[k] is not None else float("nan") for r in res["rows"]], "o-", label=f"weighted {k}")
    ax.plot(
        xs,
        [r["label_accuracy"] if r["label_accuracy"] is not None else float("nan") for r in res["rows"]],
        "k--",
        label="label accuracy of T",
    )
    for r in res["rows"]:  # how many pairs each point stands on
        ax.annotate(
            f"{r['pairs_scored']} pairs, {r['samples']} samples",
            (r["noise"], 0.05),
            fontsize=7,
            rotation=90,
            ha="center",
            va="bottom",
        )
    ax.set_xlabel("detector noise (miss, false positive, confusion rate; jitter half)")
    ax.set_ylim(0, 1.05)
    ax.set_title(f"{res['scene']}, {res['iterations']} iterations")
    ax.legend(fontsize=8)
    fig.savefig(path, dpi=100, bbox_inches="tight")
    plt.close(fig)
    return Path(path)
