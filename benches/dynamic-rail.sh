#!/usr/bin/env bash
# The dynamic rail's throughput (docs/performance.md, "Line models"): the metro case of
# benches/metro-case.sh (3-mass chain, 30 spans of 8 m, f64, the 20 Hz filter) at 100 modes on
# N instances at 20–80 km/h, and at 200 modes with Δt 5e-5 s on 64 instances, each at every
# SIMD level of the modal loops (PANTOSWEEP_CPU_SIMD); then, for scale, the same chain on the
# stiffness rail over the same line and the default collector's 2-DOF.
#
#   bash benches/dynamic-rail.sh [N]                       # builds --release first
#   PANTOSWEEP_BIN=target/release/pantosweep bash benches/dynamic-rail.sh [N]   # that binary, no build
#   BASELINE=/path/to/pantosweep bash benches/dynamic-rail.sh
#       # also runs each dynamic-rail case on that (older) binary right after this one's, in the
#       # same run, and prints the ratio
set -euo pipefail
cd "$(dirname "$0")/.."
source benches/binary.sh
source benches/metro-case.sh
n=${1:-1024}
rate() { sed -n 's/^instance-steps\/s *//p'; }
# One case: its rate on this build at each level, and on the baseline when given.
case_() {
  local name=$1; shift
  local levels=(avx512 avx2 portable) now base
  for level in "${levels[@]}"; do
    now=$(PANTOSWEEP_CPU_SIMD=$level "$bin" bench --engine cpu "$@" | rate)
    echo "$name, $level: $now instance-steps/s"
    if [ "$level" = avx512 ] && [ -n "${BASELINE:-}" ]; then
      base=$("$BASELINE" bench --engine cpu "$@" | rate)
      echo "$name, baseline $BASELINE: $base instance-steps/s; ratio $(python3 -c "print(f'{$now / $base:.2f}')")"
    fi
  done
}
echo "== dynamic rail"
case_ "metro, 100 modes, dt 1e-4, $n instances" "${metro[@]}" --instances "$n"
case_ "metro, 200 modes, dt 5e-5, 64 instances" "${metro[@]}" --set catenary.modes=200 \
  --set simulation.dt=5e-5 --instances 64
metro+=(--set 'catenary.profile="fem"')  # the stiffness rail's K(x): the FE profile of this rail
echo "== stiffness rail, same line"; "$bin" bench --engine cpu "${metro[@]}" --set 'catenary.model="stiffness"' --instances "$n" | tail -n 1
echo "== default collector, 2-DOF (20 s)"; "$bin" bench --engine cpu --instances "$n" | tail -n 1
