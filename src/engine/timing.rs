//! What instances in one lane group or GPU batch share (their step counts), and each
//! instance's track clock (its phase rates).

use crate::model::irregularity::ContactFace;
use crate::params::Params;
use crate::stats::window::{span_window, WindowSpec};

/// The step counts that instances in one lane group must share.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Timing {
    /// N: the last step index (the statistics window's last step: nothing after it is run).
    pub steps: u64,
    /// The first step counted in the statistics.
    pub first_counted: u64,
    /// Steps averaged into one spectrum sample.
    pub decimation: u32,
    /// The order of the low-pass applied to F_c before its statistics; 0 when off.
    pub lowpass_order: u32,
}

impl Timing {
    /// The steps of `p`: its statistics window ([`span_window`]: the time skip, the spans left
    /// out at either end, the run's end) and its filter. `p` must have been built
    /// ([`crate::model::build()`] checks the window).
    pub fn of(p: &Params) -> Self {
        let window = span_window(&WindowSpec::of(p))
            .unwrap_or_else(|e| panic!("the statistics window of a built model: {e}"));
        let s = &p.simulation;
        Timing {
            steps: window.last,
            first_counted: window.first,
            decimation: s.spectrum_decimation(),
            lowpass_order: if s.lowpass_hz > 0.0 {
                s.lowpass_order
            } else {
                0
            },
        }
    }

    /// Steps counted in the statistics.
    pub fn counted(&self) -> u64 {
        self.steps + 1 - self.first_counted.min(self.steps + 1)
    }
}

/// Per-step rates of the track phases of one instance, in cycles per step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PhaseRates {
    /// V Δt / L.
    pub span: f64,
    /// V Δt / L_b.
    pub beam: f64,
    /// V Δt, m: the contact point's advance per step (x_n = x_0 + n V Δt).
    pub step_length: f64,
    /// x_0, m: the leading contact point at step 0, the train's length D
    /// ([`crate::params::TrainParams::length`]; 0 for one collector).
    pub start: f64,
    /// x_0 / L and x_0 / L_b, cycles.
    pub start_span: f64,
    pub start_beam: f64,
    /// d_c, m: how far each collector of the train runs behind the leading one (0 for the
    /// leading one; [`crate::params::TrainParams::pantograph_offsets`]), 0 past the last.
    pub behind: [f64; crate::params::MAX_COLLECTORS],
}

impl PhaseRates {
    pub fn of(p: &Params) -> Self {
        let dx = p.simulation.speed_mps() * p.simulation.dt;
        let start = p.train.length();
        let mut behind = [0.0; crate::params::MAX_COLLECTORS];
        for (b, d) in behind.iter_mut().zip(&p.train.pantograph_offsets) {
            *b = *d;
        }
        PhaseRates {
            behind,
            span: dx / p.catenary.span,
            beam: dx / p.track.beam_length,
            step_length: dx,
            start,
            start_span: start / p.catenary.span,
            start_beam: start / p.track.beam_length,
        }
    }

    /// The phases of the leading contact point at step `n`, computed in f64: span cycles
    /// reduced to [0, 1) (K is periodic), beam cycles kept whole (the first joint is at one
    /// beam).
    pub fn at(&self, n: u64) -> (f64, f64) {
        let span = n as f64 * self.span + self.start_span;
        (span - span.floor(), n as f64 * self.beam + self.start_beam)
    }

    /// x_n, m: the leading contact point at step `n`.
    pub fn x_at(&self, n: u64) -> f64 {
        n as f64 * self.step_length + self.start
    }

    /// x_n − d_c, m: collector `c`'s contact point at step `n` (0 the leading one).
    pub fn collector_x_at(&self, c: usize, n: u64) -> f64 {
        self.x_at(n) - self.behind[c]
    }
}

/// What the time loop needs of one instance besides its stepper.
#[derive(Debug, Clone, PartialEq)]
pub struct LaneClock {
    /// Its track phase rates.
    pub rates: PhaseRates,
    /// Its contact face's irregularity, `None` on the ideal line.
    pub face: Option<ContactFace>,
    /// F_s, N: the reference of the statistics sums.
    pub static_force: f64,
    /// Δt, s (for the spectrum's sample rate).
    pub dt: f64,
    /// The low-pass cut-off, Hz (used when [`Timing::lowpass_order`] > 0).
    pub lowpass_hz: f64,
}

impl LaneClock {
    pub fn of(p: &Params) -> Self {
        LaneClock {
            rates: PhaseRates::of(p),
            face: ContactFace::of(p),
            static_force: p.pantograph.static_force,
            dt: p.simulation.dt,
            lowpass_hz: p.simulation.lowpass_hz,
        }
    }
}
