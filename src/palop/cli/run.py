"""Commands that run the agent: the demo, one run, and what reads a run (trace, report, viewer)."""

from __future__ import annotations

from pathlib import Path

import typer

from ..rundir import RunDir
from .common import CONFIG, METHOD, SET, app, env_options, handled, resolve_run, safe_name


def _bar():
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    return Progress(
        TextColumn("[bold]{task.description:28s}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        TextColumn("{task.fields[info]}"),
    )


@app.command()
@handled
def demo(
    scene: str | None = typer.Option(None, "--scene", help="scene (default: bathroom_25; grid_0 on grid)"),
    env: str | None = typer.Option(None, "--env", help="environment (see `palop envs`; default household)"),
    iterations: int | None = typer.Option(
        None, "--iterations", min=1, help="the agent's budget (default: the method's)"
    ),
    out: Path | None = typer.Option(None, "--out", help="demo directory (default runs/demo-SCENE-TIME)"),
    symbolic: bool = typer.Option(False, "--symbolic", help="only the symbolic demo: compile, plan, print"),
    objects: int = typer.Option(3, "--objects", min=1, max=1000, help="objects a type in the symbolic demo"),
    planner: str | None = typer.Option(None, "--planner", help="planner backend (see `palop planners`)"),
    method: str | None = METHOD,
    config: Path | None = CONFIG,
    sets: list[str] | None = SET,
) -> None:
    """The demo `make run` shows: on one scene the agent learns, trains, is evaluated, and a report is written.

    It runs the `palop` method unless --method says another; G is rendered from 300 poses (a quick G;
    experiments use the tree's 600) unless --config or --set give groundtruth.poses."""
    if symbolic:
        from ..demo import symbolic_demo

        symbolic_demo(objects, planner or "palop", typer.echo)
        return
    import time as _time

    from ..evaluate.report import write_report
    from ..evaluate.table import build_table, render_table
    from ..pipeline import run_scene

    name = env or "household"
    scene = scene or ("grid_0" if name == "grid" else "bathroom_25")
    flags = {
        "groundtruth.poses": (300, "palop demo"),
        "env.name": (env, "--env"),
        "env.scene": (scene, "--scene"),
        "agent.budget.iterations": (iterations, "--iterations"),
        "agent.planning.planner": (planner, "--planner"),
    }
    cfg = resolve_run(method, config, sets, flags)
    out = out or Path("runs") / f"demo-{safe_name(scene)}-{_time.strftime('%Y%m%d-%H%M%S')}"
    t0 = _time.perf_counter()
    n = cfg.agent.budget.iterations
    with _bar() as bar:
        tasks = {
            "gt": bar.add_task("1/4 ground truth G", total=cfg.groundtruth.poses, info=""),
            "agent": bar.add_task("2/4 the agent", total=n, info=""),
            "train": bar.add_task("3/4 train what is left", total=None, info=""),
            "evaluate": bar.add_task("4/4 evaluate", total=1, info=""),
        }

        def progress(stage: str, p: dict) -> None:
            if stage == "gt":
                bar.update(tasks["gt"], completed=p["done"], info=f"{p['crops']} crops")
            elif stage == "agent":
                bar.update(
                    tasks["agent"],
                    completed=p["iteration"],
                    info=f"{p['action'][:30]:30s} samples {p['samples']:5d} pairs done {p['done']}/{p['pairs']}",
                )
            elif stage == "train":
                bar.update(tasks["train"], info=p["pair"])
            else:
                bar.update(tasks["agent"], completed=n)
                bar.update(tasks["train"], total=1, completed=1)
                bar.update(tasks["evaluate"], completed=1)

        r = run_scene(cfg, out, progress=progress)
    page = write_report(r["run"], out / RunDir.REPORT)
    print_summary(r["summary"], r["run"])
    res = r["evaluation"]
    typer.echo(render_table(build_table({res["variant"]: [res]}), "md", f1=True))
    typer.echo(f"demo done in {_time.perf_counter() - t0:.0f} s; report: {page}")


@app.command()
@handled
def run(
    scene: str | None = typer.Option(None, "--scene", help="scene name (default: the environment's)"),
    env: str | None = typer.Option(None, "--env", help="environment (see `palop envs`; default household)"),
    env_option: list[str] | None = typer.Option(
        None, "--env-option", help="an environment setting KEY=VALUE, repeatable (e.g. platform=CloudRendering)"
    ),
    domain: str | None = typer.Option(None, "--domain", help="base domain: a shipped name or a PDDL file"),
    close_to: str | None = typer.Option(None, "--close-to", help="the domain's proximity predicate"),
    pairs: str | None = typer.Option(
        None, "--pairs", help="pairs file (TYPE PROPERTY a line), TYPE:PROP,..., or 'all'"
    ),
    iterations: int | None = typer.Option(None, "--iterations", min=1, help="low-level operations the run may spend"),
    detector: str | None = typer.Option(
        None, "--detector", help="gt (default), noisy:RATE, learned[:WEIGHTS]; see `palop detectors`"
    ),
    out: Path | None = typer.Option(None, "--out", help="run directory (default runs/SCENE-DETECTOR)"),
    resume: bool = typer.Option(False, "--resume", help="continue the run in --out (its saved config wins)"),
    seed: int | None = typer.Option(None, "--seed", min=0, max=2**31 - 1, help="the episode's seed (the start pose)"),
    sufficient: int | None = typer.Option(None, "--sufficient", min=1, help="samples of (t, v) that suffice"),
    planner: str | None = typer.Option(None, "--planner", help="planner backend (see `palop planners`)"),
    classifier: str | None = typer.Option(
        None, "--classifier", help="what the Train action trains (KIND:key=value,...), or none"
    ),
    method: str | None = METHOD,
    config: Path | None = CONFIG,
    sets: list[str] | None = SET,
) -> None:
    """Run the agent (Algorithm 1) on a scene: plan, act, collect labelled crops, train.

    The config is the method (`palop` unless --method says another), then --config, then the flags
    here, then each --set; `palop config` with the same options prints it."""
    from ..agent import run_agent

    flags = {
        "env.name": (env, "--env"),
        "env.scene": (scene, "--scene"),
        "env.settings": (env_options(env_option) if env_option else None, "--env-option"),
        "domain.name": (domain, "--domain"),
        "domain.close_to": (close_to, "--close-to"),
        "domain.pairs": (pairs, "--pairs"),
        "agent.budget.iterations": (iterations, "--iterations"),
        "agent.seed": (seed, "--seed"),
        "agent.observe.sufficient": (sufficient, "--sufficient"),
        "agent.planning.planner": (planner, "--planner"),
        "detector": (detector, "--detector"),
        "classifier": (classifier, "--classifier"),
    }
    cfg = resolve_run(method, config, sets, flags)
    out = out or Path("runs") / safe_name(f"{cfg.env.scene or cfg.env.name}-{cfg.detector.spec}")
    if cfg.detector.kind == "learned" and not resume:  # say which weights, so a run never uses others unnoticed
        from ..perception.learned import default_weights, is_packaged

        w = Path(cfg.detector.options.get("weights") or default_weights())
        typer.echo(f"detector weights: {w}" + (" (palop's own)" if is_packaged(w) else ""))
    with _bar() as bar:
        task = bar.add_task("iterations", total=cfg.agent.budget.iterations, info="")

        def progress(p: dict) -> None:
            bar.update(
                task,
                completed=p["iteration"],
                total=p["budget"],
                info=f"{p['action'][:34]:34s} {p['outcome'][:22]:22s} samples {p['samples']:5d} "
                f"objects {p['objects']:3d} pairs done {p['done']}/{p['pairs']}",
            )

        summary = run_agent(cfg, out, progress=progress, resume=resume)
    print_summary(summary, out)


def print_summary(s: dict, out: Path) -> None:
    """The few lines a finished run prints."""
    typer.echo(
        f"run {out}: stopped on {s['stop']} after {s['iterations']} iterations, {s['seconds']:.1f} s "
        f"({s['plans']} plans, {s['plan_seconds']:.2f} s planning)"
    )
    acc = s.get("label_accuracy")
    typer.echo(
        f"  objects anchored: {len(s['objects'])}; samples saved: {s['samples']}"
        + (f"; label accuracy (audit) {acc * 100:.2f}% of {s['labels_audited']}" if acc is not None else "")
    )
    typer.echo(f"  pairs done {s['pairs_done']}, learned {len(s['learned'])}")
    for pair, c in sorted(s["pairs"].items()):
        typer.echo(f"    {pair:28s} +{c['positive']:5d}  -{c['negative']:5d}")


@app.command()
@handled
def trace(run_dir: Path = typer.Argument(..., help="run directory")) -> None:
    """Summarise a run's trace: actions and their outcomes, samples over iterations."""
    from ..agent import trace_summary

    t = trace_summary(run_dir)
    typer.echo(f"{run_dir}: {t['segments']} segment(s)")
    for name, outcomes in sorted(t["actions"].items()):
        typer.echo(
            f"  {name:12s} " + ", ".join(f"{k} x{v}" for k, v in sorted(outcomes.items(), key=lambda kv: -kv[1]))
        )
    so = t["samples_over_iterations"]
    if so:
        marks = [so[int(i * (len(so) - 1) / 4)] for i in range(5)]
        typer.echo("  samples by iteration: " + ", ".join(f"{it}: {n}" for it, n in marks))
    if t["end"]:
        end = t["end"]
        typer.echo(
            f"  end: {end.get('stop')} at iteration {end.get('iterations')}, {end.get('samples')} samples, "
            f"{len(end.get('learned') or [])} pairs learned"
        )


@app.command()
@handled
def report(
    run_dir: Path = typer.Argument(..., help="run directory"),
    out: Path | None = typer.Option(None, "-o", "--out", help="HTML file (default RUN/report.html)"),
    screenshot: Path | None = typer.Option(None, "--screenshot", help="also save a PNG (headless Chromium)"),
) -> None:
    """Write the run's HTML report: table, crops, labels over iterations, training curves, map and path."""
    from ..evaluate.report import screenshot as shot
    from ..evaluate.report import write_report

    path = write_report(run_dir, out)
    if screenshot:
        shot(path, screenshot)
    typer.echo(f"wrote {path}" + (f" and {screenshot}" if screenshot else ""))


@app.command()
@handled
def view(
    run_dir: Path = typer.Argument(..., help="run directory"),
    out: Path | None = typer.Option(None, "-o", "--out", help="HTML file (default RUN/view.html)"),
    max_frames: int = typer.Option(4000, "--max-frames", min=1, help="frames shown at most, spread over the run"),
    max_crops: int = typer.Option(3000, "--max-crops", min=0, help="sample crops shown at most, spread over the run"),
    screenshot: Path | None = typer.Option(None, "--screenshot", help="also save a PNG (headless Chromium)"),
) -> None:
    """Write the run viewer: one HTML file that replays the run (frames, actions, plan, map, samples, predictions)."""
    from ..evaluate.report import screenshot as shot
    from ..evaluate.viewer import write_view

    path = write_view(run_dir, out, max_frames=max_frames, max_thumbs=max_crops)
    if screenshot:
        shot(path, screenshot)
    size = path.stat().st_size / 1e6
    typer.echo(
        f"wrote {path} ({size:.1f} MB); open it in a browser" + (f"; screenshot {screenshot}" if screenshot else "")
    )
