"""The paper's protocol from a config file: per cell (scene x variant x seed) collect G, run the agent,
train, evaluate; an offline baseline per scene; then the table across scenes with its spread.

A cell's directory holds ``done.json`` once it finished (a rerun skips it) or ``failed.json`` with the
error (the other cells go on). Cells run on an executor: a local process pool (default) or Ray.
"""

from __future__ import annotations

import json
import os
import time
import tomllib
import traceback
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path

from ..config import RunConfig, from_dict
from ..errors import ConfigError, MissingDependencyError
from ..rundir import RunDir, write_json

__all__ = ["ExperimentConfig", "load_config", "plan_cells", "run_cell", "run_experiment", "aggregate", "Cell"]

VARIANTS = {"gtd": "gt"}  # variant -> detector; ND joins when a learned detector is configured


@dataclass
class ExperimentConfig:
    """An experiment: which cells (scenes x variants x seeds, and the baseline) and each cell's run.

    ``run`` is the config tree of every agent run (``[run]``, ``[run.agent]``, ``[run.domain]`` in the
    TOML); each cell sets its scene, seed and detector on a copy. ``iterations``, ``pairs``,
    ``classifier`` and ``sufficient`` are accepted in ``[experiment]`` as shortcuts for their places
    in ``run``.
    """

    name: str = "experiment"
    scenes: list[str] = field(default_factory=lambda: ["bathroom_25"])
    variants: list[str] = field(default_factory=lambda: ["gtd"])
    seeds: list[int] = field(default_factory=lambda: [0])
    gt_poses: int = 600
    gt_seed: int = 7
    baseline: bool = True
    # after the run, retrain every pair on all T holds then (the agent's own models kept in models-agent/);
    # the paper scores the models its Train actions made (False)
    retrain_final: bool = False
    out: str = "runs/experiments/experiment"
    detectors: dict[str, str] = field(default_factory=dict)  # variant -> detector name (overrides VARIANTS)
    run: RunConfig = field(default_factory=RunConfig)

    # the shortcuts, read and written through the run tree
    @property
    def iterations(self) -> int:
        """The run's iteration budget (run.agent.iterations)."""
        return self.run.agent.iterations

    @property
    def pairs(self) -> str:
        """The run's pairs (run.domain.pairs)."""
        return self.run.domain.pairs

    @property
    def classifier(self) -> str:
        """The run's classifier kind (run.classifier)."""
        return self.run.classifier


SHORTCUTS = {
    "iterations": ("agent", "iterations"),
    "sufficient": ("agent", "sufficient"),
    "pairs": ("domain", "pairs"),
    "classifier": (None, "classifier"),
}


def load_config(path: Path) -> ExperimentConfig:
    """Read and check an experiment TOML before anything runs: keys, value types, scenes, variants.

    Raises:
        ConfigError: naming the file, the table, the key and what is allowed.
    """
    path = Path(path)
    try:
        raw = tomllib.loads(path.read_text())
    except FileNotFoundError as e:
        raise ConfigError(f"no experiment config at {path}") from e
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"{path}: {e}") from e
    unknown = sorted(set(raw) - {"experiment", "run"})
    if unknown:
        raise ConfigError(
            f"{path}: unknown table [{unknown[0]}] (tables: [experiment], [run], [run.agent], [run.domain], [run.env])"
        )
    sec = raw.get("experiment")
    if not isinstance(sec, dict):
        raise ConfigError(f"{path}: needs an [experiment] table")
    sec = dict(sec)
    run_raw = dict(raw.get("run", {}))
    for key, (table, field_name) in SHORTCUTS.items():
        if key not in sec:
            continue
        dst = run_raw.setdefault(table, {}) if table else run_raw
        if not isinstance(dst, dict) or field_name in dst:
            raise ConfigError(
                f"{path}: [experiment] {key} and [run{'.' + table if table else ''}] {field_name} both given; keep one"
            )
        dst[field_name] = sec.pop(key)
    if "run" in sec:
        raise ConfigError(f"{path}: give the run's settings as a [run] table, not [experiment] run")
    if isinstance(sec.get("scenes"), str):
        raise ConfigError(f"{path}: [experiment] scenes must be a list, e.g. scenes = [{sec['scenes']!r}]")
    cfg = from_dict(ExperimentConfig, {**sec, "run": run_raw}, f"{path} [experiment]")
    cfg.run.validate()
    cfg.scenes = expand_scenes(cfg.scenes, f"{path}: [experiment] scenes")
    if not cfg.seeds or len(set(cfg.seeds)) != len(cfg.seeds) or any(x < 0 for x in cfg.seeds):
        raise ConfigError(f"{path}: [experiment] seeds must be distinct integers >= 0, got {cfg.seeds}")
    if cfg.gt_poses < 1:
        raise ConfigError(f"{path}: [experiment] gt_poses must be at least 1, got {cfg.gt_poses}")
    for v in cfg.variants:
        if v not in VARIANTS and v not in cfg.detectors:
            raise ConfigError(
                f"{path}: variant {v!r} has no detector; known: {', '.join(VARIANTS)} "
                f'(or give [experiment] detectors = {{{v} = "NAME"}})'
            )
    return cfg


