//! The multi-mass (chain) collector (docs/model.md §6): the 2- and 3-mass models of EN 50318 and
//! of the rigid-catenary literature.
//!
//! Masses m_1 (head) … m_n (n ≤ [`MAX_MASSES`]); a spring and damper (k_i, c_i) joins m_i to
//! m_{i+1} for i < n, and (k_n, c_n) joins m_n to the vehicle (the bogie, the collector's base).
//! Coordinates z_i are positive towards the rail and measured from the unloaded rail surface, as
//! z_H in docs/model.md §1. The uplift F_s acts on m_n: the reference length of k_n is set so
//! that the static contact force against a rail of mean stiffness K0 is F_s. Every spring i < n
//! then carries F_s in compression, so the static equilibrium is
//!
//! ```text
//! z_1,s = F_s / K0,    z_{i+1},s = z_i,s + F_s / k_i   (i = 1 … n − 1)
//! ```
//!
//! and, in the deviations u_i = z_i − z_i,s (the static parts cancel exactly),
//!
//! ```text
//! m_1 ü_1 = k_1 (u_2 − u_1) + c_1 (u̇_2 − u̇_1) + (F_s − F_c)            − m_1 ζ
//! m_i ü_i = k_i (u_{i+1} − u_i) + c_i (u̇_{i+1} − u̇_i)
//!         − k_{i−1} (u_i − u_{i−1}) − c_{i−1} (u̇_i − u̇_{i−1})          − χ m_i ζ
//! ```
//!
//! with u_{n+1} ≡ 0 (the base), χ = 0 in paper mode (the bogie's inertial load on the head only,
//! Eq. 1) and 1 with full base excitation. With n = 2, (m, k, c) = ([M_H, M_F], [K_H, K_F],
//! [C_H, C_F]) this is the 2-DOF model of docs/model.md §4 without dry friction (B_F = 0).
//!
//! Everything here is f64 and host-side: validation, the matrices, the modes. The time step is
//! [`crate::integrate::chain`].

use nalgebra::{DMatrix, SymmetricEigen};

/// The longest chain: the state of the step is a fixed-size array of this length.
pub const MAX_MASSES: usize = 4;

/// A chain collector as a user describes it, head first. SI units.
#[derive(Debug, Clone, PartialEq)]
pub struct ChainSpec {
    /// m_1 (head) … m_n, kg. Positive, finite; 1 ≤ n ≤ [`MAX_MASSES`].
    pub masses: Vec<f64>,
    /// k_1 … k_n, N/m: k_i joins m_i to m_{i+1}, k_n joins m_n to the vehicle. Positive, finite.
    pub stiffnesses: Vec<f64>,
    /// c_1 … c_n, N·s/m, paired with the stiffnesses. Non-negative, finite.
    pub dampings: Vec<f64>,
    /// F_s, N: the contact force in static equilibrium (the uplift on m_n). Positive, finite.
    pub static_force: f64,
}

/// A chain that the model rejects, naming the parameter key at fault.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ChainError {
    #[error("key `{key}` = {value}: {reason}")]
    Invalid {
        /// The dotted key, e.g. `pantograph.masses`.
        key: &'static str,
        /// The value as given.
        value: String,
        reason: String,
    },
}

/// The parameter keys of a chain, as `pantograph.*` keys.
pub const KEY_MASSES: &str = "pantograph.masses";
pub const KEY_STIFFNESSES: &str = "pantograph.stiffnesses";
pub const KEY_DAMPINGS: &str = "pantograph.dampings";
pub const KEY_STATIC_FORCE: &str = "pantograph.static_force";

impl ChainSpec {
    /// The 2-mass chain equal to the 2-DOF collector without friction: masses [M_H, M_F],
    /// stiffnesses [K_H, K_F], dampings [C_H, C_F] (docs/model.md §4).
    pub fn two_mass(p: &crate::params::PantographParams) -> Self {
        ChainSpec {
            masses: vec![p.m_head, p.m_frame],
            stiffnesses: vec![p.k_head, p.k_frame],
            dampings: vec![p.c_head, p.c_frame],
            static_force: p.static_force,
        }
    }

