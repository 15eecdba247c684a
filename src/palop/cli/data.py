"""Commands over a run's data: its dataset T, ground-truth sets G, training, evaluation, the tables."""

from __future__ import annotations

from pathlib import Path

import typer

from ..config import DEFAULT_CLASSIFIER, G_SEED
from ..rundir import RunDir
from .common import app, fail, handled

CLASSIFIER = typer.Option(
    DEFAULT_CLASSIFIER,
    "--classifier",
    help="classifier kind (see `palop classifiers`), options after a colon: KIND:balance=objects,linear_weight_decay=0.1",
)
dataset_app = typer.Typer(no_args_is_help=True, help="A run's dataset T[t,p]: counts, export.")
app.add_typer(dataset_app, name="dataset")


@dataset_app.command("export")
@handled
def dataset_export(
    run_dir: Path = typer.Argument(..., help="run directory"),
    imagefolder: Path = typer.Option(..., "--imagefolder", help="output directory (ImageFolder layout)"),
    link: bool = typer.Option(False, "--link", help="hard-link instead of copying"),
) -> None:
    """Export a run's crops as DIR/TYPE-PROP/VALUE/*.png."""
    from ..learn import Dataset

    if not RunDir(run_dir).dataset.exists():
        raise fail(f"no dataset in {run_dir} (expected {RunDir(run_dir).dataset})")
    ds = Dataset(run_dir)
    try:
        n = ds.export_imagefolder(imagefolder, link=link)
    finally:
        ds.close()
    typer.echo(f"exported {n} samples to {imagefolder}")


@dataset_app.command("stats")
@handled
def dataset_stats(run_dir: Path = typer.Argument(..., help="run directory")) -> None:
    """Samples per pair and value, and the label audit."""
    from ..learn import Dataset

    if not RunDir(run_dir).dataset.exists():
        raise fail(f"no dataset in {run_dir} (expected {RunDir(run_dir).dataset})")
    ds = Dataset(run_dir)
    try:
        c = ds.counts()
        for t, p in sorted({(t, p) for t, p, _ in c}):
            typer.echo(f"{t:14s} {p:8s} +{c.get((t, p, True), 0):5d} -{c.get((t, p, False), 0):5d}")
        ok, n = ds.label_accuracy()
        typer.echo(
            f"total {len(ds)}; labels matching the simulator: {ok}/{n}" + (f" ({ok / n * 100:.2f}%)" if n else "")
        )
    finally:
        ds.close()


@app.command("collect-gt")
@handled
def collect_gt_cmd(
    scene: str = typer.Option(..., "--scene", help="scene name"),
    out: Path = typer.Option(..., "--out", help="directory for the ground-truth set"),
    poses: int = typer.Option(600, "--poses", min=1, help="random poses to take"),
    seed: int = typer.Option(G_SEED, "--seed", min=0, max=2**31 - 1, help="a different seed gives a disjoint set"),
    env: str = typer.Option("household", "--env", help="a simulator environment (see `palop envs`)"),
    design: str = typer.Option(
        "redraw",
        "--design",
        help="redraw (the paper's: every object's values drawn again every 5 poses) or natural "
        "(the scene's values kept, one object's property changed every 25 poses)",
    ),
) -> None:
    """Collect a ground-truth set G[t,p] of a scene: random poses, labels from the simulator."""
    from rich.progress import Progress

    from ..evaluate.groundtruth import collect_gt

    with Progress() as bar:
        task = bar.add_task("poses", total=poses)
        counts = collect_gt(
            scene,
            out,
            poses=poses,
            seed=seed,
            env=env,
            design=design,
            progress=lambda k, n, s: bar.update(task, completed=k, description=f"poses ({s} crops)"),
        )
    typer.echo(f"wrote {out}: {sum(counts.values())} samples over {len({k.rsplit(':', 1)[0] for k in counts})} pairs")


