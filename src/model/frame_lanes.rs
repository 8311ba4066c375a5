//! The nonlinear frame's per-step terms on any [`Real`]: the closed-form kinematics of
//! [`super::frame`] and the coefficients f1…f4 of its equation of motion, branch-free, so that
//! the CPU engine runs one instance per SIMD lane (`integrate::nonlinear_lanes`).
//!
//! The same linkage and the same formulas as [`FrameParams::kinematics`] and
//! [`FrameParams::coefficients_from`], written without angles: a body's orientation is carried
//! as its unit vector u(φ) = (cos φ, sin φ) instead of φ, so the dyads need no `atan2` and the
//! bodies no `sin_cos` (u1 = (J − P1) / a, u2 = (J − P2) / b, sin(φ2 − φ1) = u1 × u2). The only
//! transcendental left is (cos α, sin α) of the lower frame, by [`sin_cos`]. The f64 reference
//! ([`super::frame`]) agrees to rounding (`tests/it/nonlinear_lanes.rs`).
//!
//! Where the scalar path returns an error (a loop that cannot close, a toggle), the terms here
//! are NaN in that lane: an empty circle–circle intersection gives √(negative) = NaN, a toggle is
//! set to NaN by a select, and NaN then runs through the step, which the time loop reports as a
//! diverged instance.

use super::frame::FrameParams;
use crate::real::{sin_cos, Real, Reals};
use std::ops::{Add, Sub};

/// Below this |sin| of a dyad's transmission angle the lane is at a toggle (as in `frame`).
const TOGGLE_SIN: f64 = 1e-9;

/// The constants of one dyad J = P1 + a u(φ1) = P2 + b u(φ2).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[repr(C)]
pub struct DyadConstants<T> {
    /// The link lengths a = |P1 J| and b = |P2 J|, m.
    pub a: T,
    pub b: T,
    /// 1/a, 1/b, 1/m.
    pub inv_a: T,
    pub inv_b: T,
    /// b², m², and b² − a², m².
    pub b2: T,
    pub b2_minus_a2: T,
    /// The branch σ = ±1.
    pub sigma: T,
}

/// The per-instance constants of the frame's step, from a (calibrated) [`FrameParams`].
///
/// Points are `[x, z]` in m in the frame of the body they sit on, as in [`FrameParams`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[repr(C)]
pub struct FrameLanes<T> {
    /// L_AC, m.
    pub l_ac: T,
    /// Loop A-C-D-B: C + L_CD u(γ) = B + L_BD u(β).
    pub rod: DyadConstants<T>,
    /// Loop D-E-F-G: E + L_EF u(μ) = G + L_GF u(θ).
    pub seat: DyadConstants<T>,
    /// Hinge B on the base, m.
    pub b: [T; 2],
    /// G on the upper frame (L_CG at ε from C→D), E on the rod, P on the lower frame, m.
    pub g_local: [T; 2],
    pub e_on_rod: [T; 2],
    pub spring_eye: [T; 2],
    /// K on the base, m.
    pub spring_anchor: [T; 2],
    /// Centres of the lower frame, upper frame, rod, balance bar and head seat, m.
    pub centres: [[T; 2]; 5],
    /// Their masses (kg) and centroidal inertias (kg·m²).
    pub masses: [T; 5],
    pub inertias: [T; 5],
    /// Hinge damping U_A…U_G (N·m·s/rad) and friction B_A…B_G (N·m).
    pub damping: [T; 7],
    pub friction: [T; 7],
    /// c (N·s/m), k_s (N/m), l_0 (m) of the spring.
    pub spring_damping: T,
    pub spring_stiffness: T,
    pub spring_free_length: T,
    /// g_z, m/s².
    pub gravity_z: T,
    /// 1 / v_ε, s/rad.
    pub inv_friction_velocity: T,
}

// SAFETY: `#[repr(C)]`, and every field is a `T` or made of `T`.
unsafe impl<T: Copy> Reals<T> for DyadConstants<T> {}
// SAFETY: as above.
unsafe impl<T: Copy> Reals<T> for FrameLanes<T> {}

impl DyadConstants<f64> {
    fn new(a: f64, b: f64, sigma: i8) -> Self {
        DyadConstants {
            a,
            b,
            inv_a: 1.0 / a,
            inv_b: 1.0 / b,
            b2: b * b,
            b2_minus_a2: b * b - a * a,
            sigma: f64::from(sigma),
        }
    }
}

