//! The contact force of one run along the line (`simulate --plot`): F_c, the filtered force
//! where a low-pass is set, and on a line of several sections what each rail carries, against
//! the contact point's position x over the statistics window.

use super::plot::{font, line_plot, Line};
use super::OutputError;
use crate::record::Sample;
use std::path::Path;

/// The most buckets a line of the figure holds: a longer window is drawn as the envelope of its
/// buckets of consecutive steps (each bucket's smallest and largest value, in the order they
/// occur), so that a force oscillating faster than the figure's pixels keeps its extremes.
pub const MAX_BUCKETS: usize = 4000;

/// The lines of the figure: F_c, the filtered force, rail a's share, rail b's share.
const LINES: usize = 4;

/// A point of a line: (x \[m\], force \[N\]).
type Point = (f64, f64);

/// A run's samples kept for the figure: those of the steps `window`, as the envelope of buckets
/// of `every` steps per line.
#[derive(Debug, Clone)]
pub struct SeriesPlot {
    window: std::ops::RangeInclusive<u64>,
    every: u64,
    seen: u64,
    /// Each line's points so far, and its open bucket's (smallest, largest) (x, value).
    lines: [Vec<Point>; LINES],
    bucket: [Option<(Point, Point)>; LINES],
}

impl SeriesPlot {
    /// Keeps the steps `window` (the statistics window) of a run, in at most [`MAX_BUCKETS`]
    /// buckets per line.
    pub fn new(window: std::ops::RangeInclusive<u64>) -> Self {
        let steps = window.end().saturating_sub(*window.start()) + 1;
        SeriesPlot {
            window,
            every: steps.div_ceil(MAX_BUCKETS as u64).max(1),
            seen: 0,
            lines: Default::default(),
            bucket: [None; LINES],
        }
    }

    /// Takes the run's next sample (step 0 first).
    pub fn push(&mut self, s: Sample) {
        let n = self.seen;
        self.seen += 1;
        if !self.window.contains(&n) {
            return;
        }
        let values = [
            s.contact_force,
            s.filtered_force,
            s.rail_forces[0],
            s.rail_forces[1],
        ];
        for (bucket, v) in self.bucket.iter_mut().zip(values) {
            if !v.is_finite() {
                continue;
            }
            let p = (s.x, v);
            *bucket = Some(match *bucket {
                None => (p, p),
                Some((lo, hi)) => (if v < lo.1 { p } else { lo }, if v > hi.1 { p } else { hi }),
            });
        }
        if (n - self.window.start() + 1).is_multiple_of(self.every) || n == *self.window.end() {
            self.close_buckets();
        }
    }

    /// Ends each line's open bucket: its extremes, in the order they occurred.
    fn close_buckets(&mut self) {
        for (line, bucket) in self.lines.iter_mut().zip(&mut self.bucket) {
            if let Some((lo, hi)) = bucket.take() {
                let (a, b) = if lo.0 <= hi.0 { (lo, hi) } else { (hi, lo) };
                line.push(a);
                if b != a {
                    line.push(b);
                }
            }
        }
    }

    /// Draws the figure into `path` (PNG), titled `title`; the text is left out where no font
    /// is found ([`font`]).
    pub fn draw(&self, path: &Path, title: &str) -> Result<(), OutputError> {
        const LABELS: [&str; LINES] = [
            "F_c",
            "F_c filtered",
            "rail a (1st, 3rd, …)",
            "rail b (2nd, 4th, …)",
        ];
        // The rails first, so that F_c, which one rail carries alone away from an overlap,
        // is drawn over them.
        let lines: Vec<Line> = [2, 3, 0, 1]
            .into_iter()
            .filter(|&i| !self.lines[i].is_empty())
            .map(|i| Line::new(LABELS[i].to_string(), self.lines[i].clone()))
            .collect();
        line_plot(
            path,
            title,
            ("contact point x, m", "contact force, N"),
            &lines,
            font().is_some(),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(n: u64) -> Sample {
        let f = 60.0 + (0.37 * n as f64).sin() + 1e-6 * n as f64;
        Sample {
            t: n as f64 * 1e-4,
            x: n as f64 * 1e-3,
            z_head: 0.0,
            z_frame: 0.0,
            contact_force: f,
            filtered_force: f64::NAN,
            rail_uplift: 0.0,
            masses: [f64::NAN; crate::record::SAMPLE_MASSES],
            rail_forces: [f64::NAN; 2],
            trailing_forces: [f64::NAN; crate::record::SAMPLE_TRAILING],
            trailing_uplifts: [f64::NAN; crate::record::SAMPLE_TRAILING],
        }
    }

    #[test]
    fn the_envelope_keeps_the_windows_extremes_in_order_within_its_buckets() {
        let window = 10..=200_009u64;
        let mut plot = SeriesPlot::new(window.clone());
        for n in 0..=200_100 {
            plot.push(sample(n));
        }
        let kept = &plot.lines[0];
        let forces = window.clone().map(|n| sample(n).contact_force);
        let (lo, hi) = forces.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), f| {
            (a.min(f), b.max(f))
        });
        let kept_hi = kept.iter().map(|p| p.1).fold(f64::NEG_INFINITY, f64::max);
        let kept_lo = kept.iter().map(|p| p.1).fold(f64::INFINITY, f64::min);
        assert_eq!((kept_lo, kept_hi), (lo, hi));
        assert!(kept.len() <= 2 * MAX_BUCKETS, "{}", kept.len());
        assert!(
            kept.windows(2).all(|w| w[0].0 < w[1].0),
            "in the order of x"
        );
        let (first, last) = (kept[0].0, kept[kept.len() - 1].0);
        assert!(
            first >= sample(10).x && last <= sample(200_009).x,
            "{first} … {last}"
        );
        assert!(plot.lines[1].is_empty(), "no filter: no filtered line");
    }
}
