//! The friction oscillator of docs/methods.md §1: a mass on a moving belt with a Duffing spring and
//! elasto-plastic (Dupont et al. 2002) friction.
//!
//! State `y = (X, Ẋ, z)`: position, velocity and bristle deflection.

use crate::elementary;
use crate::params::{Params, ZConvention};
use crate::system::DynamicalSystem;
use std::f64::consts::PI;

/// Lanes of [`Oscillator::rhs_lanes`]: the 2n + 1 = 7 states of a step of the paper's map
/// estimator and a spare.
pub const LANES: usize = 8;

/// One state component of [`LANES`] states.
pub type Lanes = [f64; LANES];

/// Index of the velocity `Ẋ` in the state vector.
pub const VELOCITY: usize = 1;

/// The oscillator at one validated parameter point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Oscillator {
    p: Params,
    inv_m: f64,
    inv_vs2: f64,
    inv_sigma0: f64,
}

impl Oscillator {
    /// Builds the model; the parameters are already checked.
    pub fn new(p: Params) -> Self {
        Self {
            p,
            inv_m: 1.0 / p.m,
            inv_vs2: 1.0 / (p.vs * p.vs),
            inv_sigma0: 1.0 / p.sigma0,
        }
    }

    /// The parameters.
    pub fn params(&self) -> &Params {
        &self.p
    }

    /// Relative velocity `V_R = V0 − Ẋ` of belt and body.
    #[inline]
    pub fn relative_velocity(&self, y: &[f64]) -> f64 {
        self.p.v0 - y[VELOCITY]
    }

    /// Stribeck curve `g(V_R) = N0 (μk + (μs − μk) exp(−V_R²/Vs²))`.
    #[inline]
    pub fn stribeck(&self, vr: f64) -> f64 {
        self.p.n0
            * (self.p.mu_k + (self.p.mu_s - self.p.mu_k) * elementary::exp(-vr * vr * self.inv_vs2))
    }

    /// `α(z, V_R)` given `g(V_R)`: zero when `V_R z < 0` (the bristle relaxes), otherwise the
    /// smooth elastic-to-plastic transition between `z_ba` and `z_max`.
    #[inline]
    fn alpha(&self, z: f64, vr: f64, g: f64) -> f64 {
        if vr * z < 0.0 {
            return 0.0;
        }
        let (z_max, z_ba) = match self.p.z {
            ZConvention::SteadyState { ratio } => {
                let z_max = g * self.inv_sigma0;
                (z_max, ratio * z_max)
            }
            ZConvention::Constant { z_max, z_ba } => (z_max, z_ba),
        };
        let az = z.abs();
        if az <= z_ba {
            0.0
        } else if az >= z_max {
            1.0
        } else {
            0.5 * (elementary::sin(PI * (az - 0.5 * (z_max + z_ba)) / (z_max - z_ba)) + 1.0)
        }
    }

    /// Bristle deflection rate `ż = (1 − α σ0/g z sgn(V_R)) V_R`.
    #[inline]
    fn z_rate(&self, z: f64, vr: f64) -> f64 {
        let g = self.stribeck(vr);
        let a = self.alpha(z, vr, g);
        // sgn(V_R)·V_R = |V_R|, and sgn(0) = 0 makes no difference there.
        vr - a * self.p.sigma0 / g * z * vr.abs()
    }

    /// Friction force per unit normal load `f_R = σ0 z + σ1 ż + σ2 V_R`.
    pub fn friction(&self, y: &[f64]) -> f64 {
        let vr = self.relative_velocity(y);
        self.p.sigma0 * y[2] + self.p.sigma1 * self.z_rate(y[2], vr) + self.p.sigma2 * vr
    }
}

impl Oscillator {
    /// The right-hand side given the forcing `U0 sin(Ω t)`.
    #[inline]
    fn rhs_forced(&self, forcing: f64, y: &[f64], dy: &mut [f64]) {
        let p = &self.p;
        let (x, xd, z) = (y[0], y[1], y[2]);
        let vr = p.v0 - xd;
        let zd = self.z_rate(z, vr);
        let f_r = p.sigma0 * z + p.sigma1 * zd + p.sigma2 * vr;
        dy[0] = xd;
        dy[1] = (-p.d * xd - p.k1 * x * x * x - p.k2 * x + p.n0 * f_r + forcing) * self.inv_m;
        dy[2] = zd;
    }
}

