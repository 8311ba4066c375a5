//! The rail as a dynamic structure (docs/model.md §6; paper Eq. 14): an Euler–Bernoulli beam on
//! mass–spring–damper brackets, reduced to its lowest modes.
//!
//! # Model
//!
//! The rail (EI, ρA = `mass_per_m`) runs over x ∈ [0, N·L], N = `spans`, discretised with
//! two-node Hermite (cubic) beam elements, `elements_per_span` per span of length h, dofs
//! `(w, θ)` per node; the element matrices are those of [`crate::model::rail_fem`] (stiffness and
//! consistent mass). `w(x, t)` \[m\] is the deflection in +z, the direction the collector pushes.
//!
//! - **Brackets** at x = j·L, j = 0 … N (both ends included: the end conditions are brackets like
//!   every other support) are a spring `k_support` and a damper `c_support` from the rail's `w`
//!   dof at that node to ground, and the bracket mass `m_support` lumped on the same `w` dof (the
//!   bracket moves with the rail at its clamp). `k_support = ∞` is a rigid bracket: its `w` dof
//!   is eliminated (then `m_support` and `c_support` do not act).
//! - **Joints** (busbar or expansion joints) are point masses `joint_mass` at x = k·`joint_spacing`,
//!   k = 0, 1, … (`joint_spacing = 0`: none). They are *distributed consistently*: a point mass m at
//!   local coordinate ξ of an element adds `m N(ξ)ᵀ N(ξ)` to its mass matrix (N the Hermite shape
//!   functions), the exact kinetic energy of the point under the element's interpolation. A joint
//!   on a node (within 1e-9 of the element length) is snapped onto it, where this is a lumped mass
//!   on the node's `w` dof; the mesh need not be aligned with the joints.
//! - **Damping** is Rayleigh, `C = α M + β K` of the assembled rail (beam, brackets and joints),
//!   plus the bracket dampers. The modal damping matrix `Φᵀ C Φ` is projected and only its diagonal
//!   kept, `2 ζ_j ω_j = φ_jᵀ C φ_j`. The Rayleigh part is diagonal exactly; the bracket dampers are
//!   not proportional and couple modes: [`DynamicRail::damping_coupling`] reports the largest
//!   dropped off-diagonal term relative to the diagonal, `max_{j≠k} |c_jk| / √(c_jj c_kk)` (0 for
//!   `c_support = 0`).
//!
//! # Modal reduction
//!
//! `K φ = ω² M φ`, with the bracket and joint masses inside M, is solved for its lowest `modes`
//! modes alone on the banded FE matrices (`band_eigen`: Sturm-count bisection, then inverse
//! iteration, each pair checked), with the dense solve (Cholesky of M, symmetric eigen of
//! `L⁻¹ K L⁻ᵀ`) as the fallback where the band solver declines. Each kept mode is re-normalised to
//! `φᵀ M φ = 1` and its ω² taken as the Rayleigh quotient `φᵀ K φ` (more accurate for the low modes
//! than an eigenvalue, whose absolute error scales with the largest eigenvalue). The rail's
//! deflection is `w(x, t) = Σ_j φ_j(x) q_j(t)`, φ_j(x) evaluated through the shape functions of the
//! element holding x ([`DynamicRail::deflection_weights`]). φ_j are in m/√kg, q_j in √kg·m.
//!
//! A point force inside an element also bends the element between its nodes, which the nodal
//! interpolation misses; the exact Euler–Bernoulli completion is the clamped–clamped "bubble"
//! compliance `b(ξ) = ξ³ (1−ξ)³ h³ / (3 EI)` [m/N] at the load ([`DynamicRail::bubble_compliance`],
//! as in `rail_fem`). The coupled step puts it in series with the contact spring (a massless static
//! correction), so that the all-modes static compliance equals the FE rail's for any mesh.
//!
//! # Gravity and the static state
//!
//! `gravity` g is the acceleration towards the collector, i.e. in −z. The static state is the rail
//! sagging under ρA g and `joint_mass` g with every bracket held at the design height (w = 0): the
//! brackets' springs are unstrained there, their preload carries the rail's and their own weight
//! (`m_support` g acts on a held dof and does not bend the rail). It is solved on the beam with the
//! bracket `w` dofs constrained to 0, independent of `k_support`. [`DynamicRail::static_sag`]
//! interpolates the exact nodal values and adds the element bubbles of the uniform load
//! (`q ξ²(1−ξ)² h⁴ / (24 EI)`) and of the joint point loads, so it is exact for the Euler–Bernoulli
//! beam on any mesh. Dynamics are deviations from this state: `w_total = w_g(x) + Σ φ_j q_j`.
//!
//! Units: SI throughout (m, N, kg, s, rad).

