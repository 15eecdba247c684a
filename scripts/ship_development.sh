#!/bin/sh
# The development results shipped under docs/results/development/, from the runs' complete scenes
# merged with what is already shipped: a scene whose cells have all finished in the runs replaces
# its shipped rows, every other shipped scene stays as it is. The shipped files are the record, so
# runs spread over machines (whose runs/ folders do not travel) add up, a scene at a time.
#
#   scripts/ship_development.sh           # then: python scripts/tables.py --check, and commit
#
# Reads runs/experiments/development (experiments/development.toml: a scene is complete with its 21
# cells, 20 variants and the baseline), observe-unsure (1 cell a scene) and nd-threshold (2); writes
# cells.csv.gz (the complete scenes' rows of the experiment's cells.csv), options/observe-unsure.csv.gz
# and options/nd-threshold.csv.gz (the same for the options' experiments), ablations.json
# (studies/ablations.py), g-natural/ (studies/g_natural.py, which collects a complete scene's
# G-natural in its runs folder and scores its cells there; --rescore makes g_natural.json from the
# merged file), options.json (studies/options.py), then the tables of docs/results/ablations.md
# (scripts/tables.py). Needs the venv `make setup` makes.
set -eu
root=$(git rev-parse --show-toplevel)
cd "$root"
PATH="$root/.venv/bin:$PATH"
runs=${PALOP_RUNS:-runs/experiments}
out=docs/results/development
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
mkdir -p "$out/options" "$out/g-natural"

merge() { python scripts/merge_cells.py "$@"; }

summary() { [ -d "$1" ] && palop experiment summary "$1" > /dev/null || true; }

summary "$runs/development"
complete=$(merge "$runs/development" 21 "$out/cells.csv.gz")
echo "development, complete in the runs: ${complete:-none}"
[ -f "$out/cells.csv.gz" ] || { echo "$0: nothing shipped and no complete scene in $runs/development" >&2; exit 1; }
python studies/ablations.py "$out/cells.csv.gz" --out "$out/ablations.json" | tail -1
if [ -n "$complete" ]; then
    python studies/g_natural.py "$runs/development" --scenes "$complete" --out "$tmp/g" | tail -1
    merge "$runs/development" 21 "$out/g-natural/cells.csv.gz" "$tmp/g/cells.csv.gz" > /dev/null
fi
python studies/g_natural.py "$out/g-natural" --rescore "$out/cells.csv.gz" | tail -1

summary "$runs/observe-unsure"
c=$(merge "$runs/observe-unsure" 1 "$out/options/observe-unsure.csv.gz")
echo "observe-unsure, complete in the runs: ${c:-none}"
summary "$runs/nd-threshold"
c=$(merge "$runs/nd-threshold" 2 "$out/options/nd-threshold.csv.gz")
echo "nd-threshold, complete in the runs: ${c:-none}"
set --
if [ -f "$out/options/observe-unsure.csv.gz" ]; then
    set -- "$@" --option observe-unsure "$out/options/observe-unsure.csv.gz:palop-unsure-gtd" "$out/cells.csv.gz:palop-gtd"
fi
if [ -f "$out/options/nd-threshold.csv.gz" ]; then
    set -- "$@" --option nd-threshold "$out/options/nd-threshold.csv.gz:palop-nd_030" "$out/options/nd-threshold.csv.gz:palop-nd"
fi
[ $# -eq 0 ] || python studies/options.py "$@" --out "$out/options.json" | tail -1
python scripts/tables.py