impl Oscillator {
    /// The forcing `U0 sin(Ω t)` at [`LANES`] times: [`DynamicalSystem::rhs`]'s forcing
    /// on every lane, bit for bit.
    #[inline(always)]
    pub fn forcing_lanes(&self, t: Lanes) -> Lanes {
        let mut arg = [0.0; LANES];
        for i in 0..LANES {
            arg[i] = self.p.omega * t[i];
        }
        let s = elementary::sin_lanes(arg);
        let mut f = [0.0; LANES];
        for i in 0..LANES {
            f[i] = self.p.u0 * s[i];
        }
        f
    }

    /// The right-hand side of [`LANES`] states `y = [x, ẋ, z]` stored component-major,
    /// given the forcing: the operations of [`DynamicalSystem::rhs`] on every lane in the
    /// same order, so that lane `i` of `dy` is bit for bit the right-hand side of state
    /// `i`. A branch is a select of values computed on every lane; the sine of the α
    /// transition is computed only when some lane is in it (a lane's value does not depend
    /// on whether its neighbours needed it).
    #[inline(always)]
    pub fn rhs_lanes(&self, forcing: f64, y: [&Lanes; 3], dy: &mut [Lanes; 3]) {
        let p = &self.p;
        let [x, v, z] = y;
        let (steady, ratio, zmax_c, zba_c) = match p.z {
            ZConvention::SteadyState { ratio } => (true, ratio, 0.0, 0.0),
            ZConvention::Constant { z_max, z_ba } => (false, 0.0, z_max, z_ba),
        };
        let mut vr = [0.0; LANES];
        let mut e = [0.0; LANES];
        for i in 0..LANES {
            vr[i] = p.v0 - v[i];
            e[i] = -vr[i] * vr[i] * self.inv_vs2;
        }
        let e = elementary::exp_lanes(e);
        let mut g = [0.0; LANES];
        for i in 0..LANES {
            g[i] = p.n0 * (p.mu_k + (p.mu_s - p.mu_k) * e[i]);
        }
        let mut zmax = [zmax_c; LANES];
        let mut zba = [zba_c; LANES];
        if steady {
            for i in 0..LANES {
                zmax[i] = g[i] * self.inv_sigma0;
                zba[i] = ratio * zmax[i];
            }
        }
        // α = 0 (relaxing or elastic), α = 1 (plastic) or the transition, decided by
        // comparisons combined without short-circuits, so that the loop is straight-line
        // lane arithmetic (the same decisions as `alpha`'s branches, NaN included: a lane
        // where no comparison holds is in the transition).
        let mut alpha = [0.0; LANES];
        let mut transition = [false; LANES];
        let mut any = false;
        for i in 0..LANES {
            let az = z[i].abs();
            let relaxed = (vr[i] * z[i] < 0.0) | (az <= zba[i]);
            let plastic = !relaxed & (az >= zmax[i]);
            transition[i] = !relaxed & !plastic;
            alpha[i] = if plastic { 1.0 } else { 0.0 };
            any |= transition[i];
        }
        if any {
            let mut arg = [0.0; LANES];
            for i in 0..LANES {
                let az = z[i].abs();
                arg[i] = PI * (az - 0.5 * (zmax[i] + zba[i])) / (zmax[i] - zba[i]);
            }
            let s = elementary::sin_lanes(arg);
            for i in 0..LANES {
                if transition[i] {
                    alpha[i] = 0.5 * (s[i] + 1.0);
                }
            }
        }
        let [dx, dv, dz] = dy;
        for i in 0..LANES {
            let zd = vr[i] - alpha[i] * p.sigma0 / g[i] * z[i] * vr[i].abs();
            let f_r = p.sigma0 * z[i] + p.sigma1 * zd + p.sigma2 * vr[i];
            dx[i] = v[i];
            dv[i] = (-p.d * v[i] - p.k1 * x[i] * x[i] * x[i] - p.k2 * x[i] + p.n0 * f_r + forcing)
                * self.inv_m;
            dz[i] = zd;
        }
    }
}

impl DynamicalSystem for Oscillator {
    fn dim(&self) -> usize {
        3
    }

    #[inline]
    fn rhs(&self, t: f64, y: &[f64], dy: &mut [f64]) {
        self.rhs_forced(self.p.u0 * elementary::sin(self.p.omega * t), y, dy);
    }

