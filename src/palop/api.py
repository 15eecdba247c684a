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

from .config import LEGACY_AGENT, Layers, build, load_method, nest
from .pddl import Pair

__all__ = ["learn_properties"]


def learn_properties(
    domain: Any,
    pairs: str | list[Pair] | list[tuple[str, str]],
    env: Any,
    out: str | Path,
    detector: Any = "gt",
    classifier: Any = None,
    close_to: str | None = None,
    scene: str | None = None,
    progress: Any = None,
    method: str = "palop",
    settings: dict[str, Any] | None = None,
    **agent: Any,
) -> dict:
    """Run the agent (Algorithm 1) and return its summary; the run directory is ``out``.

    ``method`` is a shipped method (``palop``, ``paper``) or a method file; ``settings`` sets any key of
    the config tree by its path (``{"agent.observe.views": 4}``); ``agent`` takes the agent's
    settings by their short names (``iterations=400``, ``sufficient=20``, ``pair_order="plan"``).
    ``classifier`` unset: the method's.
    """
    from .agent.run import run_agent
    from .pddl.ast import Domain

    env_obj = None if isinstance(env, str) else env
    det_obj = None if isinstance(detector, str) else detector
    trainer = None if isinstance(classifier, str) or classifier is None else classifier
    dom_obj = domain if isinstance(domain, Domain) else None
    pair_list = None
    if not isinstance(pairs, str):
        pair_list = [p if isinstance(p, Pair) else Pair(*p) for p in pairs]
    tree: dict[str, Any] = {
        "env.name": env if isinstance(env, str) else type(env).__name__,
        "env.scene": scene,
        "domain.name": None if dom_obj is not None else str(domain),
        "domain.pairs": pairs if isinstance(pairs, str) else "all",
        "domain.close_to": close_to,
        "detector": detector if isinstance(detector, str) else "gt",
    }
    if classifier is not None:
        tree["classifier"] = classifier if isinstance(classifier, str) else "none"
    for k, v in agent.items():
        if k != "seed" and k not in LEGACY_AGENT:
            from .errors import ConfigError

            raise ConfigError(f"learn_properties: unknown agent setting {k!r} (short names: {', '.join(LEGACY_AGENT)})")
        tree["agent.seed" if k == "seed" else f"agent.{LEGACY_AGENT[k]}"] = v
    tree.update(settings or {})
    layers: Layers = load_method(method).stack()
    for k, v in tree.items():
        layers.add(nest(k, v), "learn_properties")
    if env_obj is not None:
        from .registry import ENVIRONMENTS

        name = tree["env.name"]
        if name not in ENVIRONMENTS:  # recorded in config.json; resuming needs it registered
            ENVIRONMENTS.register(name, type(env_obj), "registered by learn_properties")
    objects: dict[str, Any] = {"env": env_obj, "detector": det_obj, "domain": dom_obj}  # parts given as objects
    return run_agent(build(layers), Path(out), pairs=pair_list, progress=progress, trainer=trainer, **objects)
