"""palop's command line: one subcommand a stage, no logic of its own."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import NoReturn

import typer

from .config import DEFAULT_CLASSIFIER, DEFAULT_ITERATIONS
from .errors import ConfigError, PalopError
from .rundir import RunDir

# rich markup off: help texts hold brackets such as G[t,p] and rho[t,p], which rich would swallow
app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    rich_markup_mode=None,
    pretty_exceptions_enable=False,
    help="palop: plan and act to learn object properties.",
)


def _version(value: bool) -> None:
    if value:
        from . import __version__

        typer.echo(f"palop {__version__}")
        raise typer.Exit()


@app.callback()
def _main(
    version: bool = typer.Option(
        False, "--version", callback=_version, is_eager=True, help="print palop's version and exit"
    ),
) -> None:
    """palop: plan and act to learn object properties."""


def _safe(text: str) -> str:
    """A run-folder name from free text: letters, digits, '-', '_' and '.' only."""
    import re

    return re.sub(r"[^A-Za-z0-9_.-]+", "_", text).strip("._") or "run"


def _env_options(options: list[str] | None) -> dict:
    """--env-option KEY=VALUE settings for the environment; VALUE read as JSON when it parses (30, true), else text."""
    import json

    out: dict = {}
    for opt in options or []:
        key, sep, value = opt.partition("=")
        if not sep or not key.isidentifier():
            raise ConfigError(f"--env-option {opt!r}: expected KEY=VALUE (e.g. platform=CloudRendering)")
        try:
            out[key] = json.loads(value)
        except ValueError:
            out[key] = value
    return out


def _fail(e: Exception, code: int = 1) -> NoReturn:
    typer.echo(f"error: {e}", err=True)
    raise typer.Exit(code)


def _pairs(domain, pairs: str | None):
    from .domains import SHIPPED, pairs_path
    from .pddl import read_pairs

    if pairs in (None, "all"):
        if domain.name in SHIPPED:
            return read_pairs(pairs_path(domain.name))
        raise PalopError("--pairs FILE is needed for a domain that palop does not ship")
    return read_pairs(pairs)


def _domain_arg(domain: str):
    from .domains import SHIPPED, domain_path
    from .pddl import read_domain

    return read_domain(domain_path(domain) if domain in SHIPPED and not Path(domain).exists() else domain)


@app.command()
def domains() -> None:
    """List the shipped base domains."""
    from .domains import list_domains

    for name, d, p, doc in list_domains():
        typer.echo(f"{name:12s} {doc}\n{'':12s} domain: {d}\n{'':12s} pairs:  {p}")


@app.command()
def extend(
    domain: str = typer.Argument(..., help="base domain file, or a shipped domain's name"),
    pairs: str | None = typer.Option(
        None,
        "--pairs",
        help="pairs file (TYPE PROPERTY a line), TYPE:PROP,..., or 'all' (default: a shipped domain's pairs, all)",
    ),
    out: Path = typer.Option(..., "-o", "--out", help="directory to write the learning domain to"),
    problem: int = typer.Option(
        0,
        "--problem",
        min=0,
        help="also write DIR/problem.pddl: the learning problem with this many objects of each type (0: none)",
    ),
    encoding: str = typer.Option("fast", "--encoding", help="fast (planner-friendly) or paper"),
    explored_for: str = typer.Option("pair", "--explored-for", help="pair (default) or type (the paper's)"),
    close_to: str | None = typer.Option(
        None,
        "--close-to",
        help="the base domain's unary proximity predicate that observe "
        "requires (default: the shipped domain's, else close_to)",
    ),
) -> None:
    """Compile a base domain into the learning domain and write it to DIR/domain.pddl.

    --pairs defaults to the shipped domain's pairs file ('all'); a domain palop does not ship needs one.
    """
    from .domains import SHIPPED
    from .pddl import compile_learning_domain, write_domain

    try:
        base = _domain_arg(domain)
        if close_to is None:
            close_to = SHIPPED[domain].close_to if domain in SHIPPED and not Path(domain).exists() else "close_to"
        c = compile_learning_domain(
            base,
            _pairs(base, pairs),
            encoding=encoding,  # type: ignore[arg-type]
            explored_for=explored_for,
            close_to=close_to,
        )  # type: ignore[arg-type]
        out.mkdir(parents=True, exist_ok=True)
        (out / "domain.pddl").write_text(write_domain(c.strict_domain()))
        if problem:
            from .pddl import write_problem

            objs = {f"{t}_{i}": t for t in sorted({p.type for p in c.pairs}) for i in range(problem)}
            facts = {("has_type", o, c.type_const[t]) for o, t in objs.items()}
            (out / "problem.pddl").write_text(write_problem(c.problem(objs, facts)))
    except PalopError as e:
        _fail(e)
    typer.echo(f"wrote {out / 'domain.pddl'}: {len(c.pairs)} pairs, encoding {encoding}")
    if problem:
        typer.echo(f"wrote {out / 'problem.pddl'}: {problem} object(s) of each type, nothing known yet")
    for k, v in c.added.items():
        typer.echo(f"  added {k}: {len(v)}" + (f" ({', '.join(v[:6])}{', ...' if len(v) > 6 else ''})" if v else ""))


@app.command()
def plan(
    domain: Path = typer.Argument(..., exists=True, dir_okay=False, help="domain file"),
    problem: Path = typer.Argument(..., exists=True, dir_okay=False, help="problem file"),
    planner: str = typer.Option("palop", "--planner", help="planner backend (see `palop planners`)"),
    timeout: float = typer.Option(60.0, "--timeout", min=0.01, help="time limit in seconds"),
) -> None:
    """Plan for a PDDL problem and print the validated plan."""
    from .pddl import read_domain, read_problem
    from .planning import Plan, Timeout, make_planner, validate_plan

    try:
        d = read_domain(domain)
        p = read_problem(problem, d)
        pl = make_planner(planner)
        r = pl.plan(d, p, timeout)
        if isinstance(r, Plan):
            validate_plan(d, p, r.steps)
    except PalopError as e:
        _fail(e)
    if isinstance(r, Timeout):
        _fail(PalopError(f"no plan within {timeout:g} s ({planner}); raise --timeout"), 3)
    if not isinstance(r, Plan):
        _fail(PalopError(f"unsolvable: {r.reason}"), 2)
    for line in r.lines():
        typer.echo(line)
    typer.echo(f"; {len(r)} steps, valid, {r.seconds * 1000:.1f} ms ({planner})")


@app.command()
def planners() -> None:
    """List the planner backends."""
    from .planning import planner_names

    for n, doc in planner_names().items():
        typer.echo(f"{n:14s} {doc}")


@app.command()
def demo(
    scene: str | None = typer.Option(
        None, "--scene", help="scene (default: bathroom_25, a test scene; grid_0 on grid)"
    ),
    env: str = typer.Option("household", "--env", help="environment (see `palop envs`)"),
    iterations: int = typer.Option(
        DEFAULT_ITERATIONS, "--iterations", min=1, help="the agent's budget of low-level operations"
    ),
    out: Path | None = typer.Option(None, "--out", help="demo directory (default runs/demo-SCENE-TIME)"),
    symbolic: bool = typer.Option(False, "--symbolic", help="only the symbolic demo: compile, plan, print"),
    objects: int = typer.Option(3, "--objects", min=1, help="objects a type in the symbolic demo"),
    planner: str = typer.Option("palop", "--planner", help="planner backend (see `palop planners`)"),
) -> None:
    """The demo `make run` shows: on one test scene the agent learns, trains, is evaluated, and a report is written."""
    if symbolic:
        from .demo import symbolic_demo

        try:
            symbolic_demo(objects, planner, typer.echo)
        except PalopError as e:
            _fail(e)
        return
    import time as _time

    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from .config import AgentConfig, EnvConfig, RunConfig
    from .evaluate.report import write_report
    from .evaluate.table import build_table, render_table
    from .pipeline import run_scene

    scene = scene or ("grid_0" if env == "grid" else "bathroom_25")
    out = out or Path("runs") / f"demo-{_safe(scene)}-{_time.strftime('%Y%m%d-%H%M%S')}"
    t0 = _time.perf_counter()
    cfg = RunConfig(env=EnvConfig(env, scene), agent=AgentConfig(iterations=iterations, planner=planner))
    try:
        cfg.validate()
        with Progress(
            TextColumn("[bold]{task.description:28s}"),
            BarColumn(),
            MofNCompleteColumn(),
            TimeElapsedColumn(),
            TextColumn("{task.fields[info]}"),
        ) as bar:
            tasks = {
                "gt": bar.add_task("1/4 ground truth G", total=300, info=""),
                "agent": bar.add_task("2/4 the agent", total=iterations, info=""),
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
                    bar.update(tasks["agent"], completed=iterations)
                    bar.update(tasks["train"], total=1, completed=1)
                    bar.update(tasks["evaluate"], completed=1)

            r = run_scene(cfg, out, progress=progress)
        page = write_report(r["run"], out / RunDir.REPORT)
    except PalopError as err:
        _fail(err)
    _print_summary(r["summary"], r["run"])
    res = r["evaluation"]
    typer.echo(render_table(build_table({res["variant"]: [res]}), "md", f1=True))
    typer.echo(f"demo done in {_time.perf_counter() - t0:.0f} s; report: {page}")


@app.command()
def envs() -> None:
    """List the registered environments."""
    from .envs.registry import ENVIRONMENTS

    for n, doc in ENVIRONMENTS.docs().items():
        typer.echo(f"{n:12s} {doc}")


@app.command()
def detectors() -> None:
    """List the registered detectors (--detector NAME[:ARG])."""
    from .perception.detector import DETECTORS

    for n, doc in DETECTORS.docs().items():
        typer.echo(f"{n:12s} {doc}")


sim_app = typer.Typer(no_args_is_help=True, help="The embedded simulator: scenes, renders, the gallery.")
app.add_typer(sim_app, name="sim")


@sim_app.command("scenes")
def sim_scenes(
    split: str | None = typer.Option(
        None, "--split", help="train, val, test (the 120 of the paper's split) or heldout (indices 30 up)"
    ),
    heldout: int = typer.Option(5, "--heldout", min=0, help="held-out scenes a room kind listed with --split heldout"),
) -> None:
    """List the scenes with their split, size and object count (any KIND_30 and up is a held-out layout)."""
    from .sim import generate_scene, heldout_names, scene_names, scene_split

    if split not in (None, "train", "val", "test", "heldout"):
        _fail(PalopError(f"--split must be train, val, test or heldout, not {split!r}"))
    for n in heldout_names(heldout) if split == "heldout" else scene_names():
        sp = scene_split(n)
        if split and sp != split:
            continue
        s = generate_scene(n)
        typer.echo(f"{n:16s} {sp:7s} {s.size[0]:.2f} x {s.size[1]:.2f} m  {len(s.objects):3d} objects")


@sim_app.command("render")
def sim_render(
    scene: str = typer.Argument(..., help="scene name, e.g. kitchen_25 (see `palop sim scenes`)"),
    out: Path = typer.Option(Path("scene.png"), "-o", "--out", help="PNG file to write"),
    width: int = typer.Option(640, "--width", help="image width, pixels"),
    height: int = typer.Option(480, "--height", help="image height, pixels"),
    fov: float = typer.Option(90.0, "--fov", help="vertical field of view, degrees"),
    seed: int = typer.Option(0, "--seed", help="seed of the camera pose and the property values"),
) -> None:
    """Render one view of a scene to a PNG."""
    from .sim.gallery import render_scene

    try:
        render_scene(scene, out, width, height, seed, fov)
    except PalopError as e:
        _fail(e)
    typer.echo(f"wrote {out}")


@sim_app.command("gallery")
def sim_gallery(
    out: Path = typer.Option(Path("docs/images/sim-gallery.png"), "-o", "--out", help="PNG file to write"),
    tile: int = typer.Option(112, "--tile", min=32, help="side of each tile, pixels"),
) -> None:
    """One image: a test scene of each room kind and every (type, property) pair, false | true."""
    from .sim.gallery import gallery

    out.parent.mkdir(parents=True, exist_ok=True)
    try:
        gallery(out, tile, progress=lambda t, p: typer.echo(f"  {t} {p}", err=True))
    except PalopError as e:
        _fail(e)
    typer.echo(f"wrote {out}")


@app.command()
def run(
    scene: str | None = typer.Option(
        None, "--scene", help="scene name (default: the environment's; see `palop sim scenes`)"
    ),
    env: str = typer.Option("household", "--env", help="environment (see `palop envs`)"),
    env_option: list[str] | None = typer.Option(
        None,
        "--env-option",
        help="an environment setting KEY=VALUE, repeatable (e.g. platform=CloudRendering for ai2thor)",
    ),
    domain: str | None = typer.Option(
        None, "--domain", help="base domain: a shipped name or a PDDL file (default: the environment's)"
    ),
    close_to: str | None = typer.Option(
        None, "--close-to", help="the domain's proximity predicate (default: the shipped domain's, else close_to)"
    ),
    pairs: str = typer.Option("all", "--pairs", help="pairs file (TYPE PROPERTY a line), TYPE:PROP,..., or 'all'"),
    iterations: int = typer.Option(
        DEFAULT_ITERATIONS, "--iterations", min=1, help="low-level operations the run may spend"
    ),
    detector: str = typer.Option(
        "gt",
        "--detector",
        help="gt, noisy:RATE (noisy:miss=..,fp=..,confuse=..,jitter=..), learned[:WEIGHTS]; see `palop detectors`",
    ),
    out: Path | None = typer.Option(None, "--out", help="run directory (default runs/SCENE-DETECTOR)"),
    resume: bool = typer.Option(False, "--resume", help="continue the run in --out"),
    seed: int = typer.Option(0, "--seed", min=0, help="the episode's seed (the agent's start pose)"),
    sufficient: int | None = typer.Option(
        None,
        "--sufficient",
        min=1,
        help="samples of (t, v) that suffice (default: the environment's recommendation, else 50)",
    ),
    planner: str = typer.Option("palop", "--planner", help="planner backend (see `palop planners`)"),
    classifier: str = typer.Option(
        DEFAULT_CLASSIFIER,
        "--classifier",
        help="what the Train action trains (see `palop classifiers`; KIND:key=value,... sets its options), or none",
    ),
) -> None:
    """Run the agent (Algorithm 1) on a scene: plan, act, collect labelled crops, train."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from .agent import run_agent
    from .config import AgentConfig, DomainConfig, EnvConfig, RunConfig

    try:
        settings = _env_options(env_option)
    except PalopError as e:
        _fail(e)
    cfg = RunConfig(
        env=EnvConfig(env, scene, settings),
        domain=DomainConfig(domain, pairs, close_to),
        agent=AgentConfig(iterations=iterations, seed=seed, sufficient=sufficient, planner=planner),
        detector=detector,
        classifier=classifier,
    )
    out = out or Path("runs") / _safe(f"{scene or env}-{detector}")
    if detector.partition(":")[0] == "learned":  # say which weights, so a run never uses others unnoticed
        from .perception.learned import default_weights, is_packaged

        w = Path(detector.partition(":")[2] or default_weights())
        typer.echo(f"detector weights: {w}" + (" (palop's own)" if is_packaged(w) else ""))
    try:
        if not resume:
            cfg.validate()
        with Progress(
            TextColumn("[bold]{task.description}"),
            BarColumn(),
            MofNCompleteColumn(),
            TimeElapsedColumn(),
            TextColumn("{task.fields[info]}"),
            transient=False,
        ) as bar:
            task = bar.add_task("iterations", total=iterations, info="")

            def progress(p: dict) -> None:
                bar.update(
                    task,
                    completed=p["iteration"],
                    total=p["budget"],
                    info=f"{p['action'][:34]:34s} {p['outcome'][:22]:22s} samples {p['samples']:5d} "
                    f"objects {p['objects']:3d} pairs done {p['done']}/{p['pairs']}",
                )

            summary = run_agent(cfg, out, progress=progress, resume=resume)
    except PalopError as e:
        _fail(e)
    _print_summary(summary, out)


