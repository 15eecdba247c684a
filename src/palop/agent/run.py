"""Run directories: one agent run on one scene, from a RunConfig, never overwritten, resumable."""

from __future__ import annotations

from collections.abc import Callable
from contextlib import ExitStack
from dataclasses import replace
from pathlib import Path
from typing import Any

from ..config import ConfigKeyError, RunConfig, from_dict, upgrade_legacy
from ..errors import ConfigError, PalopError
from ..learn.datasets import Dataset
from ..pddl import Pair, read_domain, read_pairs
from ..pddl.ast import Domain
from ..rundir import RunDir
from .loop import Agent, Trainer

__all__ = [
    "run_agent",
    "resume_run",
    "trace_summary",
    "RunExistsError",
    "load_pairs",
    "sim_audit",
    "resolve_domain",
    "make_trainer",
]


class RunExistsError(PalopError):
    """The run directory holds another run (continue it with --resume, or choose another --out)."""


def resolve_domain(cfg: RunConfig, env_domain: str | None = None) -> tuple[Domain, str, Path | None]:
    """The base domain of a run, its proximity predicate, and its shipped pairs file (None for a file).

    ``cfg.domain.name`` is a shipped domain's name or a PDDL file; unset, the environment's domain.
    """
    from ..domains import SHIPPED

    name = cfg.domain.name or env_domain
    if name is None:
        raise ConfigError(f"environment {cfg.env.name!r} names no base domain: give one (--domain NAME|FILE)")
    if name in SHIPPED and not Path(name).exists():
        sd = SHIPPED[name]
        return read_domain(sd.domain_path), cfg.domain.close_to or sd.close_to, sd.pairs_path
    if not Path(name).exists():
        raise ConfigError(f"--domain {name!r} is neither a shipped domain ({', '.join(SHIPPED)}) nor a file")
    return read_domain(name), cfg.domain.close_to or "close_to", None


def load_pairs(spec: str | None, domain: str | Path | None = None) -> list[Pair]:
    """Pairs from 'all' (the shipped domain's file), a pairs file, or inline ``TYPE:PROP,TYPE:PROP``.

    ``domain`` is a shipped domain's name or its pairs file; inline pairs must be among its pairs.
    """
    from ..domains import pairs_path

    shipped = None
    if domain is not None:
        shipped = Path(domain) if Path(str(domain)).suffix == ".txt" else pairs_path(str(domain))
    if spec in (None, "all"):
        if shipped is None:
            raise ConfigError("--pairs FILE or TYPE:PROP,... is needed for a domain that palop does not ship")
        return read_pairs(shipped)
    if Path(spec).exists():
        return read_pairs(spec)
    out: list[Pair] = []
    allp = set(read_pairs(shipped)) if shipped is not None else None
    for item in spec.split(","):
        t, sep, p = item.strip().partition(":")
        if not sep or not t or not p:
            raise ConfigError(f"--pairs: {item!r} is not a file nor a TYPE:PROPERTY pair")
        pair = Pair(t, p)
        if allp is not None and pair not in allp:
            raise ConfigError(f"--pairs: {item!r} is not a pair of the domain's pairs file {shipped}")
        if pair in out:
            raise ConfigError(f"--pairs: {item!r} is given twice")
        out.append(pair)
    return out


def sim_audit(env) -> Callable | None:
    """The label audit on a simulator: the true value of the detected object's property at that moment."""
    from ..envs.base import SimulatorEnv

    if not isinstance(env, SimulatorEnv):
        return None

    def audit(obs, det, prop: str) -> bool | None:
        idx = det.truth
        if idx is None and obs.instance is not None:  # a learned detector: the instance under most of the mask
            import numpy as np

            ids, n = np.unique(obs.instance[det.mask & (obs.instance >= 0)], return_counts=True)
            idx = int(ids[n.argmax()]) if len(ids) else None
        if idx is None:
            return None
        t, props = env.object_properties(idx)
        return props.get(prop) if t == det.type else None

    return audit


def make_trainer(classifier) -> Trainer | None:
    """The Train action's trainer for a classifier config or spec (kind 'none': record only)."""
    from ..config import ClassifierConfig

    cfg = classifier if isinstance(classifier, ClassifierConfig) else ClassifierConfig.from_spec(classifier or "none")
    if not cfg.trains:
        return None
    from ..errors import MissingDependencyError

    try:
        import torch  # noqa: F401  (checked now, not at the first Train action)
    except ImportError as e:
        raise MissingDependencyError(
            f"classifier {cfg.kind!r} needs PyTorch, which is not installed: "
            "pip install 'palop[learn]' (or --set classifier=none)"
        ) from e
    from ..learn.train import TorchTrainer

    return TorchTrainer(cfg)


