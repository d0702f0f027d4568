#!/usr/bin/env bash
# Replaces audit/advisory-db with RustSec's advisory database from a git
# snapshot of rustsec/advisory-db (a clone, or a bare git directory), and
# records its commit and date in audit/advisory-db/SNAPSHOT.
#
#   scripts/check/advisory_db_refresh.sh PATH-TO-ADVISORY-DB-GIT
set -euo pipefail
cd "$(dirname "$0")/../.."
src=${1:?usage: advisory_db_refresh.sh PATH-TO-ADVISORY-DB-GIT}
if [ -d "$src/.git" ]; then src="$src/.git"; fi
git --git-dir="$src" rev-parse --verify HEAD >/dev/null \
  || { echo "advisory_db_refresh: $src is not a git snapshot of rustsec/advisory-db" >&2; exit 1; }
rm -rf audit/advisory-db.new
mkdir -p audit/advisory-db.new
git --git-dir="$src" archive HEAD crates rust LICENSE.txt README.md | tar -x -C audit/advisory-db.new
echo "rustsec/advisory-db $(git --git-dir="$src" log -1 --format='%H (%cs)')" > audit/advisory-db.new/SNAPSHOT
rm -rf audit/advisory-db
mv audit/advisory-db.new audit/advisory-db
echo "audit/advisory-db: $(cat audit/advisory-db/SNAPSHOT), $(find audit/advisory-db/crates -name '*.md' | wc -l) advisories"
