//! The closed-form position analysis of the linkage: each loop solved as a dyad (a circle–circle
//! intersection) with its first and second α-derivatives, and [`FrameParams::kinematics`], which
//! chains the dyads from the crank to the head seat.

use super::{FrameError, FrameParams, Kinematics, Vec2};

/// Below this |sin| of a dyad's transmission angle the linkage is at (or too near) a toggle
/// position, where the velocity ratios are unbounded.
const TOGGLE_SIN: f64 = 1e-9;

/// The unit vector at angle `phi` (rad, counter-clockwise from +x).
#[inline]
pub(super) fn unit(phi: f64) -> Vec2 {
    Vec2::new(phi.cos(), phi.sin())
}

/// +90° rotation.
#[inline]
fn perp(v: Vec2) -> Vec2 {
    Vec2::new(-v.y, v.x)
}

#[inline]
fn rotate(phi: f64, local: [f64; 2]) -> Vec2 {
    let (s, c) = phi.sin_cos();
    Vec2::new(c * local[0] - s * local[1], s * local[0] + c * local[1])
}

/// A point moving with its derivatives along α.
#[derive(Clone, Copy)]
struct Moving {
    r: Vec2,
    dr: Vec2,
    d2r: Vec2,
}

/// A point fixed on a body whose origin moves as `o` and whose angle is φ (φ', φ'').
fn on_body(o: Moving, phi: f64, dphi: f64, d2phi: f64, local: [f64; 2]) -> Moving {
    let rel = rotate(phi, local);
    Moving {
        r: o.r + rel,
        dr: o.dr + dphi * perp(rel),
        d2r: o.d2r + d2phi * perp(rel) - dphi * dphi * rel,
    }
}

/// The dyad: joint J = P1 + a u(φ1) = P2 + b u(φ2), with φ1, φ2 and their α-derivatives.
struct Dyad {
    phi1: f64,
    phi2: f64,
    dphi1: f64,
    dphi2: f64,
    d2phi1: f64,
    d2phi2: f64,
}

enum DyadFail {
    Open,
    Toggle,
}

/// Solves the dyad in closed form. `sigma` (±1) picks the intersection on the
/// counter-clockwise (+1) or clockwise (−1) side of the line P2 → P1.
fn dyad(p1: Moving, p2: Moving, a: f64, b: f64, sigma: f64) -> Result<Dyad, DyadFail> {
    let w = p1.r - p2.r;
    let d = w.norm();
    if d <= 0.0 {
        return Err(DyadFail::Open);
    }
    let wh = w / d;
    let x = (d * d + b * b - a * a) / (2.0 * d);
    let h2 = b * b - x * x;
    if h2.is_nan() || h2 < 0.0 {
        return Err(DyadFail::Open);
    }
    let j = p2.r + x * wh + sigma * h2.sqrt() * perp(wh);
    let v1 = j - p1.r;
    let v2 = j - p2.r;
    let phi1 = v1.y.atan2(v1.x);
    let phi2 = v2.y.atan2(v2.x);
    let (u1, u2) = (unit(phi1), unit(phi2));
    // a φ1' n1 − b φ2' n2 = −w'; dotted with u2 and u1 (n1·u2 = sin(φ2 − φ1), n2·u1 = −that).
    let s12 = (phi2 - phi1).sin();
    if s12.abs() < TOGGLE_SIN {
        return Err(DyadFail::Toggle);
    }
    let dw = p1.dr - p2.dr;
    let dphi1 = -dw.dot(&u2) / (a * s12);
    let dphi2 = -dw.dot(&u1) / (b * s12);
    // a φ1'' n1 − b φ2'' n2 = −w'' + a φ1'² u1 − b φ2'² u2 =: R.
    let rhs = -(p1.d2r - p2.d2r) + a * dphi1 * dphi1 * u1 - b * dphi2 * dphi2 * u2;
    let d2phi1 = rhs.dot(&u2) / (a * s12);
    let d2phi2 = rhs.dot(&u1) / (b * s12);
    Ok(Dyad {
        phi1,
        phi2,
        dphi1,
        dphi2,
        d2phi1,
        d2phi2,
    })
}

fn fixed(r: [f64; 2]) -> Moving {
    Moving {
        r: Vec2::new(r[0], r[1]),
        dr: Vec2::zeros(),
        d2r: Vec2::zeros(),
    }
}