def _redone(rd: RunDir) -> int:
    """Iterations spent after a checkpoint by processes that were stopped, summed over the run."""
    from ..rundir import to_int

    return sum(to_int(rec.get("redone")) for rec in rd.records() if rec.get("event") == "resumed")


def _indexed(rd: RunDir) -> int:
    """Rows in the run's dataset index (0 when it is missing, empty or unreadable)."""
    import sqlite3

    if not rd.dataset.exists():
        return 0
    try:
        con = sqlite3.connect(f"file:{rd.dataset}?mode=ro", uri=True)
        try:
            return int(con.execute("SELECT COUNT(*) FROM samples").fetchone()[0])
        finally:
            con.close()
    except sqlite3.Error:
        return 0


def _saved(rd: RunDir) -> tuple[RunConfig, list[Pair]]:
    raw = rd.read_config()
    if not isinstance(raw, dict) or not isinstance(raw.get("run"), dict):
        raise ConfigError(f"{rd.config} was written by an older palop (no 'run' table); start a new run")
    try:
        cfg = from_dict(RunConfig, upgrade_legacy(raw["run"]))
    except ConfigKeyError as e:
        raise ConfigKeyError(e.path, e.detail, str(rd.config)) from None
    return cfg, [Pair(*p.split(":")) for p in raw["pairs"]]


def run_agent(
    config: RunConfig,
    out: Path,
    pairs: list[Pair] | None = None,
    progress=None,
    resume: bool = False,
    trainer: Trainer | None = None,
    env: Any = None,
    detector: Any = None,
    executor: Any = None,
    domain: Domain | None = None,
) -> dict:
    """Run the agent as ``config`` says; writes config, trace, dataset, models and summary in ``out``.

    ``pairs`` overrides ``config.domain.pairs``; ``env``, ``detector`` and ``domain`` may be objects
    (then the config's names are only recorded). On ``resume`` the saved config wins and the run goes on for the
    iterations it has left. ``executor`` is an Executor subclass (a seam for tests and extensions).
    """
    rd = RunDir(out)
    locks = ExitStack()
    if resume:
        if not rd.is_run():
            raise ConfigError(f"{rd.root} is not a run directory (no {RunDir.CONFIG}); nothing to resume")
        if any((rd.root / "images").rglob("*.png")) and _indexed(rd) == 0:
            raise ConfigError(
                f"{rd.root} has images but no index of them ({rd.dataset} missing or empty); "
                "refusing to resume over them (restore the index, or start a new run with another --out)"
            )
        locks.enter_context(rd.lock())  # before anything is read for writing: a second writer stops here
        config, pairs = _saved(rd)
    elif not rd.is_empty():
        raise RunExistsError(f"run directory {rd.root} exists; use --resume to continue it or choose another --out")

    with locks:
        return _run(rd, config, pairs, progress, resume, trainer, env, detector, executor, domain, locks)