@dataclass(frozen=True)
class Cell:
    """One unit of an experiment: an agent run (scene, variant, seed) or a scene's offline baseline."""

    kind: str  # "agent" or "baseline"
    scene: str
    variant: str
    seed: int

    @property
    def key(self) -> str:
        """The cell's directory under the experiment's out: SCENE/VARIANT-SEED or SCENE/offline."""
        return f"{self.scene}/{self.variant}-{self.seed}" if self.kind == "agent" else f"{self.scene}/offline"


def expand_scenes(items: list[str], where: str) -> list[str]:
    """Scene names and splits (``train``, ``val``, ``test``, ``heldout``) as scene names, each once."""
    from ..sim import heldout_names, scene_names, scene_split

    scenes: list[str] = []
    for sc in items:
        if sc in ("train", "val", "test"):
            scenes += [n for n in scene_names() if scene_split(n) == sc]
        elif sc == "heldout":  # 5 new layouts a room kind, indices 30-34 (name more as KIND_35, ...)
            scenes += heldout_names(5)
        else:
            scene_split(sc)  # raises with "did you mean" for an unknown scene
            scenes.append(sc)
    if not scenes:
        raise ConfigError(f"{where} is empty")
    if len(set(scenes)) != len(scenes):
        dup = next(sc for sc in scenes if scenes.count(sc) > 1)
        raise ConfigError(f"{where} lists {dup!r} twice (a cell would run twice)")
    return scenes


def plan_cells(cfg: ExperimentConfig) -> list[Cell]:
    """Every cell of the experiment, agent runs first, then the baselines."""
    cells = [Cell("agent", s, v, seed) for s in cfg.scenes for v in cfg.variants for seed in cfg.seeds]
    if cfg.baseline:
        cells += [Cell("baseline", s, "offline", 0) for s in cfg.scenes]
    return cells


def _run_config(cfg: ExperimentConfig, scene: str, detector: str = "gt", seed: int = 0) -> RunConfig:
    """A cell's run: the experiment's run tree with the cell's scene, seed and detector."""
    from dataclasses import replace

    r = cfg.run
    return replace(r, env=replace(r.env, scene=scene), agent=replace(r.agent, seed=seed), detector=detector)


def run_cell(cfg: ExperimentConfig, cell: Cell, progress: Callable[[str, dict], None] | None = None) -> dict:
    """One cell, start to end (:func:`palop.pipeline.run_scene`); returns what it wrote to ``done.json``."""
    from ..rundir import RunDir

    root = Path(cfg.out)
    cdir = RunDir(root / cell.key)
    if cdir.done.exists():
        return cdir.read_json(cdir.done)
    cdir.root.mkdir(parents=True, exist_ok=True)
    with cdir.lock():  # one writer a cell: a second run of the experiment stops here with the holder's pid
        return _run_cell(cfg, cell, cdir, root, progress)


