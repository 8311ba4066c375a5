//! Static finite-element model of the rigid conductor rail (docs/model.md §2, paper Eq. 12–13).
//!
//! # Model
//!
//! The conductor rail (aluminium profile with its clamped contact strip) is a straight,
//! continuous Euler–Bernoulli beam of bending stiffness `EI` [N·m²] running over `spans` equal
//! spans of length `L` \[m\]. At every support (insulator bracket), including the two outer ends,
//! the rail rests on a lateral spring of stiffness `k_support` [N/m]; the rail is continuous over
//! the supports and free to rotate there (the brackets carry no moment). The outer ends are
//! therefore *pinned onto springs*: simply supported when `k_support = ∞`. The middle span (the
//! number of spans is odd) is the one evaluated; with several spans on either side it is
//! representative of a long rail, free of end effects.
//!
//! The beam is discretised with two-node Hermite (cubic) elements, two degrees of freedom per
//! node: the deflection `w` \[m\] in the direction of the contact force and the rotation `θ`
//! \[rad\]. The global stiffness matrix is assembled densely (a few hundred dofs), the support
//! springs are added on the support nodes' `w` dofs, and the matrix is factorised once
//! (Cholesky). A unit contact force `F` at position `x` within the middle span is then applied as
//! the consistent nodal load vector of the Hermite shape functions of the element containing it
//! (one right-hand side per load position), and the deflection under the load is read back with
//! the same shape functions. Because Hermite elements are exact at the nodes for an
//! Euler–Bernoulli beam, the interior deflection is completed with the element's fixed–fixed
//! "bubble" under the point load, `F a³ b³ / (3 EI l_e³)` (`a`, `b` the distances from the load to
//! the element's ends): the point compliance is then exact for any mesh, and refining the mesh
//! only changes results at rounding level.
//!
//! The point stiffness of the catenary seen by the collector is `K(x) = F / w(x)` [N/m], sampled
//! over one span, `x` measured from a support. Its extremes give the law of docs/model.md §2
//!
//! ```text
//! K0 = (Kmax + Kmin)/2,   λ = (Kmax − Kmin)/(Kmax + Kmin),   K(x) ≈ K0 (1 + λ cos(2π x / L))
//! ```
//!
//! (Kmax at a support, Kmin at mid-span for usual rails); [`StiffnessProfile::cosine_fit`] is that
//! cosine, [`StiffnessProfile::interpolate`] the sampled FE profile itself.
//!
//! A rigid support (`k_support = f64::INFINITY`) is implemented by eliminating the `w` dof of the
//! support nodes (no penalty). The point stiffness at a rigid support is then infinite, so
//! `k_max = ∞`, `k0 = ∞` and `λ = 1`: the cosine fit is degenerate for rigid supports.
//!
//! # Assumptions
//!
//! Static, linear, small deflections; Euler–Bernoulli beam (no shear deformation, no rotary
//! inertia), uniform section, equal spans, identical brackets, no axial force (a conductor rail
//! carries no tension, unlike a wire catenary). The mass per metre and the bracket mass do not
//! enter the static stiffness; they are carried in [`RailSpec`] (and returned with the profile)
//! for the dynamic extension, and [`first_span_frequency_hz`] uses them for the lowest natural
//! frequency of the same FE model (consistent beam mass matrix plus lumped bracket masses).
//!
//! Units: SI throughout (m, N, kg, s).

use nalgebra::{Cholesky, DMatrix, DVector, Dyn, SymmetricEigen};
use serde::{Deserialize, Serialize};

/// The rail's description is a plain input value and lives with the other parameters in
/// [`crate::params::rail`]; this module computes what it implies.
pub use crate::params::rail::RailSpec;