    fn as_oscillator(&self) -> Option<&Oscillator> {
        Some(self)
    }

    fn rhs_many(&self, t: f64, ys: &[f64], dys: &mut [f64]) {
        // The forcing depends on t alone: one sine for every copy.
        let forcing = self.p.u0 * elementary::sin(self.p.omega * t);
        for (y, dy) in ys.chunks_exact(3).zip(dys.chunks_exact_mut(3)) {
            self.rhs_forced(forcing, y, dy);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::{ParamName, RawParams};
    use approx::assert_relative_eq;

    #[test]
    fn steady_sliding_has_zero_bristle_rate() {
        // With z_max = g/σ0 the bristle saturates at z = z_max: ż = 0 in steady sliding.
        let o = Oscillator::new(Params::default());
        let vr = 0.05;
        let z = o.stribeck(vr) / o.params().sigma0;
        assert!(o.z_rate(z, vr).abs() < 1e-15);
        // f_R then equals g + σ2 V_R: Coulomb–Stribeck friction plus viscous friction.
        let y = [0.0, o.params().v0 - vr, z];
        assert_relative_eq!(
            o.friction(&y),
            o.stribeck(vr) + o.params().sigma2 * vr,
            max_relative = 1e-14
        );
    }

    #[test]
    fn rhs_many_equals_rhs_per_copy() {
        let o = Oscillator::new(Params::default());
        let ys = [0.2, 0.05, 0.001, -0.1, 0.11, 0.0018, 0.0, 0.1, -0.002];
        let mut many = [0.0; 9];
        o.rhs_many(3.7, &ys, &mut many);
        for c in 0..3 {
            let mut one = [0.0; 3];
            o.rhs(3.7, &ys[3 * c..3 * c + 3], &mut one);
            assert_eq!(one, many[3 * c..3 * c + 3]);
        }
    }

    #[test]
    fn rhs_lanes_equal_rhs_per_state_bit_for_bit() {
        // Every branch of α: relaxing, elastic, the transition, plastic; both conventions.
        let ys = [
            [0.2, 0.05, 0.001],
            [-0.1, 0.11, 0.0018],
            [0.0, 0.1, -0.002],
            [0.3, 0.02, 0.0019],
            [0.05, 0.09, 0.00175],
            [-0.2, 0.2, -0.0017],
            [0.1, -0.3, 0.0],
            [1.5, 0.0, 0.0025],
        ];
        let mut constant = RawParams::default();
        constant
            .set(ParamName::ZMax, 0.002)
            .set(ParamName::ZBa, 0.0015);
        for o in [
            Oscillator::new(Params::default()),
            Oscillator::new(constant.check().unwrap()),
        ] {
            assert_lanes_match_rhs(&o, &ys, 3.7);
        }
    }

    /// `rhs_lanes` on the states `ys` at time `t` equals `rhs` state by state, bit for bit
    /// (a NaN where `rhs` gives a NaN).
    fn assert_lanes_match_rhs(o: &Oscillator, ys: &[[f64; 3]; LANES], t: f64) {
        let lanes: [Lanes; 3] = std::array::from_fn(|c| std::array::from_fn(|i| ys[i][c]));
        let f = o.forcing_lanes([t; LANES]);
        let mut dy = [[0.0; LANES]; 3];
        o.rhs_lanes(f[0], [&lanes[0], &lanes[1], &lanes[2]], &mut dy);
        for (i, y) in ys.iter().enumerate() {
            let mut one = [0.0; 3];
            o.rhs(t, y, &mut one);
            for c in 0..3 {
                if one[c].is_nan() {
                    assert!(dy[c][i].is_nan(), "state {i} component {c}");
                } else {
                    assert_eq!(
                        one[c].to_bits(),
                        dy[c][i].to_bits(),
                        "state {i} component {c}"
                    );
                }
            }
        }
    }

    #[test]
    fn rhs_lanes_equal_rhs_at_the_boundaries_of_alpha() {
        // |z| exactly at z_ba and at z_max with V_R ≠ 0 (both signs of z and of V_R),
        // z = −0 and a NaN state, for both conventions: the lanes' comparisons must take
        // the scalar branches' side at every boundary.
        let mut constant = RawParams::default();
        constant
            .set(ParamName::ZMax, 0.002)
            .set(ParamName::ZBa, 0.0015);
        for o in [
            Oscillator::new(Params::default()),
            Oscillator::new(constant.check().unwrap()),
        ] {
            let p = *o.params();
            // V_R as the right-hand side computes it from ẋ, so that the bounds below are
            // exactly the ones it compares with.
            let (xd_pos, xd_neg) = (p.v0 - 0.05, p.v0 + 0.05);
            let (vr_pos, vr_neg) = (p.v0 - xd_pos, p.v0 - xd_neg);
            assert!(vr_pos > 0.0 && vr_neg < 0.0);
            let bounds = |vr: f64| match p.z {
                ZConvention::SteadyState { ratio } => {
                    let z_max = o.stribeck(vr) * o.inv_sigma0;
                    (ratio * z_max, z_max)
                }
                ZConvention::Constant { z_max, z_ba } => (z_ba, z_max),
            };
            let (ba_pos, max_pos) = bounds(vr_pos);
            let (ba_neg, max_neg) = bounds(vr_neg);
            let ys = [
                [0.1, xd_pos, ba_pos],
                [0.1, xd_neg, -ba_neg],
                [0.1, xd_pos, max_pos],
                [-0.1, xd_neg, -max_neg],
                [0.1, xd_pos, -max_pos],
                [0.2, xd_pos, -0.0],
                [0.3, xd_pos, 0.5 * (ba_pos + max_pos)],
                [0.0, xd_pos, f64::NAN],
            ];
            assert_lanes_match_rhs(&o, &ys, 1.3);
            // The boundary states are what they claim: α's branches on either side.
            assert_eq!(o.alpha(ba_pos, vr_pos, o.stribeck(vr_pos)), 0.0);
            assert_eq!(o.alpha(max_pos, vr_pos, o.stribeck(vr_pos)), 1.0);
            assert_eq!(o.alpha(-max_neg, vr_neg, o.stribeck(vr_neg)), 1.0);
        }
    }

    #[test]
    fn stribeck_limits() {
        let o = Oscillator::new(Params::default());
        assert_relative_eq!(o.stribeck(0.0), 0.3, max_relative = 1e-15);
        assert_relative_eq!(o.stribeck(10.0), 0.15, max_relative = 1e-12);
    }

    #[test]
    fn alpha_branches() {
        let mut r = RawParams::default();
        r.set(ParamName::ZMax, 2.0).set(ParamName::ZBa, 1.0);
        let o = Oscillator::new(r.check().unwrap());
        let g = 1.0;
        assert_eq!(o.alpha(0.5, 1.0, g), 0.0);
        assert_eq!(o.alpha(-0.5, -1.0, g), 0.0);
        assert_eq!(o.alpha(2.5, 1.0, g), 1.0);
        assert_relative_eq!(o.alpha(1.5, 1.0, g), 0.5, max_relative = 1e-15);
        assert_relative_eq!(o.alpha(-1.5, -1.0, g), 0.5, max_relative = 1e-15);
        // Opposite signs of V_R and z: the bristle is unloading, purely elastic.
        assert_eq!(o.alpha(2.5, -1.0, g), 0.0);
        // Continuity at the branch ends.
        assert!(o.alpha(1.0 + 1e-9, 1.0, g) < 1e-12);
        assert!(o.alpha(2.0 - 1e-9, 1.0, g) > 1.0 - 1e-12);
    }

    #[test]
    fn rhs_matches_hand_computation() {
        let o = Oscillator::new(Params::default());
        let y = [0.2, 0.05, 0.001];
        let mut dy = [0.0; 3];
        let t = 1.3;
        o.rhs(t, &y, &mut dy);
        let p = o.params();
        let vr = 0.05;
        let g = 0.15 + 0.15 * (-(vr * vr) / 0.01f64).exp();
        // |z| = 0.001 < z_ba = 0.7 g/σ0 ≈ 0.0016, so α = 0 and ż = V_R.
        assert!(0.001 < 0.7 * g / 100.0);
        let zd = vr;
        let f_r = 100.0 * 0.001 + 10.0 * zd + 0.1 * vr;
        let xdd = -0.75 * 0.008 - 0.3 * 0.2 + f_r + 0.1 * (0.6 * t).sin();
        assert_eq!(dy[0], 0.05);
        assert_relative_eq!(dy[1], xdd, max_relative = 1e-14);
        assert_relative_eq!(dy[2], zd, max_relative = 1e-14);
        assert_eq!(p.m, 1.0);
    }
}
