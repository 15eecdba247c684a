#!/bin/sh
# The pre-registered test run (docs/results/final/protocol.md, step 2), a scene at a time: each
# held-out scene's 15 cells (paper and palop, GTD and ND, seeds 0-2; the baseline's three G-train
# draws) run with the frozen commit's code (scripts/frozen_run.sh, 2 workers), and the scene merged
# into docs/results/final/cells.csv.gz (scripts/merge_cells.py) as soon as its last cell is done.
# A machine's runs/ folder does not outlive it; the shipped file does, so the run goes on from the
# next scene on another machine. A scene already shipped is never run again; a scene cut off before
# its last cell runs again from its first cell (its cells are seeded: the same figures). With every
# scene in, docs/results/final/summary.json is made from the shipped cells.
#
#   scripts/test_run.sh COMMIT             # COMMIT: the protocol's "Frozen at commit" line
#   scripts/test_run.sh COMMIT --dry-run   # which scenes are shipped and which would run
#
# The first start (nothing shipped, no runs/experiments/heldout) runs scripts/ready_for_test.py and
# stops unless it passes. Needs the venv `make setup` makes.
set -eu
[ $# -ge 1 ] || { echo "usage: $0 COMMIT [--dry-run]" >&2; exit 2; }
root=$(git rev-parse --show-toplevel)
cd "$root"
PATH="$root/.venv/bin:$PATH"
final=${PALOP_FINAL:-docs/results/final}
runs=runs/experiments/heldout
dry=${2:-}
commit=$(git rev-parse --verify --quiet "$1^{commit}") || { echo "$0: $1 is not a commit here" >&2; exit 2; }
named=$(sed -n 's/^Frozen at commit `\([0-9a-f]*\)`.*/\1/p' "$final/protocol.md" | head -1)
case "$commit" in
    "${named:-none}"*) ;;
    *) echo "$0: $final/protocol.md names ${named:-no} frozen commit, not $1 (its line: Frozen at commit \`HASH\`.)" >&2; exit 2 ;;
esac
if [ ! -f "$final/cells.csv.gz" ] && [ ! -d "$runs" ] && [ "$dry" != --dry-run ]; then
    python scripts/ready_for_test.py || { echo "$0: not ready for the test run (above)" >&2; exit 1; }
fi
scenes=$(python -c 'from palop.experiments.protocol import expand_scenes; print(" ".join(expand_scenes(["heldout"])))')
shipped=""
if [ -f "$final/cells.csv.gz" ]; then
    shipped=$(python -c 'import csv, gzip, sys; print(" ".join(sorted({r["scene"] for r in csv.DictReader(gzip.open(sys.argv[1], "rt"))})))' "$final/cells.csv.gz")
fi
left=0
for s in $scenes; do
    case " $shipped " in *" $s "*) echo "$s: shipped"; continue ;; esac
    left=$((left + 1))
    if [ "$dry" = --dry-run ]; then echo "$s: would run"; continue; fi
    echo "$s: running ($(date -u +%FT%TZ))"
    scripts/frozen_run.sh "$commit" experiments/heldout.toml --workers 2 --scenes "$s"
    palop experiment summary "$runs" > /dev/null
    got=$(python scripts/merge_cells.py "$runs" 15 "$final/cells.csv.gz")
    case ",$got," in *",$s,"*) echo "$s: shipped into $final/cells.csv.gz" ;; *) echo "$0: $s did not finish its 15 cells" >&2; exit 1 ;; esac
    left=$((left - 1))
done
[ "$dry" = --dry-run ] && exit 0
[ "$left" -eq 0 ] || exit 1
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
cp "$final/cells.csv.gz" "$tmp/"
palop experiment summary "$tmp" > /dev/null
cp "$tmp/summary.json" "$final/summary.json"
echo "every held-out scene is in: $final/summary.json and cells.csv.gz (commit them)"
