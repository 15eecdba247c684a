"""Detector-noise sweep: weighted precision and recall of the learned classifiers against detector noise.

For each noise level x, the agent runs with ``noisy:x`` (misses, false positives and type confusions
at rate x, box jitter x/2) on the same scene and seed, its classifiers are trained and scored on the
same G. Results as JSON, then a plot.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Callable

__all__ = ["noise_sweep", "plot_sweep"]


def noise_sweep(scene: str, levels: list[float], out: Path, iterations: int = 2000, seed: int = 0,
                gt_poses: int = 600, classifier: str = "efficientnet-lite0-linear", pairs: str = "all",
                progress: Callable[[str], None] | None = None) -> dict:
    from ..agent import AgentConfig, run_agent
    from ..agent.run import load_pairs
    from ..evaluate.evaluation import evaluate_run
    from ..evaluate.groundtruth import collect_gt
    from ..learn.train import train_run

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    gt = out / "G"
    if not (gt / "complete").exists():
        collect_gt(scene, gt, poses=gt_poses, seed=7)
        (gt / "complete").write_text("")
    rows = []
    for x in levels:
        d = out / f"noise-{x:g}"
        spec = "gt" if x == 0 else f"noisy:{x:g}"
        if not (d / "evaluation.json").exists():
            if not (d / "summary.json").exists():
                run_agent(AgentConfig(scene=scene, seed=seed, iterations=iterations, detector=spec), d,
                          load_pairs(pairs), classifier=classifier, resume=(d / "config.json").exists())
            train_run(d, workers=1)
            evaluate_run(d, gt, variant=f"noise-{x:g}")
        ev = json.loads((d / "evaluation.json").read_text())
        s = json.loads((d / "summary.json").read_text())
        w = ev["weighted"]["all"]
        rows.append({"noise": x, "detector": spec, "precision": w["precision"], "recall": w["recall"], "f1": w["f1"],
                     "pairs_scored": w["pairs"], "samples": s["samples"], "label_accuracy": s["label_accuracy"],
                     "objects": len(s["objects"])})
        if progress:
            progress(f"noise {x:g}: P {w['precision']} R {w['recall']} over {w['pairs']} pairs")
    res = {"scene": scene, "iterations": iterations, "seed": seed, "rows": rows}
    (out / "sweep.json").write_text(json.dumps(res, indent=1))
    plot_sweep(res, out / "sweep.png")
    return res


def plot_sweep(res: dict, path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    xs = [r["noise"] for r in res["rows"]]
    fig, ax = plt.subplots(figsize=(6, 4))
    for k in ("precision", "recall", "f1"):
        ax.plot(xs, [r[k] if r[k] is not None else float("nan") for r in res["rows"]], "o-", label=f"weighted {k}")
    ax.plot(xs, [r["label_accuracy"] if r["label_accuracy"] is not None else float("nan") for r in res["rows"]],
            "k--", label="label accuracy of T")
    for r in res["rows"]:  # how many pairs each point stands on
        ax.annotate(f"{r['pairs_scored']} pairs, {r['samples']} samples", (r["noise"], 0.05), fontsize=7, rotation=90,
                    ha="center", va="bottom")
    ax.set_xlabel("detector noise (miss, false positive, confusion rate; jitter half)")
    ax.set_ylim(0, 1.05)
    ax.set_title(f"{res['scene']}, {res['iterations']} iterations")
    ax.legend(fontsize=8)
    fig.savefig(path, dpi=100, bbox_inches="tight")
    plt.close(fig)
    return Path(path)
