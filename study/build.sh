#!/usr/bin/env bash
# Builds the study's pinned pigoal, the commit in study/COMMIT, into study/bin/pigoal: every run
# of the study comes from this one build (PLAN.md), whatever main has become since. The
# source is a git worktree under target/; it shares target/ with the main checkout, so only
# pigoal's own crates compile (a few minutes), not its dependencies.
set -euo pipefail
cd "$(dirname "$0")/.."
commit=$(tr -d '[:space:]' < study/COMMIT)
src=target/study-src
if [ -d "$src" ]; then
  git -C "$src" checkout --quiet --detach "$commit"
else
  git worktree add --quiet --detach "$src" "$commit"
fi
(cd "$src" && CARGO_TARGET_DIR="$OLDPWD/target" cargo build --release --quiet -p pigoal)
mkdir -p study/bin
cp target/release/pigoal study/bin/pigoal
# The main checkout's next build puts its own binary back in place of the one just copied.
rm target/release/pigoal
version=$(study/bin/pigoal --version)
case $version in
  *"(commit $commit)"*) echo "study/bin/pigoal: $version" ;;
  *) echo "study/bin/pigoal is '$version', not a clean build of $commit" >&2; exit 1 ;;
esac