def _print_summary(s: dict, out: Path) -> None:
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
def trace(run_dir: Path = typer.Argument(..., help="run directory")) -> None:
    """Summarise a run's trace: actions and their outcomes, samples over iterations."""
    from .agent import trace_summary

    try:
        t = trace_summary(run_dir)
    except PalopError as e:
        _fail(e)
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
            f"  end: {end['stop']} at iteration {end['iterations']}, {end['samples']} samples, "
            f"{len(end['learned'])} pairs learned"
        )


dataset_app = typer.Typer(no_args_is_help=True, help="A run's dataset T[t,p]: counts, export.")
app.add_typer(dataset_app, name="dataset")


@dataset_app.command("export")
def dataset_export(
    run_dir: Path = typer.Argument(..., help="run directory"),
    imagefolder: Path = typer.Option(..., "--imagefolder", help="output directory (ImageFolder layout)"),
    link: bool = typer.Option(False, "--link", help="hard-link instead of copying"),
) -> None:
    """Export a run's crops as DIR/TYPE-PROP/VALUE/*.png."""
    from .learn import Dataset

    if not RunDir(run_dir).dataset.exists():
        _fail(PalopError(f"no dataset in {run_dir} (expected {RunDir(run_dir).dataset})"))
    try:
        ds = Dataset(run_dir)
    except PalopError as e:
        _fail(e)
    try:
        n = ds.export_imagefolder(imagefolder, link=link)
    except PalopError as e:
        _fail(e)
    finally:
        ds.close()
    typer.echo(f"exported {n} samples to {imagefolder}")