def _run_cell(cfg: ExperimentConfig, cell: Cell, cdir, root: Path, progress) -> dict:
    from ..evaluate.evaluation import offline_baseline
    from ..learn.classifiers import ClassifierConfig
    from ..pipeline import ground_truth_set, run_scene
    from ..rundir import RunDir, write_json

    if cdir.done.exists():  # finished by another process while this one waited
        return cdir.read_json(cdir.done)
    t0 = time.perf_counter()
    rc = _run_config(cfg, cell.scene)
    if cell.kind == "baseline":
        times: dict[str, float] = {}
        gt = ground_truth_set(rc, root / cell.scene / "G", cfg.gt_poses, cfg.gt_seed)
        times["collect_gt"] = time.perf_counter() - t0
        t = time.perf_counter()
        train_gt = ground_truth_set(rc, root / cell.scene / "G-train", cfg.gt_poses, cfg.gt_seed + 1000)
        times["collect_train_gt"] = time.perf_counter() - t
        t = time.perf_counter()
        ev = offline_baseline(train_gt, gt, ClassifierConfig.from_spec(cfg.classifier))
        times["train_and_evaluate"] = time.perf_counter() - t
        write_json(cdir.evaluation, ev)
        evaluation = cdir.evaluation
    else:
        detector = cfg.detectors.get(cell.variant, VARIANTS.get(cell.variant, "gt"))
        rc = _run_config(cfg, cell.scene, detector, cell.seed)
        r = run_scene(
            rc,
            cdir.root,
            gt=root / cell.scene / "G",
            gt_poses=cfg.gt_poses,
            gt_seed=cfg.gt_seed,
            variant=cell.variant,
            progress=(lambda st, p: progress(cell.key, p) if st == "agent" else None) if progress else None,
            retrain_final=cfg.retrain_final,
        )
        times, ev = r["seconds"], r["evaluation"]
        evaluation = RunDir(r["run"]).evaluation
    times["total"] = time.perf_counter() - t0
    done = {
        "cell": asdict(cell),
        "key": cell.key,
        "seconds": times,
        "evaluation": str(evaluation),
        "weighted": ev["weighted"],
    }
    write_json(cdir.done, done)
    (cdir.root / "failed.json").unlink(missing_ok=True)
    return done


def _cell_job(args) -> dict:
    cfg, cell = args
    try:
        import torch

        torch.set_num_threads(1)
    except ImportError:  # pragma: no cover
        pass
    try:
        return run_cell(cfg, cell)
    except Exception as e:  # noqa: BLE001 - a failed cell is recorded, the others go on
        cdir = Path(cfg.out) / cell.key
        cdir.mkdir(parents=True, exist_ok=True)
        rec = {
            "cell": asdict(cell),
            "key": cell.key,
            "error": f"{type(e).__name__}: {e}",
            "traceback": traceback.format_exc(),
        }
        (cdir / "failed.json").write_text(json.dumps(rec, indent=1))
        return rec


