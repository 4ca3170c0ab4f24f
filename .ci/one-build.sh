#!/usr/bin/env bash
# Fails when `cargo test --release` would rebuild a dependency that `cargo build --release` built: every
# package in both dependency trees must resolve to the same features (dev-dependencies can change them).
set -euo pipefail
cd "$(dirname "$0")/.."
tree() { cargo tree --locked --prefix none -f '{p} {f}' -e "$1" --target all | sed 's/ (\*)$//' | sort -u; }
build=$(tree normal,build)
test=$(tree normal,build,dev)
# packages ("name vX.Y.Z") present in both, with their feature lines
diff=$(join -j1 -t$'\t' \
  <(echo "$build" | awk '{k=$1" "$2; $1=$2=""; f[k]=f[k] "|" $0} END {for (k in f) print k "\t" f[k]}' | sort) \
  <(echo "$test" | awk '{k=$1" "$2; $1=$2=""; f[k]=f[k] "|" $0} END {for (k in f) print k "\t" f[k]}' | sort) \
  | awk -F'\t' '$2 != $3 {print "  " $1 ": build [" $2 "] test [" $3 "]"}')
if [ -n "$diff" ]; then
  echo "FAIL: cargo test --release would rebuild these dependencies with other features:" >&2
  echo "$diff" >&2
  echo "fix: choose the dev-dependency's features, or name the dependency with the same features in [dependencies]" >&2
  exit 1
fi
echo "OK: cargo build --release and cargo test --release resolve the same features for every shared dependency"
