#!/usr/bin/env bash
# The dynamic rail's throughput (docs/performance.md, "Line models"): the metro case of
# sweeps/metro-rigid-ocs.toml (3-mass chain, 30 spans of 8 m, 100 modes, f64, the 20 Hz filter)
# on 1024 instances at 20–80 km/h, on the dynamic rail and, in the same run, on the stiffness
# rail (the FE profile of the same rail), then the default collector's 2-DOF for scale.
#
#   bash benches/dynamic-rail.sh            # builds --release first
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --quiet
bin=target/release/pantosweep
metro=(
  --set 'pantograph.model="chain"' --set 'pantograph.masses=[10.31,6.15,15.30]'
  --set 'pantograph.stiffnesses=[53415.8,6754.2,40687.0]' --set 'pantograph.dampings=[29.6,0.2,1.14]'
  --set pantograph.static_force=110.0
  --set 'catenary.model="dynamic"' --set catenary.span=8.0 --set catenary.spans=30
  --set catenary.ei=2.69e5 --set catenary.mass_per_m=7.25 --set catenary.k_support=6.0e4
  --set catenary.m_support=7.0 --set catenary.joint_mass=2.84 --set catenary.joint_spacing=12.0
  --set catenary.rayleigh_alpha=0.0125 --set catenary.rayleigh_beta=1.0e-4 --set catenary.gravity=9.81
  --set catenary.contact_stiffness=82300.0 --set catenary.modes=100 --set catenary.elements_per_span=8
  --set 'catenary.profile="fem"' --set track.tolerance=0
  --set simulation.dt=0.0001 --set simulation.lowpass_hz=20.0 --set simulation.skip=0
  --set simulation.skip_spans=8 --set simulation.end_skip_spans=8
)
n=${1:-1024}
echo "== dynamic rail"; "$bin" bench "${metro[@]}" --instances "$n"
echo "== stiffness rail, same line"; "$bin" bench "${metro[@]}" --set 'catenary.model="stiffness"' --instances "$n"
echo "== default collector, 2-DOF (20 s)"; "$bin" bench --instances "$n"