@dataset_app.command("stats")
def dataset_stats(run_dir: Path = typer.Argument(..., help="run directory")) -> None:
    """Samples per pair and value, and the label audit."""
    from .learn import Dataset

    if not RunDir(run_dir).dataset.exists():
        _fail(PalopError(f"no dataset in {run_dir} (expected {RunDir(run_dir).dataset})"))
    try:
        ds = Dataset(run_dir)
    except PalopError as e:
        _fail(e)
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
def collect_gt_cmd(
    scene: str = typer.Option(..., "--scene", help="scene name"),
    out: Path = typer.Option(..., "--out", help="directory for the ground-truth set"),
    poses: int = typer.Option(600, "--poses", min=1, help="random poses to take"),
    seed: int = typer.Option(7, "--seed", help="a different seed gives a disjoint set"),
    env: str = typer.Option("household", "--env", help="a simulator environment (see `palop envs`)"),
) -> None:
    """Collect a ground-truth set G[t,p] of a scene: random poses, labels from the simulator."""
    from rich.progress import Progress

    from .evaluate.groundtruth import collect_gt

    try:
        with Progress() as bar:
            task = bar.add_task("poses", total=poses)
            counts = collect_gt(
                scene,
                out,
                poses=poses,
                seed=seed,
                env=env,
                progress=lambda k, n, s: bar.update(task, completed=k, description=f"poses ({s} crops)"),
            )
    except PalopError as e:
        _fail(e)
    typer.echo(f"wrote {out}: {sum(counts.values())} samples over {len({k.rsplit(':', 1)[0] for k in counts})} pairs")


