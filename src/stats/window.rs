//! The statistics window of a run as step indices (docs/model.md §9).
//!
//! Step n is counted when the collector, at x = V n Δt, is inside the window in spans of the
//! line and the start-up time is over:
//!
//! ```text
//! skip_spans · L ≤ V n Δt ≤ (N − end_skip_spans) · L,   n Δt ≥ skip,   n ≤ n_end
//! ```
//!
//! so the counted steps are n_first ..= n_last. A step that lands on a boundary is counted: the
//! comparisons are made in step units with a tolerance of 1e-9 step (relative, at least 1e-9),
//! far below one step and far above the rounding of V n Δt, so V·n·Δt = skip_spans·L in exact
//! arithmetic counts whatever the floating-point rounding, and the step one Δt before does not.
//! The time skip is today's `SimulationParams::first_counted_step`. n_end is the run's last
//! step: floor(N L / (V Δt)) on a line of N = `catenary.spans` spans (the collector at its end;
//! with S sections N is S × `catenary.spans` and the overlaps take (S − 1) e off N L),
//! round(duration / Δt) without one. Without `catenary.spans` (a periodic stiffness rail without
//! ends) only the start of the window in spans applies. The engines stop at n_last: nothing
//! after the window changes a statistic.

/// The inputs of the window, SI units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WindowSpec {
    /// V, m/s (≥ 0).
    pub speed: f64,
    /// Δt, s (> 0).
    pub dt: f64,
    /// L, m: the span (bracket spacing).
    pub span: f64,
    /// N: spans of the line (`catenary.spans` × `catenary.sections`), or `None` for a rail
    /// without ends.
    pub spans: Option<u32>,
    /// (S − 1) e, m: what the overlaps of S sections take off N L, the line being N L less it
    /// long (0 for one section; [`crate::params::CatenaryParams::overlaps_length`]).
    pub overlaps: f64,
    /// Spans left out at the start of the line.
    pub skip_spans: u32,
    /// Spans left out at its end (needs `spans`).
    pub end_skip_spans: u32,
    /// The start-up time left out, s (`simulation.skip`, ≥ 0).
    pub skip: f64,
    /// n_end, the run's last step (see the module doc).
    pub steps: u64,
    /// D, m: a train's length from its leading to its last collector (0 for one collector).
    /// Each collector's path is D shorter than the line (the last one starts at x = 0, the
    /// leading one at D, and the run ends when the leading one reaches the line's end), and the
    /// window leaves the skipped spans out of each path: in the leading collector's travel
    /// V n Δt, skip_spans · L ≤ V n Δt ≤ (N − end_skip_spans) · L − D.
    pub train_length: f64,
}

impl WindowSpec {
    /// The window of `p`. Where the line has a length, `catenary.spans` spans (required by the
    /// dynamic rail, optional on the stiffness rail, which then runs the same line), the run
    /// lasts until the contact point reaches its end, floor(N L / (V Δt)) steps, and
    /// `simulation.duration` is not used; otherwise it lasts round(duration / Δt) steps.
    pub fn of(p: &crate::params::Params) -> Self {
        let s = &p.simulation;
        let c = &p.catenary;
        let spans = c.spans.map(|n| n * c.sections.max(1));
        let overlaps = c.overlaps_length();
        let steps = match spans {
            Some(n) if s.speed_mps() > 0.0 => {
                let q = (n as f64 * c.span - p.train.length() - overlaps) / (s.speed_mps() * s.dt);
                (q + STEP_TOLERANCE * q.max(1.0)).floor() as u64
            }
            _ => s.steps(),
        };
        WindowSpec {
            speed: s.speed_mps(),
            dt: s.dt,
            span: c.span,
            spans,
            overlaps,
            skip_spans: s.skip_spans,
            end_skip_spans: s.end_skip_spans,
            skip: s.skip,
            steps,
            train_length: p.train.length(),
        }
    }
}

/// The counted steps n_first ..= n_last (never empty).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StepWindow {
    pub first: u64,
    pub last: u64,
}

impl StepWindow {
    /// Steps counted.
    pub fn samples(&self) -> u64 {
        self.last - self.first + 1
    }

    /// Whether step `n` is counted.
    pub fn contains(&self, n: u64) -> bool {
        (self.first..=self.last).contains(&n)
    }
}

/// A window that cannot be formed, naming the key at fault.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum WindowError {
    #[error("key `{key}` = {value}: {reason}")]
    Invalid {
        key: &'static str,
        value: String,
        reason: String,
    },
    #[error("key `{key}` = {value}: the statistics window holds no step: {reason}")]
    Empty {
        key: &'static str,
        value: String,
        reason: String,
    },
}

/// Tolerance of the boundary comparisons, in steps (relative for large step counts).
const STEP_TOLERANCE: f64 = 1e-9;

