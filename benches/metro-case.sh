# The metro case of sweeps/metro-rigid-ocs.toml at 100 rail modes (the figures of docs/performance.md
# were measured so; the sweep itself now keeps its default 200) as `--set` arguments (sourced by the bench
# scripts): the 3-mass chain on the dynamic rail, 30 spans of 8 m, 100 modes, Δt 0.1 ms, the
# 20 Hz filter, the window without 8 spans at either end.
metro=(
  --set 'pantograph.model="chain"' --set 'pantograph.masses=[10.31,6.15,15.30]'
  --set 'pantograph.stiffnesses=[53415.8,6754.2,40687.0]' --set 'pantograph.dampings=[29.6,0.2,1.14]'
  --set pantograph.static_force=110.0
  --set 'catenary.model="dynamic"' --set catenary.span=8.0 --set catenary.spans=30
  --set catenary.ei=2.69e5 --set catenary.mass_per_m=7.25 --set catenary.k_support=6.0e4
  --set catenary.m_support=7.0 --set catenary.joint_mass=2.84 --set catenary.joint_spacing=12.0
  --set catenary.rayleigh_alpha=0.0125 --set catenary.rayleigh_beta=1.0e-4 --set catenary.gravity=9.81
  --set catenary.contact_stiffness=82300.0 --set catenary.modes=100 --set catenary.elements_per_span=8
  --set track.tolerance=0 --set simulation.dt=0.0001 --set simulation.lowpass_hz=20.0
  --set simulation.skip=0 --set simulation.skip_spans=8 --set simulation.end_skip_spans=8
)