@app.command()
def classifiers() -> None:
    """List the property classifiers."""
    from .learn.classifiers import classifier_names

    for n, doc in classifier_names().items():
        typer.echo(f"{n:26s} {doc}")


@app.command()
def train(
    run_dir: Path = typer.Argument(..., help="run directory (or a ground-truth set, for the baseline)"),
    classifier: str = typer.Option(
        DEFAULT_CLASSIFIER,
        "--classifier",
        help="classifier kind (see `palop classifiers`), options after a colon: KIND:balance=objects,linear_weight_decay=0.1",
    ),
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
    from .learn.classifiers import ClassifierConfig
    from .learn.train import train_run

    try:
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
    except PalopError as e:
        _fail(e)
    typer.echo(f"trained {sum(r.get('trained', False) for r in res)} classifiers in {run_dir / 'models'}")


@app.command()
def evaluate(
    run_dir: Path = typer.Argument(..., help="run directory with trained models"),
    gt: Path = typer.Option(..., "--gt", help="ground-truth set of the same scene (palop collect-gt)"),
    variant: str | None = typer.Option(None, "--variant", help="nd, gtd or offline (default: from the detector)"),
) -> None:
    """Precision, recall, F1 per pair on G; writes RUN/evaluation.json and prints the table."""
    from .evaluate.evaluation import evaluate_run
    from .evaluate.table import build_table, render_table

    try:
        res = evaluate_run(run_dir, gt, variant)
    except PalopError as e:
        _fail(e)
    typer.echo(render_table(build_table({res["variant"]: [res]}), "md", f1=True))
    typer.echo("G: the support (crops of the pair in the ground-truth set); T: the run's samples of it")
    typer.echo(f"wrote {run_dir / 'evaluation.json'}")


@app.command()
def baseline(
    train_gt: Path = typer.Argument(..., help="a second ground-truth set of the scene (another --seed)"),
    gt: Path = typer.Option(..., "--gt", help="the ground-truth set to evaluate on"),
    classifier: str = typer.Option(
        DEFAULT_CLASSIFIER,
        "--classifier",
        help="classifier kind (see `palop classifiers`), options after a colon: KIND:balance=objects,linear_weight_decay=0.1",
    ),
) -> None:
    """The offline baseline: train on one ground-truth set, evaluate on another."""
    from .evaluate.evaluation import offline_baseline
    from .learn.classifiers import ClassifierConfig

    try:
        res = offline_baseline(train_gt, gt, ClassifierConfig.from_spec(classifier))
    except PalopError as e:
        _fail(e)
    w = res["weighted"]["all"]
    typer.echo(
        f"offline baseline: weighted precision {w['precision']:.3f}, recall {w['recall']:.3f} over {w['pairs']} pairs"
        if w["pairs"]
        else "offline baseline: no pair with both values"
    )


@app.command()
def table(
    results: list[Path] = typer.Argument(..., help="evaluation.json files or directories holding them"),
    fmt: str = typer.Option("md", "--format", help="md, latex or csv"),
    with_paper: bool = typer.Option(False, "--with-paper", help="the paper's Table 2 numbers beside palop's"),
    out: Path | None = typer.Option(None, "-o", "--out", help="write the table to this file (default: print it)"),
    f1: bool = typer.Option(False, "--f1", help="add each variant's F1 (the paper's table has P and R only)"),
) -> None:
    """The paper's Table 2 from evaluation results (ND, GTD, offline), averaged over scenes; G is the support."""
    from .evaluate.table import build_table, load_results, render_table

    try:
        text = render_table(build_table(load_results(results)), fmt, with_paper, f1)
    except PalopError as e:
        _fail(e)
    if out:
        out.write_text(text)
        typer.echo(f"wrote {out}")
    else:
        typer.echo(text)


@app.command()
def report(
    run_dir: Path = typer.Argument(..., help="run directory"),
    out: Path | None = typer.Option(None, "-o", "--out", help="HTML file (default RUN/report.html)"),
    screenshot: Path | None = typer.Option(None, "--screenshot", help="also save a PNG (headless Chromium)"),
) -> None:
    """Write the run's HTML report: table, crops, labels over iterations, training curves, map and path."""
    from .evaluate.report import screenshot as shot
    from .evaluate.report import write_report

    try:
        path = write_report(run_dir, out)
        if screenshot:
            shot(path, screenshot)
    except PalopError as e:
        _fail(e)
    typer.echo(f"wrote {path}" + (f" and {screenshot}" if screenshot else ""))


@app.command()
def view(
    run_dir: Path = typer.Argument(..., help="run directory"),
    out: Path | None = typer.Option(None, "-o", "--out", help="HTML file (default RUN/view.html)"),
    max_frames: int = typer.Option(4000, "--max-frames", min=1, help="frames shown at most, spread over the run"),
    max_crops: int = typer.Option(3000, "--max-crops", min=0, help="sample crops shown at most, spread over the run"),
    screenshot: Path | None = typer.Option(None, "--screenshot", help="also save a PNG (headless Chromium)"),
) -> None:
    """Write the run viewer: one HTML file that replays the run (frames, actions, plan, map, samples, predictions)."""
    from .evaluate.report import screenshot as shot
    from .evaluate.viewer import write_view

    try:
        path = write_view(run_dir, out, max_frames=max_frames, max_thumbs=max_crops)
        if screenshot:
            shot(path, screenshot)
    except PalopError as e:
        _fail(e)
    size = path.stat().st_size / 1e6
    typer.echo(
        f"wrote {path} ({size:.1f} MB); open it in a browser" + (f"; screenshot {screenshot}" if screenshot else "")
    )


detector_app = typer.Typer(no_args_is_help=True, help="The learned object detector (the ND variant).")
app.add_typer(detector_app, name="detector")


@detector_app.command("collect")
def detector_collect(
    split: str = typer.Option("train", "--split", help="train, val or test"),
    out: Path | None = typer.Option(None, "--out", help="default data/detection/SPLIT"),
    frames: int = typer.Option(50, "--frames", min=1, help="frames a scene"),
    seed: int = typer.Option(0, "--seed", help="seed of the poses (another seed, other frames)"),
) -> None:
    """Images with boxes and types from the simulator's masks, as COCO JSON."""
    from rich.progress import Progress

    from .learn.detection import collect_detection_data

    out = out or Path("data/detection") / split
    try:
        with Progress() as bar:
            task = bar.add_task(f"{split} frames", total=None)
            r = collect_detection_data(
                split, out, frames, seed=seed, progress=lambda k, n: bar.update(task, completed=k, total=n)
            )
    except PalopError as e:
        _fail(e)
    typer.echo(f"wrote {out}: {r['images']} images, {r['annotations']} boxes, {r['scenes']} scenes")


@detector_app.command("train")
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
    from .learn.detection import train_detector

    try:
        meta = train_detector(
            data,
            out,
            epochs,
            batch_size,
            lr,
            threads,
            max_seconds=max_minutes * 60 if max_minutes else None,
            arch=arch,
            progress=lambda r: typer.echo(
                f"  epoch {r['epoch']}: loss {r['loss']:.3f}, {r['images_per_s']:.1f} images/s"
            ),
        )
    except PalopError as e:
        _fail(e)
    typer.echo(f"wrote {out} ({meta['seconds'] / 60:.1f} min, {meta['epochs_run']} epochs)")
    typer.echo(f"  evaluate it: palop detector eval --weights {out}; use it: palop run --detector learned:{out}")


@detector_app.command("eval")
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
) -> None:
    """COCO mAP@0.5 and per-type recall on a COCO folder (the validation scenes), and frames a second."""
    from .learn.detection import ensure_val_data, evaluate_detector, record_eval
    from .perception.learned import default_weights, is_packaged

    weights = weights or default_weights()
    typer.echo(f"weights: {weights}" + (" (palop's own)" if is_packaged(weights) else ""))
    try:
        ensure_val_data(data, say=typer.echo)
        r = evaluate_detector(weights, data, 100 if quick else None, threads)
    except PalopError as e:
        _fail(e)
    for t, v in sorted(r["per_type"].items()):
        typer.echo(f"  {t:14s} AP50 {v['ap50']:.3f}  recall {v['recall']:.3f}  ({v['instances']} boxes)")
    th = r["best_f1_threshold"]
    typer.echo(
        f"  best F1 {th['f1']:.3f} at score {th['score']:.2f} (precision {th['precision']:.3f}, "
        f"recall {th['recall']:.3f}): the agent's default threshold for these weights"
    )
    if not quick:
        where = record_eval(weights, r, data, out)
        typer.echo(f"  kept in {where}" if where else f"  (could not write beside {weights})")
    typer.echo(f"RESULT map50={r['map50']:.3f} detector_fps={r['fps']:.1f}")


