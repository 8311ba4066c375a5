//! The fitted values' uncertainty: the weighted least-squares sandwich from the residuals'
//! Jacobian at the best point, by central differences (the module doc of [`super`]).

use super::FitProblem;
use crate::engine::{Engine, Precision};
use nalgebra::{DMatrix, SymmetricEigen};

/// The step of the central differences, in the box's coordinates.
const JACOBIAN_STEP: f64 = 1e-3;

type Jacobian = (Option<Vec<f64>>, Option<String>, Vec<(Vec<f64>, Vec<f64>)>);

/// The free values' standard deviations per 1 % target uncertainty at `u` (module doc), or why
/// there are none; and the Jacobian's evaluations (point, residuals).
pub(super) fn uncertainty(
    problem: &FitProblem,
    u: &[f64],
    engine: &Engine,
    precision: Precision,
) -> Result<Jacobian, crate::error::SimError> {
    let d = u.len();
    let m = problem.targets.len();
    let mut points = Vec::new();
    let mut steps = Vec::new();
    for i in 0..d {
        let lo = (u[i] - JACOBIAN_STEP).max(0.0);
        let hi = (u[i] + JACOBIAN_STEP).min(1.0);
        for x in [lo, hi] {
            let mut p = u.to_vec();
            p[i] = x;
            points.push(p);
        }
        steps.push(hi - lo);
    }
    let residuals = problem.residuals(&points, engine, precision)?;
    let j = DMatrix::from_fn(m, d, |t, i| {
        (residuals[2 * i + 1][t] - residuals[2 * i][t]) / steps[i]
    });
    let evaluated = points.into_iter().zip(residuals).collect();
    if j.iter().any(|v| !v.is_finite()) {
        return Ok((
            None,
            Some("a run near the best point failed: no uncertainty".into()),
            evaluated,
        ));
    }
    let jtj = j.transpose() * &j;
    let eigen = SymmetricEigen::new(jtj.clone());
    let (lmax, lmin) = (eigen.eigenvalues.max(), eigen.eigenvalues.min());
    if m < d || !(lmin > 1e-10 * lmax && lmax > 0.0) {
        let k = eigen.eigenvalues.imin();
        let weakest = eigen.eigenvectors.column(k).iamax();
        let why = if m < d {
            format!("{m} target(s) for {d} free keys")
        } else {
            format!(
                "the targets hardly change along one direction (condition {:.1e})",
                lmax / lmin.max(f64::MIN_POSITIVE)
            )
        };
        return Ok((
            None,
            Some(format!(
                "not identifiable: {why}; {} is the least determined key (fix it, or add a target that depends on it)",
                problem.free[weakest].key
            )),
            evaluated,
        ));
    }
    // A relative error ε_t in target t moves its weighted residual by −w_t ε_t, so the fitted
    // point moves by (JᵀJ)⁻¹ Jᵀ W ε: with every ε_t of standard deviation 0.01, its covariance
    // is 10⁻⁴ (JᵀJ)⁻¹ (Jᵀ W² J) (JᵀJ)⁻¹ (10⁻⁴ (JᵀJ)⁻¹ when every weight is 1).
    let inverse = jtj.try_inverse().expect("positive definite");
    let w2 = DMatrix::from_diagonal(&nalgebra::DVector::from_iterator(
        m,
        problem.targets.iter().map(|t| t.weight * t.weight),
    ));
    let covariance = &inverse * (j.transpose() * w2 * &j) * &inverse * 1e-4;
    let sigma = (0..d)
        .map(|i| covariance[(i, i)].sqrt() * problem.free[i].slope(u[i]).abs())
        .collect();
    Ok((Some(sigma), None, evaluated))
}
