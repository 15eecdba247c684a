"""One scene end to end: the ground-truth set G, the agent's run, training what is left, evaluation.

``palop demo``, every cell of ``palop experiment run`` and every level of the noise sweep call
:func:`run_scene`; nothing else orchestrates these stages. Each stage is skipped when its output
exists already, so a killed pipeline picks up where it stopped.
"""

from __future__ import annotations

import os
import shutil
import time
from collections.abc import Callable
from pathlib import Path

from .config import ClassifierConfig, RunConfig
from .rundir import RunDir, write_json

__all__ = ["run_scene", "ground_truth_set", "train_rest", "retrain_all", "release_memory"]
GT_COMPLETE = "complete"


def ground_truth_set(
    config: RunConfig,
    out: Path,
    seed: int | None = None,
    progress: Callable[[int, int, int], None] | None = None,
) -> Path:
    """A scene's G in ``out`` (``config.groundtruth``: its poses and seed; ``seed`` another, as
    G-train's), collected once; safe when several processes ask for it at once.

    It is collected in a hidden temporary folder and renamed into place when complete.
    """
    from .evaluate.groundtruth import collect_gt

    out = Path(out)
    if (out / GT_COMPLETE).exists():
        return out
    out.parent.mkdir(parents=True, exist_ok=True)
    _remove_stale(out.parent, out.name)
    tmp = out.parent / f".{out.name}-{os.getpid()}-{time.time_ns()}"
    try:
        collect_gt(
            config.env.scene or "",
            tmp,
            poses=config.groundtruth.poses,
            seed=config.groundtruth.seed if seed is None else seed,
            progress=progress,
            env=config.env.name,
            settings=dict(config.env.settings),
        )
        try:
            os.rename(tmp, out)
        except OSError:  # another process made it first
            pass
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return out


def release_memory() -> None:
    """Free what a scene left behind before the next one: its crops' features, cycles (gc) and the C
    allocator's idle arenas.

    Without it a process that runs scene after scene (an experiment's worker) grows by a few hundred
    megabytes over the first cells: glibc keeps freed memory of torch and numpy in its arenas.
    """
    import ctypes
    import gc

    from .learn.classifiers import feature_folders, forget_features
    from .learn.datasets import forget_crops

    # the features of the two ground-truth sets used last stay (the next cells are mostly of the same
    # scene: cells are planned scene by scene); a run's own go with it
    kept = [f for f in feature_folders() if (Path(f) / GT_COMPLETE).exists()][-2:]
    forget_features(keep=lambda folder: folder in kept)
    forget_crops()  # the crops' pixels kept since they were written: their features are what stays
    gc.collect()
    try:
        ctypes.CDLL("libc.so.6").malloc_trim(0)
    except (OSError, AttributeError):  # not glibc: nothing to trim
        pass


def _remove_stale(parent: Path, name: str) -> None:
    """Temporary G folders (``.NAME-PID-NS``) of processes that no longer live: a kill's leftovers."""
    for d in parent.glob(f".{name}-*-*"):
        try:
            pid = int(d.name.split("-")[-2])
        except ValueError:
            continue
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            shutil.rmtree(d, ignore_errors=True)
        except PermissionError:
            pass


def train_rest(
    run_dir: Path, classifier: ClassifierConfig, progress: Callable[[dict], None] | None = None
) -> list[dict]:
    """Train every pair with both values in T that the agent did not train itself (the paper trains on
    whatever T holds at the end)."""
    from .learn.datasets import Dataset
    from .learn.train import train_run
    from .pddl import Pair

    rd = RunDir(run_dir)
    ds = Dataset(rd.root)
    try:
        c = ds.counts()
    finally:
        ds.close()
    rest = sorted(
        {Pair(t, p) for t, p, _ in c if c.get((t, p, True)) and c.get((t, p, False)) and not rd.model(t, p).exists()},
        key=str,
    )
    if not rest:
        return []
    return train_run(rd.root, classifier, pairs=rest, workers=1, progress=progress)


def retrain_all(
    run_dir: Path, classifier: ClassifierConfig, progress: Callable[[dict], None] | None = None
) -> list[dict]:
    """Retrain every pair with both values on all the run's T; the agent's models move to ``models-agent/``
    first (once: a rerun retrains again from the same data)."""
    import os

    from .learn.train import train_run

    rd = RunDir(run_dir)
    kept = rd.root / "models-agent"
    if rd.models.exists() and not kept.exists():
        os.replace(rd.models, kept)
    return train_run(rd.root, classifier, workers=1, progress=progress)


def run_scene(
    config: RunConfig,
    out: Path,
    gt: Path | None = None,
    variant: str | None = None,
    progress: Callable[[str, dict], None] | None = None,
) -> dict:
    """Run the whole pipeline for one scene; returns {summary, evaluation, seconds, run}.

    Args:
        config: the run's config tree (environment, scene, domain, agent, detector, classifier).
        out: the pipeline's directory: ``out/run`` is the run directory, ``out/G`` the ground-truth set
            unless ``gt`` names a shared one.
        variant: the name the evaluation records (default: from the detector).
        progress: ``progress(stage, info)`` with stage in gt, agent, train, evaluate.

    G is collected as ``config.groundtruth`` says. With ``config.train.retrain_final`` every pair with
    both values is retrained on all of T after the run (the agent's own models move to
    ``models-agent/``); otherwise the models its Train actions made are scored, as in the paper, and
    only pairs it left untrained are trained.
    """
    from .agent.run import run_agent
    from .evaluate.evaluation import evaluate_run

    out = Path(out)
    if config.env.scene is None:  # the environment's default scene, named in every file that follows
        from dataclasses import replace

        from .envs import make

        env = make(config.env.name, **config.env.settings)
        config = replace(config, env=replace(config.env, scene=getattr(env, "scene", None)))
        env.close()
    times: dict[str, float] = {}
    t0 = time.perf_counter()
    g = ground_truth_set(
        config,
        gt or out / "G",
        progress=(lambda k, n, c: progress("gt", {"done": k, "total": n, "crops": c})) if progress else None,
    )
    times["collect_gt"] = time.perf_counter() - t0
    rd = RunDir(out / "run")
    t = time.perf_counter()
    if rd.summary.exists():
        summary = rd.read_json(rd.summary)
    else:
        summary = run_agent(
            config, rd.root, resume=rd.is_run(), progress=(lambda p: progress("agent", p)) if progress else None
        )
    times["agent"] = time.perf_counter() - t
    times["agent_training"] = float(summary.get("train_seconds", 0.0))
    t = time.perf_counter()
    if config.classifier.trains and config.train.retrain_final:
        retrain_all(rd.root, config.classifier, progress=(lambda r: progress("train", r)) if progress else None)
    elif config.classifier.trains:
        train_rest(rd.root, config.classifier, progress=(lambda r: progress("train", r)) if progress else None)
    times["train_rest"] = time.perf_counter() - t
    t = time.perf_counter()
    ev = evaluate_run(rd.root, g, variant=variant)
    if progress:
        progress("evaluate", ev)
    times["evaluate"] = time.perf_counter() - t
    times["total"] = time.perf_counter() - t0
    result = {"run": str(rd.root), "gt": str(g), "seconds": times, "weighted": ev["weighted"]}
    write_json(rd.done, result)
    release_memory()
    return {"summary": summary, "evaluation": ev, "seconds": times, "run": rd.root, "gt": g}