impl FrameLanes<f64> {
    /// The constants of `p` (its spring preload as calibrated).
    pub fn new(p: &FrameParams) -> Self {
        FrameLanes {
            l_ac: p.l_ac,
            rod: DyadConstants::new(p.l_cd, p.l_bd, p.branch_rod),
            seat: DyadConstants::new(p.l_ef, p.l_gf, p.branch_seat),
            b: p.b,
            g_local: [p.l_cg * p.epsilon.cos(), p.l_cg * p.epsilon.sin()],
            e_on_rod: p.e_on_rod,
            spring_eye: p.spring_eye,
            spring_anchor: p.spring_anchor,
            centres: [
                p.centre_lower,
                p.centre_upper,
                p.centre_rod,
                p.centre_balance,
                p.centre_seat,
            ],
            masses: p.masses(),
            inertias: p.inertias(),
            damping: p.hinge_damping(),
            friction: p.hinge_friction(),
            spring_damping: p.spring_damping,
            spring_stiffness: p.spring_stiffness,
            spring_free_length: p.spring_free_length,
            gravity_z: p.gravity_z,
            inv_friction_velocity: 1.0 / p.friction_velocity,
        }
    }
}

/// What the paper step needs of the frame at one α (the fields of
/// [`super::frame::FrameCoefficients`] it uses).
#[derive(Debug, Clone, Copy)]
pub struct StepTerms<T> {
    /// f1 = J (kg·m²), f2 = ½ dJ/dα (kg·m²/rad), f3 (N·m·s/rad), f4 (N·m).
    pub f1: T,
    pub f2: T,
    pub f3: T,
    pub f4: T,
    /// z_G (m), z_G' (m/rad).
    pub z_g: T,
    pub dz_g: T,
    /// M_α = −T l_KP' and g_z Σ m_i z_Qi', N·m.
    pub spring_torque: T,
    pub gravity_torque: T,
    /// Σ m_i z_Qi', kg·m/rad.
    pub mass_moment: T,
}

/// A vector of the pantograph plane, `[x, z]`.
#[derive(Debug, Clone, Copy)]
struct V2<T> {
    x: T,
    y: T,
}

impl<T: Real> V2<T> {
    #[inline(always)]
    fn of(p: [T; 2]) -> Self {
        V2 { x: p[0], y: p[1] }
    }
    #[inline(always)]
    fn scale(self, k: T) -> Self {
        V2 {
            x: k * self.x,
            y: k * self.y,
        }
    }
    #[inline(always)]
    fn dot(self, o: Self) -> T {
        self.x * o.x + self.y * o.y
    }
    /// +90° rotation.
    #[inline(always)]
    fn perp(self) -> Self {
        V2 {
            x: -self.y,
            y: self.x,
        }
    }
}

impl<T: Real> Add for V2<T> {
    type Output = Self;
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        V2 {
            x: self.x + o.x,
            y: self.y + o.y,
        }
    }
}

impl<T: Real> Sub for V2<T> {
    type Output = Self;
    #[inline(always)]
    fn sub(self, o: Self) -> Self {
        V2 {
            x: self.x - o.x,
            y: self.y - o.y,
        }
    }
}

/// A point with its first and second α-derivatives.
#[derive(Debug, Clone, Copy)]
struct Moving<T> {
    r: V2<T>,
    dr: V2<T>,
    d2r: V2<T>,
}

/// A body's orientation u(φ) with φ' and φ''.
#[derive(Debug, Clone, Copy)]
struct Turning<T> {
    u: V2<T>,
    rate: T,
    rate_deriv: T,
}

/// `local` rotated by φ: (c l0 − s l1, s l0 + c l1), as `frame::rotate`.
#[inline(always)]
fn rotate<T: Real>(u: V2<T>, local: [T; 2]) -> V2<T> {
    V2 {
        x: u.x * local[0] - u.y * local[1],
        y: u.y * local[0] + u.x * local[1],
    }
}

/// The point at `local` on a body whose origin moves as `o` and turns as `b` (`frame::on_body`).
#[inline(always)]
fn on_body<T: Real>(o: &Moving<T>, b: &Turning<T>, local: [T; 2]) -> Moving<T> {
    let rel = rotate(b.u, local);
    Moving {
        r: o.r + rel,
        dr: o.dr + rel.perp().scale(b.rate),
        d2r: o.d2r + rel.perp().scale(b.rate_deriv) - rel.scale(b.rate * b.rate),
    }
}

/// The point at `local` on a body turning as `b` about the fixed point `o` (its derivatives
/// those of [`on_body`] with a still origin).
#[inline(always)]
fn on_fixed<T: Real>(o: V2<T>, b: &Turning<T>, local: [T; 2]) -> Moving<T> {
    let rel = rotate(b.u, local);
    Moving {
        r: o + rel,
        dr: rel.perp().scale(b.rate),
        d2r: rel.perp().scale(b.rate_deriv) - rel.scale(b.rate * b.rate),
    }
}

