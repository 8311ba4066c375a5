#!/usr/bin/env bash
# The scale benchmark: lazy planning, one shard of a large plan, a 10^7-instance 1-step
# Latin-hypercube sweep end to end (unsharded, and as 100 shards merged from their ~5 000
# parts), and the report on the merged file. Prints wall time and peak resident memory of
# each step (GNU time), and the per-instance planning cost.
#
#   cargo build --release && benches/scale.sh            # 10^7 instances (about 15 min, 4 GB disk)
#   benches/scale.sh --instances 1000000                  # a quicker pass
#
# PANTOSWEEP_BIN picks the binary (default target/release/pantosweep); SCALE_DIR the scratch
# folder (default target/scale, removed at the end unless KEEP=1).
set -euo pipefail

n=10000000
while [ $# -gt 0 ]; do
    case "$1" in
        --instances) n="$2"; shift 2 ;;
        *) echo "usage: $0 [--instances N]" >&2; exit 2 ;;
    esac
done
bin=${PANTOSWEEP_BIN:-target/release/pantosweep}
dir=${SCALE_DIR:-target/scale}
rm -rf "$dir"
mkdir -p "$dir"
[ "${KEEP:-0}" = 1 ] || trap 'rm -rf "$dir"' EXIT

# A 1-step LHS over four axes (the planning benchmark's, benches/plan-lhs-200k.toml).
sweep() {
    cat > "$dir/lhs-$1.toml" <<EOF
models = ["linear"]
combine = "lhs"
samples = $1
seed = 7
dt = 1e-4
duration = 1e-4
skip = 0.0
[[axis]]
key = "simulation.speed_kmh"
range = { min = 20.0, max = 80.0 }
[[axis]]
key = "catenary.k_max"
range = { min = 1.3e5, max = 1.6e5 }
[[axis]]
key = "track.tolerance"
range = { min = 0.001, max = 0.02 }
[[axis]]
key = "pantograph.static_force"
range = { min = 40.0, max = 80.0 }
EOF
    echo "$dir/lhs-$1.toml"
}

# measure LABEL INSTANCES CMD...: runs CMD under GNU time; prints wall s, peak MB, µs/instance.
measure() {
    local label=$1 count=$2
    shift 2
    /usr/bin/time -f "%e %M" -o "$dir/time" "$@" > "$dir/out" 2> "$dir/err" || {
        cat "$dir/err" >&2
        exit 1
    }
    read -r wall kb < "$dir/time"
    awk -v l="$label" -v w="$wall" -v kb="$kb" -v n="$count" 'BEGIN {
        printf "%-44s %9.2f s %8.0f MB %10.3f µs/instance\n", l, w, kb / 1024, w * 1e6 / n }'
    grep -m1 -h "planned in" "$dir/err" | sed 's/^/    /' || true
}

echo "machine: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs)"
echo "binary: $bin ($("$bin" --version))"
m=1000000
small=$(sweep $m)
big=$(sweep "$n")
measure "plan $m (every instance checked)" $m "$bin" plan "$small"
measure "run $m, shard 3/100 (folder)" $((m / 100)) \
    "$bin" run "$small" --engine cpu --shard 3/100 --out "$dir/small-shard"
measure "plan $n (every instance checked)" "$n" "$bin" plan "$big"
measure "run $n unsharded, merged (end to end)" "$n" \
    "$bin" run "$big" --engine cpu --out "$dir/big.parquet"

# 100 shards, two at a time, then the merge of their parts.
shards() {
    seq 0 99 | xargs -P 2 -I{} "$bin" run "$big" --engine cpu --shard {}/100 --out "$dir/sharded.parquet"
}
export -f shards
export bin big dir
measure "run $n as 100 shards (2 at a time)" "$n" bash -c shards
parts=$("$bin" plan "$big" --out "$dir/sharded.parquet" --dir)
echo "    $(find "$parts" -name '*.parquet' | wc -l) parts"
measure "merge $n rows" "$n" "$bin" merge "$parts" --out "$dir/merged.parquet"
measure "report on $n rows" "$n" "$bin" report "$dir/merged.parquet"
# The report of the merged shards against the unsharded run's (one after the other: each holds
# the rows), the first line (the file's name) left out.
tail -n +2 "$dir/out" > "$dir/report-merged"
"$bin" report "$dir/big.parquet" | tail -n +2 > "$dir/report-unsharded"
cmp "$dir/report-merged" "$dir/report-unsharded" && echo "the merged shards report as the unsharded run does"