mod assembly;

use assembly::{gauss_mean, Mesh};
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// The physical description of a dynamic rail and its discretisation. SI units.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DynamicRailSpec {
    /// Number of spans N ≥ 1; the rail runs over x ∈ [0, N·L] with brackets at x = j·L, j = 0 … N.
    pub spans: usize,
    /// Bracket spacing L, m; positive and finite.
    pub span: f64,
    /// Bending stiffness EI in the contact direction, N·m²; positive and finite.
    pub ei: f64,
    /// Mass per metre ρA of rail and contact strip, kg/m; positive and finite.
    pub mass_per_m: f64,
    /// Bracket stiffness to ground, N/m; positive, `f64::INFINITY` for rigid brackets.
    pub k_support: f64,
    /// Bracket mass lumped on the rail's `w` dof at the bracket, kg; finite, ≥ 0.
    pub m_support: f64,
    /// Bracket viscous damper to ground, N·s/m; finite, ≥ 0.
    pub c_support: f64,
    /// Point mass of one joint, kg; finite, ≥ 0.
    pub joint_mass: f64,
    /// Joint spacing, m: joints at x = k·`joint_spacing`, k = 0, 1, …; 0 for none; finite, ≥ 0.
    pub joint_spacing: f64,
    /// Rayleigh mass-proportional coefficient α of C = αM + βK, 1/s; finite, ≥ 0.
    pub rayleigh_alpha: f64,
    /// Rayleigh stiffness-proportional coefficient β of C = αM + βK, s; finite, ≥ 0.
    pub rayleigh_beta: f64,
    /// Gravitational acceleration towards the collector (−z), m/s²: 9.81 for an overhead
    /// conductor rail, 0 for a monorail's side rail; finite, ≥ 0.
    pub gravity: f64,
    /// Hermite beam elements per span, ≥ 1 (at most [`MAX_ELEMENTS`] in all).
    pub elements_per_span: usize,
    /// Number of retained modes, 1 … the FE model's free dofs.
    pub modes: usize,
}

/// The largest number of elements of one rail (the dense fallback eigenproblem, and the bracket
/// heights' static factor, are O(dofs³)).
pub const MAX_ELEMENTS: usize = 1200;

/// Errors of the dynamic rail. Each message names the offending field.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DynamicRailError {
    /// A [`DynamicRailSpec`] field is out of range.
    #[error("invalid dynamic rail parameter `{field}` = {value}: {reason}")]
    InvalidSpec {
        /// Field name, e.g. `"modes"`.
        field: &'static str,
        /// The rejected value (integers converted to f64).
        value: f64,
        /// What was expected.
        reason: String,
    },
    /// A position or window outside the rail [0, N·L].
    #[error("`{field}` = {value} m is outside the rail [0, {length}] m")]
    OutsideRail {
        /// What the position is, e.g. `"window start"`.
        field: &'static str,
        /// The rejected position, m.
        value: f64,
        /// The rail length N·L, m.
        length: f64,
    },
    /// A matrix that should be positive definite is not (should not happen for a valid spec).
    #[error("the {0} matrix of the dynamic rail is not positive definite")]
    NotPositiveDefinite(&'static str),
}

fn bad(field: &'static str, value: f64, reason: impl Into<String>) -> DynamicRailError {
    DynamicRailError::InvalidSpec {
        field,
        value,
        reason: reason.into(),
    }
}

/// The `[catenary]` key of each [`DynamicRailSpec`] field.
pub fn key_of(field: &str) -> String {
    format!("catenary.{field}")
}

