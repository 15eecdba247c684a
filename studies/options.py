"""Whether a candidate option beats the method it would join: each option's cells paired by scene and
seed with the method's, on the development scenes both have finished.

The development step of docs/results/final/protocol.md weighs each candidate option (observation
where the classifiers are unsure; the learned detector's lower threshold) against ``palop`` by the
rule that weighs palop's own changes: the mean over the development scenes of the paired difference
in F1 over all present pairs, final once all 40 scenes are in. Each ``--option`` names the option,
its cells and variant, and the reference's cells and variant (a folder or a cells.csv, then
``:VARIANT``). Writes ``{option: {compare, metric, scenes_required}}`` (``--out``; default a scratch
file), the ``compare`` part as ``palop experiment compare --json`` writes it; the development page's
options table is made from it (``python scripts/tables.py``).

    python studies/options.py \
        --option observe-unsure runs/experiments/observe-unsure:palop-unsure-gtd \
            docs/results/development/cells.csv.gz:palop-gtd \
        --option nd-threshold runs/experiments/nd-threshold:palop-nd_030 runs/experiments/nd-threshold:palop-nd \
        --out docs/results/development/options.json
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

from palop.errors import ConfigError
from palop.experiments.summary import compare_experiments, load_cells

#: the rule's metric and the scenes at which its reading is final (the protocol's development split)
METRIC, SCENES = "f1_all_present_pairs", 40


def source(text: str) -> tuple[Path, str]:
    """``FOLDER:VARIANT`` or ``CSV:VARIANT`` as (path, variant)."""
    path, sep, variant = text.rpartition(":")
    if not sep or not path or not variant:
        raise ConfigError(f"{text!r}: give a folder or cells.csv and its variant, as PATH:VARIANT")
    return Path(path), variant


def option(cells: list[dict], variant: str, ref_cells: list[dict], against: str) -> dict:
    """One option's entry: its paired comparison with the reference, the rule's metric and scenes."""
    r = compare_experiments(cells, ref_cells, variant, against)
    if not r["pairs"]:
        raise ConfigError(f"{variant} and {against} have no (scene, seed) in common")
    return {"compare": r, "metric": METRIC, "scenes_required": SCENES}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--option",
        nargs=3,
        action="append",
        default=[],
        metavar=("NAME", "CELLS:VARIANT", "REFERENCE:VARIANT"),
        help="an option, its cells and the reference's (repeatable)",
    )
    ap.add_argument("--out", type=Path, default=Path(tempfile.gettempdir()) / "palop-options.json")
    a = ap.parse_args(argv)
    if not a.option:
        ap.error("give at least one --option NAME CELLS:VARIANT REFERENCE:VARIANT")
    out = {}
    try:
        for name, mine, ref in a.option:
            (p, v), (q, w) = source(mine), source(ref)
            out[name] = option(load_cells(p), v, load_cells(q), w)
    except ConfigError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    a.out.parent.mkdir(parents=True, exist_ok=True)
    a.out.write_text(json.dumps(out, indent=1, sort_keys=True) + "\n")
    for name, r in out.items():
        c = r["compare"]
        m = c["metrics"][METRIC]
        print(
            f"{name}: {c['variant']}, {c['pairs']} (scene, seed) pairs; {METRIC} {m['a']:.3f} against "
            f"{m['b']:.3f}, mean difference {m['mean_diff']:+.3f} (higher in {m['higher']}, lower in {m['lower']})"
        )
    print(f"wrote {a.out}")
    print("RESULT " + " ".join(f"{n}_pairs={r['compare']['pairs']}" for n, r in out.items()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
