#!/bin/sh
# An experiment run with the code of one commit, whatever the checkout holds now: the protocol's
# test run with its frozen methods, or a long run spread over sessions while work goes on.
#
#   scripts/frozen_run.sh COMMIT CONFIG [palop experiment run options ...]
#   scripts/frozen_run.sh 9865d8e experiments/development.toml --workers 2 --scenes kitchen_22
#
# COMMIT is checked out once as a git worktree in $PALOP_FROZEN_DIR/COMMIT (default .frozen/, which
# git ignores); palop is imported from there (PYTHONPATH), CONFIG is read from there (the file as
# that commit has it), and the run's folders are written where CONFIG's [experiment] out says,
# from here. Needs the venv `make setup` makes (.venv).
set -eu
[ $# -ge 2 ] || { echo "usage: $0 COMMIT CONFIG [palop experiment run options ...]" >&2; exit 2; }
root=$(git rev-parse --show-toplevel)
commit=$(git rev-parse --verify --quiet "$1^{commit}") || { echo "$0: $1 is not a commit here" >&2; exit 2; }
config=$2
shift 2
dir=${PALOP_FROZEN_DIR:-$root/.frozen}
tree=$dir/$commit
if [ ! -d "$tree" ]; then
    mkdir -p "$dir"
    git worktree add --detach "$tree" "$commit" >&2
fi
[ -f "$tree/$config" ] || { echo "$0: $config is not in commit $commit" >&2; exit 2; }
PYTHONPATH="$tree/src"
export PYTHONPATH
where=$("$root/.venv/bin/python" -c 'import palop, os; print(os.path.dirname(palop.__file__))')
case "$where" in
    "$tree"/*) ;;
    *) echo "$0: palop is imported from $where, not from $tree" >&2; exit 3 ;;
esac
echo "palop $(git -C "$tree" rev-parse --short HEAD) from $tree" >&2
exec "$root/.venv/bin/palop" experiment run "$tree/$config" "$@"