impl DynamicRailSpec {
    /// The dynamic rail `c` describes (`catenary.model = "dynamic"`), or the first key it
    /// lacks: `ei`, `mass_per_m`, `k_support`, `spans`, `contact_stiffness` (checked here though
    /// not a field: the coupled model needs it) and `modes` have no default here (building the
    /// model puts [`crate::model::resolution::default_modes`] in place of a missing count).
    pub fn of(c: &crate::params::CatenaryParams) -> Result<Self, &'static str> {
        let ei = c.ei.ok_or("catenary.ei")?;
        let mass_per_m = c.mass_per_m.ok_or("catenary.mass_per_m")?;
        let k_support = c.k_support.ok_or("catenary.k_support")?;
        let spans = c.spans.ok_or("catenary.spans")?;
        c.contact_stiffness.ok_or("catenary.contact_stiffness")?;
        let modes = c.modes.ok_or("catenary.modes")?;
        Ok(DynamicRailSpec {
            spans: spans as usize,
            span: c.span,
            ei,
            mass_per_m,
            k_support,
            m_support: c.m_support.unwrap_or(0.0),
            c_support: c.c_support,
            joint_mass: c.joint_mass,
            joint_spacing: c.joint_spacing,
            rayleigh_alpha: c.rayleigh_alpha,
            rayleigh_beta: c.rayleigh_beta,
            gravity: c.gravity,
            elements_per_span: c.elements_per_span as usize,
            modes: modes as usize,
        })
    }

    /// Number of free dofs of the FE model: 2 per node, less the rigid brackets' `w` dofs.
    pub fn free_dofs(&self) -> usize {
        let nodes = self.spans * self.elements_per_span + 1;
        let rigid = if self.k_support.is_infinite() {
            self.spans + 1
        } else {
            0
        };
        2 * nodes - rigid
    }

    /// Checks every field (see the field docs for the ranges).
    pub fn validate(&self) -> Result<(), DynamicRailError> {
        let positive = |field, v: f64, unit: &str| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(bad(
                    field,
                    v,
                    format!("must be positive and finite ({unit})"),
                ))
            }
        };
        let non_negative = |field, v: f64, unit: &str| {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                Err(bad(field, v, format!("must be finite and >= 0 ({unit})")))
            }
        };
        if self.spans == 0 {
            return Err(bad("spans", 0.0, "must be at least 1"));
        }
        positive("span", self.span, "m")?;
        positive("ei", self.ei, "N·m²")?;
        positive("mass_per_m", self.mass_per_m, "kg/m")?;
        if self.k_support.is_nan() || self.k_support <= 0.0 {
            return Err(bad(
                "k_support",
                self.k_support,
                "must be positive (N/m; inf = rigid)",
            ));
        }
        non_negative("m_support", self.m_support, "kg")?;
        non_negative("c_support", self.c_support, "N·s/m")?;
        non_negative("joint_mass", self.joint_mass, "kg")?;
        non_negative("joint_spacing", self.joint_spacing, "m; 0 = no joints")?;
        non_negative("rayleigh_alpha", self.rayleigh_alpha, "1/s")?;
        non_negative("rayleigh_beta", self.rayleigh_beta, "s")?;
        non_negative("gravity", self.gravity, "m/s²")?;
        let ne = self.elements_per_span;
        if ne == 0 || self.spans.saturating_mul(ne) > MAX_ELEMENTS {
            return Err(bad(
                "elements_per_span",
                ne as f64,
                format!(
                    "must be at least 1, with spans × elements_per_span <= {MAX_ELEMENTS} \
                     (here {} spans)",
                    self.spans
                ),
            ));
        }
        let dofs = self.free_dofs();
        if self.modes == 0 || self.modes > dofs {
            return Err(bad(
                "modes",
                self.modes as f64,
                format!("must be between 1 and the FE model's {dofs} free dofs"),
            ));
        }
        Ok(())
    }

    /// The rail length N·L, m.
    pub fn length(&self) -> f64 {
        self.spans as f64 * self.span
    }

    /// The bits of every field: equal keys, equal rails (the key of [`super::rails::RailBank`]).
    pub fn key(&self) -> [u64; 14] {
        [
            self.spans as u64,
            self.span.to_bits(),
            self.ei.to_bits(),
            self.mass_per_m.to_bits(),
            self.k_support.to_bits(),
            self.m_support.to_bits(),
            self.c_support.to_bits(),
            self.joint_mass.to_bits(),
            self.joint_spacing.to_bits(),
            self.rayleigh_alpha.to_bits(),
            self.rayleigh_beta.to_bits(),
            self.gravity.to_bits(),
            self.elements_per_span as u64,
            self.modes as u64,
        ]
    }
}

/// (mean sag \[m\], mean compliance [m/N]) by the window's (x0, x1) bits.
type WindowMeans = std::collections::HashMap<(u64, u64), (f64, f64)>;

