#!/bin/sh
# The development step (docs/results/final/protocol.md) from what is shipped: every development
# scene not yet in docs/results/development/cells.csv.gz (experiments/development.toml), and every
# scene of each candidate option not yet in docs/results/development/options/ (observe-unsure,
# nd-threshold), each with the one commit its experiment runs with, two jobs at once with one
# worker each, and scripts/ship_development.sh after each job (under a lock). A machine's runs/
# folder does not outlive it; the shipped files do, so this goes on from them on any machine.
#
#   scripts/development_run.sh              # resumable; commit docs/results/development as it ships
#   scripts/development_run.sh --dry-run    # the jobs left, in order
#
# A job is one scene of one experiment: `dev:SCENE` (its 21 cells), `unsure:SCENE` (1),
# `nd:SCENE` (2). PALOP_DEV_PARALLEL sets how many run at once (default 2). Needs the venv
# `make setup` makes. PALOP_DEVELOPMENT: another folder of shipped files (a check of --dry-run).
set -eu
root=$(git rev-parse --show-toplevel)
cd "$root"
PATH="$root/.venv/bin:$PATH"
out=${PALOP_DEVELOPMENT:-docs/results/development}
# the commit each experiment runs with (docs/results/ablations.md, "The code each part ran with")
DEV=9865d8e UNSURE=b6488eb ND=db05c18
if [ "${1:-}" = --job ]; then
    kind=${2%%:*} s=${2#*:}
    echo "$2: running ($(date -u +%FT%TZ))"
    case $kind in
        dev) scripts/frozen_run.sh $DEV experiments/development.toml --workers 1 --scenes "$s" ;;
        unsure) scripts/frozen_run.sh $UNSURE experiments/observe-unsure.toml --workers 1 --scenes "$s" ;;
        nd) scripts/frozen_run.sh $ND experiments/nd-threshold.toml --workers 1 --scenes "$s" ;;
        *) echo "$0: $2 is not a job (dev:, unsure: or nd: and a scene)" >&2; exit 2 ;;
    esac
    mkdir -p runs/logs
    flock runs/logs/ship.lock scripts/ship_development.sh > runs/logs/ship-last.log 2>&1 ||
        { echo "$0: scripts/ship_development.sh failed after $2 (runs/logs/ship-last.log)" >&2; exit 1; }
    echo "$2: shipped"
    exit 0
fi
jobs=$(python - "$out" <<'PY'
import csv, gzip, sys
from pathlib import Path
from palop.experiments.protocol import expand_scenes

out = Path(sys.argv[1])

def shipped(name: str) -> set[str]:
    p = out / name
    return {r["scene"] for r in csv.DictReader(gzip.open(p, "rt"))} if p.exists() else set()

have = {"dev": shipped("cells.csv.gz"), "unsure": shipped("options/observe-unsure.csv.gz"),
        "nd": shipped("options/nd-threshold.csv.gz")}
print(" ".join(f"{k}:{s}" for s in expand_scenes(["development"]) for k in have if s not in have[k]))
PY
)
if [ "${1:-}" = --dry-run ]; then
    for j in $jobs; do echo "$j"; done
    exit 0
fi
[ -n "$jobs" ] || { echo "development: every scene of every part is shipped"; exit 0; }
# each frozen worktree made once, before two jobs could both make it
for c in $DEV $UNSURE $ND; do
    [ -d "${PALOP_FROZEN_DIR:-$root/.frozen}/$(git rev-parse "$c^{commit}")" ] ||
        scripts/frozen_run.sh $c experiments/development.toml --help > /dev/null
done
printf '%s\n' $jobs | xargs -P "${PALOP_DEV_PARALLEL:-2}" -n 1 "$root/scripts/development_run.sh" --job
