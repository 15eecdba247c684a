"""PDDL readers side by side: speed and error quality on palop's compiled domains.

Compares palop's reader with the PyPI readers installed beside it (Fast Downward's translator
parser, ``pddl``, ``pymimir``); those missing are reported as such.

    python benchmarks/parsers.py [--quick]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from _common import machine, result_line, write_json  # noqa: E402

from palop.domains import domain_path, pairs_path  # noqa: E402
from palop.pddl import compile_learning_domain, parse_domain, parse_problem, read_domain, read_pairs  # noqa: E402
from palop.pddl.normalize import expand_either  # noqa: E402
from palop.pddl.writer import write_domain, write_problem  # noqa: E402

BROKEN = "(define (domain d)\n  (:predicates (p ?x))\n  (:action a :parameters (?x) :effect (p ?y)))\n"


def readers():
    def palop_(d, p):
        dom = parse_domain(Path(d).read_text(), d)
        parse_problem(Path(p).read_text(), p, dom)

    out = {"palop": palop_}
    try:
        from fast_downward.translate import pddl_parser

        out["fd-translator"] = lambda d, p: pddl_parser.open(domain_filename=d, problem_filename=p)
    except ImportError:
        pass
    try:
        from pddl import parse_domain as pd, parse_problem as pp

        out["pddl"] = lambda d, p: (pd(d), pp(p))
    except ImportError:
        pass
    try:
        import pymimir

        out["pymimir"] = lambda d, p: pymimir.Problem(pymimir.Domain(Path(d)), Path(p))
    except ImportError:
        pass
    return out


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--out", type=Path, default=Path("benchmarks/results/parsers.json"))
    a = ap.parse_args(argv)
    base = read_domain(domain_path("household"))
    pairs = read_pairs(pairs_path("household"))
    rows: dict = {}
    with tempfile.TemporaryDirectory() as tmp:
        for enc in ("fast", "paper"):
            c = compile_learning_domain(base, pairs, encoding=enc)
            dfile = Path(tmp, f"{enc}-d.pddl")
            dfile.write_text(write_domain(expand_either(c.domain)))
            for n in ([200] if a.quick else [10, 200, 500]):
                types = sorted({p.type for p in pairs})
                objs = {f"{types[i % 32]}_{i}": types[i % 32] for i in range(n)}
                prob = c.problem(objs, {("has_type", o, c.type_const[t]) for o, t in objs.items()})
                pfile = Path(tmp, f"{enc}-{n}.pddl")
                pfile.write_text(write_problem(prob))
                for name, fn in readers().items():
                    ts, err = [], None
                    for _ in range(3 if a.quick else 7):
                        t0 = time.perf_counter()
                        try:
                            fn(str(dfile), str(pfile))
                        except BaseException as e:  # noqa: BLE001 - we report what each reader does
                            err = f"{type(e).__name__}: {str(e)[:160]}"
                            break
                        ts.append(time.perf_counter() - t0)
                    rows.setdefault(name, {})[f"{enc}-{n}"] = (
                        {"median_ms": statistics.median(ts) * 1000} if ts else {"error": err})
        bfile = Path(tmp, "broken.pddl")
        bfile.write_text(BROKEN)
        pfile = Path(tmp, "fast-200.pddl") if Path(tmp, "fast-200.pddl").exists() else None
        for name, fn in readers().items():
            try:
                if name == "palop":
                    parse_domain(BROKEN, str(bfile))
                elif name == "pymimir":
                    import pymimir
                    pymimir.Domain(bfile)
                elif name == "pddl":
                    from pddl import parse_domain as pd
                    pd(str(bfile))
                else:
                    from fast_downward.translate import pddl_parser
                    pddl_parser.pddl_file.parse_pddl_file("domain", str(bfile))
                msg = "accepted (no error)"
            except BaseException as e:  # noqa: BLE001
                msg = f"{type(e).__name__}: {' '.join(str(e).split())[:200]}"
            rows.setdefault(name, {})["error_on_unbound_variable"] = msg
    for name, r in rows.items():
        print(f"\n{name}")
        for k, v in r.items():
            print(f"  {k:28s} {v.get('median_ms', v.get('error')) if isinstance(v, dict) else v}")
    write_json(a.out if not a.quick else a.out.with_name("parsers-quick.json"), {"readers": rows, "machine": machine()})
    print(result_line(palop_parse_ms_200=rows["palop"]["fast-200"]["median_ms"]))


if __name__ == "__main__":
    main()
