//! A fit's outcome for its reader: the report, `--json`, the evaluations' table and the
//! convergence figure.

use super::search::Stage;
use super::{FitOutcome, FitProblem};
use std::fmt::Write;
use std::path::Path;

impl FitOutcome {
    /// The report: each target against its measured value, the best values with their
    /// uncertainty (or the warning), and how the search went.
    pub fn render(&self, problem: &FitProblem) -> String {
        let mut s = String::new();
        let _ = writeln!(
            s,
            "fit of {} free key(s) to {} target(s): {} evaluations, objective {:.4e} (Σ of squared weighted relative residuals){}",
            problem.free.len(),
            problem.targets.len(),
            self.evaluations.len(),
            self.objective,
            if self.converged { "; the last CMA-ES run converged" } else { "; stopped at the budget" }
        );
        let _ = writeln!(
            s,
            "\n  target                        measured         model    residual"
        );
        for (i, t) in problem.targets.iter().enumerate() {
            let _ = writeln!(
                s,
                "  {:<26} {:>12.4} {:>13.4} {:>10.2} %",
                t.label(),
                t.value,
                self.model_values[i],
                100.0 * (self.model_values[i] - t.value) / t.value
            );
        }
        let _ = writeln!(
            s,
            "\n  free key                        best value    ± per 1 % in the targets      box"
        );
        for (i, f) in problem.free.iter().enumerate() {
            let unc = match &self.uncertainty {
                Some(u) => format!("{:>12.4e}", u[i]),
                None => format!("{:>12}", "–"),
            };
            let _ = writeln!(
                s,
                "  {:<28} {:>12.6e}   {unc}               [{:e}, {:e}]{}",
                f.key,
                self.best[i],
                f.min,
                f.max,
                if self.best_point[i] < 0.01 || self.best_point[i] > 0.99 {
                    "  at the box's edge"
                } else {
                    ""
                }
            );
        }
        if let Some(w) = &self.warning {
            let _ = writeln!(s, "\nwarning: {w}");
        }
        s
    }

    /// `{"best": {key: value}, "objective", "evaluations", "targets": [{…, "model", "residual"}],
    /// "uncertainty": {key: σ} or null, "warning"}`.
    pub fn to_json(&self, problem: &FitProblem) -> serde_json::Value {
        let best: serde_json::Map<String, serde_json::Value> = problem
            .free
            .iter()
            .zip(&self.best)
            .map(|(f, v)| (f.key.clone(), (*v).into()))
            .collect();
        let uncertainty = self.uncertainty.as_ref().map(|u| {
            problem
                .free
                .iter()
                .zip(u)
                .map(|(f, v)| (f.key.clone(), (*v).into()))
                .collect::<serde_json::Map<String, serde_json::Value>>()
        });
        let targets: Vec<serde_json::Value> = problem
            .targets
            .iter()
            .enumerate()
            .map(|(i, t)| {
                serde_json::json!({
                    "speed_kmh": t.speed_kmh,
                    "statistic": t.statistic,
                    "model_name": t.model.name(),
                    "collector": t.collector,
                    "value": t.value,
                    "weight": t.weight,
                    "model": self.model_values[i],
                    "residual": self.residuals[i],
                })
            })
            .collect();
        serde_json::json!({
            "best": best,
            "objective": self.objective,
            "evaluations": self.evaluations.len(),
            "converged": self.converged,
            "targets": targets,
            "uncertainty": uncertainty,
            "warning": self.warning,
        })
    }

    /// Every evaluation as a table: `evaluation`, `stage` (`global`, `cmaes`, `jacobian`),
    /// `generation`, each free key, each target's model value (named by [`super::Target::label`]) and
    /// `objective`.
    pub fn evaluations_frame(
        &self,
        problem: &FitProblem,
    ) -> polars::prelude::PolarsResult<polars::prelude::DataFrame> {
        use polars::prelude::*;
        let e = &self.evaluations;
        let mut columns = vec![
            Column::new(
                "evaluation".into(),
                (0..e.len() as u64).collect::<Vec<u64>>(),
            ),
            Column::new(
                "stage".into(),
                e.iter()
                    .map(|v| v.search.stage.name())
                    .collect::<Vec<&str>>(),
            ),
            Column::new(
                "generation".into(),
                e.iter().map(|v| v.search.generation).collect::<Vec<u64>>(),
            ),
        ];
        for (i, f) in problem.free.iter().enumerate() {
            columns.push(Column::new(
                f.key.as_str().into(),
                e.iter()
                    .map(|v| f.value(v.search.point[i]))
                    .collect::<Vec<f64>>(),
            ));
        }
        for (i, t) in problem.targets.iter().enumerate() {
            columns.push(Column::new(
                t.label().as_str().into(),
                e.iter().map(|v| v.model_values[i]).collect::<Vec<f64>>(),
            ));
        }
        columns.push(Column::new(
            "objective".into(),
            e.iter().map(|v| v.search.objective).collect::<Vec<f64>>(),
        ));
        DataFrame::new(e.len(), columns)
    }
}

impl FitOutcome {
    /// The convergence figure (PNG): the best objective so far against the evaluations, on a
    /// log₁₀ scale, the global stage and CMA-ES as one line.
    pub fn plot_convergence(&self, path: &Path) -> Result<(), crate::output::OutputError> {
        use crate::output::plot::{font, line_plot, Line};
        let mut best = f64::INFINITY;
        let points: Vec<(f64, f64)> = self
            .evaluations
            .iter()
            .enumerate()
            .filter(|(_, e)| e.search.stage != Stage::Jacobian)
            .filter_map(|(i, e)| {
                best = best.min(e.search.objective);
                (best.is_finite() && best > 0.0).then(|| ((i + 1) as f64, best.log10()))
            })
            .collect();
        line_plot(
            path,
            "fit: the best objective so far",
            ("evaluations", "log10 of the objective"),
            &[Line::new("best so far".into(), points)],
            font().is_some(),
        )
    }
}
