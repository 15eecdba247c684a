"""Commands of experiments: run a protocol (scenes x methods x detectors x seeds), score it again,
compare two, break a gap down, and the detector-noise sweep."""

from __future__ import annotations

import json
from pathlib import Path

import typer

from ..errors import ConfigError
from ..rundir import RunDir
from .common import CONFIG, METHOD, SET, app, f2, fail, handled, resolve_run

experiment_app = typer.Typer(no_args_is_help=True, help="Experiments: the paper's protocol, locally or on Ray.")
app.add_typer(experiment_app, name="experiment")


def _names(text: str | None, flag: str) -> list[str] | None:
    if text is None:
        return None
    out = [x.strip() for x in text.split(",") if x.strip()]
    if not out:
        raise fail(f"{flag} {text!r}: give names, comma-separated")
    return out


def _keep(result: dict, path: Path | None) -> None:
    """``--json FILE``: the result as data too."""
    if path is not None:
        path.write_text(json.dumps(result, indent=1))
        typer.echo(f"wrote {path}")


@experiment_app.command("run")
@handled
def experiment_run(
    config: Path = typer.Argument(..., help="experiment config (TOML), e.g. experiments/final.toml"),
    executor: str = typer.Option("local", "--executor", help="local (process pool) or ray"),
    address: str | None = typer.Option(None, "--address", help="Ray cluster address"),
    workers: int | None = typer.Option(None, "--workers", min=1, max=512, help="parallel cells (default: the cores)"),
    out: Path | None = typer.Option(None, "--out", help="the experiment's folder instead of [experiment] out"),
    scenes: str | None = typer.Option(
        None, "--scenes", help="run only these scenes (names or splits, comma-separated)"
    ),
    iterations: int | None = typer.Option(
        None, "--iterations", min=1, help="each run's budget (the folder gets an -Nit suffix unless --out is given)"
    ),
    variants: str | None = typer.Option(
        None, "--variants", help="run only these variants (METHOD-DETECTOR, comma-separated, e.g. palop-gtd)"
    ),
    seeds: str | None = typer.Option(None, "--seeds", help="start seeds instead of the config's (comma-separated)"),
    baseline: bool | None = typer.Option(
        None, "--baseline/--no-baseline", help="run the offline baseline cells or not (default: the config's)"
    ),
    rerun_changed: bool = typer.Option(
        False, "--rerun-changed", help="rerun the cells run under another config (kept as KEY.replaced-HASH)"
    ),
    methods: list[str] | None = typer.Option(
        None, "--method", help="run this method instead of [experiment] methods (repeatable)"
    ),
    sets: list[str] | None = SET,
) -> None:
    """Run every cell (scene x method x detector x seed, and the baseline) not yet done, then aggregate.

    A cell run under another config than the file gives now is refused, never reused (--rerun-changed
    reruns it); --set KEY=VALUE goes over the file's [run] tables for every method."""
    from rich.progress import Progress

    from ..experiments import load_config, plan_cells, run_experiment
    from ..experiments.protocol import expand_scenes

    extra = list(sets or []) + ([f"agent.budget.iterations={iterations}"] if iterations else [])
    cfg = load_config(config, extra, methods)
    if scenes:
        cfg.scenes = expand_scenes(_names(scenes, "--scenes") or [], cfg.env, "--scenes")
    if variants:
        want = _names(variants, "--variants") or []
        unknown = [v for v in want if v not in cfg.variants]
        if unknown:
            raise ConfigError(f"--variants {','.join(unknown)}: not in {config} (it has {', '.join(cfg.variants)})")
        keep_methods = {cfg.variant(v)[0] for v in want}
        keep_dets = {cfg.variant(v)[1] for v in want}
        cfg.method_configs = {k: v for k, v in cfg.method_configs.items() if k in keep_methods}
        cfg.detectors = {k: v for k, v in cfg.detectors.items() if k in keep_dets}
    if seeds:
        try:
            cfg.seeds = [int(x) for x in _names(seeds, "--seeds") or []]
        except ValueError as e:
            raise ConfigError(f"--seeds {seeds!r}: give integers, comma-separated") from e
        if len(set(cfg.seeds)) != len(cfg.seeds) or min(cfg.seeds) < 0 or max(cfg.seeds) >= 2**31:
            raise ConfigError(f"--seeds {seeds!r}: distinct integers in 0..2**31-1")
    if baseline is not None:
        cfg.baseline = baseline
    if iterations and not out:  # cells of another budget never mix with the config's own
        cfg.out = f"{cfg.out}-{iterations}it"
    if out:
        cfg.out = str(out)
    cells = plan_cells(cfg)
    with Progress() as bar:
        task = bar.add_task("cells", total=len(cells))
        bar.update(task, completed=sum(RunDir(Path(cfg.out) / c.key).done.exists() for c in cells))

        def progress(r: dict) -> None:
            bar.advance(task)
            w = r.get("weighted", {}).get("all", {})
            bar.console.print(
                f"  {r['key']}: "
                + (
                    f"failed: {r['error']}"
                    if "error" in r
                    else f"done in {r['seconds']['total']:.0f} s, weighted P {f2(w.get('precision'))} "
                    f"R {f2(w.get('recall'))}"
                )
            )

        agg = run_experiment(cfg, executor, workers, address, progress, rerun_changed=rerun_changed)
    typer.echo(
        f"{agg['done']}/{agg['cells']} cells done, {len(agg['failed'])} failed; "
        f"table: {Path(cfg.out) / 'table.md'}; summary: {Path(cfg.out) / 'summary.json'}"
    )
    for f in agg["failed"]:
        typer.echo(f"  failed {f['key']}: {f['error']}")
    for d in agg.get("resumed", []):
        typer.echo(f"  resumed {d['key']}: {d['segments']} segments, {d['from_checkpoint']} from a checkpoint")
    if agg["failed"]:
        raise typer.Exit(1)  # a failed cell fails the command (the others' results are kept)


