"""palop from Python: one call runs the agent on any domain, environment, detector and classifier.

    import palop
    summary = palop.learn_properties("grid", "lamp:lit,crate:opened", env="grid", out="runs/mine")

Each part is a registered name or an object: ``domain`` a shipped domain's name, a PDDL file or a
parsed :class:`~palop.pddl.ast.Domain`; ``env`` a registered environment's name or an
:class:`~palop.envs.Environment`; ``detector`` a spec (``gt``, ``noisy:0.2``, ...) or a
:class:`~palop.perception.Detector`; ``classifier`` a kind (``palop classifiers``), ``none``, or a
trainer with ``train(pair, dataset, run_dir) -> dict``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from .config import DEFAULT_CLASSIFIER, AgentConfig, DomainConfig, EnvConfig, RunConfig
from .pddl import Pair

__all__ = ["learn_properties"]


def learn_properties(
    domain: Any,
    pairs: str | list[Pair] | list[tuple[str, str]],
    env: Any,
    out: str | Path,
    detector: Any = "gt",
    classifier: Any = DEFAULT_CLASSIFIER,
    close_to: str | None = None,
    scene: str | None = None,
    progress: Any = None,
    **agent: Any,
) -> dict:
    """Run the agent (Algorithm 1) and return its summary; the run directory is ``out``.

    ``agent`` holds :class:`~palop.config.AgentConfig` fields (``iterations=400``, ``sufficient=20``).
    """
    from .agent.run import run_agent
    from .pddl.ast import Domain

    env_obj = None if isinstance(env, str) else env
    det_obj = None if isinstance(detector, str) else detector
    trainer = None if isinstance(classifier, str) else classifier
    dom_obj = domain if isinstance(domain, Domain) else None
    pair_list = None
    if not isinstance(pairs, str):
        pair_list = [p if isinstance(p, Pair) else Pair(*p) for p in pairs]
    cfg = RunConfig(
        env=EnvConfig(env if isinstance(env, str) else type(env).__name__, scene),
        domain=DomainConfig(
            None if dom_obj is not None else str(domain), pairs if isinstance(pairs, str) else "all", close_to
        ),
        agent=AgentConfig(**agent),
        detector=detector if isinstance(detector, str) else "gt",
        classifier=classifier if isinstance(classifier, str) else "none",
    )
    if env_obj is not None:
        from .envs.registry import ENVIRONMENTS

        if cfg.env.name not in ENVIRONMENTS:  # recorded in config.json; resuming needs it registered
            ENVIRONMENTS.register(cfg.env.name, type(env_obj), "registered by learn_properties")
    return run_agent(
        cfg,
        Path(out),
        pairs=pair_list,
        progress=progress,
        trainer=trainer,
        env=env_obj,
        detector=det_obj,
        domain=dom_obj,
    )
