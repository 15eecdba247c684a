"""Run directories: one agent run on one scene, never overwritten, resumable."""

from __future__ import annotations

import json
import os
from dataclasses import asdict, fields
from pathlib import Path
from typing import Callable

from ..errors import ConfigError, PalopError
from ..learn.datasets import Dataset
from ..pddl import Pair, read_domain, read_pairs
from .agent import Agent, AgentConfig

__all__ = ["run_agent", "resume_run", "trace_summary", "RunExistsError", "load_pairs", "sim_audit"]


class RunExistsError(PalopError):
    pass


def load_pairs(spec: str | None, domain_name: str = "household") -> list[Pair]:
    from ..domains import pairs_path

    if spec in (None, "all"):
        return read_pairs(pairs_path(domain_name))
    if Path(spec).exists():
        return read_pairs(spec)
    out = []  # inline: "cup:dirty,fridge:is_open"
    allp = set(read_pairs(pairs_path(domain_name)))
    for item in spec.split(","):
        t, _, p = item.strip().partition(":")
        pair = Pair(t, p)
        if pair not in allp:
            raise ConfigError(f"--pairs: {item!r} is not a file nor a TYPE:PROPERTY pair of the {domain_name} domain")
        out.append(pair)
    return out


def sim_audit(env) -> Callable:
    """The label audit: the simulator's value of the detected object's property at that moment."""

    def audit(obs, det, prop: str) -> bool | None:
        idx = det.truth
        if idx is None and obs.instance is not None:  # a learned detector: the instance under most of the mask
            import numpy as np

            ids, n = np.unique(obs.instance[det.mask & (obs.instance >= 0)], return_counts=True)
            idx = int(ids[n.argmax()]) if len(ids) else None
        if idx is None:
            return None
        props = env.sim.objects[idx].props
        return props.get(prop) if obs.instance_types[idx] == det.type else None

    return audit


def _write_json(path: Path, data: dict) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(data, indent=2, default=str))
    os.replace(tmp, path)


def _segments(run_dir: Path) -> tuple[int, int]:
    """(segments started so far, iterations done) from the trace."""
    segs, its = 0, 0
    p = run_dir / "trace.jsonl"
    if p.exists():
        for line in p.read_text().splitlines():
            try:
                rec = json.loads(line)
            except json.JSONDecodeError:  # a line cut by a kill
                continue
            if rec.get("event") == "start":
                segs += 1
            its = max(its, int(rec.get("iteration", rec.get("iterations", 0)) or 0))
    return segs, its


def run_agent(config: AgentConfig, out: Path, pairs: list[Pair], progress=None, resume: bool = False,
              trainer=None, env=None, classifier: str | None = "none") -> dict:
    """Run the agent on ``config.scene``; writes config.json, trace.jsonl, dataset, summary.json in ``out``.

    The Train action trains rho[t,p] with ``classifier`` (a kind of :mod:`palop.learn.classifiers`) and
    saves it under ``out/models``; ``"none"`` records the hand-over only (``trainer`` overrides both).
    """
    out = Path(out)
    config.validate()
    if out.exists() and any(out.iterdir()) and not resume:
        raise RunExistsError(f"run directory {out} exists; use --resume to continue it or choose another --out")
    out.mkdir(parents=True, exist_ok=True)
    if resume and (out / "config.json").exists():
        saved = json.loads((out / "config.json").read_text())
        names = {f.name for f in fields(AgentConfig)}
        config = AgentConfig(**{k: v for k, v in saved["agent"].items() if k in names})
        pairs = [Pair(*p.split(":")) for p in saved["pairs"]]
        classifier = saved.get("classifier", classifier)
    else:
        _write_json(out / "config.json", {"agent": asdict(config), "pairs": [f"{p.type}:{p.prop}" for p in pairs],
                                          "classifier": classifier})
    segment, done = _segments(out)
    remaining = config.iterations - done
    ds = Dataset.open(out)
    from ..domains import domain_path
    from ..envs import make

    own_env = env is None
    env = env or make("household", scene=config.scene, width=config.width, height=config.height,
                      fieldOfView=config.fov)
    agent = None
    try:
        if remaining <= 0:
            raise RunExistsError(f"run {out} has already spent its {config.iterations} iterations")
        cfg = AgentConfig(**{**asdict(config), "iterations": remaining})
        if trainer is None and classifier not in (None, "none"):
            from ..learn.classifiers import ClassifierConfig
            from ..learn.train import TorchTrainer

            trainer = TorchTrainer(ClassifierConfig(kind=classifier))
        agent = Agent(env, read_domain(domain_path("household")), pairs, cfg, out, out.name, ds,
                      trainer=trainer, segment=segment, start_iteration=done, progress=progress,
                      audit=sim_audit(env) if hasattr(env, "sim") else None)
        agent._trace({"event": "start", "iteration": done, "scene": config.scene})
        summary = agent.run_loop()
        summary["config"]["iterations"] = config.iterations
        _write_json(out / "summary.json", summary)
        return summary
    finally:
        if agent is not None:
            agent.close()
        ds.close()
        if own_env:
            env.close()


def resume_run(out: Path, progress=None, trainer=None, classifier: str | None = "none") -> dict:
    if not (Path(out) / "config.json").exists():
        raise ConfigError(f"{out} is not a run directory (no config.json)")
    return run_agent(AgentConfig(), out, [], progress=progress, resume=True, trainer=trainer, classifier=classifier)


def trace_summary(run_dir: Path) -> dict:
    """What a run did, from its trace: actions and outcomes, samples over iterations, segments."""
    p = Path(run_dir) / "trace.jsonl"
    if not p.exists():
        raise ConfigError(f"no trace in {run_dir} (expected {p})")
    actions: dict[str, dict[str, int]] = {}
    samples_over = []
    ends = []
    segs = 0
    total = 0
    for line in p.read_text().splitlines():
        try:
            r = json.loads(line)
        except json.JSONDecodeError:
            continue
        ev = r.get("event")
        if ev == "start":
            segs += 1
        elif ev == "action":
            name = r["action"].strip("()").split()[0]
            kind = r["outcome"].split(" (")[0].split(";")[0]
            actions.setdefault(name, {}).setdefault(kind, 0)
            actions[name][kind] += 1
            total += r.get("samples_added", 0)
            samples_over.append((r["iteration"], total))
        elif ev == "end":
            ends.append(r)
    return {"segments": segs, "actions": actions, "samples_over_iterations": samples_over,
            "end": ends[-1] if ends else None}
