"""Whether the pre-registered test run may start: each check of docs/results/final/protocol.md's
procedure, step 1, read from the repository.

The test run (experiments/heldout.toml) is run once. Before it starts, development must be complete
and applied: all 40 development scenes in the shipped ablations, the rule's reading final, every
change the rule drops gone from ``palop`` and every one it keeps still there, each candidate option
read on all its scenes and, where it wins, taken (a method option: ``palop`` is the option's method;
a detector option: the test run's ND detector is the option's), the commit that freezes the methods
named in protocol.md and the method files, the test experiment and the detector weights the same
at that commit as here, and no test run begun.

    python scripts/ready_for_test.py        # a line a check; exit 0 only when every one passes
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

PROTOCOL = "docs/results/final/protocol.md"
#: what the frozen commit must hold as the working tree does: the methods, the test run, the detector
FROZEN_PATHS = (
    "src/palop/config/methods",
    "experiments/heldout.toml",
    "experiments/methods",
    "src/palop/perception/weights",
)
#: each candidate option and how taking it shows: the method file it is, or the detector it is
OPTIONS = {
    "observe-unsure": ("method", "experiments/methods/palop-unsure.toml"),
    "nd-threshold": ("detector", "experiments/nd-threshold.toml", "nd_030"),
}
FREEZE = re.compile(r"^Frozen at commit `([0-9a-f]{7,40})`", re.M)


def _git(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True)


def checks(root: Path = ROOT) -> list[tuple[bool, str]]:
    """(passed, what) for each check, in the protocol's order."""
    from palop.config import load_method
    from palop.config.load import flatten
    from palop.experiments import load_config
    from palop.experiments.protocol import expand_scenes

    out: list[tuple[bool, str]] = []
    dev = set(expand_scenes(["development"]))
    abl = json.loads((root / "docs/results/development/ablations.json").read_text())
    have = set(abl["scenes"])
    out.append((have == dev, f"the shipped ablations cover {len(have & dev)} of the {len(dev)} development scenes"))
    dec = abl["decisions"]
    out.append(
        (bool(dec["final"]), "the rule's reading is final" if dec["final"] else "the rule's reading is not final")
    )
    changes = load_method("palop").named_changes
    for ch, d in sorted(dec["changes"].items()):
        there = ch in changes
        ok = there == (d["decision"] == "keep")
        out.append(
            (
                ok,
                f"{ch}: the rule says {d['decision']} ({d['f1_all_present_pairs']:+.4f}); palop {'has' if there else 'has not'} it",
            )
        )
    opts = json.loads((root / "docs/results/development/options.json").read_text())
    heldout = load_config(root / "experiments/heldout.toml")
    palop_tree = flatten(load_method("palop").config().to_dict())
    for name, how in OPTIONS.items():
        r = opts.get(name)
        if r is None:
            out.append((False, f"{name}: not in options.json"))
            continue
        pairs, need = r["compare"]["pairs"], r["scenes_required"]
        wins = r["compare"]["metrics"][r["metric"]]["mean_diff"] > 0
        if how[0] == "method":
            taken = flatten(load_method(str(root / how[1])).config().to_dict()) == palop_tree
        else:
            taken = heldout.detectors.get("nd") == load_config(root / how[1]).detectors[how[2]]
        out.append((pairs >= need, f"{name}: read on {pairs} of {need} scenes"))
        out.append(
            (taken == wins, f"{name}: {'wins' if wins else 'does not win'}; {'taken' if taken else 'not taken'}")
        )
    m = FREEZE.search((root / PROTOCOL).read_text())
    if m is None:
        out.append((False, f"{PROTOCOL} names no freezing commit (a line `Frozen at commit `HASH``)"))
    else:
        c = m.group(1)
        known = _git("cat-file", "-e", f"{c}^{{commit}}").returncode == 0
        out.append((known, f"the freezing commit {c} {'exists' if known else 'is not in this repository'}"))
        if known:
            same = _git("diff", "--quiet", c, "--", *FROZEN_PATHS).returncode == 0
            out.append(
                (
                    same,
                    f"the methods, the test experiment and the detector weights are {'the same at' if same else 'not those of'} {c}",
                )
            )
    begun = (root / "runs/experiments/heldout").exists()
    out.append(
        (
            not begun,
            "no test run has begun here" if not begun else "runs/experiments/heldout exists: the test run has begun",
        )
    )
    return out


def main() -> int:
    results = checks()
    for ok, what in results:
        print(f"{'ok  ' if ok else 'NOT '} {what}")
    bad = sum(not ok for ok, _ in results)
    print(f"RESULT ready={int(not bad)} failing={bad}")
    return 0 if not bad else 1


if __name__ == "__main__":
    sys.exit(main())
