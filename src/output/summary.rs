//! The summary of one run, with the names shared by `simulate --json`, the sweep Parquet
//! columns and the report.

use crate::engine::RunResult;
use serde::Serialize;

/// One run's reported quantities (MODEL.md, "What a run reports").
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunSummary {
    /// `linear` or `nonlinear`.
    pub model: String,
    /// Running speed, km/h.
    pub speed_kmh: f64,
    /// `ok` or `diverged`.
    pub status: String,
    /// Samples in the evaluation window.
    pub samples: u64,
    /// F_m, N.
    pub mean_n: f64,
    /// σ, N.
    pub std_n: f64,
    pub max_n: f64,
    pub min_n: f64,
    /// F_m + 3σ and F_m − 3σ, N.
    pub upper_extreme_n: f64,
    pub lower_extreme_n: f64,
    /// Share of the window without contact, %.
    pub contact_loss_pct: f64,
    /// Separate losses of contact.
    pub contact_losses: u64,
    /// EN 50367-style checks: σ ≤ 0.3 F_m; F_m − 3σ > 0.
    pub std_check_ok: bool,
    pub min_check_ok: bool,
    /// Strongest spectral peaks of F_c − F_m, Hz, strongest first, and their amplitudes, N.
    pub peaks_hz: Vec<f64>,
    pub peak_amplitudes_n: Vec<f64>,
    /// Modal frequencies of the linear(ised) system in contact with K0, Hz.
    pub modes_hz: Vec<f64>,
}

impl RunSummary {
    pub fn new(model: &str, speed_kmh: f64, result: &RunResult, modes_hz: &[f64]) -> Self {
        let s = &result.stats;
        RunSummary {
            model: model.to_string(),
            speed_kmh,
            status: result.status.name().to_string(),
            samples: s.samples,
            mean_n: s.mean_n,
            std_n: s.std_n,
            max_n: s.max_n,
            min_n: s.min_n,
            upper_extreme_n: s.upper_extreme_n(),
            lower_extreme_n: s.lower_extreme_n(),
            contact_loss_pct: s.contact_loss_pct,
            contact_losses: s.contact_losses,
            std_check_ok: s.std_check_ok(),
            min_check_ok: s.min_check_ok(),
            peaks_hz: result.peaks.iter().map(|p| p.freq_hz).collect(),
            peak_amplitudes_n: result.peaks.iter().map(|p| p.amplitude_n).collect(),
            modes_hz: modes_hz.to_vec(),
        }
    }
}

impl RunSummary {
    /// The header of the Table-1-style listing that `table` and `report` print.
    pub fn table_header() -> String {
        format!(
            "{:>10} {:>8} {:>9} {:>8} {:>9} {:>9} {:>9} {:>9} {:>7} {:>6}  {}",
            "model",
            "V km/h",
            "mean N",
            "std N",
            "max N",
            "min N",
            "Fm+3σ N",
            "Fm−3σ N",
            "loss %",
            "losses",
            "peaks Hz"
        )
    }

    /// This run as one line of that listing (peaks in Hz, strongest first; a status other than
    /// `ok` in brackets).
    pub fn table_line(&self) -> String {
        let peaks: Vec<String> = self.peaks_hz.iter().map(|f| format!("{f:.2}")).collect();
        format!(
            "{:>10} {:>8.2} {:>9.3} {:>8.3} {:>9.3} {:>9.3} {:>9.3} {:>9.3} {:>7.3} {:>6}  {}{}",
            self.model,
            self.speed_kmh,
            self.mean_n,
            self.std_n,
            self.max_n,
            self.min_n,
            self.upper_extreme_n,
            self.lower_extreme_n,
            self.contact_loss_pct,
            self.contact_losses,
            peaks.join(", "),
            if self.status == "ok" {
                String::new()
            } else {
                format!("  [{}]", self.status)
            }
        )
    }
}