/// A bracket: j, the one at x = j L ([`DynamicRail::nearest_bracket`], whose mode values
/// [`DynamicRail::bracket_modes`] gives).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BracketRef {
    pub index: usize,
}

/// Where bracket j's w dof sits in the mode table: element and entry (0: w1, 2: w2) of each
/// mode's four; bracket j is node j e_s, the last node being its element's second.
fn bracket_dof(mesh: &Mesh, j: usize) -> (usize, usize) {
    let node = j * mesh.ne;
    if node < mesh.n_el {
        (node, 0)
    } else {
        (mesh.n_el - 1, 2)
    }
}

/// A dynamic rail reduced to its lowest modes, with its static sag. Build it once per distinct
/// rail ([`super::rails::RailBank::dynamic`]) and share it between instances.
#[derive(Debug, Clone)]
pub struct DynamicRail {
    spec: DynamicRailSpec,
    mesh: Mesh,
    /// ω_j, rad/s, ascending.
    omegas: Vec<f64>,
    /// ζ_j = φ_jᵀ C φ_j / (2 ω_j), dimensionless.
    zetas: Vec<f64>,
    /// max_{j≠k} |c_jk| / √(c_jj c_kk) of the dropped modal damping coupling.
    coupling: f64,
    /// `[element][mode][4]`: the mode's dof values (w1, θ1, w2, θ2) on each element.
    table: Vec<f64>,
    /// `[element][dof][mode]`: the same values with each dof's modes contiguous, as the CPU's
    /// vectorised modal sums read them ([`DynamicRail::element_dofs`]).
    dof_table: Vec<f64>,
    /// `[bracket][mode]`: each mode's w at each bracket node (a copy of the table's entries, laid
    /// out so that the corrector reads it at unit stride).
    bracket_table: Vec<f64>,
    /// Static sag per node (w, θ), m and rad.
    sag: Vec<f64>,
    /// [`DynamicRail::window_means`] already computed, by the window's bits.
    means: Arc<std::sync::Mutex<WindowMeans>>,
    /// The static stiffness the bracket heights act through, factored when first needed.
    bracket_factor: Arc<std::sync::OnceLock<nalgebra::Cholesky<f64, nalgebra::Dyn>>>,
}

impl DynamicRail {
    /// Validates the spec, assembles the FE model, reduces it to `spec.modes` modes and solves the
    /// static sag.
    pub fn new(spec: &DynamicRailSpec) -> Result<Self, DynamicRailError> {
        spec.validate()?;
        let mesh = Mesh::new(spec);
        let modal = assembly::reduce(spec, &mesh)?;
        let sag = assembly::static_sag(spec, &mesh)?;
        let modes = modal.omegas.len();
        let bracket_table = (0..=spec.spans)
            .flat_map(|j| {
                let (element, dof) = bracket_dof(&mesh, j);
                let block = &modal.table[element * 4 * modes..(element + 1) * 4 * modes];
                block[dof..]
                    .iter()
                    .step_by(4)
                    .copied()
                    .collect::<Vec<f64>>()
            })
            .collect();
        let dof_table = modal
            .table
            .chunks_exact(4 * modes)
            .flat_map(|block| (0..4).flat_map(move |a| block[a..].iter().step_by(4).copied()))
            .collect();
        Ok(DynamicRail {
            spec: *spec,
            mesh,
            omegas: modal.omegas,
            zetas: modal.zetas,
            coupling: modal.coupling,
            table: modal.table,
            dof_table,
            bracket_table,
            sag,
            means: Default::default(),
            bracket_factor: Default::default(),
        })
    }

    /// The spec it was built from.
    pub fn spec(&self) -> &DynamicRailSpec {
        &self.spec
    }

    /// The rail length N·L, m.
    pub fn length(&self) -> f64 {
        self.mesh.length
    }

    /// Number of elements.
    pub fn elements(&self) -> usize {
        self.mesh.n_el
    }

    /// Element length h, m.
    pub fn element_length(&self) -> f64 {
        self.mesh.h
    }

    /// Number of retained modes.
    pub fn modes(&self) -> usize {
        self.omegas.len()
    }

    /// Natural circular frequencies ω_j [rad/s] of the retained modes, ascending.
    pub fn omegas(&self) -> &[f64] {
        &self.omegas
    }