/// Discretisation options of the FE model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(default)]
pub struct FemOptions {
    /// Total number of spans modelled; odd, so that there is a middle span (the one evaluated).
    /// 7 leaves three spans on either side, enough for the end effects to die out for usual rails.
    pub spans: usize,
    /// Beam elements per span, ≥ 1. (The point compliance is exact for any mesh, see the module
    /// doc; more elements give a finer deflection curve.)
    pub elements_per_span: usize,
    /// Number of sampling intervals of the stiffness profile over one span, ≥ 2; the profile has
    /// `samples_per_span + 1` points `x = i L / samples_per_span`, both supports included. Use an
    /// even number so that mid-span is sampled.
    pub samples_per_span: usize,
}

impl Default for FemOptions {
    fn default() -> Self {
        FemOptions {
            spans: 7,
            elements_per_span: 16,
            samples_per_span: 64,
        }
    }
}

/// Errors of the rail FE model. Each message names the offending field and its value.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FemError {
    /// A [`RailSpec`] field is out of range.
    #[error("invalid rail parameter `{field}` = {value}: {reason}")]
    InvalidSpec {
        /// Field name, e.g. `"ei"`.
        field: &'static str,
        /// The rejected value.
        value: f64,
        /// What was expected.
        reason: &'static str,
    },
    /// A [`FemOptions`] field is out of range.
    #[error("invalid FE option `{field}` = {value}: {reason}")]
    InvalidOptions {
        /// Field name, e.g. `"spans"`.
        field: &'static str,
        /// The rejected value.
        value: usize,
        /// What was expected.
        reason: &'static str,
    },
    /// A load position outside the evaluated span `[0, L]`.
    #[error("load position `x` = {x} m is outside the span [0, {span}] m")]
    LoadOutsideSpan {
        /// The rejected position, m.
        x: f64,
        /// The span length, m.
        span: f64,
    },
    /// The assembled matrix could not be factorised (should not happen for a valid spec).
    #[error("the {0} matrix is not positive definite")]
    NotPositiveDefinite(&'static str),
}

impl RailSpec {
    /// Checks every field (see the field docs for the ranges).
    pub fn validate(&self) -> Result<(), FemError> {
        let bad = |field, value, reason| {
            Err(FemError::InvalidSpec {
                field,
                value,
                reason,
            })
        };
        if !(self.ei.is_finite() && self.ei > 0.0) {
            return bad(
                "ei",
                self.ei,
                "bending stiffness must be positive and finite (N·m²)",
            );
        }
        if !(self.span.is_finite() && self.span > 0.0) {
            return bad(
                "span",
                self.span,
                "support spacing must be positive and finite (m)",
            );
        }
        if self.k_support.is_nan() || self.k_support <= 0.0 {
            return bad(
                "k_support",
                self.k_support,
                "support stiffness must be positive (N/m; inf = rigid)",
            );
        }
        if !(self.mass_per_m.is_finite() && self.mass_per_m >= 0.0) {
            return bad(
                "mass_per_m",
                self.mass_per_m,
                "must be finite and >= 0 (kg/m)",
            );
        }
        if !(self.m_support.is_finite() && self.m_support >= 0.0) {
            return bad("m_support", self.m_support, "must be finite and >= 0 (kg)");
        }
        Ok(())
    }
}

impl FemOptions {
    /// Checks every field (see the field docs for the ranges).
    pub fn validate(&self) -> Result<(), FemError> {
        let bad = |field, value, reason| {
            Err(FemError::InvalidOptions {
                field,
                value,
                reason,
            })
        };
        if self.spans.is_multiple_of(2) {
            return bad(
                "spans",
                self.spans,
                "the number of spans must be odd (1, 3, 5, ...)",
            );
        }
        if self.elements_per_span == 0 {
            return bad(
                "elements_per_span",
                self.elements_per_span,
                "must be at least 1",
            );
        }
        if self.samples_per_span < 2 {
            return bad(
                "samples_per_span",
                self.samples_per_span,
                "must be at least 2",
            );
        }
        Ok(())
    }
}

