# The pantosweep binary a bench script runs, as `$bin` (sourced by the bench scripts, from the
# repository root): $PANTOSWEEP_BIN where set (an existing build, no build step), else the
# release build, built first.
bin=${PANTOSWEEP_BIN:-}
if [ -z "$bin" ]; then
  cargo build --release --quiet
  bin=target/release/pantosweep
fi