/// The counted steps of `w` (see the module doc).
pub fn span_window(w: &WindowSpec) -> Result<StepWindow, WindowError> {
    check_inputs(w)?;
    let first_time = ((w.skip / w.dt) - 1e-9).ceil().max(0.0) as u64;
    let lo = w.skip_spans as f64 * w.span; // m
    let hi = w
        .spans
        .map(|n| (n as f64 - w.end_skip_spans as f64) * w.span - w.train_length - w.overlaps);
    if let (Some(n), Some(hi)) = (w.spans, hi) {
        if hi < lo && hi + w.train_length >= lo {
            return Err(empty(
                "train.pantograph_offsets",
                format!("{} m from first to last collector", w.train_length),
                format!(
                    "skip_spans = {} and end_skip_spans = {} leave nothing of each collector's \
                     path, the {n}-span line less the train",
                    w.skip_spans, w.end_skip_spans
                ),
            ));
        }
        if hi < lo {
            let (key, value) = if w.end_skip_spans > 0 {
                ("simulation.end_skip_spans", w.end_skip_spans)
            } else {
                ("simulation.skip_spans", w.skip_spans)
            };
            return Err(empty(
                key,
                value.to_string(),
                format!(
                    "skip_spans = {} and end_skip_spans = {} leave nothing of a {n}-span line",
                    w.skip_spans, w.end_skip_spans
                ),
            ));
        }
    }
    let dx = w.speed * w.dt; // m per step
    let (first_space, last_space) = if dx > 0.0 {
        let q_lo = lo / dx;
        let first = (q_lo - STEP_TOLERANCE * q_lo.max(1.0)).ceil().max(0.0) as u64;
        let last = hi.map_or(u64::MAX, |hi| {
            let q_hi = hi / dx;
            (q_hi + STEP_TOLERANCE * q_hi.max(1.0)).floor() as u64
        });
        (first, last)
    } else if w.skip_spans == 0 {
        (0, u64::MAX) // at rest at x = 0, inside [0, hi]
    } else {
        return Err(empty(
            "simulation.skip_spans",
            w.skip_spans.to_string(),
            "at V = 0 the collector never leaves x = 0".into(),
        ));
    };
    if first_space > last_space {
        return Err(empty(
            "simulation.skip_spans",
            w.skip_spans.to_string(),
            format!(
                "no step lands in x ∈ [{lo}, {}] m at V Δt = {dx} m",
                hi.unwrap_or(f64::INFINITY)
            ),
        ));
    }
    if first_space > w.steps {
        return Err(empty(
            "simulation.duration",
            (w.steps as f64 * w.dt).to_string(),
            format!(
                "the run ends at x = {} m, before the window opens at {lo} m",
                w.steps as f64 * dx
            ),
        ));
    }
    let first = first_space.max(first_time);
    let last = last_space.min(w.steps);
    if first > last {
        return Err(empty(
            "simulation.skip",
            w.skip.to_string(),
            format!(
                "the start-up skip ends at step {first_time} (x = {} m), after the window's last \
                 step {last}",
                first_time as f64 * dx
            ),
        ));
    }
    Ok(StepWindow { first, last })
}

