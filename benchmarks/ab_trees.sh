#!/usr/bin/env bash
# Run one benchmark script from two revisions of the tree, alternating, in one session:
#   bash benchmarks/ab_trees.sh REV_A REV_B ROUNDS benchmarks/bench_core.py [ARGS...]
# Each revision is checked out into a temporary worktree and imported from there (PYTHONPATH);
# the script itself is taken from each revision too.  Output: every run's stdout, labelled.
set -euo pipefail
a=$1; b=$2; rounds=$3; script=$4; shift 4
top=$(git rev-parse --show-toplevel)
tmp=$(mktemp -d)
trap 'git -C "$top" worktree remove --force "$tmp/a" >/dev/null 2>&1; git -C "$top" worktree remove --force "$tmp/b" >/dev/null 2>&1; rm -rf "$tmp"' EXIT
git -C "$top" worktree add -q --detach "$tmp/a" "$a"
git -C "$top" worktree add -q --detach "$tmp/b" "$b"
for r in $(seq 1 "$rounds"); do
  for side in a b; do
    rev=$([ $side = a ] && echo "$a" || echo "$b")
    echo "=== round $r, tree $side ($rev = $(git -C "$top" rev-parse --short "$rev"))"
    (cd "$tmp/$side" && PYTHONPATH="$tmp/$side/src" python "$script" "$@")
  done
done
