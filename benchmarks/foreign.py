"""palop's planner and Fast Downward side by side on IPC domains nobody here wrote.

Every problem of a folder of IPC domains (``--bench DIR``: one folder a domain holding ``domain.pddl``
or ``domainK.pddl`` beside ``taskK.pddl``; any copy of the IPC benchmark domains; the figures in
docs/benchmarks.md are of 21 domains, 3 problems each): palop's
default planner (the fast path, handing to Fast Downward's translator and search where it is not
the right tool) and the Fast Downward driver (lama-first), the same time limit, every plan
validated by palop's own validator. Ratios are palop's wall time over FD's on problems both solve.

    python benchmarks/foreign.py --bench DIR [--quick] [--timeout 30]   (or PALOP_IPC_BENCH=DIR)
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from _common import machine, result_line, write_json  # noqa: E402

from palop.errors import PalopError  # noqa: E402
from palop.pddl import read_domain, read_problem  # noqa: E402
from palop.planning import Plan, Timeout, make_planner, validate_plan  # noqa: E402

BENCH = os.environ.get("PALOP_IPC_BENCH")  # the folder of IPC domains, when --bench is not given


def problems(root: Path, first_only: bool) -> list[tuple[str, Path, Path]]:
    """(domain name, domain file, problem file) for every task of the benchmark folder."""
    out = []
    for d in sorted(p for p in root.iterdir() if p.is_dir()):
        tasks = sorted(d.glob("task*.pddl"))[: 1 if first_only else None]
        for t in tasks:
            k = t.stem[len("task"):]
            dom = d / f"domain{k}.pddl" if (d / f"domain{k}.pddl").exists() else d / "domain.pddl"
            out.append((d.name, dom, t))
    return out


def run(planner_name: str, dom, prob, timeout: float) -> dict:
    pl = make_planner(planner_name)
    t = time.perf_counter()
    try:
        r = pl.plan(dom, prob, timeout)
    except PalopError as e:
        return {"result": "error", "seconds": time.perf_counter() - t, "error": str(e)[:300]}
    finally:
        pl.close()
    wall = time.perf_counter() - t
    rec = {"seconds": wall, "result": type(r).__name__.lower()}
    if isinstance(r, Plan):
        validate_plan(dom, prob, r.steps)  # raises on an invalid plan
        rec.update(valid=True, length=len(r.steps), method=r.stats.get("method"))
    if isinstance(r, Timeout):
        rec["overshoot"] = wall - timeout
    return rec


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="the first problem of each domain, 10 s limit")
    ap.add_argument("--timeout", type=float, default=None, help="time limit a call (default 30; quick 10)")
    ap.add_argument("--bench", type=Path, default=Path(BENCH) if BENCH else None,
                    help="a folder of IPC domains: DOMAIN/domain.pddl and DOMAIN/taskK.pddl (default $PALOP_IPC_BENCH)")
    ap.add_argument("--out", type=Path, default=Path(__file__).parent / "results" / "foreign.json")
    a = ap.parse_args()
    if a.bench is None or not a.bench.is_dir():
        print(f"skipped: no folder of IPC domains at {a.bench} (give --bench DIR or set PALOP_IPC_BENCH)")
        return
    timeout = a.timeout or (10.0 if a.quick else 30.0)
    rows = []
    print(f"{'domain':14s} {'task':8s} {'palop s':>8s} {'fd s':>8s} {'ratio':>6s}  palop / fd")
    for name, dfile, pfile in problems(a.bench, a.quick):
        dom = read_domain(dfile)
        prob = read_problem(pfile, dom)
        row = {"domain": name, "task": pfile.stem, "palop": run("palop", dom, prob, timeout),
               "fd": run("fd", dom, prob, timeout)}
        p, f = row["palop"], row["fd"]
        ok = p["result"] == "plan" and f["result"] == "plan"
        row["ratio"] = p["seconds"] / f["seconds"] if ok else None
        rows.append(row)
        ratio = f"{row['ratio']:6.2f}" if ok else "     -"
        print(f"{name:14s} {pfile.stem:8s} {p['seconds']:8.2f} {f['seconds']:8.2f} {ratio}  "
              f"{p['result']}{'/' + p['method'] if p.get('method') else ''} / {f['result']}", flush=True)
    ratios = [r["ratio"] for r in rows if r["ratio"] is not None]
    solved_p = sum(r["palop"]["result"] == "plan" for r in rows)
    solved_f = sum(r["fd"]["result"] == "plan" for r in rows)
    lost = [f"{r['domain']}/{r['task']}" for r in rows if r["fd"]["result"] == "plan" and r["palop"]["result"] != "plan"]
    over = [x["overshoot"] for r in rows for x in (r["palop"], r["fd"]) if "overshoot" in x]
    res = {"solved_palop": solved_p, "solved_fd": solved_f, "problems": len(rows),
           "median_ratio": statistics.median(ratios) if ratios else None, "worst_ratio": max(ratios) if ratios else None,
           "fd_solved_palop_not": lost, "max_overshoot_s": max(over) if over else 0.0, "timeout": timeout}
    print(f"solved: palop {solved_p}, fd {solved_f} of {len(rows)}; median ratio {res['median_ratio']:.2f}, "
          f"worst {res['worst_ratio']:.2f}; FD solved, palop not: {', '.join(lost) or 'none'}; "
          f"longest overshoot of a timeout {res['max_overshoot_s']:.2f} s")
    write_json(a.out if not a.quick else a.out.with_name("foreign-quick.json"),
               {"machine": machine(), "quick": a.quick, "rows": rows, **res})
    print(result_line(solved_palop=solved_p, solved_fd=solved_f, median_ratio=res["median_ratio"],
                      worst_ratio=res["worst_ratio"]))


if __name__ == "__main__":
    main()
