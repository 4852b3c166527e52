#!/usr/bin/env bash
# Builds the study's pinned pigoal, the commit in study/COMMIT, into study/bin/pigoal: every run
# of the study comes from this one build (PLAN.md), whatever main has become since. The source
# is a git worktree under target/, built into a target folder of its own (target/study; a first
# build takes as long as a cold build, about 15 minutes on 2 cores). It cannot share the main
# checkout's: cargo names the workspace crates' artifacts without their path, so the two
# checkouts would overwrite each other's artifacts and take them for fresh.
set -euo pipefail
cd "$(dirname "$0")/.."
commit=$(tr -d '[:space:]' < study/COMMIT)
src=target/study-src
if [ -d "$src" ]; then
  git -C "$src" checkout --quiet --detach "$commit"
else
  git worktree add --quiet --detach "$src" "$commit"
fi
(cd "$src" && CARGO_TARGET_DIR="$OLDPWD/target/study" cargo build --release --quiet -p pigoal)
mkdir -p study/bin
cp target/study/release/pigoal study/bin/pigoal
version=$(study/bin/pigoal --version)
case $version in
  *"(commit $commit)"*) echo "study/bin/pigoal: $version" ;;
  *) echo "study/bin/pigoal is '$version', not a clean build of $commit" >&2; exit 1 ;;
esac
