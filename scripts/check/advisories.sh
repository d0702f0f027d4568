#!/usr/bin/env bash
# Checks every crate GUARD builds with (Cargo.lock, python/Cargo.lock)
# against RustSec's advisory database, read from the snapshot committed in
# audit/advisory-db (nothing is fetched: cargo-audit runs with --no-fetch,
# and its yanked-crate check, which asks crates.io, is off in
# .cargo/audit.toml). An advisory found fails the check, unless
# .cargo/audit.toml lists it with the reason it does not apply.
#
# cargo-audit is installed from crates.io on first use (about 15 minutes
# on two cores); scripts/check/advisory_db_refresh.sh updates the snapshot.
set -euo pipefail
cd "$(dirname "$0")/../.."
version=0.23.0
if ! cargo audit --version 2>/dev/null | grep -q "cargo-audit-audit $version\|cargo-audit $version"; then
  echo "advisories: installing cargo-audit $version (once)" >&2
  cargo install --quiet --locked cargo-audit --version "$version"
fi
echo "advisories: RustSec snapshot $(cat audit/advisory-db/SNAPSHOT)"
for lock in Cargo.lock python/Cargo.lock; do
  cargo audit --no-fetch --stale --db audit/advisory-db --file "$lock"
done
