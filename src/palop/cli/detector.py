"""Commands of the learned object detector (the paper's ND): collect data, train, evaluate."""

from __future__ import annotations

from pathlib import Path

import typer

from .common import app, handled

detector_app = typer.Typer(no_args_is_help=True, help="The learned object detector (the ND variant).")
app.add_typer(detector_app, name="detector")


@detector_app.command("collect")
@handled
def detector_collect(
    split: str = typer.Option("train", "--split", help="train, val or test"),
    out: Path | None = typer.Option(None, "--out", help="default data/detection/SPLIT"),
    frames: int = typer.Option(50, "--frames", min=1, help="frames a scene"),
    seed: int = typer.Option(0, "--seed", min=0, max=2**31 - 1, help="seed of the poses (another seed, other frames)"),
) -> None:
    """Images with boxes and types from the simulator's masks, as COCO JSON."""
    from rich.progress import Progress

    from ..learn.detection import collect_detection_data

    out = out or Path("data/detection") / split
    with Progress() as bar:
        task = bar.add_task(f"{split} frames", total=None)
        r = collect_detection_data(
            split, out, frames, seed=seed, progress=lambda k, n: bar.update(task, completed=k, total=n)
        )
    typer.echo(f"wrote {out}: {r['images']} images, {r['annotations']} boxes, {r['scenes']} scenes")


@detector_app.command("train")
@handled
def detector_train(
    data: list[Path] = typer.Option(
        [Path("data/detection/train")], "--data", help="a COCO folder; repeat to train on several"
    ),
    out: Path = typer.Option(
        Path("models/detector/detector.pt"),
        "--out",
        help="weights file to write (its metadata beside it as .json); used only where you name it",
    ),
    epochs: int = typer.Option(10, "--epochs", min=1, help="passes over the data (ends early at --max-minutes)"),
    batch_size: int = typer.Option(8, "--batch-size", min=1, help="images a step"),
    lr: float = typer.Option(1e-3, "--lr", help="the learning rate at the start of the schedule"),
    threads: int = typer.Option(2, "--threads", min=1, help="torch threads"),
    max_minutes: float | None = typer.Option(
        None,
        "--max-minutes",
        help="train this long, whatever --epochs says (the learning rate anneals over the time)",
    ),
    arch: str = typer.Option("p2", "--arch", help="p2 (strides 4-32) or p3 (strides 8-32)"),
) -> None:
    """Train the detector (FCOS on EfficientNet-Lite0) on a COCO folder."""
    from ..learn.detection import train_detector

    meta = train_detector(
        data,
        out,
        epochs,
        batch_size,
        lr,
        threads,
        max_seconds=max_minutes * 60 if max_minutes else None,
        arch=arch,
        progress=lambda r: typer.echo(f"  epoch {r['epoch']}: loss {r['loss']:.3f}, {r['images_per_s']:.1f} images/s"),
    )
    typer.echo(f"wrote {out} ({meta['seconds'] / 60:.1f} min, {meta['epochs_run']} epochs)")
    typer.echo(f"  evaluate it: palop detector eval --weights {out}; use it: palop run --detector learned:{out}")


@detector_app.command("eval")
@handled
def detector_eval(
    weights: Path | None = typer.Option(None, "--weights", help="weights file (default: the ones palop ships)"),
    data: Path = typer.Option(
        Path("data/detection/val"),
        "--data",
        help="COCO folder of the validation scenes (collected first when the default is missing)",
    ),
    quick: bool = typer.Option(False, "--quick", help="the first 100 images, and nothing written"),
    threads: int = typer.Option(2, "--threads", min=1, help="torch threads"),
    out: Path | None = typer.Option(
        None,
        "--out",
        help="where to keep the metrics (default: beside your weights; detector-eval.json for palop's own)",
    ),
    size: int | None = typer.Option(
        None, "--size", min=32, max=1024, help="the side frames are resized to inside the model (default: its own)"
    ),
    at: list[float] = typer.Option(
        [], "--at", min=0.0, max=1.0, help="also precision, recall and recall by box size at this score (repeatable)"
    ),
) -> None:
    """COCO mAP@0.5 and per-type recall on a COCO folder (the validation scenes), and frames a second."""
    from ..learn.detection import ensure_val_data, evaluate_detector, record_eval
    from ..perception.learned import default_weights, is_packaged, read_meta

    weights = weights or default_weights()
    typer.echo(f"weights: {weights}" + (" (palop's own)" if is_packaged(weights) else ""))
    ensure_val_data(data, say=typer.echo)
    r = evaluate_detector(weights, data, 100 if quick else None, threads, at=at, size=size)
    for t, v in sorted(r["per_type"].items()):
        typer.echo(f"  {t:14s} AP50 {v['ap50']:.3f}  recall {v['recall']:.3f}  ({v['instances']} boxes)")
    th = r["best_f1_threshold"]
    # the agent's threshold is the F1-best of the evaluation kept beside the weights: this one when it
    # is written there (your own weights, no --out), else the one recorded before (palop's own: never written)
    recorded = read_meta(weights).get("eval", {}).get("best_f1_threshold", {}).get("score")
    # an evaluation at another size than the model's is no threshold for the agent: kept only with --out
    resized = size is not None and size != r["size_trained"]
    keep = not quick and (out is not None or not resized)
    if keep and out is None and not is_packaged(weights):
        says = "recorded with the weights: the agent's threshold"
    elif recorded is not None:
        says = f"the agent uses the one recorded with the weights, {recorded:.2f}"
    else:
        says = "the agent uses 0.4 (no evaluation is recorded with the weights)"
    typer.echo(
        f"  best F1 {th['f1']:.3f} at score {th['score']:.2f} (precision {th['precision']:.3f}, "
        f"recall {th['recall']:.3f}); {says}"
    )
    for a in r.get("at", []):
        sizes = ", ".join(
            f"{k} px {v['recall']:.2f}" for k, v in a["recall_by_size"].items() if v["recall"] is not None
        )
        typer.echo(
            f"  at score {a['score']:.2f}: precision {a['precision']:.3f}, recall {a['recall']:.3f}, "
            f"F1 {a['f1']:.3f}; recall by box side: {sizes}"
        )
    if keep:
        where = record_eval(weights, r, data, out)
        typer.echo(f"  kept in {where}" if where else f"  (could not write beside {weights})")
    elif resized and not quick:
        typer.echo(f"  not kept: at --size {size} (the model's is {r['size_trained']}) only with --out")
    typer.echo(f"RESULT map50={r['map50']:.3f} detector_fps={r['fps']:.1f}")