@app.command()
@handled
def train(
    run_dir: Path = typer.Argument(..., help="run directory (or a ground-truth set, for the baseline)"),
    classifier: str = CLASSIFIER,
    epochs: int | None = typer.Option(
        None,
        "--epochs",
        min=1,
        help="training passes: epochs of the fine-tuned kinds (default 10), full-batch steps of the linear head (300)",
    ),
    lr: float | None = typer.Option(
        None, "--lr", help="learning rate (default 1e-4 for the fine-tuned kinds, 1e-2 for the linear head)"
    ),
    input_size: int = typer.Option(96, "--input-size", help="crops are resized to this square, pixels"),
    balance: str | None = typer.Option(
        None,
        "--balance",
        help="weigh training crops: none, classes (both values alike), objects (each object alike), "
        "objects+classes (default: the classifier's default)",
    ),
    workers: int | None = typer.Option(None, "--workers", min=1, help="parallel trainings (default: 2 on 2+ cores)"),
) -> None:
    """Train rho[t,p] for every pair with both values in the run's T; models go to RUN/models."""
    from ..learn.classifiers import ClassifierConfig
    from ..learn.train import train_run

    cfg = ClassifierConfig.from_flags(classifier, epochs, lr, input_size, balance)
    cfg.validate()
    res = train_run(
        run_dir,
        cfg,
        workers=workers,
        progress=lambda r: typer.echo(
            f"  {r['pair']:28s} +{r['positives']:5d} -{r['negatives']:5d} "
            + (
                f"trained in {r['seconds']:.1f} s, last loss {r['history'][-1]['loss']:.3f}"
                if r.get("trained")
                else r.get("reason", "")
            )
        ),
    )
    typer.echo(f"trained {sum(r.get('trained', False) for r in res)} classifiers in {run_dir / 'models'}")


@app.command()
@handled
def evaluate(
    run_dir: Path = typer.Argument(..., help="run directory with trained models"),
    gt: Path = typer.Option(..., "--gt", help="ground-truth set of the same scene (palop collect-gt)"),
    variant: str | None = typer.Option(None, "--variant", help="nd, gtd or offline (default: from the detector)"),
) -> None:
    """Precision, recall, F1 per pair on G; writes RUN/evaluation.json and prints the table."""
    from ..evaluate.evaluation import evaluate_run
    from ..evaluate.table import build_table, render_table

    res = evaluate_run(run_dir, gt, variant)
    typer.echo(render_table(build_table({res["variant"]: [res]}), "md", f1=True))
    typer.echo("G: the support (crops of the pair in the ground-truth set); T: the run's samples of it")
    typer.echo(f"wrote {run_dir / 'evaluation.json'}")


@app.command()
@handled
def baseline(
    train_gt: Path = typer.Argument(..., help="a second ground-truth set of the scene (another --seed)"),
    gt: Path = typer.Option(..., "--gt", help="the ground-truth set to evaluate on"),
    classifier: str = CLASSIFIER,
) -> None:
    """The offline baseline: train on one ground-truth set, evaluate on another."""
    from ..evaluate.evaluation import offline_baseline
    from ..learn.classifiers import ClassifierConfig

    res = offline_baseline(train_gt, gt, ClassifierConfig.from_spec(classifier))
    w = res["weighted"]["all"]
    typer.echo(
        f"offline baseline: weighted precision {w['precision']:.3f}, recall {w['recall']:.3f} over {w['pairs']} pairs"
        if w["pairs"]
        else "offline baseline: no pair with both values"
    )


@app.command()
@handled
def table(
    results: list[Path] = typer.Argument(..., help="evaluation.json files or directories holding them"),
    fmt: str = typer.Option("md", "--format", help="md, latex or csv"),
    with_paper: bool = typer.Option(False, "--with-paper", help="the paper's Table 2 numbers beside palop's"),
    out: Path | None = typer.Option(None, "-o", "--out", help="write the table to this file (default: print it)"),
    f1: bool = typer.Option(False, "--f1", help="add each variant's F1 (the paper's table has P and R only)"),
) -> None:
    """The paper's Table 2 from evaluation results (ND, GTD, offline), averaged over scenes; G is the support."""
    from ..evaluate.table import build_table, load_results, render_table

    text = render_table(build_table(load_results(results)), fmt, with_paper, f1)
    if out:
        out.write_text(text)
        typer.echo(f"wrote {out}")
    else:
        typer.echo(text)
