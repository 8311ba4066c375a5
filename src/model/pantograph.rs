//! The lumped, linearised 2-DOF pantograph (docs/model.md §4; paper Eq. 1 and 6).
//!
//! Coordinates z_F (frame, at G) and z_H (head), positive towards the rail, measured from the
//! unloaded rail surface:
//!
//! M_F z̈_F = F_s − K_F (z_F − z_F,s) − C_F ż_F − B_F s(ż_F) − K_H (z_F − z_H) − C_H (ż_F − ż_H) − χ M_F ζ
//! M_H z̈_H = K_H (z_F − z_H) + C_H (ż_F − ż_H) − F_c − M_H ζ
//!
//! with s(v) = tanh(v / v_ε) and χ = 0 in paper mode.

use crate::params::PantographParams;
use nalgebra::{Matrix2, SymmetricEigen};

/// The 2-DOF collector.
#[derive(Debug, Clone, PartialEq)]
pub struct LinearPantograph {
    pub params: PantographParams,
}

/// The static equilibrium against a rail of mean stiffness K0, velocities zero.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Equilibrium {
    /// z_H,s = F_s / K0, m.
    pub z_head: f64,
    /// z_F,s = z_H,s + F_s / K_H, m.
    pub z_frame: f64,
}

impl LinearPantograph {
    pub fn new(params: &PantographParams) -> Self {
        LinearPantograph {
            params: params.clone(),
        }
    }

    /// The static equilibrium against contact stiffness `k0` (N/m).
    pub fn equilibrium(&self, k0: f64) -> Equilibrium {
        let p = &self.params;
        let z_head = p.static_force / k0;
        Equilibrium {
            z_head,
            z_frame: z_head + p.static_force / p.k_head,
        }
    }

    /// Mass matrix, order (z_F, z_H), kg.
    pub fn mass(&self) -> Matrix2<f64> {
        Matrix2::new(self.params.m_frame, 0.0, 0.0, self.params.m_head)
    }

    /// Stiffness matrix in contact with a spring `k_contact` (N/m), order (z_F, z_H), N/m.
    pub fn stiffness(&self, k_contact: f64) -> Matrix2<f64> {
        let p = &self.params;
        Matrix2::new(
            p.k_frame + p.k_head,
            -p.k_head,
            -p.k_head,
            p.k_head + k_contact,
        )
    }

    /// Viscous damping matrix, order (z_F, z_H), N·s/m.
    pub fn damping(&self) -> Matrix2<f64> {
        let p = &self.params;
        Matrix2::new(p.c_frame + p.c_head, -p.c_head, -p.c_head, p.c_head)
    }

    /// Undamped natural angular frequencies in contact with `k_contact`, rad/s, ascending.
    ///
    /// Solves K φ = ω² M φ through the symmetric form M^{-1/2} K M^{-1/2}.
    pub fn natural_omegas(&self, k_contact: f64) -> [f64; 2] {
        let m = self.mass();
        let inv_sqrt = Matrix2::new(1.0 / m[(0, 0)].sqrt(), 0.0, 0.0, 1.0 / m[(1, 1)].sqrt());
        let a = inv_sqrt * self.stiffness(k_contact) * inv_sqrt;
        let eig = SymmetricEigen::new(a);
        let mut w = [
            eig.eigenvalues[0].max(0.0).sqrt(),
            eig.eigenvalues[1].max(0.0).sqrt(),
        ];
        w.sort_by(|a, b| a.partial_cmp(b).unwrap());
        w
    }

    /// Undamped natural frequencies in contact with `k_contact`, Hz, ascending.
    pub fn modes_hz(&self, k_contact: f64) -> [f64; 2] {
        self.natural_omegas(k_contact)
            .map(|w| w / std::f64::consts::TAU)
    }
}