experiment_app = typer.Typer(no_args_is_help=True, help="Experiments: the paper's protocol, locally or on Ray.")
app.add_typer(experiment_app, name="experiment")


@experiment_app.command("run")
def experiment_run(
    config: Path = typer.Argument(..., help="experiment config (TOML), e.g. experiments/smoke.toml"),
    executor: str = typer.Option("local", "--executor", help="local (process pool) or ray"),
    address: str | None = typer.Option(None, "--address", help="Ray cluster address"),
    workers: int | None = typer.Option(None, "--workers", min=1, help="parallel cells (default: the cores)"),
    out: Path | None = typer.Option(None, "--out", help="the experiment's folder instead of [experiment] out"),
    scenes: str | None = typer.Option(
        None, "--scenes", help="run only these scenes (names or train, val, test, heldout; comma-separated)"
    ),
    iterations: int | None = typer.Option(
        None,
        "--iterations",
        min=1,
        help="each run's budget instead of the config's (the folder gets an -Nit suffix unless --out is given)",
    ),
    variants: str | None = typer.Option(
        None, "--variants", help="run only these of the config's variants (comma-separated, e.g. gtd)"
    ),
    seeds: str | None = typer.Option(None, "--seeds", help="start seeds instead of the config's (comma-separated)"),
    baseline: bool | None = typer.Option(
        None, "--baseline/--no-baseline", help="run the offline baseline cells or not (default: the config's)"
    ),
) -> None:
    """Run every cell (scene x variant x seed, and the baseline) not yet done, then aggregate."""
    from dataclasses import replace

    from rich.progress import Progress

    from .experiments import load_config, plan_cells, run_experiment
    from .experiments.protocol import expand_scenes

    try:
        cfg = load_config(config)
        if scenes:
            cfg.scenes = expand_scenes([x.strip() for x in scenes.split(",") if x.strip()], "--scenes")
        if variants:
            want = [x.strip() for x in variants.split(",") if x.strip()]
            unknown = [v for v in want if v not in cfg.variants]
            if unknown:
                raise ConfigError(f"--variants {','.join(unknown)}: not in {config} (it has {', '.join(cfg.variants)})")
            cfg.variants = want
        if seeds:
            try:
                cfg.seeds = [int(x) for x in seeds.split(",") if x.strip()]
            except ValueError as e:
                raise ConfigError(f"--seeds {seeds!r}: give integers, comma-separated") from e
            if not cfg.seeds or len(set(cfg.seeds)) != len(cfg.seeds) or min(cfg.seeds) < 0:
                raise ConfigError(f"--seeds {seeds!r}: distinct integers >= 0")
        if baseline is not None:
            cfg.baseline = baseline
        if iterations:
            cfg.run = replace(cfg.run, agent=replace(cfg.run.agent, iterations=iterations))
            if not out:  # cells of another budget never mix with the config's own
                cfg.out = f"{cfg.out}-{iterations}it"
        if out:
            cfg.out = str(out)
        cells = plan_cells(cfg)
        with Progress() as bar:
            task = bar.add_task("cells", total=len(cells))
            done0 = sum(RunDir(Path(cfg.out) / c.key).done.exists() for c in cells)
            bar.update(task, completed=done0)

            def progress(r: dict) -> None:
                bar.advance(task)
                bar.console.print(
                    f"  {r['key']}: "
                    + (
                        f"failed: {r['error']}"
                        if "error" in r
                        else f"done in {r['seconds']['total']:.0f} s, weighted P "
                        f"{_f2(r['weighted']['all']['precision'])} R {_f2(r['weighted']['all']['recall'])}"
                    )
                )

            agg = run_experiment(cfg, executor, workers, address, progress)
    except PalopError as e:
        _fail(e)
    typer.echo(
        f"{agg['done']}/{agg['cells']} cells done, {len(agg['failed'])} failed; "
        f"table: {Path(cfg.out) / 'table.md'}; data: {Path(cfg.out) / 'aggregate.json'}"
    )
    for f in agg["failed"]:
        typer.echo(f"  failed {f['key']}: {f['error']}")
    for d in agg.get("resumed", []):
        typer.echo(f"  resumed {d['key']}: {d['segments']} segments, {d['from_checkpoint']} from a checkpoint")
    if agg["failed"]:
        raise typer.Exit(1)  # a failed cell fails the command (the others' results are kept)