    /// Modal damping ratios ζ_j (dimensionless) of the retained modes: `φ_jᵀ C φ_j / (2 ω_j)`,
    /// i.e. `α/(2ω_j) + β ω_j/2` plus the bracket dampers' diagonal share.
    pub fn damping_ratios(&self) -> &[f64] {
        &self.zetas
    }

    /// The dropped off-diagonal modal damping, `max_{j≠k} |c_jk| / √(c_jj c_kk)` over the retained
    /// modes (dimensionless, ≤ 1 since C is positive semi-definite); 0 for proportional damping.
    pub fn damping_coupling(&self) -> f64 {
        self.coupling
    }

    /// The mode table, laid out `[element][mode][4]`: entry `(e · modes + j) · 4 + a` is mode j's
    /// value of dof a ∈ (w1 [m/√kg], θ1 [rad/√kg], w2, θ2) on element e (0 for an eliminated
    /// dof). One element's block of `modes × 4` values is contiguous.
    pub fn mode_table(&self) -> &[f64] {
        &self.table
    }

    /// Element e's block of the mode table: `modes × 4` values.
    #[inline]
    pub fn element_modes(&self, e: usize) -> &[f64] {
        let m4 = 4 * self.omegas.len();
        &self.table[e * m4..(e + 1) * m4]
    }

    /// Element e's four dofs' values for every mode, `[w1, θ1, w2, θ2]`, each `modes` long: the
    /// block of [`DynamicRail::element_modes`] transposed, so that one dof's modes are contiguous.
    #[inline]
    pub fn element_dofs(&self, e: usize) -> [&[f64]; 4] {
        let m = self.omegas.len();
        let block = &self.dof_table[4 * m * e..4 * m * (e + 1)];
        let (w1, rest) = block.split_at(m);
        let (t1, rest) = rest.split_at(m);
        let (w2, t2) = rest.split_at(m);
        [w1, t1, w2, t2]
    }

    /// Element index and local coordinate ξ ∈ [0, 1] of position x \[m\]; x is clamped to the rail
    /// [0, N·L] (callers keep the collector on the rail).
    #[inline]
    pub fn shape_at(&self, x: f64) -> (usize, f64) {
        self.mesh.locate(x)
    }

    /// Hermite shape functions of the mesh's elements at ξ, for the dofs (w1, θ1, w2, θ2)
    /// (dimensionless, m, dimensionless, m).
    #[inline]
    pub fn shape_functions(&self, xi: f64) -> [f64; 4] {
        crate::model::rail_fem::hermite(xi, self.mesh.h)
    }

    /// φ_j(x) [m/√kg] for every retained mode j, through the shape functions of the element
    /// holding x. `out.len()` must equal [`DynamicRail::modes`].
    pub fn deflection_weights(&self, x: f64, out: &mut [f64]) {
        assert_eq!(out.len(), self.modes(), "one weight per mode");
        let (e, xi) = self.shape_at(x);
        let n = self.shape_functions(xi);
        for (o, b) in out.iter_mut().zip(self.element_modes(e).chunks_exact(4)) {
            *o = n[0] * b[0] + n[1] * b[1] + n[2] * b[2] + n[3] * b[3];
        }
    }

    /// The bracket nearest x: bracket j = round(s / e_s) (ties to even), at node j e_s, with
    /// s = x / h clamped to the rail as [`DynamicRail::shape_at`] clamps it and e_s the elements
    /// per span (the GPU twin rounds the same way).
    #[inline]
    pub fn nearest_bracket(&self, x: f64) -> BracketRef {
        let ne = self.mesh.ne as f64;
        let s = (x * self.mesh.inv_h).clamp(0.0, self.mesh.n_el as f64);
        BracketRef {
            index: (s / ne).round_ties_even() as usize,
        }
    }

    /// Every retained mode's value φ_j(x_b) at bracket `b` [m/√kg]: its w dof in the mode table.
    #[inline]
    pub fn bracket_modes(&self, b: BracketRef) -> &[f64] {
        let m = self.omegas.len();
        &self.bracket_table[b.index * m..(b.index + 1) * m]
    }

    /// The element's clamped–clamped point compliance at x, `ξ³(1−ξ)³ h³ / (3 EI)` [m/N]: the
    /// deflection under a unit force between the nodes that the nodal interpolation misses.
    #[inline]
    pub fn bubble_compliance(&self, x: f64) -> f64 {
        let (_, xi) = self.shape_at(x);
        self.bubble_at(xi)
    }

