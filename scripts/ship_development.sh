#!/bin/sh
# The development results shipped under docs/results/development/, made anew from the runs: the
# scenes whose 21 cells (20 variants and the baseline) have all finished, nothing of a scene still
# running.
#
#   scripts/ship_development.sh           # then: python scripts/tables.py --check, and commit
#
# Reads runs/experiments/development (experiments/development.toml), observe-unsure and, once its
# cells exist, nd-threshold; writes cells.csv.gz (the complete scenes' rows of the experiment's
# cells.csv), ablations.json (studies/ablations.py), g-natural/ (studies/g_natural.py, which
# collects a scene's G-natural the first time) and options.json (studies/options.py), then the
# tables of docs/results/ablations.md (scripts/tables.py). Needs the venv `make setup` makes.
set -eu
root=$(git rev-parse --show-toplevel)
cd "$root"
PATH="$root/.venv/bin:$PATH"
runs=${PALOP_RUNS:-runs/experiments}
out=docs/results/development
cells=21
complete=$(for d in "$runs"/development/*_2?; do
    [ -d "$d" ] || continue
    n=$(ls "$d"/*/done.json 2>/dev/null | wc -l)
    [ "$n" -ge $cells ] && basename "$d"
done | paste -sd, -)
[ -n "$complete" ] || { echo "$0: no development scene has all its $cells cells in $runs/development" >&2; exit 1; }
echo "complete: $complete"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
palop experiment summary "$runs/development" > /dev/null
python - "$complete" "$runs/development/cells.csv" "$out/cells.csv.gz" <<'PY'
import csv, gzip, io, sys
keep = set(sys.argv[1].split(","))
rows = io.StringIO(newline="")
w = csv.writer(rows)
with open(sys.argv[2], newline="") as f:
    r = csv.reader(f)
    w.writerow(next(r))
    w.writerows(row for row in r if row[0] in keep)
open(sys.argv[3], "wb").write(gzip.compress(rows.getvalue().encode(), 9, mtime=0))
PY
python studies/ablations.py "$out/cells.csv.gz" --out "$out/ablations.json" | tail -1
python studies/g_natural.py "$runs/development" --scenes "$complete" --out "$out/g-natural" | tail -1
palop experiment summary "$runs/observe-unsure" > /dev/null
set -- --option observe-unsure "$runs/observe-unsure:palop-unsure-gtd" "$out/cells.csv.gz:palop-gtd"
if ls "$runs"/nd-threshold/*/palop-nd_030-0/done.json > /dev/null 2>&1; then
    palop experiment summary "$runs/nd-threshold" > /dev/null
    set -- "$@" --option nd-threshold "$runs/nd-threshold:palop-nd_030" "$runs/nd-threshold:palop-nd"
fi
python studies/options.py "$@" --out "$out/options.json" | tail -1
python scripts/tables.py