    /// The chain `p` describes: its `masses`, `stiffnesses` and `dampings` with
    /// `pantograph.model = "chain"`, the 2-mass chain of [`ChainSpec::two_mass`] otherwise.
    pub fn of(p: &crate::params::PantographParams) -> Self {
        match p.model {
            crate::params::CollectorModel::TwoMass => Self::two_mass(p),
            crate::params::CollectorModel::Chain => ChainSpec {
                masses: p.masses.clone(),
                stiffnesses: p.stiffnesses.clone(),
                dampings: p.dampings.clone(),
                static_force: p.static_force,
            },
        }
    }

    /// The static position of mass i above the head's, z_i,s − z_1,s = F_s Σ_{l<i} 1/k_l, m.
    pub fn static_offset(&self, i: usize) -> f64 {
        self.stiffnesses[..i]
            .iter()
            .map(|k| self.static_force / k)
            .sum()
    }

    /// n, the number of masses (valid after [`ChainSpec::validate`]).
    pub fn len(&self) -> usize {
        self.masses.len()
    }

    /// Whether the chain has no mass (never true of a valid chain).
    pub fn is_empty(&self) -> bool {
        self.masses.is_empty()
    }

    /// Checks the arrays (equal lengths 1..=[`MAX_MASSES`]; masses and stiffnesses positive,
    /// dampings non-negative, all finite) and F_s (positive, finite).
    pub fn validate(&self) -> Result<(), ChainError> {
        let n = self.masses.len();
        if n == 0 {
            return Err(invalid(
                KEY_MASSES,
                list(&self.masses),
                format!(
                    "pantograph.model = \"chain\" needs its masses: set {KEY_MASSES}, \
                     {KEY_STIFFNESSES} and {KEY_DAMPINGS} (1 to {MAX_MASSES} of each, head \
                     first; docs/collector-and-rail.md)"
                ),
            ));
        }
        if n > MAX_MASSES {
            return Err(invalid(
                KEY_MASSES,
                list(&self.masses),
                format!("a chain has 1 to {MAX_MASSES} masses (head first), not {n}"),
            ));
        }
        for (key, values) in [
            (KEY_STIFFNESSES, &self.stiffnesses),
            (KEY_DAMPINGS, &self.dampings),
        ] {
            if values.len() != n {
                return Err(invalid(
                    key,
                    list(values),
                    format!(
                        "has {} entries but {KEY_MASSES} has {n}: one spring and damper per \
                         mass, the last to the vehicle",
                        values.len()
                    ),
                ));
            }
        }
        let checks: [(&'static str, &Vec<f64>, bool, &str); 3] = [
            (KEY_MASSES, &self.masses, false, "kg"),
            (KEY_STIFFNESSES, &self.stiffnesses, false, "N/m"),
            (KEY_DAMPINGS, &self.dampings, true, "N·s/m"),
        ];
        for (key, values, zero_ok, unit) in checks {
            if let Some((i, v)) = values
                .iter()
                .enumerate()
                .find(|(_, v)| !(v.is_finite() && (**v > 0.0 || (zero_ok && **v == 0.0))))
            {
                let want = if zero_ok { "non-negative" } else { "positive" };
                return Err(invalid(
                    key,
                    list(values),
                    format!(
                        "entry {} is {v} {unit}: each must be {want} and finite",
                        i + 1
                    ),
                ));
            }
        }
        if !(self.static_force.is_finite() && self.static_force > 0.0) {
            return Err(invalid(
                KEY_STATIC_FORCE,
                self.static_force.to_string(),
                "the static contact force must be positive and finite".into(),
            ));
        }
        Ok(())
    }

    /// The static equilibrium z_1,s … z_n,s (m) against a rail of mean stiffness `k0` (N/m).
    pub fn equilibrium(&self, k0: f64) -> Vec<f64> {
        let mut z = Vec::with_capacity(self.len());
        let mut zi = self.static_force / k0;
        for i in 0..self.len() {
            z.push(zi);
            zi += self.static_force / self.stiffnesses[i];
        }
        z
    }

    /// The mass matrix, head first, kg.
    pub fn mass_matrix(&self) -> DMatrix<f64> {
        DMatrix::from_diagonal(&nalgebra::DVector::from_vec(self.masses.clone()))
    }

    /// The tridiagonal matrix of the springs (or, with `self.dampings`, the dampers) between
    /// neighbours and to the base, head first.
    fn chain_matrix(&self, values: &[f64]) -> DMatrix<f64> {
        let n = self.len();
        let mut a = DMatrix::zeros(n, n);
        for (i, &k) in values.iter().enumerate() {
            a[(i, i)] += k;
            if i + 1 < n {
                a[(i + 1, i + 1)] += k;
                a[(i, i + 1)] -= k;
                a[(i + 1, i)] -= k;
            }
        }
        a
    }

    /// The stiffness matrix in contact with a spring `k_contact` (N/m) on the head, N/m.
    pub fn stiffness_matrix(&self, k_contact: f64) -> DMatrix<f64> {
        let mut k = self.chain_matrix(&self.stiffnesses);
        k[(0, 0)] += k_contact;
        k
    }

    /// The viscous damping matrix, N·s/m.
    pub fn damping_matrix(&self) -> DMatrix<f64> {
        self.chain_matrix(&self.dampings)
    }

    /// The undamped modes in contact with `k_contact` (N/m): (ω in rad/s, shape φ with
    /// φᵀ M φ = 1), ascending in ω. Solved as K φ = ω² M φ in the symmetric form
    /// M^{-1/2} K M^{-1/2}.
    pub fn modes(&self, k_contact: f64) -> Vec<(f64, Vec<f64>)> {
        let n = self.len();
        let inv_sqrt: Vec<f64> = self.masses.iter().map(|m| 1.0 / m.sqrt()).collect();
        let k = self.stiffness_matrix(k_contact);
        let a = DMatrix::from_fn(n, n, |i, j| inv_sqrt[i] * k[(i, j)] * inv_sqrt[j]);
        let eig = SymmetricEigen::new(a);
        let mut modes: Vec<(f64, Vec<f64>)> = (0..n)
            .map(|j| {
                let shape = (0..n)
                    .map(|i| eig.eigenvectors[(i, j)] * inv_sqrt[i])
                    .collect();
                (eig.eigenvalues[j].max(0.0).sqrt(), shape)
            })
            .collect();
        modes.sort_by(|a, b| a.0.total_cmp(&b.0));
        modes
    }

    /// The undamped natural angular frequencies in contact with `k_contact`, rad/s, ascending.
    pub fn natural_omegas(&self, k_contact: f64) -> Vec<f64> {
        self.modes(k_contact).into_iter().map(|(w, _)| w).collect()
    }

    /// The undamped natural frequencies in contact with `k_contact`, Hz, ascending.
    pub fn modes_hz(&self, k_contact: f64) -> Vec<f64> {
        self.natural_omegas(k_contact)
            .into_iter()
            .map(|w| w / std::f64::consts::TAU)
            .collect()
    }
}

fn invalid(key: &'static str, value: String, reason: String) -> ChainError {
    ChainError::Invalid { key, value, reason }
}

fn list(values: &[f64]) -> String {
    let items: Vec<String> = values.iter().map(|v| v.to_string()).collect();
    format!("[{}]", items.join(", "))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn en50318_three_mass() -> ChainSpec {
        ChainSpec {
            masses: vec![10.31, 6.15, 15.30],
            stiffnesses: vec![53_415.8, 6_754.2, 40_687.0],
            dampings: vec![29.6, 0.2, 1.14],
            static_force: 110.0,
        }
    }

    #[test]
    fn a_valid_chain_passes_and_each_bad_array_names_its_key() {
        let good = en50318_three_mass();
        good.validate().unwrap();
        let key_of = |spec: ChainSpec| match spec.validate() {
            Err(ChainError::Invalid { key, .. }) => key,
            Ok(()) => panic!("{spec:?} accepted"),
        };
        let with = |f: &dyn Fn(&mut ChainSpec)| {
            let mut s = good.clone();
            f(&mut s);
            s
        };
        assert_eq!(key_of(with(&|s| s.masses.clear())), KEY_MASSES);
        assert_eq!(key_of(with(&|s| s.masses = vec![1.0; 5])), KEY_MASSES);
        assert_eq!(key_of(with(&|s| s.masses[1] = 0.0)), KEY_MASSES);
        assert_eq!(key_of(with(&|s| s.masses[2] = f64::NAN)), KEY_MASSES);
        assert_eq!(
            key_of(with(&|s| s.stiffnesses.pop().map(drop).unwrap())),
            KEY_STIFFNESSES
        );
        assert_eq!(key_of(with(&|s| s.stiffnesses[0] = -1.0)), KEY_STIFFNESSES);
        assert_eq!(
            key_of(with(&|s| s.stiffnesses[0] = f64::INFINITY)),
            KEY_STIFFNESSES
        );
        assert_eq!(key_of(with(&|s| s.dampings.push(1.0))), KEY_DAMPINGS);
        assert_eq!(key_of(with(&|s| s.dampings[1] = -0.1)), KEY_DAMPINGS);
        assert_eq!(key_of(with(&|s| s.static_force = 0.0)), KEY_STATIC_FORCE);
        // Zero damping is allowed.
        with(&|s| s.dampings = vec![0.0; 3]).validate().unwrap();
        let message = with(&|s| s.dampings.push(1.0))
            .validate()
            .unwrap_err()
            .to_string();
        assert!(message.contains("pantograph.dampings") && message.contains("has 4 entries"));
    }

    /// The equilibrium balances every spring: K0 z_1 = F_s and k_i (z_{i+1} − z_i) = F_s.
    #[test]
    fn equilibrium_carries_the_static_force_through_every_spring() {
        let spec = en50318_three_mass();
        let k0 = 82_300.0;
        let z = spec.equilibrium(k0);
        assert!((k0 * z[0] - spec.static_force).abs() < 1e-12 * spec.static_force);
        for i in 0..2 {
            let f = spec.stiffnesses[i] * (z[i + 1] - z[i]);
            assert!((f - spec.static_force).abs() < 1e-12 * spec.static_force);
        }
    }

    /// A single mass on its spring against the rail: ω² = (k_1 + K0) / m_1; two masses: the
    /// closed-form roots of the 2×2 characteristic polynomial.
    #[test]
    fn modes_match_closed_forms_and_are_mass_normalised() {
        let one = ChainSpec {
            masses: vec![3.0],
            stiffnesses: vec![2000.0],
            dampings: vec![0.0],
            static_force: 50.0,
        };
        let w = one.natural_omegas(1e5)[0];
        assert!((w - ((1e5 + 2000.0) / 3.0_f64).sqrt()).abs() < 1e-12 * w);

        let (m1, m2, k1, k2, kc) = (3.0, 8.5, 1.5e5, 2000.0, 1.2e5);
        let two = ChainSpec {
            masses: vec![m1, m2],
            stiffnesses: vec![k1, k2],
            dampings: vec![0.0, 0.0],
            static_force: 59.2,
        };
        // det(K − ω² M) = 0: m1 m2 ω⁴ − (m1 (k1 + k2) + m2 (k1 + kc)) ω² + (k1 + kc)(k1 + k2) − k1² = 0.
        let (a, b, c) = (
            m1 * m2,
            m1 * (k1 + k2) + m2 * (k1 + kc),
            (k1 + kc) * (k1 + k2) - k1 * k1,
        );
        let disc = (b * b - 4.0 * a * c).sqrt();
        let exact = [
            ((b - disc) / (2.0 * a)).sqrt(),
            ((b + disc) / (2.0 * a)).sqrt(),
        ];
        let modes = two.modes(kc);
        let m = two.mass_matrix();
        for (j, (w, phi)) in modes.iter().enumerate() {
            assert!((w - exact[j]).abs() < 1e-10 * exact[j], "mode {j}");
            let phi = nalgebra::DVector::from_vec(phi.clone());
            assert!(((phi.transpose() * &m * &phi)[0] - 1.0).abs() < 1e-12);
        }
    }
}