fn check_inputs(w: &WindowSpec) -> Result<(), WindowError> {
    let checks: [(&'static str, f64, bool); 4] = [
        ("simulation.dt", w.dt, w.dt.is_finite() && w.dt > 0.0),
        ("catenary.span", w.span, w.span.is_finite() && w.span > 0.0),
        (
            "simulation.speed_kmh",
            w.speed * 3.6,
            w.speed.is_finite() && w.speed >= 0.0,
        ),
        (
            "simulation.skip",
            w.skip,
            w.skip.is_finite() && w.skip >= 0.0,
        ),
    ];
    for (key, value, ok) in checks {
        if !ok {
            return Err(WindowError::Invalid {
                key,
                value: value.to_string(),
                reason: "must be finite and positive (Δt, L) or non-negative (V, skip)".into(),
            });
        }
    }
    if w.spans.is_none() && w.end_skip_spans > 0 {
        return Err(WindowError::Invalid {
            key: "simulation.end_skip_spans",
            value: w.end_skip_spans.to_string(),
            reason: "a line without ends has no last span to leave out: give catenary.spans \
                     (the line's length in spans)"
                .into(),
        });
    }
    Ok(())
}

fn empty(key: &'static str, value: String, reason: String) -> WindowError {
    WindowError::Empty { key, value, reason }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The metro line case (docs/line-models.md): L = 8 m, 30 spans, 8 skipped at each end.
    fn metro(speed_kmh: f64) -> WindowSpec {
        let speed = speed_kmh / 3.6;
        let dt = 1e-4;
        WindowSpec {
            speed,
            dt,
            span: 8.0,
            spans: Some(30),
            overlaps: 0.0,
            skip_spans: 8,
            end_skip_spans: 8,
            skip: 0.0,
            steps: (30.0 * 8.0 / (speed * dt)).round() as u64,
            train_length: 0.0,
        }
    }

    /// Boundaries that land exactly on a step (in exact arithmetic): 72 km/h = 20 m/s and
    /// 100 km/h (V Δt = 1/360 m: 2880 steps a span, not exact in binary) are counted, the
    /// steps just outside are not.
    #[test]
    fn a_step_on_a_boundary_is_counted_and_one_step_before_is_not() {
        for (kmh, steps_per_span) in [(72.0, 4000u64), (100.0, 2880), (144.0, 2000)] {
            let w = span_window(&metro(kmh)).unwrap();
            assert_eq!(w.first, 8 * steps_per_span, "{kmh} km/h");
            assert_eq!(w.last, 22 * steps_per_span, "{kmh} km/h");
            assert!(w.contains(w.first) && !w.contains(w.first - 1));
            assert!(w.contains(w.last) && !w.contains(w.last + 1));
            assert_eq!(w.samples(), 14 * steps_per_span + 1);
        }
    }

    /// Boundaries between steps: the window is exactly the steps whose x lies inside, found by a
    /// scan (the gaps are far above rounding here).
    #[test]
    fn boundaries_between_steps_take_the_steps_inside() {
        for (kmh, span) in [(60.0, 8.0001), (97.3, 7.9), (160.0, 8.371)] {
            let mut spec = metro(kmh);
            spec.span = span;
            spec.steps = (30.0 * span / (spec.speed * spec.dt)).ceil() as u64;
            let w = span_window(&spec).unwrap();
            let x = |n: u64| spec.speed * n as f64 * spec.dt;
            let inside = |n: u64| x(n) >= 8.0 * span && x(n) <= 22.0 * span;
            let scanned: Vec<u64> = (0..=spec.steps).filter(|&n| inside(n)).collect();
            assert_eq!(w.first, scanned[0], "{kmh} km/h, L = {span}");
            assert_eq!(w.last, *scanned.last().unwrap(), "{kmh} km/h, L = {span}");
        }
    }

    /// The time skip and the span window combine; without spans the window is today's
    /// [first_counted_step, steps].
    #[test]
    fn the_time_skip_combines_with_the_spans_and_alone_is_todays_window() {
        let mut spec = metro(72.0); // 4000 steps a span, 0.4 s a span
        spec.skip = 4.0; // step 40 000 = 10 spans
        let w = span_window(&spec).unwrap();
        assert_eq!((w.first, w.last), (40_000, 88_000));
        spec.skip = 3.2; // step 32 000 = 8 spans exactly: the spans decide
        assert_eq!(span_window(&spec).unwrap().first, 32_000);

        let sim = crate::params::Params::default().simulation;
        let alone = WindowSpec {
            speed: sim.speed_mps(),
            dt: sim.dt,
            span: 0.85,
            spans: None,
            overlaps: 0.0,
            skip_spans: 0,
            end_skip_spans: 0,
            skip: sim.skip,
            steps: sim.steps(),
            train_length: 0.0,
        };
        let w = span_window(&alone).unwrap();
        assert_eq!((w.first, w.last), (sim.first_counted_step(), sim.steps()));
        for skip in [0.0, 0.3, 0.7001, 1.0, 2.5] {
            let sim = crate::params::SimulationParams { skip, ..sim };
            let w = span_window(&WindowSpec { skip, ..alone }).unwrap();
            assert_eq!(w.first, sim.first_counted_step(), "skip = {skip}");
        }
    }

    #[test]
    fn an_empty_window_is_an_error_naming_the_key() {
        let key = |spec: WindowSpec| match span_window(&spec) {
            Err(WindowError::Empty { key, .. }) | Err(WindowError::Invalid { key, .. }) => key,
            Ok(w) => panic!("{spec:?} gave {w:?}"),
        };
        // The spans skipped overlap.
        assert_eq!(
            key(WindowSpec {
                end_skip_spans: 23,
                ..metro(72.0)
            }),
            "simulation.end_skip_spans"
        );
        assert_eq!(
            key(WindowSpec {
                skip_spans: 31,
                end_skip_spans: 0,
                ..metro(72.0)
            }),
            "simulation.skip_spans"
        );
        // The time skip runs past the window's end.
        assert_eq!(
            key(WindowSpec {
                skip: 9.0,
                ..metro(72.0)
            }),
            "simulation.skip"
        );
        // The run ends before the window opens.
        assert_eq!(
            key(WindowSpec {
                steps: 31_999,
                ..metro(72.0)
            }),
            "simulation.duration"
        );
        // At rest the collector never reaches the window; an end skip needs a line with ends.
        assert_eq!(
            key(WindowSpec {
                speed: 0.0,
                ..metro(72.0)
            }),
            "simulation.skip_spans"
        );
        assert_eq!(
            key(WindowSpec {
                spans: None,
                overlaps: 0.0,
                ..metro(72.0)
            }),
            "simulation.end_skip_spans"
        );
        assert_eq!(
            key(WindowSpec {
                dt: 0.0,
                ..metro(72.0)
            }),
            "simulation.dt"
        );
        // A window of one point holds the one step on it: not empty.
        let point = WindowSpec {
            end_skip_spans: 22,
            ..metro(72.0)
        };
        let w = span_window(&point).unwrap();
        assert_eq!((w.first, w.last, w.samples()), (32_000, 32_000, 1));
        // … but one between steps is.
        let between = WindowSpec {
            span: 8.0001,
            ..point
        };
        assert_eq!(key(between), "simulation.skip_spans");
        let message = span_window(&between).unwrap_err().to_string();
        assert!(message.contains("holds no step"), "{message}");
    }
}