/// The dyad of `frame::dyad` on unit vectors: the orientations of the links P1→J and P2→J.
#[inline(always)]
fn dyad<T: Real>(p1: &Moving<T>, p2: &Moving<T>, c: &DyadConstants<T>) -> (Turning<T>, Turning<T>) {
    let w = p1.r - p2.r;
    let d = w.dot(w).sqrt();
    let inv_d = T::ONE / d; // d = 0: inf, and 0 · inf = NaN below
    let wh = w.scale(inv_d);
    let x = (d * d + c.b2_minus_a2) * (T::of(0.5) * inv_d);
    let h = (c.b2 - x * x).sqrt(); // NaN where the loop cannot close
    let j = p2.r + wh.scale(x) + wh.perp().scale(c.sigma * h);
    let u1 = (j - p1.r).scale(c.inv_a);
    let u2 = (j - p2.r).scale(c.inv_b);
    let s12 = u1.x * u2.y - u1.y * u2.x; // sin(φ2 − φ1)
    let toggle = T::select(s12.abs().lt(T::of(TOGGLE_SIN)), T::of(f64::NAN), T::ZERO);
    let inv_s12 = T::ONE / s12 + toggle;
    let (ia, ib) = (c.inv_a * inv_s12, c.inv_b * inv_s12);
    // a φ1' n1 − b φ2' n2 = −w', dotted with u2 and u1.
    let dw = p1.dr - p2.dr;
    let dphi1 = -dw.dot(u2) * ia;
    let dphi2 = -dw.dot(u1) * ib;
    // a φ1'' n1 − b φ2'' n2 = −w'' + a φ1'² u1 − b φ2'² u2.
    let rhs = (p2.d2r - p1.d2r) + u1.scale(c.a * dphi1 * dphi1) - u2.scale(c.b * dphi2 * dphi2);
    let one = Turning {
        u: u1,
        rate: dphi1,
        rate_deriv: rhs.dot(u2) * ia,
    };
    let two = Turning {
        u: u2,
        rate: dphi2,
        rate_deriv: rhs.dot(u1) * ib,
    };
    (one, two)
}

/// The frame's step terms at α (rad): [`FrameParams::coefficients`] on lanes, NaN in a lane
/// whose linkage does not close there.
#[inline(always)]
pub fn step_terms<T: Real>(c: &FrameLanes<T>, alpha: T) -> StepTerms<T> {
    let (s, co) = sin_cos(alpha);
    let lower = Turning {
        u: V2 { x: co, y: s },
        rate: T::ONE,
        rate_deriv: T::ZERO,
    };
    let origin = V2 {
        x: T::ZERO,
        y: T::ZERO,
    };
    let b_pt = V2::of(c.b);
    let still = Moving {
        r: b_pt,
        dr: origin,
        d2r: origin,
    };
    let elbow = on_fixed(origin, &lower, [c.l_ac, T::ZERO]);
    let (upper, rod) = dyad(&elbow, &still, &c.rod); // γ, β
    let g = on_body(&elbow, &upper, c.g_local);
    let e = on_fixed(b_pt, &rod, c.e_on_rod);
    let (balance, seat) = dyad(&e, &g, &c.seat); // μ, θ
                                                 // Spring K–P.
    let p = on_fixed(origin, &lower, c.spring_eye);
    let v = p.r - V2::of(c.spring_anchor);
    let l_kp = v.dot(v).sqrt();
    let dl_kp = v.dot(p.dr) / l_kp;
    // Centres, their rates, and the sums of `coefficients_from`.
    let q = [
        on_fixed(origin, &lower, c.centres[0]),
        on_body(&elbow, &upper, c.centres[1]),
        on_fixed(b_pt, &rod, c.centres[2]),
        on_body(&e, &balance, c.centres[3]),
        on_body(&g, &seat, c.centres[4]),
    ];
    let bodies = [&lower, &upper, &rod, &balance, &seat];
    let (mut f1, mut f2, mut mass_moment) = (T::ZERO, T::ZERO, T::ZERO);
    for i in 0..5 {
        let (m, inertia, w) = (c.masses[i], c.inertias[i], bodies[i].rate);
        f1 += m * q[i].dr.dot(q[i].dr) + inertia * w * w;
        f2 += m * q[i].dr.dot(q[i].d2r) + inertia * w * bodies[i].rate_deriv;
        mass_moment += m * q[i].dr.y;
    }
    let (k2, k3, k4, k5) = (rod.rate, upper.rate, balance.rate, seat.rate);
    let r = [T::ONE, k2, k3 - T::ONE, k3 - k2, k4 - k2, k5 - k4, k5 - k3];
    let mut f3 = c.spring_damping * dl_kp * dl_kp;
    let mut f4 = T::ZERO;
    for ((&rh, &uh), &bh) in r.iter().zip(&c.damping).zip(&c.friction) {
        f3 += uh * rh * rh;
        f4 += bh * rh.abs();
    }
    let tension = c.spring_stiffness * (l_kp - c.spring_free_length);
    StepTerms {
        f1,
        f2,
        f3,
        f4,
        z_g: g.r.y,
        dz_g: g.dr.y,
        spring_torque: -tension * dl_kp,
        gravity_torque: c.gravity_z * mass_moment,
        mass_moment,
    }
}