    /// [`DynamicRail::bubble_compliance`] at local coordinate ξ.
    #[inline]
    pub(crate) fn bubble_at(&self, xi: f64) -> f64 {
        let s = xi * (1.0 - xi);
        s * s * s * self.mesh.bubble_scale
    }

    /// The static compliance of the reduced model at x, `Σ_j φ_j(x)² / ω_j² + b(x)` [m/N]: the
    /// deflection at x under a unit static force at x. With all modes it is the FE rail's.
    pub fn modal_static_compliance(&self, x: f64) -> f64 {
        let mut phi = vec![0.0; self.modes()];
        self.deflection_weights(x, &mut phi);
        self.static_compliance_of(&phi) + self.bubble_compliance(x)
    }

    fn static_compliance_of(&self, phi: &[f64]) -> f64 {
        phi.iter()
            .zip(&self.omegas)
            .map(|(p, w)| p * p / (w * w))
            .sum()
    }

    /// The static sag w_g(x) \[m\] of the rail under its weight (≤ 0 for gravity > 0: towards the
    /// collector), brackets at the design height; exact for the Euler–Bernoulli beam.
    pub fn static_sag(&self, x: f64) -> f64 {
        let (e, xi) = self.shape_at(x);
        self.static_sag_local(e, xi)
    }

    /// [`DynamicRail::static_sag`] on element e at ξ.
    #[inline]
    pub(crate) fn static_sag_local(&self, e: usize, xi: f64) -> f64 {
        self.static_sag_with(e, xi, &self.shape_functions(xi))
    }

    /// [`DynamicRail::static_sag_local`] with the shape functions `n` at ξ already evaluated.
    #[inline]
    pub(crate) fn static_sag_with(&self, e: usize, xi: f64, n: &[f64; 4]) -> f64 {
        let d = &self.sag[2 * e..2 * e + 4];
        let nodal = n[0] * d[0] + n[1] * d[1] + n[2] * d[2] + n[3] * d[3];
        let s = xi * (1.0 - xi);
        nodal + s * s * self.mesh.sag_bubble + self.mesh.joint_bubbles(e, xi)
    }

    /// The rail's static displacement, as nodal (w \[m\], θ \[rad\]) values node-major like the
    /// sag, when bracket j (at x = j L, j = 0 … N) is installed `heights[j]` m above its design
    /// position (+ away from the collector): an elastic bracket pulls the rail through its
    /// spring, a rigid one holds it there. Linear in the heights; the first call factors the
    /// static stiffness, which later calls (other seeds on this rail) reuse.
    ///
    /// # Panics
    ///
    /// If `heights` does not hold one height per bracket (N + 1).
    pub fn bracket_shape(&self, heights: &[f64]) -> Result<Vec<f64>, DynamicRailError> {
        assert_eq!(heights.len(), self.spec.spans + 1, "one height per bracket");
        let factor = match self.bracket_factor.get() {
            Some(f) => f,
            None => {
                let f = assembly::bracket_factor(&self.spec, &self.mesh)?;
                self.bracket_factor.get_or_init(|| f)
            }
        };
        Ok(assembly::bracket_shape(
            &self.spec, &self.mesh, factor, heights,
        ))
    }

    /// The Hermite interpolation on element e at ξ of nodal values (w, θ) laid out like the sag
    /// (a [`DynamicRail::bracket_shape`]), m.
    #[inline]
    pub fn nodal_local(&self, nodal: &[f64], e: usize, xi: f64) -> f64 {
        self.nodal_with(nodal, e, &self.shape_functions(xi))
    }

    /// [`DynamicRail::nodal_local`] with the shape functions `n` at ξ already evaluated.
    #[inline]
    pub fn nodal_with(&self, nodal: &[f64], e: usize, n: &[f64; 4]) -> f64 {
        let d = &nodal[2 * e..2 * e + 4];
        n[0] * d[0] + n[1] * d[1] + n[2] * d[2] + n[3] * d[3]
    }

    fn check_window(&self, x0: f64, x1: f64) -> Result<(), DynamicRailError> {
        let length = self.length();
        let outside = |field, value| DynamicRailError::OutsideRail {
            field,
            value,
            length,
        };
        if !(x0.is_finite() && (0.0..length).contains(&x0)) {
            return Err(outside("window start", x0));
        }
        if !(x1.is_finite() && x1 > x0 && x1 <= length) {
            return Err(outside("window end", x1));
        }
        Ok(())
    }