def _run(rd, config, pairs, progress, resume, trainer, env, detector, executor, domain, locks) -> dict:
    from ..envs import make

    own_env = env is None
    if own_env:
        kw = dict(config.env.settings)
        if config.env.scene is not None:
            kw["scene"] = config.env.scene
        env = make(config.env.name, **kw)
    try:
        config = replace(
            config,
            agent=config.agent.resolve(getattr(env, "agent_settings", {})),
            env=replace(config.env, scene=config.env.scene or getattr(env, "scene", None)),
        )
        config.validate()
        if domain is not None:  # a parsed Domain object: its proximity predicate as configured
            base, close_to, shipped_pairs = domain, config.domain.close_to or "close_to", None
        else:
            base, close_to, shipped_pairs = resolve_domain(config, getattr(env, "domain", None))
        if pairs is None:
            pairs = load_pairs(config.domain.pairs, shipped_pairs)
        if detector is None:
            from ..perception import make_detector

            detector = make_detector(config.detector)
        if not resume:
            # start the episode once before anything is written: a bad scene or a missing extra fails
            # here and leaves no directory behind to block the retry
            env.reset(seed=config.agent.seed, scene=config.env.scene)
            rd.root.mkdir(parents=True, exist_ok=True)
            locks.enter_context(rd.lock())
            if rd.is_run():  # another process started a run here meanwhile
                raise RunExistsError(f"run directory {rd.root} was started by another process; use --resume")
            rd.write_config(
                {
                    "run": config.to_dict(),
                    "pairs": [f"{p.type}:{p.prop}" for p in pairs],
                    "close_to": close_to,
                    "domain_file": str(base.source or ""),
                }
            )
        segment, done = rd.segments()
        checkpoint = None
        if resume and rd.checkpoint.exists() and hasattr(env, "set_state"):
            from .checkpoint import load_checkpoint

            # the episode continues from the last whole action: the budget counts the episode's own
            # iterations, so the part of an action cut by the stop is redone (and reported as redone)
            checkpoint = load_checkpoint(rd.checkpoint)
            redone = max(0, done - int(checkpoint["iteration"]))
            done = int(checkpoint["iteration"])
        remaining = config.agent.budget.iterations - done
        if remaining <= 0:
            raise RunExistsError(f"run {rd.root} has already spent its {config.agent.budget.iterations} iterations")
        trainer = trainer or make_trainer(config.classifier)
        if checkpoint is not None and hasattr(trainer, "restore"):
            trainer.restore(rd.root)  # the classifiers trained before the stop set beliefs again
        ds = Dataset.open(rd.root)
        rolled = ds.rollback(int(checkpoint["iteration"]), segment) if checkpoint is not None else 0
        agent = None
        frames = None
        if config.agent.record.every:
            from .frames import FrameRecorder

            frames = FrameRecorder(
                rd.frames, every=config.agent.record.every, size=config.agent.record.size, segment=segment
            )
        try:
            agent = Agent(
                env,
                base,
                pairs,
                replace(config.agent, budget=replace(config.agent.budget, iterations=remaining)),
                rd.root,
                rd.root.name,
                ds,
                detector,
                trainer=trainer,
                segment=segment,
                start_iteration=done,
                scene=config.env.scene,
                close_to=close_to,
                encoding=config.domain.encoding,
                explored_for=config.domain.explored_for,
                progress=progress,
                audit=sim_audit(env),
                frames=frames,
                **({"executor": executor} if executor else {}),
            )
            agent._trace({"event": "start", "iteration": done, "scene": config.env.scene, "env": config.env.name})
            if checkpoint is not None:
                agent._trace(
                    {
                        "event": "resumed",
                        "iteration": done,
                        "from": "checkpoint",
                        "redone": redone,
                        "rolled_back": rolled,
                    }
                )
            summary = agent.run_loop(resume=checkpoint)
            summary["config"] = config.to_dict()
            summary["iterations_redone"] = _redone(rd)
            rd.write_summary(summary)
            return summary
        finally:
            if agent is not None:
                agent.close()
            if frames is not None:
                frames.close()
            ds.close()
    finally:
        if own_env:
            env.close()


def resume_run(out: Path, progress=None, trainer: Trainer | None = None) -> dict:
    """Continue the run in ``out`` with its saved config."""
    return run_agent(RunConfig(), out, progress=progress, resume=True, trainer=trainer)


def trace_summary(run_dir: Path) -> dict:
    """What a run did, from its trace: actions and their outcomes, samples over iterations, segments."""
    from ..rundir import to_int

    rd = RunDir(run_dir)
    if not rd.trace.exists():
        raise ConfigError(f"no trace in {run_dir} (expected {rd.trace})")
    actions: dict[str, dict[str, int]] = {}
    samples_over = []
    ends = []
    segs = 0
    total = 0
    for r in rd.records():
        ev = r.get("event")
        if ev == "start":
            segs += 1
        elif ev == "action":
            name = (str(r.get("action", "")).strip("()").split() or ["?"])[0]
            kind = str(r.get("outcome", "")).split(" (")[0].split(";")[0]
            actions.setdefault(name, {}).setdefault(kind, 0)
            actions[name][kind] += 1
            total += to_int(r.get("samples_added"))
            samples_over.append((to_int(r.get("iteration")), total))
        elif ev in ("refine", "after_train"):  # a visit after the goal, or after a Train action
            kind = "samples" if r.get("samples_added") else "no view"
            actions.setdefault(ev, {}).setdefault(kind, 0)
            actions[ev][kind] += 1
            total += to_int(r.get("samples_added"))
            samples_over.append((to_int(r.get("iteration")), total))
        elif ev == "end":
            ends.append(r)
    return {
        "segments": segs,
        "actions": actions,
        "samples_over_iterations": samples_over,
        "end": ends[-1] if ends else None,
    }
