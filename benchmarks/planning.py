"""Replanning latency of every planner backend on the agent's kind of problem sequence.

For each size (known objects, all 38 pairs of the household domain), a replanning sequence is
generated as the agent lives it: plan, execute the first step symbolically, sense (observations
sometimes insufficient, new objects sometimes found), replan. The palop backend answers the whole
sequence with its caches warm, as in a run; Fast Downward's CLI and its in-process translator
answer a subsample of the same problems. Every plan is validated.

    python benchmarks/planning.py            # 10, 50, 200, 500 objects
    python benchmarks/planning.py --quick    # 200 objects, < 60 s
"""

from __future__ import annotations

import argparse
import random
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from _common import machine, result_line, stats_ms, write_json  # noqa: E402

from palop.domains import domain_path, pairs_path  # noqa: E402
from palop.pddl import Problem, compile_learning_domain, read_domain, read_pairs  # noqa: E402
from palop.planning import Plan, make_planner, validate_plan  # noqa: E402
from palop.planning.validate import simulate  # noqa: E402


def initial_state(c, n: int, rng: random.Random):
    types = sorted({p.type for p in c.pairs})
    objs = {}
    for i in range(n):
        t = types[i % len(types)] if i < len(types) else rng.choice(types)
        objs[f"{t}_{i}"] = t
    facts = {("has_type", o, c.type_const[t]) for o, t in objs.items()}
    return objs, facts


def replanning_sequence(c, n: int, calls: int, seed: int):
    """Run the symbolic agent loop with the palop planner; return problems and palop's latencies."""
    rng = random.Random(seed)
    objs, facts = initial_state(c, n, rng)
    planner = make_planner("palop")
    problems, latencies, lengths = [], [], []
    next_id = n
    for _ in range(calls):
        p = c.problem(objs, facts)
        t0 = time.perf_counter()
        r = planner.plan(c.domain, p, 60)
        latencies.append(time.perf_counter() - t0)
        assert isinstance(r, Plan), r
        validate_plan(c.domain, p, r.steps)
        problems.append(p)
        lengths.append(len(r))
        if not r.steps:
            break
        step = r.steps[0]
        facts = set(simulate(c.domain, p, [step])) - c.derived_facts(p.init)
        facts = {f for f in facts if f[0] not in ("all_viewed", "free_close_to")}
        # sensing: observations are often insufficient, and new objects turn up
        if step[0] == "observe" and rng.random() < 0.5:
            facts.discard(("sufficient_obs", step[1][1], step[1][2]))
        if rng.random() < 0.03:
            t = rng.choice(sorted({x.type for x in c.pairs}))
            o = f"{t}_{next_id}"
            next_id += 1
            objs[o] = t
            facts.add(("has_type", o, c.type_const[t]))
    return problems, latencies, lengths, planner.stats


def time_backend(name: str, c, problems: list[Problem]) -> list[float]:
    pl = make_planner(name)
    out = []
    for p in problems:
        t0 = time.perf_counter()
        r = pl.plan(c.domain, p, 120)
        out.append(time.perf_counter() - t0)
        assert isinstance(r, Plan), (name, r)
        validate_plan(c.domain, p, r.steps)
    return out


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="200 objects only, a short sequence (< 60 s)")
    ap.add_argument("--sizes", type=int, nargs="*", default=None)
    ap.add_argument("--calls", type=int, default=None, help="replanning calls a size (palop)")
    ap.add_argument("--fd-calls", type=int, default=None, help="problems a size for the Fast Downward backends")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=Path("benchmarks/results/planning.json"))
    a = ap.parse_args(argv)
    sizes = a.sizes or ([200] if a.quick else [10, 50, 200, 500])
    calls = a.calls or (60 if a.quick else 200)
    fd_calls = a.fd_calls or (10 if a.quick else 12)
    c = compile_learning_domain(read_domain(domain_path("household")), read_pairs(pairs_path("household")))
    rows = {}
    for n in sizes:
        problems, lat, lengths, st = replanning_sequence(c, n, calls, a.seed)
        rng = random.Random(a.seed + n)
        sample = sorted(rng.sample(range(len(problems)), min(fd_calls, len(problems))))
        sub = [problems[i] for i in sample]
        fd = time_backend("fd", c, sub)
        fdt = time_backend("fd-translate", c, sub)
        cold = [time_backend("palop", c, [p])[0] for p in sub[:3]]  # a fresh planner: nothing cached
        nosearch = make_planner("palop", use_agenda=False)
        full = []
        for p in sub:
            t0 = time.perf_counter()
            r = nosearch.plan(c.domain, p, 120)
            full.append(time.perf_counter() - t0)
            validate_plan(c.domain, p, r.steps)
        rows[n] = {
            "palop_replan": stats_ms(lat), "palop_replan_same_sample": stats_ms([lat[i] for i in sample]),
            "palop_first_call": stats_ms(cold), "palop_cached_grounding_fd_search": stats_ms(full[1:] or full),
            "fd_subprocess": stats_ms(fd), "fd_translate_inprocess": stats_ms(fdt),
            "plan_length_median": sorted(lengths)[len(lengths) // 2], "calls": len(lat),
            "palop_stats": st,
        }
        r = rows[n]
        print(f"\n{n} objects, {len(c.pairs)} pairs, {len(lat)} replanning calls ({len(sub)} for FD):")
        print(f"  {'backend':36s} {'median ms':>10s} {'min':>8s} {'max':>8s}")
        for k in ("palop_replan", "palop_replan_same_sample", "palop_first_call", "palop_cached_grounding_fd_search",
                  "fd_translate_inprocess", "fd_subprocess"):
            s = r[k]
            print(f"  {k:36s} {s['median_ms']:10.1f} {s['min_ms']:8.1f} {s['max_ms']:8.1f}")
        print(f"  speed-up over the FD CLI (medians, same problems): "
              f"{r['fd_subprocess']['median_ms'] / r['palop_replan_same_sample']['median_ms']:.1f}x")
    out = {"sizes": rows, "pairs": len(c.pairs), "machine": machine(), "quick": a.quick, "seed": a.seed}
    write_json(a.out if not a.quick else a.out.with_name("planning-quick.json"), out)
    key = 200 if 200 in rows else sizes[0]
    print(result_line(**{f"replan_ms_{key}": rows[key]["palop_replan"]["median_ms"],
                         f"fd_subprocess_ms_{key}": rows[key]["fd_subprocess"]["median_ms"]}))
    return out


if __name__ == "__main__":
    main()