/// The point stiffness of the catenary over one span, from [`stiffness_profile`].
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
pub struct StiffnessProfile {
    /// Sample positions, m from the (left) support of the middle span, uniform over `[0, L]`,
    /// both ends included.
    pub x: Vec<f64>,
    /// Point stiffness `K(x) = F / w(x)` at each sample, N/m (`∞` at a rigid support).
    pub k: Vec<f64>,
    /// Largest sampled stiffness, N/m (at a support for usual rails).
    pub k_max: f64,
    /// Smallest sampled stiffness, N/m (at mid-span for usual rails).
    pub k_min: f64,
    /// `K0 = (k_max + k_min)/2`, N/m (docs/model.md §2, paper Eq. 13).
    pub k0: f64,
    /// `λ = (k_max − k_min)/(k_max + k_min)`, dimensionless (docs/model.md §2, paper Eq. 13);
    /// 1 for rigid supports.
    pub lambda: f64,
    /// The rail it was computed for (span `L`, and the masses carried for the dynamic extension).
    pub rail: RailSpec,
}

impl StiffnessProfile {
    /// The cosine of docs/model.md §2 (paper Eq. 12), `K0 (1 + λ cos(2π x / L))`, N/m; `x` any
    /// distance in m. Equals `k_max` at the supports and `k_min` at mid-span. Degenerate
    /// (`∞`/NaN) for rigid supports.
    pub fn cosine_fit(&self, x: f64) -> f64 {
        let c = (2.0 * std::f64::consts::PI * x / self.rail.span).cos();
        self.k0 * (1.0 + self.lambda * c)
    }

    /// Periodic linear interpolation of the sampled profile, N/m; `x` any distance in m (reduced
    /// modulo the span `L`).
    pub fn interpolate(&self, x: f64) -> f64 {
        let n = self.x.len();
        if n == 0 {
            return f64::NAN;
        }
        if n == 1 {
            return self.k[0];
        }
        let x0 = self.x[0];
        let period = self.rail.span;
        let xm = x0 + (x - x0).rem_euclid(period);
        // First index whose x exceeds xm; the interval is [i-1, i].
        let i = self.x.partition_point(|&xi| xi <= xm).clamp(1, n - 1);
        let (xa, xb) = (self.x[i - 1], self.x[i]);
        let (ka, kb) = (self.k[i - 1], self.k[i]);
        if xb <= xa {
            return ka;
        }
        let t = ((xm - xa) / (xb - xa)).clamp(0.0, 1.0);
        if t == 0.0 {
            ka
        } else if t == 1.0 {
            kb
        } else {
            ka + t * (kb - ka)
        }
    }
}

/// Hermite shape functions of a beam element of length `le` at `ξ ∈ [0, 1]`, for the dofs
/// `(w1, θ1, w2, θ2)`.
pub(crate) fn hermite(xi: f64, le: f64) -> [f64; 4] {
    let x2 = xi * xi;
    let x3 = x2 * xi;
    [
        1.0 - 3.0 * x2 + 2.0 * x3,
        le * (xi - 2.0 * x2 + x3),
        3.0 * x2 - 2.0 * x3,
        le * (x3 - x2),
    ]
}

/// Element stiffness matrix of an Euler–Bernoulli beam element, dofs `(w1, θ1, w2, θ2)`.
pub(crate) fn element_stiffness(ei: f64, le: f64) -> [[f64; 4]; 4] {
    let c = ei / (le * le * le);
    let l = le;
    let l2 = le * le;
    [
        [12.0 * c, 6.0 * l * c, -12.0 * c, 6.0 * l * c],
        [6.0 * l * c, 4.0 * l2 * c, -6.0 * l * c, 2.0 * l2 * c],
        [-12.0 * c, -6.0 * l * c, 12.0 * c, -6.0 * l * c],
        [6.0 * l * c, 2.0 * l2 * c, -6.0 * l * c, 4.0 * l2 * c],
    ]
}

