#!/bin/sh
# The pre-registered test run (docs/results/final/protocol.md, step 2), a scene at a time: each
# held-out scene's 15 cells (paper and palop, GTD and ND, seeds 0-2; the baseline's three G-train
# draws) run with the frozen commit's code (scripts/frozen_run.sh), two scenes at once with one
# worker each (the 2 workers of step 2, with no core idle while a scene's last cell finishes), and
# each scene merged into docs/results/final/cells.csv.gz (scripts/merge_cells.py) as soon as its
# last cell is done. A machine's runs/ folder does not outlive it; the shipped file does, so the
# run goes on from the next scene on another machine. A scene already shipped is never run again; a
# scene cut off before its last cell runs again from its first cell (its cells are seeded: the same
# figures). With every scene in, docs/results/final/summary.json is made from the shipped cells.
#
#   scripts/test_run.sh COMMIT             # COMMIT: the protocol's "Frozen at commit" line
#   scripts/test_run.sh COMMIT --dry-run   # which scenes are shipped and which would run
#
# The first start (nothing shipped, no runs/experiments/heldout) runs scripts/ready_for_test.py and
# stops unless it passes. PALOP_TEST_PARALLEL sets how many scenes run at once (default 2);
# PALOP_TEST_CONFIG another experiment file to run the same way (a check of this script: e.g.
# experiments/smoke.toml); PALOP_FINAL another folder for protocol.md and the shipped files. Needs
# the venv `make setup` makes.
set -eu
[ $# -ge 1 ] || { echo "usage: $0 COMMIT [--dry-run]" >&2; exit 2; }
root=$(git rev-parse --show-toplevel)
cd "$root"
PATH="$root/.venv/bin:$PATH"
final=${PALOP_FINAL:-docs/results/final}
config=${PALOP_TEST_CONFIG:-experiments/heldout.toml}
dry=${2:-}
commit=$(git rev-parse --verify --quiet "$1^{commit}") || { echo "$0: $1 is not a commit here" >&2; exit 2; }
named=$(sed -n 's/^Frozen at commit `\([0-9a-f]*\)`.*/\1/p' "$final/protocol.md" | head -1)
case "$commit" in
    "${named:-none}"*) ;;
    *) echo "$0: $final/protocol.md names ${named:-no} frozen commit, not $1 (its line: Frozen at commit \`HASH\`.)" >&2; exit 2 ;;
esac
# the experiment's folder, scenes and cells a scene, from the config (heldout.toml: 20 scenes, 15 cells)
eval "$(python - "$config" <<'PY'
import shlex, sys
from palop.experiments import load_config
from palop.experiments.protocol import plan_cells
cfg = load_config(sys.argv[1])
print(f"runs={shlex.quote(str(cfg.out))}")
print(f"scenes={shlex.quote(' '.join(cfg.scenes))}")
print(f"per_scene={len(plan_cells(cfg)) // len(cfg.scenes)}")
PY
)"
# one scene (what the run below starts, PALOP_TEST_PARALLEL at a time): its cells, then shipped
if [ "$dry" = --scene ]; then
    s=$3
    echo "$s: running ($(date -u +%FT%TZ))"
    scripts/frozen_run.sh "$commit" "$config" --workers 1 --scenes "$s"
    got=$(flock "$runs.lock" sh -c 'palop experiment summary "$1" > /dev/null && python scripts/merge_cells.py "$1" "$2" "$3"' - "$runs" "$per_scene" "$final/cells.csv.gz")
    case ",$got," in *",$s,"*) echo "$s: shipped into $final/cells.csv.gz" ;; *) echo "$0: $s did not finish its $per_scene cells" >&2; exit 1 ;; esac
    exit 0
fi
if [ "$config" = experiments/heldout.toml ] && [ ! -f "$final/cells.csv.gz" ] && [ ! -d "$runs" ] && [ "$dry" != --dry-run ]; then
    python scripts/ready_for_test.py || { echo "$0: not ready for the test run (above)" >&2; exit 1; }
fi
mkdir -p "$(dirname "$runs")"
shipped() {
    [ -f "$final/cells.csv.gz" ] || return 0
    python -c 'import csv, gzip, sys; print(" ".join(sorted({r["scene"] for r in csv.DictReader(gzip.open(sys.argv[1], "rt"))})))' "$final/cells.csv.gz"
}
done_=$(shipped)
todo=""
verb="to run"
[ "$dry" = --dry-run ] && verb="would run"
for s in $scenes; do
    case " $done_ " in *" $s "*) echo "$s: shipped" ;; *) echo "$s: $verb"; todo="$todo $s" ;; esac
done
[ "$dry" = --dry-run ] && exit 0
# the frozen worktree made once, before the scenes start (two at once would both make it)
[ -z "$todo" ] || scripts/frozen_run.sh "$commit" "$config" --help > /dev/null
[ -z "$todo" ] || printf '%s\n' $todo | xargs -P "${PALOP_TEST_PARALLEL:-2}" -n 1 "$root/scripts/test_run.sh" "$commit" --scene || true
done_=$(shipped)
for s in $scenes; do
    case " $done_ " in *" $s "*) ;; *) echo "$0: $s is not shipped; run this again to go on" >&2; exit 1 ;; esac
done
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
cp "$final/cells.csv.gz" "$tmp/"
palop experiment summary "$tmp" > /dev/null
cp "$tmp/summary.json" "$final/summary.json"
echo "every held-out scene is in: $final/summary.json and cells.csv.gz (commit them)"