@experiment_app.command("summary")
@handled
def experiment_summary(
    folder: Path = typer.Argument(..., help="an experiment's folder ([experiment] out), e.g. runs/experiments/final"),
    also: list[Path] = typer.Option(
        [], "--with", help="a cells.csv whose cells the folder has not (repeatable): a protocol run in parts"
    ),
    with_variant: list[str] = typer.Option(
        [], "--with-variant", help="take only this variant's cells from the --with files (repeatable; default: all)"
    ),
) -> None:
    """Score every finished cell of an experiment again: summary.json and cells.csv, the results
    tables, and the paper's Table 2 layout over every cell (table.md, .tex, .csv)."""
    from ..evaluate.table import paper_table
    from ..experiments.summary import (
        load_cells,
        merge_cells,
        read_cells_csv,
        render_results,
        write_summary,
        write_tables,
    )

    if folder.is_file():
        raise fail(f"{folder}: a file; give the folder it is in (summary.json and cells.csv are written there)")
    cells = load_cells(folder)
    for csv_path in also:
        extra = [c for c in read_cells_csv(csv_path) if not with_variant or c["variant"] in with_variant]
        cells, added = merge_cells(cells, extra)
        typer.echo(f"--with {csv_path}: {added} cells the folder has not")
    summary = write_summary(folder, cells)
    write_tables(folder, cells)
    typer.echo(render_results(summary, paper_table()), nl=False)
    typer.echo(f"wrote {folder / 'summary.json'}, {folder / 'cells.csv'} and {folder / 'table.md'} (.tex, .csv)")