    /// ([`DynamicRail::mean_static_sag`], [`DynamicRail::mean_static_compliance`]) over
    /// [x0, x1], computed once per window and rail: every instance on a shared rail with the
    /// same window asks for them (O(elements × modes) each).
    pub fn window_means(&self, x0: f64, x1: f64) -> Result<(f64, f64), DynamicRailError> {
        let key = (x0.to_bits(), x1.to_bits());
        if let Some(m) = self.means.lock().expect("means lock").get(&key) {
            return Ok(*m);
        }
        let m = (
            self.mean_static_sag(x0, x1)?,
            self.mean_static_compliance(x0, x1)?,
        );
        self.means.lock().expect("means lock").insert(key, m);
        Ok(m)
    }

    /// Mean static sag over [x0, x1] \[m\] (exact Gauss quadrature of the piecewise polynomial).
    pub fn mean_static_sag(&self, x0: f64, x1: f64) -> Result<f64, DynamicRailError> {
        self.check_window(x0, x1)?;
        Ok(gauss_mean(&self.mesh, x0, x1, |x| self.static_sag(x)))
    }

    /// Mean of [`DynamicRail::modal_static_compliance`] over [x0, x1] [m/N] (exact Gauss
    /// quadrature).
    pub fn mean_static_compliance(&self, x0: f64, x1: f64) -> Result<f64, DynamicRailError> {
        self.check_window(x0, x1)?;
        let mut phi = vec![0.0; self.modes()];
        Ok(gauss_mean(&self.mesh, x0, x1, |x| {
            self.deflection_weights(x, &mut phi);
            self.static_compliance_of(&phi) + self.bubble_compliance(x)
        }))
    }
}

/// The rail's geometry as an engine evaluates it at the collector, flattened for a kernel
/// (`shaders/coupled.wgsl` reads these as they are): the mesh's scalars, the static sag's nodal
/// values and the joints inside elements. Units as in [`DynamicRail`].
#[derive(Debug, Clone, Copy)]
pub struct RailTables<'a> {
    /// Number of elements, and elements per span (a bracket at every `elements_per_span`-th
    /// node).
    pub elements: usize,
    pub elements_per_span: usize,
    /// Element length h, m, and 1/h, 1/m.
    pub h: f64,
    pub inv_h: f64,
    /// h³ / (3 EI), m/N: the point bubble is `ξ³(1−ξ)³` times this.
    pub bubble_scale: f64,
    /// The uniform-load sag bubble is `ξ²(1−ξ)²` times this, m.
    pub sag_bubble: f64,
    /// Scale of a joint's point-load sag bubble, m.
    pub joint_sag_scale: f64,
    /// Static sag per node (w \[m\], θ \[rad\]), node-major.
    pub sag: &'a [f64],
    /// The joints strictly inside element e are `joints[joint_start[e]..joint_start[e + 1]]`.
    pub joint_start: &'a [usize],
    /// Their local coordinates ξ ∈ (0, 1).
    pub joints: &'a [f64],
}

impl DynamicRail {
    /// The flattened geometry a kernel needs ([`RailTables`]).
    pub fn tables(&self) -> RailTables<'_> {
        RailTables {
            elements: self.mesh.n_el,
            elements_per_span: self.mesh.ne,
            h: self.mesh.h,
            inv_h: self.mesh.inv_h,
            bubble_scale: self.mesh.bubble_scale,
            sag_bubble: self.mesh.sag_bubble,
            joint_sag_scale: self.mesh.joint_sag_scale,
            sag: &self.sag,
            joint_start: &self.mesh.inside_start,
            joints: &self.mesh.inside,
        }
    }
}

/// How many modes of `spec`'s rail (its mode count aside) lie at or below `hz`: the count of
/// eigenvalues below (2π hz)² of the unreduced pencil, from a Sturm count (no eigensolve).
/// [`super::rails::RailBank::modes_at_or_below_hz`] keeps it per rail and frequency; the
/// default mode count ([`crate::model::resolution::default_modes`]) and `converge`'s finer mesh
/// read it there.
pub fn modes_at_or_below_hz(spec: &DynamicRailSpec, hz: f64) -> Result<usize, DynamicRailError> {
    let unreduced = DynamicRailSpec { modes: 1, ..*spec };
    unreduced.validate()?;
    assembly::modes_at_or_below(&unreduced, &Mesh::new(&unreduced), hz)
}