/// Consistent mass matrix of a beam element, dofs `(w1, θ1, w2, θ2)`.
pub(crate) fn element_mass(m: f64, le: f64) -> [[f64; 4]; 4] {
    let c = m * le / 420.0;
    let l = le;
    let l2 = le * le;
    [
        [156.0 * c, 22.0 * l * c, 54.0 * c, -13.0 * l * c],
        [22.0 * l * c, 4.0 * l2 * c, 13.0 * l * c, -3.0 * l2 * c],
        [54.0 * c, 13.0 * l * c, 156.0 * c, -22.0 * l * c],
        [-13.0 * l * c, -3.0 * l2 * c, -22.0 * l * c, 4.0 * l2 * c],
    ]
}

/// An assembled and factorised FE model of the rail; solve it for as many load positions as
/// needed.
#[derive(Debug, Clone)]
pub struct RailFem {
    rail: RailSpec,
    opts: FemOptions,
    /// Element length, m.
    le: f64,
    /// Global dof → reduced (free) dof; `None` for an eliminated dof (rigid support).
    free: Vec<Option<usize>>,
    chol: Cholesky<f64, Dyn>,
}

impl RailFem {
    /// Validates, assembles and factorises the model.
    pub fn new(rail: &RailSpec, opts: &FemOptions) -> Result<Self, FemError> {
        rail.validate()?;
        opts.validate()?;
        let (free, kmat) = assemble(rail, opts, |le| element_stiffness(rail.ei, le), true);
        let chol = Cholesky::new(kmat).ok_or(FemError::NotPositiveDefinite("stiffness"))?;
        Ok(RailFem {
            rail: *rail,
            opts: *opts,
            le: rail.span / opts.elements_per_span as f64,
            free,
            chol,
        })
    }

    /// The rail modelled.
    pub fn rail(&self) -> &RailSpec {
        &self.rail
    }

    /// The options used.
    pub fn options(&self) -> &FemOptions {
        &self.opts
    }

    /// Element index (global) and local coordinate ξ of a load at `x` ∈ [0, L] in the middle span.
    fn locate(&self, x: f64) -> Result<(usize, f64), FemError> {
        let span = self.rail.span;
        if !(x.is_finite() && (0.0..=span).contains(&x)) {
            return Err(FemError::LoadOutsideSpan { x, span });
        }
        let ne = self.opts.elements_per_span;
        let s = (x / self.le).clamp(0.0, ne as f64);
        let mut e = (s.floor() as usize).min(ne - 1);
        let mut xi = s - e as f64;
        // Snap onto nodes so that a load on a rigid support gives exactly zero deflection.
        const SNAP: f64 = 1e-9;
        if xi < SNAP {
            xi = 0.0;
        } else if xi > 1.0 - SNAP {
            if e + 1 < ne {
                e += 1;
                xi = 0.0;
            } else {
                xi = 1.0;
            }
        }
        let mid = self.opts.spans / 2;
        Ok((mid * ne + e, xi))
    }

    /// Solves for a unit load at `x` in the middle span: returns the reduced displacement
    /// vector, the element, its shape function values at the load, and ξ.
    fn solve_unit(&self, x: f64) -> Result<(DVector<f64>, usize, [f64; 4], f64), FemError> {
        let (e, xi) = self.locate(x)?;
        let n = hermite(xi, self.le);
        let mut f = DVector::zeros(self.chol.l_dirty().nrows());
        for (j, nj) in n.iter().enumerate() {
            if let Some(r) = self.free[2 * e + j] {
                f[r] += nj;
            }
        }
        let u = self.chol.solve(&f);
        Ok((u, e, n, xi))
    }

    /// Deflection `w` \[m\] of global dof `d` from a reduced solution.
    fn dof(&self, u: &DVector<f64>, d: usize) -> f64 {
        self.free[d].map_or(0.0, |r| u[r])
    }

