#!/usr/bin/env bash
# What `pantosweep converge` costs (README, "Are the numbers converged?"): the metro case of
# sweeps/metro-rigid-ocs.toml at its default 200 rail modes, 60 km/h, run once with `simulate`
# and once with `converge` (the case and its three refinements in one batch), each
# the best wall time of REPEATS, and their ratio. The times include building each rail (its FE
# reduction), which `converge` does for three rails and `simulate` for one.
#
#   bash benches/converge.sh [REPEATS]                  # builds --release first
#   PANTOSWEEP_BIN=target/debug/pantosweep bash benches/converge.sh   # an existing build
set -euo pipefail
cd "$(dirname "$0")/.."
source benches/binary.sh
source benches/metro-case.sh
# The sweep's own mode count (the default) in place of the bench scripts' 100.
case_args=()
for a in "${metro[@]}"; do [ "$a" = catenary.modes=100 ] && a=catenary.modes=200; case_args+=("$a"); done
repeats=${1:-3}
best() {
  local best=
  for _ in $(seq "$repeats"); do
    local t0 t1
    t0=$(date +%s.%N)
    "$bin" "$@" --speed-kmh 60 "${case_args[@]}" > /dev/null 2>&1
    t1=$(date +%s.%N)
    best=$(awk -v a="$best" -v b="$(awk -v x="$t0" -v y="$t1" 'BEGIN { print y - x }')" \
      'BEGIN { print (a == "" || b < a) ? b : a }')
  done
  echo "$best"
}
s=$(best simulate --model linear --engine cpu)
c=$(best converge --engine cpu)
awk -v s="$s" -v c="$c" 'BEGIN {
  printf "simulate %.2f s, converge %.2f s (4 runs in one batch): converge costs %.2f x one run\n", s, c, c / s
}'