@experiment_app.command("compare")
@handled
def experiment_compare(
    a: Path = typer.Argument(..., help="an experiment's folder, or a cells.csv (the one compared)"),
    b: Path = typer.Argument(..., help="another experiment's folder, or a cells.csv (the reference)"),
    variant: str = typer.Option("gtd", "--variant", help="the variant compared (e.g. palop-gtd, gtd, offline)"),
    against: str | None = typer.Option(
        None, "--against", help="B's variant, when it is named otherwise (default: --variant's)"
    ),
    json_out: Path | None = typer.Option(None, "--json", help="also write the comparison here (JSON)"),
) -> None:
    """Two experiments paired by scene and seed: per metric the means, the median difference A - B, and
    in how many pairs A is higher or lower."""
    from ..experiments.summary import compare_experiments, load_cells, render_compare

    r = compare_experiments(load_cells(a), load_cells(b), variant, against)
    if not r["pairs"]:
        raise ConfigError(
            f"{a} and {b} have no (scene, seed) of variant {variant!r}"
            + (f" against {against!r}" if against and against != variant else "")
            + " in common (--variant, --against)"
        )
    typer.echo(render_compare(r, str(a), str(b), r["variant"]), nl=False)
    _keep(r, json_out)


@experiment_app.command("gap")
@handled
def experiment_gap(
    sources: list[Path] = typer.Argument(
        ..., help="experiment folders or cells.csv files, their cells taken together (the first's win)"
    ),
    variant: str = typer.Option("gtd", "--variant", help="the variant whose loss is broken down"),
    against: str = typer.Option("offline", "--against", help="the reference variant"),
    top: int = typer.Option(15, "--top", min=0, max=100_000, help="how many (scene, pair) rows to print"),
    json_out: Path | None = typer.Option(None, "--json", help="also write the breakdown here (JSON)"),
) -> None:
    """Where a variant loses F1 to the offline baseline: the |G|-weighted gap over every present pair
    of the scenes both have, and each pair's, property's and object count's part of it."""
    from ..experiments.summary import load_cells, merge_cells, pair_gap, render_gap

    cells: list[dict] = []
    for s in sources:
        cells, _ = merge_cells(cells, load_cells(s))
    r = pair_gap(cells, variant, against)
    if not r["pairs"]:
        raise ConfigError(
            f"no scene has both {variant!r} and {against!r} cells in {', '.join(map(str, sources))} "
            "(add the folder or cells.csv with the other's cells, or --variant / --against)"
        )
    typer.echo(render_gap(r, variant, against, top), nl=False)
    _keep(r, json_out)


@experiment_app.command("runs")
@handled
def experiment_runs(
    summaries: list[Path] = typer.Argument(..., help="summary.json files of protocol runs, in the table's order"),
) -> None:
    """Protocol runs side by side, one row each (named by the folder their summary.json is in): GTD's
    coverage, F1, precision and recall, its F1 against the baseline's, ND's, the baseline's F1."""
    from ..experiments.summary import read_summaries, render_runs

    typer.echo(render_runs(read_summaries(summaries)), nl=False)


@experiment_app.command("noise-sweep")
@handled
def experiment_noise_sweep(
    scene: str = typer.Option("bathroom_25", "--scene", help="the scene swept"),
    levels: str = typer.Option("0,0.1,0.2,0.3,0.5", "--levels", help="noise levels, comma-separated"),
    out: Path = typer.Option(Path("runs/noise-sweep"), "--out", help="folder for the runs, sweep.json and the plot"),
    iterations: int | None = typer.Option(
        None, "--iterations", min=1, help="each run's budget (default: the method's)"
    ),
    method: str | None = METHOD,
    config: Path | None = CONFIG,
    sets: list[str] | None = SET,
) -> None:
    """Weighted precision and recall against detector noise (JSON, then sweep.png)."""
    from ..experiments.noise import noise_sweep

    try:
        xs = [float(x) for x in levels.split(",")]
    except ValueError:
        raise fail(f"--levels must be numbers separated by commas, not {levels!r}") from None
    if not all(0 <= x <= 1 for x in xs):
        raise fail(f"--levels must lie within [0, 1], got {levels!r}")
    base = resolve_run(method, config, sets, {"agent.budget.iterations": (iterations, "--iterations")})
    res = noise_sweep(scene, xs, out, base, progress=typer.echo)
    typer.echo(f"wrote {out / 'sweep.json'} and {out / 'sweep.png'} ({len(res['rows'])} levels)")
