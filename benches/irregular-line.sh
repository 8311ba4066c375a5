#!/usr/bin/env bash
# What an irregular contact face costs (docs/performance.md, "Irregular lines"): the metro case of
# sweeps/metro-irregular-line.toml (3-mass chain on the dynamic rail, 30 spans of 8 m, 100
# modes, f64, the 20 Hz filter) and the default 2-DOF collector on the stiffness rail, each run
# ideal and irregular (wave wear 2 mm over 0.8 m, bracket heights σ 1 mm) in one invocation,
# instance-steps per second and their ratio.
#
#   bash benches/irregular-line.sh [INSTANCES]          # builds --release first
#   PANTOSWEEP_BIN=target/debug/pantosweep bash benches/irregular-line.sh   # an existing build
set -euo pipefail
cd "$(dirname "$0")/.."
source benches/binary.sh
source benches/metro-case.sh
irregular=(
  --set catenary.wear_depth=0.002 --set catenary.wear_wavelength=0.8
  --set catenary.bracket_height_std=0.001 --set catenary.irregularity_seed=1
)
n=${1:-256}
rate() { awk '/^instance-steps\/s/ { print $2 }' | head -1; }
run() { echo "== $1" >&2; shift; "$bin" bench "$@" --engine cpu --instances "$n" | tee /dev/stderr | rate; }
a=$(run "dynamic rail, ideal" "${metro[@]}")
b=$(run "dynamic rail, irregular" "${metro[@]}" "${irregular[@]}")
c=$(run "2-DOF, stiffness rail, ideal (20 s)" --set simulation.duration=20)
d=$(run "2-DOF, stiffness rail, irregular (20 s)" --set simulation.duration=20 "${irregular[@]}")
awk -v a="$a" -v b="$b" -v c="$c" -v d="$d" 'BEGIN {
  printf "dynamic rail: ideal %.3g, irregular %.3g instance-steps/s: irregular costs %.3f x per step\n", a, b, a / b
  printf "2-DOF lanes:  ideal %.3g, irregular %.3g instance-steps/s: irregular costs %.3f x per step\n", c, d, c / d
}'