    /// Point compliance `w(x)/F` [m/N] under a load at `x` ∈ [0, L] (m from the left support of
    /// the middle span).
    pub fn compliance_at(&self, x: f64) -> Result<f64, FemError> {
        let (u, e, n, xi) = self.solve_unit(x)?;
        let nodal: f64 = (0..4).map(|j| n[j] * self.dof(&u, 2 * e + j)).sum();
        // Fixed–fixed element bubble under the point load: exact Euler–Bernoulli completion.
        let a = xi * self.le;
        let b = (1.0 - xi) * self.le;
        let bubble = a.powi(3) * b.powi(3) / (3.0 * self.rail.ei * self.le.powi(3));
        Ok(nodal + bubble)
    }

    /// Point stiffness `K(x) = F / w(x)` [N/m] at `x` ∈ [0, L]; `∞` at a rigid support.
    pub fn stiffness_at(&self, x: f64) -> Result<f64, FemError> {
        let c = self.compliance_at(x)?;
        Ok(if c > 0.0 { 1.0 / c } else { f64::INFINITY })
    }

    /// Deflection curve of the middle span under a unit load (1 N) at `load_x` ∈ [0, L]: node
    /// positions [m from the left support] and nodal deflections \[m\] (exact at the nodes for an
    /// Euler–Bernoulli beam). Multiply by the force for other loads (linear model).
    pub fn deflection_curve(&self, load_x: f64) -> Result<(Vec<f64>, Vec<f64>), FemError> {
        let (u, _, _, _) = self.solve_unit(load_x)?;
        let ne = self.opts.elements_per_span;
        let first = (self.opts.spans / 2) * ne;
        let xs = (0..=ne).map(|j| j as f64 * self.le).collect();
        let ws = (0..=ne).map(|j| self.dof(&u, 2 * (first + j))).collect();
        Ok((xs, ws))
    }
}

/// Assembles a global matrix from element matrices (`elem(le)`), adding the support springs when
/// `springs` is set, and eliminates the `w` dofs of rigid supports. Returns the dof map and the
/// reduced matrix.
fn assemble(
    rail: &RailSpec,
    opts: &FemOptions,
    elem: impl Fn(f64) -> [[f64; 4]; 4],
    springs: bool,
) -> (Vec<Option<usize>>, DMatrix<f64>) {
    let ne = opts.elements_per_span;
    let n_el = opts.spans * ne;
    let n_nodes = n_el + 1;
    let rigid = rail.k_support.is_infinite();
    let mut free = vec![None; 2 * n_nodes];
    let mut r = 0;
    for (d, slot) in free.iter_mut().enumerate() {
        let node = d / 2;
        let is_support = node % ne == 0;
        if rigid && is_support && d % 2 == 0 {
            continue;
        }
        *slot = Some(r);
        r += 1;
    }
    let le = rail.span / ne as f64;
    let ke = elem(le);
    let mut m = DMatrix::zeros(r, r);
    for e in 0..n_el {
        for a in 0..4 {
            let Some(ra) = free[2 * e + a] else { continue };
            for b in 0..4 {
                if let Some(rb) = free[2 * e + b] {
                    m[(ra, rb)] += ke[a][b];
                }
            }
        }
    }
    if springs && !rigid {
        for s in 0..=opts.spans {
            let ri = free[2 * s * ne].expect("support dof is free for elastic supports");
            m[(ri, ri)] += rail.k_support;
        }
    }
    (free, m)
}