def run_experiment(
    cfg: ExperimentConfig,
    executor: str = "local",
    workers: int | None = None,
    address: str | None = None,
    progress: Callable[[dict], None] | None = None,
) -> dict:
    """Run every cell not yet done, then aggregate. Returns the aggregate (also ``OUT/aggregate.json``)."""
    root = Path(cfg.out)
    root.mkdir(parents=True, exist_ok=True)
    write_json(RunDir(root).config, asdict(cfg))
    cells = plan_cells(cfg)
    todo = [c for c in cells if not RunDir(root / c.key).done.exists()]
    results: list[dict] = []
    if executor == "local":
        workers = workers or max(1, min(os.cpu_count() or 1, len(todo)))
        if workers == 1 or len(todo) <= 1:
            for c in todo:
                r = _cell_job((cfg, c))
                results.append(r)
                if progress:
                    progress(r)
        else:
            import multiprocessing as mp
            from concurrent.futures import ProcessPoolExecutor, as_completed

            with ProcessPoolExecutor(workers, mp_context=mp.get_context("spawn")) as ex:
                futs = [ex.submit(_cell_job, (cfg, c)) for c in todo]
                for f in as_completed(futs):
                    r = f.result()
                    results.append(r)
                    if progress:
                        progress(r)
    elif executor == "ray":
        # nothing of palop reaches the network: Ray's usage statistics off before Ray is imported
        os.environ["RAY_USAGE_STATS_ENABLED"] = "0"
        try:
            import ray
        except ImportError as e:
            raise MissingDependencyError("the Ray executor needs Ray: pip install 'palop[ray]'") from e
        started = False
        if not ray.is_initialized():
            kw = {"address": address} if address else {"num_cpus": workers or os.cpu_count()}
            ray.init(
                **kw, include_dashboard=False, log_to_driver=False, runtime_env={"env_vars": {"OMP_NUM_THREADS": "1"}}
            )
            started = True
        try:
            # a cell whose worker dies (killed, out of memory) is run again; its files resume it
            job = ray.remote(num_cpus=1, max_retries=3)(_cell_job)
            refs = [job.remote((cfg, c)) for c in todo]
            pending = list(refs)
            while pending:
                ready, pending = ray.wait(pending, num_returns=1)
                r = ray.get(ready[0])
                results.append(r)
                if progress:
                    progress(r)
        finally:
            if started:
                ray.shutdown()
    else:
        raise ConfigError(f"--executor must be local or ray, not {executor!r}")
    return aggregate(cfg)


def aggregate(cfg: ExperimentConfig) -> dict:
    """The table across the cells that finished: per variant, mean and 95% interval across scenes."""
    from ..evaluate.table import build_table, render_table

    root = Path(cfg.out)
    by_variant: dict[str, list[dict]] = {}
    failed, times, degraded = [], [], []
    scored: list[dict] = []
    for c in plan_cells(cfg):
        d = root / c.key
        if RunDir(d).done.exists():
            done = RunDir(d).read_json(RunDir(d).done)
            ev = json.loads(Path(done["evaluation"]).read_text())
            by_variant.setdefault(ev["variant"], []).append(ev)
            scored.append({"scene": c.scene, "seed": c.seed, "variant": ev["variant"], "evaluation": ev})
            times.append({"key": c.key, **done["seconds"]})
            trace = RunDir(d / "run").trace
            if trace.exists():
                starts = sum('"event": "start"' in line for line in trace.read_text().splitlines())
                resumed = sum('"event": "resumed"' in line for line in trace.read_text().splitlines())
                if starts > 1:  # stopped and resumed: from its checkpoint, or as a new episode without one
                    degraded.append({"key": c.key, "segments": starts, "from_checkpoint": resumed})
        elif (d / "failed.json").exists():
            failed.append(json.loads((d / "failed.json").read_text()))
    tab = build_table(by_variant) if by_variant else {"variants": [], "aggregated": {}, "pairs": []}
    out = {
        "config": asdict(cfg),
        "cells": len(plan_cells(cfg)),
        "done": sum(len(v) for v in by_variant.values()),
        "failed": [{"key": f["key"], "error": f["error"]} for f in failed],
        "resumed": degraded,  # cells that were stopped and resumed (and how)
        "times": times,
        "aggregated": tab["aggregated"],
    }
    (root / "aggregate.json").write_text(json.dumps(out, indent=1, default=str))
    from .summary import write_summary

    out["summary"] = write_summary(root, scored)["variants"]  # every variant on every present pair
    if by_variant:
        (root / "table.md").write_text(render_table(tab, "md", with_paper=True))
        (root / "table.tex").write_text(render_table(tab, "latex"))
        (root / "table.csv").write_text(render_table(tab, "csv"))
    return out
