#!/usr/bin/env bash
# Builds an edition's pinned pigoal, the commit in EDITION/COMMIT, into EDITION/bin/pigoal:
# every run of an edition comes from its one build (PLAN.md), whatever main has become since.
#
#   study/build.sh [EDITION]   (study, the first edition, by default; study/second, the second)
#
# The source is a git worktree under target/, built into a target folder of its own
# (target/study or target/study-second; a first build takes as long as a cold build, about 15
# minutes on 2 cores). It cannot share the main checkout's: cargo names the workspace crates'
# artifacts without their path, so the two checkouts would overwrite each other's artifacts and
# take them for fresh.
set -euo pipefail
cd "$(dirname "$0")/.."
edition=${1:-study}
case $edition in
  study | study/second) ;;
  *) echo "no edition '$edition' (accepted: study, study/second)" >&2; exit 2 ;;
esac
name=$(echo "$edition" | tr / -)
commit=$(tr -d '[:space:]' < "$edition/COMMIT")
src=target/$name-src
if [ -d "$src" ]; then
  git -C "$src" checkout --quiet --detach "$commit"
else
  git worktree add --quiet --detach "$src" "$commit"
fi
(cd "$src" && CARGO_TARGET_DIR="$OLDPWD/target/$name" cargo build --release --quiet -p pigoal)
mkdir -p "$edition/bin"
cp "target/$name/release/pigoal" "$edition/bin/pigoal"
version=$("$edition/bin/pigoal" --version)
case $version in
  *"(commit $commit)"*) echo "$edition/bin/pigoal: $version" ;;
  *) echo "$edition/bin/pigoal is '$version', not a clean build of $commit" >&2; exit 1 ;;
esac