/// Point stiffness profile of the middle span: `K(x)` sampled at `samples_per_span + 1` uniform
/// points over `[0, L]`, with its extremes, `K0` and `λ` (docs/model.md §2, paper
/// Eq. 12–13). The stiffness matrix is factorised once and solved once per sample.
pub fn stiffness_profile(rail: &RailSpec, opts: &FemOptions) -> Result<StiffnessProfile, FemError> {
    let fem = RailFem::new(rail, opts)?;
    let n = opts.samples_per_span;
    let mut x = Vec::with_capacity(n + 1);
    let mut k = Vec::with_capacity(n + 1);
    for i in 0..=n {
        let xi = if i == n {
            rail.span
        } else {
            i as f64 * rail.span / n as f64
        };
        x.push(xi);
        k.push(fem.stiffness_at(xi)?);
    }
    let k_max = k.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let k_min = k.iter().copied().fold(f64::INFINITY, f64::min);
    let (k0, lambda) = if k_max.is_infinite() {
        (f64::INFINITY, 1.0)
    } else {
        ((k_max + k_min) / 2.0, (k_max - k_min) / (k_max + k_min))
    };
    Ok(StiffnessProfile {
        x,
        k,
        k_max,
        k_min,
        k0,
        lambda,
        rail: *rail,
    })
}

/// Point stiffness `K(x)` [N/m] at one position `x` ∈ [0, L] of the middle span.
pub fn point_stiffness(rail: &RailSpec, opts: &FemOptions, x: f64) -> Result<f64, FemError> {
    RailFem::new(rail, opts)?.stiffness_at(x)
}

/// Deflection curve of the middle span under a unit load (1 N) at `load_x` ∈ [0, L] (m from its
/// left support): node positions \[m\] and nodal deflections \[m\]; see
/// [`RailFem::deflection_curve`]. For `spans = 1` this is the whole rail.
pub fn deflection_curve(
    rail: &RailSpec,
    opts: &FemOptions,
    load_x: f64,
) -> Result<(Vec<f64>, Vec<f64>), FemError> {
    RailFem::new(rail, opts)?.deflection_curve(load_x)
}

/// Lowest natural frequency \[Hz\] of the same FE model: consistent beam mass matrix from
/// `mass_per_m`, the bracket masses `m_support` lumped on the support nodes (elastic supports
/// only; a rigid support does not move). For rigid supports this is the simply supported span
/// mode `π/(2L²) √(EI/m)`; elastic brackets and bracket masses lower it. Requires
/// `mass_per_m > 0`.
pub fn first_span_frequency_hz(rail: &RailSpec, opts: &FemOptions) -> Result<f64, FemError> {
    rail.validate()?;
    opts.validate()?;
    if rail.mass_per_m <= 0.0 {
        return Err(FemError::InvalidSpec {
            field: "mass_per_m",
            value: rail.mass_per_m,
            reason: "must be positive for a natural frequency (kg/m)",
        });
    }
    let (free, kmat) = assemble(rail, opts, |le| element_stiffness(rail.ei, le), true);
    let (_, mut mmat) = assemble(rail, opts, |le| element_mass(rail.mass_per_m, le), false);
    if rail.k_support.is_finite() {
        let ne = opts.elements_per_span;
        for s in 0..=opts.spans {
            let ri = free[2 * s * ne].expect("support dof is free for elastic supports");
            mmat[(ri, ri)] += rail.m_support;
        }
    }
    let (w2, _) = generalized_eigen(&kmat, mmat)?;
    let w2 = w2[0];
    if w2.is_nan() || w2 <= 0.0 {
        return Err(FemError::NotPositiveDefinite("stiffness"));
    }
    Ok(w2.sqrt() / (2.0 * std::f64::consts::PI))
}

