#!/usr/bin/env bash
# Side-by-side peers: pantosweep's CPU linear engine against the same model in JAX (vmap + scan,
# CPU) and NumPy, f64 and f32, in one invocation, checked to agree on the statistics.
#
#   benches/peers/run.sh [--instances N] [--duration S] [--repeat R] [--numpy-instances M] [--skip-numpy] [--json PATH]
#
# Makes its own virtual environment under target/peers-venv (jax[cpu], numpy from the Python
# registry), builds pantosweep in release, then runs benches/peers/peers.py, which runs
# `pantosweep bench --json` and the peers and prints the table. Exit status 1 if a peer
# disagrees with pantosweep beyond the stated tolerances.
set -euo pipefail
cd "$(dirname "$0")/../.."

venv=target/peers-venv
if [ ! -x "$venv/bin/python" ]; then
  python3 -m venv "$venv"
fi
if ! "$venv/bin/python" -c 'import jax, numpy' >/dev/null 2>&1; then
  "$venv/bin/pip" install --quiet "jax[cpu]" numpy
fi

cargo build --release --quiet --bin pantosweep

exec "$venv/bin/python" benches/peers/peers.py --pantosweep target/release/pantosweep "$@"