impl FrameParams {
    /// The closed-form configuration at α, with first and second α-derivatives.
    ///
    /// Fails if α is not finite, if either loop cannot close at α, or if it is at a toggle.
    pub fn kinematics(&self, alpha: f64) -> Result<Kinematics, FrameError> {
        if !alpha.is_finite() {
            return Err(FrameError::NotFinite("alpha"));
        }
        let a_pt = Moving {
            r: Vec2::zeros(),
            dr: Vec2::zeros(),
            d2r: Vec2::zeros(),
        };
        // Lower frame: angle α, rate 1.
        let c = on_body(a_pt, alpha, 1.0, 0.0, [self.l_ac, 0.0]);
        let b = fixed(self.b);
        // Loop 1: C + L_CD u(γ) = B + L_BD u(β).
        let l1 = "A-C-D-B";
        let d1 =
            dyad(c, b, self.l_cd, self.l_bd, f64::from(self.branch_rod)).map_err(|e| match e {
                DyadFail::Open => FrameError::NoClosure { linkage: l1, alpha },
                DyadFail::Toggle => FrameError::Toggle { linkage: l1, alpha },
            })?;
        let (gamma, k3, dk3) = (d1.phi1, d1.dphi1, d1.d2phi1);
        let (beta, k2, dk2) = (d1.phi2, d1.dphi2, d1.d2phi2);
        let d = on_body(b, beta, k2, dk2, [self.l_bd, 0.0]);
        let g_local = [
            self.l_cg * self.epsilon.cos(),
            self.l_cg * self.epsilon.sin(),
        ];
        let g = on_body(c, gamma, k3, dk3, g_local);
        let e = on_body(b, beta, k2, dk2, self.e_on_rod);
        // Loop 2: E + L_EF u(μ) = G + L_GF u(θ).
        let l2 = "D-E-F-G";
        let d2 =
            dyad(e, g, self.l_ef, self.l_gf, f64::from(self.branch_seat)).map_err(
                |err| match err {
                    DyadFail::Open => FrameError::NoClosure { linkage: l2, alpha },
                    DyadFail::Toggle => FrameError::Toggle { linkage: l2, alpha },
                },
            )?;
        let (mu, k4, dk4) = (d2.phi1, d2.dphi1, d2.d2phi1);
        let (theta, k5, dk5) = (d2.phi2, d2.dphi2, d2.d2phi2);
        let f = on_body(g, theta, k5, dk5, [self.l_gf, 0.0]);
        // Spring.
        let p = on_body(a_pt, alpha, 1.0, 0.0, self.spring_eye);
        let k = Vec2::new(self.spring_anchor[0], self.spring_anchor[1]);
        let v = p.r - k;
        let l_kp = v.norm();
        let dl_kp = v.dot(&p.dr) / l_kp;
        let d2l_kp = (p.dr.dot(&p.dr) + v.dot(&p.d2r) - dl_kp * dl_kp) / l_kp;
        // Centres.
        let q1 = on_body(a_pt, alpha, 1.0, 0.0, self.centre_lower);
        let q2 = on_body(c, gamma, k3, dk3, self.centre_upper);
        let q3 = on_body(b, beta, k2, dk2, self.centre_rod);
        let q4 = on_body(e, mu, k4, dk4, self.centre_balance);
        let q5 = on_body(g, theta, k5, dk5, self.centre_seat);
        let qs = [q1, q2, q3, q4, q5];
        Ok(Kinematics {
            alpha,
            beta,
            gamma,
            delta: self.b[1].atan2(self.b[0]),
            mu,
            theta,
            k2,
            k3,
            k4,
            k5,
            dk2,
            dk3,
            dk4,
            dk5,
            a: a_pt.r,
            b: b.r,
            c: c.r,
            d: d.r,
            e: e.r,
            f: f.r,
            g: g.r,
            k,
            p: p.r,
            dg: g.dr,
            d2g: g.d2r,
            q: qs.map(|m| m.r),
            dq: qs.map(|m| m.dr),
            d2q: qs.map(|m| m.d2r),
            body_rates: [1.0, k3, k2, k4, k5],
            body_rate_derivs: [0.0, dk3, dk2, dk4, dk5],
            z_g: g.r.y,
            dz_g: g.dr.y,
            d2z_g: g.d2r.y,
            l_kp,
            dl_kp,
            d2l_kp,
        })
    }
}