@experiment_app.command("summary")
def experiment_summary(
    folder: Path = typer.Argument(..., help="an experiment's folder ([experiment] out), e.g. runs/experiments/paper"),
    readme: Path | None = typer.Option(
        None, "--readme", help="also rewrite this file's results-table block (between its two marker lines)"
    ),
    also: list[Path] = typer.Option(
        [],
        "--with",
        help="a cells.csv whose cells the folder has not (repeatable): a protocol run in parts, e.g. "
        "GTD shipped in docs/results/NAME/cells.csv and ND run later",
    ),
    with_variant: list[str] = typer.Option(
        [], "--with-variant", help="take only this variant's cells from the --with files (repeatable; default: all)"
    ),
) -> None:
    """Score every finished cell of an experiment again: summary.json and cells.csv, the results
    tables, and the paper's Table 2 layout over every cell (table.md, .tex, .csv)."""
    from .evaluate.table import paper_table
    from .experiments.summary import (
        load_cells,
        merge_cells,
        read_cells_csv,
        render_results,
        replace_readme_block,
        write_summary,
        write_tables,
    )

    try:
        if folder.is_file():
            raise ConfigError(
                f"{folder}: a file; give the folder it is in (summary.json and cells.csv are written there)"
            )
        cells = load_cells(folder)
        for csv_path in also:
            extra = [c for c in read_cells_csv(csv_path) if not with_variant or c["variant"] in with_variant]
            cells, added = merge_cells(cells, extra)
            typer.echo(f"--with {csv_path}: {added} cells the folder has not")
        summary = write_summary(folder, cells)
        write_tables(folder, cells)
        md = render_results(summary, paper_table())
        if readme is not None:
            if not readme.exists():
                raise ConfigError(f"--readme {readme}: no such file")
            readme.write_text(replace_readme_block(readme.read_text(), md, str(readme)))
    except PalopError as e:
        _fail(e)
    typer.echo(md, nl=False)
    typer.echo(
        f"wrote {folder / 'summary.json'}, {folder / 'cells.csv'} and {folder / 'table.md'} (.tex, .csv)"
        + (f"; updated {readme}" if readme else "")
    )