/// The generalized symmetric eigenproblem `K φ = ω² M φ` (`M` positive definite), reduced to
/// standard form with the Cholesky factor of `M = L Lᵀ`: `(L⁻¹ K L⁻ᵀ) ψ = ω² ψ`, `φ = L⁻ᵀ ψ`.
/// Returns the eigenvalues `ω²` [rad²/s²] in ascending order and the eigenvectors as the matching
/// columns, mass-normalised (`Φᵀ M Φ = I` up to rounding).
pub(crate) fn generalized_eigen(
    kmat: &DMatrix<f64>,
    mmat: DMatrix<f64>,
) -> Result<(Vec<f64>, DMatrix<f64>), FemError> {
    let (l, a) = standard_form(kmat, mmat)?;
    let eig = SymmetricEigen::new(a);
    let mut order: Vec<usize> = (0..eig.eigenvalues.len()).collect();
    order.sort_by(|&i, &j| eig.eigenvalues[i].total_cmp(&eig.eigenvalues[j]));
    let values = order.iter().map(|&i| eig.eigenvalues[i]).collect();
    let psi = eig.eigenvectors.select_columns(&order);
    let phi = l
        .transpose()
        .solve_upper_triangular(&psi)
        .ok_or(FemError::NotPositiveDefinite("mass"))?; // L⁻ᵀ Ψ
    Ok((values, phi))
}

/// The eigenvalues `ω²` [rad²/s²] of [`generalized_eigen`] alone, ascending (no eigenvectors:
/// several times cheaper).
pub(crate) fn generalized_eigenvalues(
    kmat: &DMatrix<f64>,
    mmat: DMatrix<f64>,
) -> Result<Vec<f64>, FemError> {
    let (_, a) = standard_form(kmat, mmat)?;
    let mut values: Vec<f64> = a.symmetric_eigenvalues().iter().copied().collect();
    values.sort_by(f64::total_cmp);
    Ok(values)
}

/// The Cholesky factor L of `M = L Lᵀ` and the symmetric `L⁻¹ K L⁻ᵀ`.
fn standard_form(
    kmat: &DMatrix<f64>,
    mmat: DMatrix<f64>,
) -> Result<(DMatrix<f64>, DMatrix<f64>), FemError> {
    let l = Cholesky::new(mmat)
        .ok_or(FemError::NotPositiveDefinite("mass"))?
        .unpack();
    let x = l
        .solve_lower_triangular(kmat)
        .ok_or(FemError::NotPositiveDefinite("mass"))?; // L⁻¹ K
    let a = l
        .solve_lower_triangular(&x.transpose())
        .ok_or(FemError::NotPositiveDefinite("mass"))?; // L⁻¹ K L⁻ᵀ
    Ok((l, (&a + a.transpose()) * 0.5))
}

/// A physically plausible aluminium conductor rail for a monorail, tuned to the default
/// collector's catenary values (Kmax ≈ 1.4e5 N/m, Kmin ≈ 1.0e5 N/m, λ ≈ 0.17).
///
/// * Section: an aluminium profile of about 2000 mm² (ρ = 2700 kg/m³: 5.4 kg/m) holding a
///   copper contact strip of about 120 mm² (8930 kg/m³: 1.1 kg/m), so `mass_per_m = 6.5` kg/m.
/// * Bending about the axis the lateral contact force bends it: if most of the area sits in two
///   flanges of ~400 mm² each at ±35 mm from the neutral axis, I ≈ 2 · 400 mm² · (35 mm)² ≈
///   1.0e-6 m⁴; with the web and the strip, `I = 1.05e-6` m⁴, at the lower end of the usual
///   1e-6..5e-6 m⁴ for conductor-rail profiles. E = 69 GPa (aluminium), so `ei = 72 450` N·m²
///   (the clamped strip's own bending stiffness is neglected).
/// * Bracket spacing `span = 3.0` m, bracket + insulator lateral stiffness `k_support =
///   1.125e5` N/m, bracket moving mass `m_support = 3.0` kg.
///
/// Measured with [`FemOptions::default`] (7 spans, 16 elements and 64 samples per span; see the
/// test `example_rail_numbers`): Kmax = 1.4032e5 N/m (at the supports), Kmin = 0.9998e5 N/m
/// (mid-span), K0 = 1.2015e5 N/m, λ = 0.1679.
pub fn example_rail() -> RailSpec {
    RailSpec {
        ei: 69.0e9 * 1.05e-6,
        mass_per_m: 6.5,
        span: 3.0,
        k_support: 1.125e5,
        m_support: 3.0,
    }
}
