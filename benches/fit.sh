#!/usr/bin/env bash
# Where a fit's time goes (docs/fit.md, "Cost"): the shipped fits run once each on the CPU
# engine; `fit` reports its wall time and the part of it spent in engine batches, and the rest
# (the search, building the parameter sets, the journal, the files) is printed as a share.
#
#   bash benches/fit.sh                                         # builds --release first
#   PANTOSWEEP_BIN=target/debug/pantosweep bash benches/fit.sh   # an existing build
set -euo pipefail
cd "$(dirname "$0")/.."
source benches/binary.sh
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
for fit in sweeps/fit-paper-table1.toml sweeps/fit-metro-line-test.toml; do
  name=$(basename "$fit" .toml)
  echo "== $fit"
  "$bin" fit "$fit" --engine cpu --out "$out/$name.parquet" --params-out "$out/$name.toml" \
    --json 2>&1 >/dev/null | grep 'evaluations in'
done