@experiment_app.command("compare")
def experiment_compare(
    a: Path = typer.Argument(..., help="an experiment's folder, or a cells.csv (the one compared)"),
    b: Path = typer.Argument(
        ..., help="another experiment's folder, or a cells.csv such as one under docs/results (the reference)"
    ),
    variant: str = typer.Option("gtd", "--variant", help="the variant compared (gtd, nd, offline)"),
    json_out: Path | None = typer.Option(None, "--json", help="also write the comparison here (JSON)"),
) -> None:
    """Two experiments paired by scene and seed: per metric the means, the median difference A - B, and
    in how many pairs A is higher or lower."""
    import json as _json

    from .experiments.summary import compare_experiments, load_cells

    try:
        r = compare_experiments(load_cells(a), load_cells(b), variant)
        if not r["pairs"]:
            raise ConfigError(f"{a} and {b} have no (scene, seed) of variant {variant!r} in common (--variant)")
    except PalopError as e:
        _fail(e)
    typer.echo(f"{a} (A) against {b} (B), {variant}, {r['pairs']} (scene, seed) pairs")
    typer.echo("| metric | A | B | median A - B | A higher / lower / equal |")
    typer.echo("|---|---:|---:|---:|---:|")
    for m, x in r["metrics"].items():
        if x["a"] is None:
            continue
        typer.echo(
            f"| {m} | {x['a']:.3f} | {x['b']:.3f} | {x['median_diff']:+.3f} | {x['higher']} / {x['lower']} / {x['equal']} |"
        )
    if json_out is not None:
        json_out.write_text(_json.dumps(r, indent=1))
        typer.echo(f"wrote {json_out}")


