"""Shared small fixtures: the household domain, compiled domains and generated states."""

from __future__ import annotations

import random

from palop.domains import domain_path, pairs_path
from palop.pddl import Pair, compile_learning_domain, read_domain, read_pairs

BASE = read_domain(domain_path("household"))
PAIRS = read_pairs(pairs_path("household"))


def compiled(encoding="fast", pairs=None, explored_for="pair"):
    return compile_learning_domain(BASE, pairs or PAIRS, encoding=encoding, explored_for=explored_for)


def random_state(c, n_objects: int, seed: int):
    """Objects of the pairs' types with random facts a learning agent could believe."""
    rng = random.Random(seed)
    types = sorted({p.type for p in c.pairs})
    objs, facts = {}, set()
    for i in range(n_objects):
        t = rng.choice(types)
        o = f"{t}{i}"
        objs[o] = t
        facts.add(("has_type", o, c.type_const[t]))
    names = list(objs)
    if names and rng.random() < 0.5:
        facts.add(("close_to", rng.choice(names)))
    for p in c.pairs:
        tc = c.type_const[p.type]
        for pos in (True, False):
            v = c.value(p.prop, pos)
            r = rng.random()
            if r < 0.2:
                facts.add(("sufficient_obs", tc, v))
            for o, t in objs.items():
                if t == p.type and rng.random() < 0.3:
                    facts.add(("viewed", o, tc, v))
        if rng.random() < 0.05:
            facts.add(("learned", tc, c.value(p.prop, True), c.value(p.prop, False)))
    for o, t in objs.items():
        for p in c.pairs:
            if p.type == t and rng.random() < 0.5:
                val = rng.random() < 0.5
                facts.add(("known", o, c.value(p.prop, val)))
                if val:
                    facts.add((p.prop, o))
    return objs, facts


def run_config(scene="bathroom_25", iterations=500, pairs="all", env="household", classifier="none", detector="gt",
               **agent):
    """A RunConfig for tests: record-only training unless a classifier is named."""
    from palop.config import AgentConfig, DomainConfig, EnvConfig, RunConfig

    return RunConfig(env=EnvConfig(env, scene), domain=DomainConfig(pairs=pairs),
                     agent=AgentConfig.short(iterations=iterations, **agent), detector=detector, classifier=classifier)


def grid_experiment(path, out, iterations=40, poses=10, detectors='["gt"]', baseline="false", classifier="none",
                    extra=""):
    """A one-cell grid experiment file (the paper's method on grid_1) for tests; returns its path."""
    from pathlib import Path

    path = Path(path)
    path.write_text(f"""
[experiment]
scenes = ["grid_1"]
methods = ["paper"]
detectors = {detectors}
baseline = {baseline}
out = "{out}"
[run]
classifier = "{classifier}"
[run.env]
name = "grid"
[run.agent.budget]
iterations = {iterations}
[run.groundtruth]
poses = {poses}
{extra}
""")
    return path