@experiment_app.command("gap")
def experiment_gap(
    sources: list[Path] = typer.Argument(
        ...,
        help="experiment folders or cells.csv files, their cells taken together (the first's win where two "
        "have one), e.g. an agent's folder and the folder or cells.csv that holds the baseline of its scenes",
    ),
    variant: str = typer.Option("gtd", "--variant", help="the variant whose loss is broken down (gtd, nd)"),
    against: str = typer.Option("offline", "--against", help="the reference variant"),
    top: int = typer.Option(15, "--top", min=0, help="how many (scene, pair) rows to print"),
    json_out: Path | None = typer.Option(None, "--json", help="also write the breakdown here (JSON)"),
) -> None:
    """Where a variant loses F1 to the offline baseline: the |G|-weighted gap over every present pair
    of the scenes both have, and each pair's, property's and object count's part of it."""
    import json as _json

    from .experiments.summary import load_cells, merge_cells, pair_gap

    try:
        cells: list[dict] = []
        for s in sources:
            cells, _ = merge_cells(cells, load_cells(s))
        r = pair_gap(cells, variant, against)
        if not r["pairs"]:
            raise ConfigError(
                f"no scene has both {variant!r} and {against!r} cells in {', '.join(map(str, sources))} "
                "(add the folder or cells.csv with the other's cells, or --variant / --against)"
            )
    except PalopError as e:
        _fail(e)
    typer.echo(
        f"{variant} against {against}, {r['scenes']} scenes, {r['pairs']} (scene, pair): F1 gap {r['gap']:+.3f} "
        f"(pooled, |G|-weighted); {r['unlearned']:.0%} of it from seeds that did not learn the pair"
    )
    for title, key in (("pair", "by_pair"), ("property", "by_property"), ("objects of the type", "by_objects")):
        typer.echo(f"\n| {title} | share of the gap | share of G | (scene, pair) |\n|---|---:|---:|---:|")
        rows = list(r[key].items())
        for k, g in rows[:top] if key == "by_pair" else rows:
            typer.echo(f"| {k} | {g['share']:.2f} | {g['G_share']:.2f} | {g['rows']} |")

    def _f(x: float | None) -> str:
        return "-" if x is None else f"{x:.3f}"

    typer.echo(
        f"\n| scene | pair | G | learned | F1 | F1 {against} | precision | precision {against} | share |"
        "\n|---|---|---:|---:|---:|---:|---:|---:|---:|"
    )
    for x in r["rows"][:top]:
        typer.echo(
            f"| {x['scene']} | {x['pair']} | {x['G']} | {x['learned']}/{x['seeds']} | {x['f1']:.3f} | "
            f"{x['f1_against']:.3f} | {_f(x['precision'])} | {_f(x['precision_against'])} | {x['share']:.2f} |"
        )
    if json_out is not None:
        json_out.write_text(_json.dumps(r, indent=1))
        typer.echo(f"wrote {json_out}")


@experiment_app.command("runs")
def experiment_runs(
    summaries: list[Path] = typer.Argument(
        ..., help="summary.json files of protocol runs, in the table's order, e.g. docs/results/*/summary.json"
    ),
    readme: Path | None = typer.Option(
        None, "--readme", help="also rewrite this file's runs-table block (between its two marker lines)"
    ),
) -> None:
    """Protocol runs side by side, one row each (named by the folder their summary.json is in): GTD's
    coverage, F1, precision and recall, its F1 against the baseline's, ND's, the baseline's F1."""
    import json as _json

    from .experiments.summary import RUNS_BEGIN, RUNS_END, render_runs, replace_readme_block

    try:
        named = []
        for p in summaries:
            if p.is_dir():
                p = p / "summary.json"
            if not p.is_file():
                raise ConfigError(f"{p}: no such file (give summary.json files, or the folders they are in)")
            try:
                named.append((p.parent.name, _json.loads(p.read_text())))
            except ValueError as e:
                raise ConfigError(f"{p}: not JSON ({e})") from e
        md = render_runs(named)
        if readme is not None:
            if not readme.exists():
                raise ConfigError(f"--readme {readme}: no such file")
            readme.write_text(replace_readme_block(readme.read_text(), md, str(readme), RUNS_BEGIN, RUNS_END))
    except PalopError as e:
        _fail(e)
    typer.echo(md, nl=False)
    if readme is not None:
        typer.echo(f"updated {readme}")


@experiment_app.command("noise-sweep")
def experiment_noise_sweep(
    scene: str = typer.Option("bathroom_25", "--scene", help="the scene swept"),
    levels: str = typer.Option("0,0.1,0.2,0.3,0.5", "--levels", help="noise levels, comma-separated"),
    iterations: int = typer.Option(DEFAULT_ITERATIONS, "--iterations", min=1, help="each run's budget"),
    out: Path = typer.Option(Path("runs/noise-sweep"), "--out", help="folder for the runs, sweep.json and the plot"),
) -> None:
    """Weighted precision and recall against detector noise (JSON, then sweep.png)."""
    from .experiments.noise import noise_sweep

    try:
        xs = [float(x) for x in levels.split(",")]
    except ValueError:
        _fail(PalopError(f"--levels must be numbers separated by commas, not {levels!r}"))
    try:
        res = noise_sweep(scene, xs, out, iterations, progress=typer.echo)
    except PalopError as e:
        _fail(e)
    typer.echo(f"wrote {out / 'sweep.json'} and {out / 'sweep.png'} ({len(res['rows'])} levels)")


def _f2(x) -> str:
    return "-" if x is None else f"{x:.2f}"


def main() -> None:
    """The console entry point: a failure of the machine itself (a full disk, a folder that cannot be
    made) is one line too, naming the file; what was collected before it stays on disk."""
    try:
        app()
    except OSError as e:
        where = f" ({e.filename})" if getattr(e, "filename", None) else ""
        typer.echo(f"error: {e.strerror or e}{where}", err=True)
        sys.exit(1)


if __name__ == "__main__":
    main()
