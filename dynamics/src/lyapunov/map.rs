//! The paper's estimator, literally (Fuhg & Fau 2019 after Balcerzak et al. 2018 and Wolf
//! 1986; the procedure is restated in `docs/lyapunov-estimators.md`): time is discretised into the
//! one-step map `x_{i+1} = G(x_i)`, `G` one classical Runge–Kutta step of fixed size `h`; at
//! every step the Jacobian of `G` is estimated column by column along the **coordinate
//! axes** by central differences `(G(x + δ e_j) − G(x − δ e_j)) / 2δ`, the frame is
//! multiplied by it and re-orthonormalised (modified Gram–Schmidt), and `ln R_kk` is summed.
//!
//! Unlike the flow estimators of the parent module, δ here is a finite perturbation of every
//! state component: for the friction oscillator δ = 1e-4 on the bristle deflection (whose
//! whole range is ~3e-3) smooths the friction law, and the estimate is not the small-δ
//! exponent. That is the point: it is the estimator that made the paper's maps.
//!
//! Why classical RK4: the paper names no map; RK4 is the fixed-step method of the
//! independent implementation we checked against (`docs/lyapunov-estimators.md`), it is
//! explicit (so `G` is a
//! cheap, smooth function of its argument), and at `h = 0.005 s` it is stable on the
//! bristle dynamics (at `h = 0.01 s` it is not, and every point looks chaotic).
//!
//! Two implementations of the same arithmetic: [`AxisMap`] for any system (the `2n + 1`
//! states back to back through `rhs_many`), and, for the friction oscillator, the lanes of
//! `super::lanes` (the 7 states component-major in 8 SIMD lanes, the forcing and the
//! logarithms of a chunk of steps computed together). Both give the same bits
//! (`tests::the_oscillator_lanes_are_the_generic_map_bit_for_bit`).

use super::{
    check_block_scale, max_abs, orthonormalise, BlockAverages, EscapeBound, FlowExtras,
    LyapunovError, LyapunovEstimate, LyapunovSettings,
};
use crate::elementary;
use crate::ode::Stats;
use crate::system::DynamicalSystem;

/// Steps of a map estimator: `run(steps, acc)` takes `steps` steps and adds each step's
/// `ln R_cc` to `acc[c]`, in step order (when `acc` is given; the transient's are dropped).
pub(super) trait Stepper {
    fn run(&mut self, steps: u64, acc: Option<&mut [f64]>) -> Result<(), LyapunovError>;
    /// Steps taken.
    fn steps(&self) -> u64;
    /// The main trajectory's current state.
    fn state(&self) -> &[f64];
}

/// The state of the map estimator between steps for any system: the main trajectory, the
/// frame and the work buffers of the `2n + 1` one-step maps.
pub(super) struct AxisMap<'a, S> {
    sys: &'a S,
    n: usize,
    k: usize,
    delta: f64,
    h: f64,
    t0: f64,
    /// Steps taken.
    steps: u64,
    /// Main trajectory.
    x: Vec<f64>,
    /// Frame `Q`, `n × k`, column-major.
    q: Vec<f64>,
    /// `JG`, `n × n`, column-major (`jg[j n + i] = ∂G_i/∂x_j`).
    jg: Vec<f64>,
    /// `JG · Q` before orthonormalisation.
    next: Vec<f64>,
    r_diag: Vec<f64>,
    // RK4 buffers for the 2n + 1 states stored back to back.
    y: Vec<f64>,
    tmp: Vec<f64>,
    /// Tell a non-finite right-hand side from a diverged trajectory (the builder's runs;
    /// the oscillator's evaluations say "diverged", as the lanes do).
    name_rhs: bool,
    k1: Vec<f64>,
    k2: Vec<f64>,
    k3: Vec<f64>,
    k4: Vec<f64>,
}

impl<'a, S: DynamicalSystem> AxisMap<'a, S> {
    pub(super) fn new(sys: &'a S, t0: f64, x0: &[f64], k: usize, delta: f64, h: f64) -> Self {
        let n = sys.dim();
        let len = n * (2 * n + 1);
        let mut q = vec![0.0; n * k];
        for j in 0..k {
            q[j * n + j] = 1.0;
        }
        Self {
            sys,
            n,
            k,
            delta,
            h,
            t0,
            steps: 0,
            x: x0.to_vec(),
            q,
            jg: vec![0.0; n * n],
            next: vec![0.0; n * k],
            r_diag: vec![0.0; k],
            y: vec![0.0; len],
            tmp: vec![0.0; len],
            name_rhs: false,
            k1: vec![0.0; len],
            k2: vec![0.0; len],
            k3: vec![0.0; len],
            k4: vec![0.0; len],
        }
    }

    /// Time of the current state; computed from the step count so that no rounding
    /// accumulates over 10⁵ steps.
    pub(super) fn t(&self) -> f64 {
        self.t0 + self.steps as f64 * self.h
    }

    /// The current frame (`n × k`, column-major).
    #[cfg(test)]
    pub(super) fn frame(&self) -> &[f64] {
        &self.q
    }

    /// One step of the map: the main state, `JG` from the `2n` axis-perturbed maps, the
    /// frame multiplied and re-orthonormalised. Returns `ln R_kk` of this step in `r_log`.
    pub(super) fn step(&mut self, r_log: &mut [f64]) -> Result<(), LyapunovError> {
        let (n, d) = (self.n, self.delta);
        let t = self.t();
        self.y[..n].copy_from_slice(&self.x);
        for j in 0..n {
            let (plus, minus) = self.y[(1 + 2 * j) * n..(3 + 2 * j) * n].split_at_mut(n);
            plus.copy_from_slice(&self.x);
            minus.copy_from_slice(&self.x);
            plus[j] += d;
            minus[j] -= d;
        }
        self.rk4(t);
        let t_next = self.t0 + (self.steps + 1) as f64 * self.h;
        if !self.y.iter().all(|v| v.is_finite()) {
            return Err(if self.name_rhs {
                self.non_finite_cause(t, t_next)
            } else {
                LyapunovError::Diverged {
                    t: t_next,
                    so_far: None,
                }
            });
        }
        for j in 0..n {
            let plus = &self.y[(1 + 2 * j) * n..(2 + 2 * j) * n];
            let minus = &self.y[(2 + 2 * j) * n..(3 + 2 * j) * n];
            for i in 0..n {
                self.jg[j * n + i] = (plus[i] - minus[i]) / (2.0 * d);
            }
        }
        self.x.copy_from_slice(&self.y[..n]);
        for c in 0..self.k {
            let col = &self.q[c * n..(c + 1) * n];
            let out = &mut self.next[c * n..(c + 1) * n];
            out.fill(0.0);
            for (j, &qj) in col.iter().enumerate() {
                for (o, g) in out.iter_mut().zip(&self.jg[j * n..(j + 1) * n]) {
                    *o += g * qj;
                }
            }
        }
        orthonormalise(&mut self.next, &mut self.r_diag, n, self.k, t_next)?;
        std::mem::swap(&mut self.q, &mut self.next);
        for (l, r) in r_log.iter_mut().zip(&self.r_diag) {
            *l = elementary::ln(*r);
        }
        self.steps += 1;
        Ok(())
    }

    /// Why a step ended non-finite: a stage whose states were finite but whose derivative
    /// is not (the right-hand side's doing, named with its time, component and state), or
    /// else a trajectory that ran off ([`LyapunovError::Diverged`] at `t_next`). The stage
    /// states are rebuilt from the step's start, which `x` still holds.
    fn non_finite_cause(&self, t: f64, t_next: f64) -> LyapunovError {
        let (n, d, h) = (self.n, self.delta, self.h);
        let len = self.y.len();
        let mut start = vec![0.0; len];
        for (c, chunk) in start.chunks_exact_mut(n).enumerate() {
            chunk.copy_from_slice(&self.x);
            if c > 0 {
                let j = (c - 1) / 2;
                chunk[j] += if c % 2 == 1 { d } else { -d };
            }
        }
        let stages: [(f64, f64, &[f64]); 4] = [
            (t, 0.0, &self.k1),
            (t + 0.5 * h, 0.5 * h, &self.k1),
            (t + 0.5 * h, 0.5 * h, &self.k2),
            (t + h, h, &self.k3),
        ];
        let outputs: [&[f64]; 4] = [&self.k1, &self.k2, &self.k3, &self.k4];
        for ((ts, a, previous), k) in stages.into_iter().zip(outputs) {
            // Stage 1's input is the start itself (0·k1 would be NaN where k1 is).
            let input_finite = (0..len).all(|i| {
                if a == 0.0 {
                    start[i]
                } else {
                    start[i] + a * previous[i]
                }
                .is_finite()
            });
            if !input_finite {
                break;
            }
            if let Some((i, value)) = crate::ode::first_non_finite(k) {
                return LyapunovError::RhsNotFinite {
                    t: ts,
                    component: i % n,
                    value,
                    companion: i >= n,
                    tangent: false,
                    so_far: None,
                };
            }
        }
        LyapunovError::Diverged {
            t: t_next,
            so_far: None,
        }
    }

    /// Classical RK4 on every state of `y` at once (`rhs_many` shares time-only terms).
    fn rk4(&mut self, t: f64) {
        let h = self.h;
        let sys = self.sys;
        sys.rhs_many(t, &self.y, &mut self.k1);
        axpy(&mut self.tmp, &self.y, 0.5 * h, &self.k1);
        sys.rhs_many(t + 0.5 * h, &self.tmp, &mut self.k2);
        axpy(&mut self.tmp, &self.y, 0.5 * h, &self.k2);
        sys.rhs_many(t + 0.5 * h, &self.tmp, &mut self.k3);
        axpy(&mut self.tmp, &self.y, h, &self.k3);
        sys.rhs_many(t + h, &self.tmp, &mut self.k4);
        let w = h / 6.0;
        for i in 0..self.y.len() {
            self.y[i] += w * (self.k1[i] + 2.0 * (self.k2[i] + self.k3[i]) + self.k4[i]);
        }
    }
}

impl<S: DynamicalSystem> Stepper for AxisMap<'_, S> {
    fn run(&mut self, steps: u64, mut acc: Option<&mut [f64]>) -> Result<(), LyapunovError> {
        // One allocation per stretch (a block), none per step.
        let mut r_log = vec![0.0; self.k];
        for _ in 0..steps {
            self.step(&mut r_log)?;
            if let Some(acc) = acc.as_deref_mut() {
                for (a, l) in acc.iter_mut().zip(r_log.iter()) {
                    *a += l;
                }
            }
        }
        Ok(())
    }

    fn steps(&self) -> u64 {
        self.steps
    }

    fn state(&self) -> &[f64] {
        &self.x
    }
}

/// `out = y + a k`.
#[inline]
fn axpy(out: &mut [f64], y: &[f64], a: f64, k: &[f64]) {
    for ((o, y), k) in out.iter_mut().zip(y).zip(k) {
        *o = y + a * k;
    }
}

/// Number of map steps covering `duration` (a whole number of steps of `h` is required).
pub(super) fn steps_of(duration: f64, h: f64, name: &'static str) -> Result<u64, LyapunovError> {
    let steps = (duration / h).round();
    if duration > 0.0 && steps < 1.0 {
        return Err(LyapunovError::InvalidSetting {
            name,
            reason: "is shorter than one map step",
        });
    }
    if ((steps * h) - duration).abs() > 1e-9 * duration.max(1.0) {
        return Err(LyapunovError::InvalidSetting {
            name,
            reason: "must be a whole number of map steps",
        });
    }
    Ok(steps as u64)
}

/// The paper's estimate from `x0` at `t0` with perturbation `delta` and map step `h`;
/// of `extras`, the escape bound (checked at the end of the transient and of every block)
/// and the time-scale check apply.
pub(super) fn estimate<S: DynamicalSystem>(
    sys: &S,
    t0: f64,
    x0: &[f64],
    s: &LyapunovSettings,
    delta: f64,
    h: f64,
    extras: FlowExtras,
) -> Result<LyapunovEstimate, LyapunovError> {
    let n = sys.dim();
    let k = s.columns(n);
    let block_len = s.t_average / s.blocks as f64;
    let transient_steps = steps_of(s.t_transient, h, "t_transient")?;
    let block_steps = steps_of(block_len, h, "t_average / blocks")?;
    if let Some(budget) = extras.map_step_budget {
        if transient_steps > budget || block_steps > budget {
            return Err(LyapunovError::InvalidSetting {
                name: "t_transient or t_average / blocks",
                reason: "needs more map steps in one stretch than the solver's max_steps \
                         (the budget of a stretch): shorten it or raise max_steps",
            });
        }
    }
    let plan = Plan {
        k,
        n,
        blocks: s.blocks,
        early_stop: s.early_stop,
        transient_steps,
        block_steps,
        h,
        t0,
        escape: extras.escape,
    };
    let check = |t: f64, x: &[f64]| {
        if extras.scale_check {
            check_block_scale(sys, t, x, block_steps as f64 * h)
        } else {
            Ok(())
        }
    };
    match sys.as_oscillator() {
        // The oscillator's lanes: the same bits, several times faster (module docs).
        Some(o) if n == 3 && k <= 3 => plan.drive(
            &mut super::lanes::OscillatorMap::new(o, t0, x0, k, delta, h),
            check,
        ),
        _ => {
            let mut map = AxisMap::new(sys, t0, x0, k, delta, h);
            map.name_rhs = extras.name_rhs;
            plan.drive(&mut map, check)
        }
    }
}

/// What a map estimate does with its steps: the transient, then blocks until the early stop
/// or the last block.
struct Plan {
    k: usize,
    n: usize,
    blocks: usize,
    early_stop: Option<super::EarlyStop>,
    transient_steps: u64,
    block_steps: u64,
    h: f64,
    t0: f64,
    escape: Option<EscapeBound>,
}

impl Plan {
    /// Drives `map`; `check(t, x)` runs once on the state after the transient.
    fn drive(
        &self,
        map: &mut impl Stepper,
        check: impl Fn(f64, &[f64]) -> Result<(), LyapunovError>,
    ) -> Result<LyapunovEstimate, LyapunovError> {
        let escape = self.escape.unwrap_or(EscapeBound::Absolute(f64::INFINITY));
        let t_of = |map: &dyn Stepper| self.t0 + map.steps() as f64 * self.h;
        let escaped = |map: &dyn Stepper, bound: f64| {
            let norm = max_abs(map.state());
            (norm > bound).then(|| LyapunovError::Escaped {
                t: t_of(map),
                norm,
                bound,
                so_far: None,
            })
        };
        let peak = max_abs(map.state());
        map.run(self.transient_steps, None)?;
        if let Some(e) = escaped(map, escape.during_transient()) {
            return Err(e);
        }
        check(t_of(map), map.state())?;
        let bound = escape.during_averaging(peak.max(max_abs(map.state())));
        let block_time = self.block_steps as f64 * self.h;
        let mut averages = BlockAverages::new(self.k, self.blocks, block_time);
        let mut averaged_steps = 0;
        let mut acc = vec![0.0; self.k];
        let stats = |map: &dyn Stepper| Stats {
            accepted: map.steps(),
            rejected: 0,
            // One right-hand side per state and stage.
            rhs_calls: map.steps() * 4 * (2 * self.n as u64 + 1),
        };
        while averages.used() < self.blocks {
            acc.fill(0.0);
            let block = map
                .run(self.block_steps, Some(&mut acc))
                .and_then(|()| escaped(map, bound).map_or(Ok(()), Err));
            if let Err(e) = block {
                return Err(if averages.used() > 0 {
                    e.with_so_far(|| averages.snapshot(stats(map), averaged_steps))
                } else {
                    e
                });
            }
            averaged_steps += self.block_steps;
            if averages.push(&acc, self.early_stop) {
                break;
            }
        }
        Ok(averages.finish(stats(map), averaged_steps))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::systems::Molaie;

    /// `ẋ = a x` (diagonal, linear): the map's exponents are `ln(RK4 amplification)/h`, exact
    /// for any δ since `G` is linear.
    struct Linear;
    impl DynamicalSystem for Linear {
        fn dim(&self) -> usize {
            2
        }
        fn rhs(&self, _t: f64, y: &[f64], dy: &mut [f64]) {
            dy[0] = 0.3 * y[0];
            dy[1] = -1.1 * y[1];
        }
    }

    fn rk4_rate(a: f64, h: f64) -> f64 {
        let z = a * h;
        (1.0 + z + z * z / 2.0 + z.powi(3) / 6.0 + z.powi(4) / 24.0).ln() / h
    }

    #[test]
    fn linear_map_exponents_are_the_rk4_amplification() {
        let s = LyapunovSettings {
            mode: super::super::Mode::Spectrum,
            t_transient: 1.0,
            t_average: 10.0,
            blocks: 5,
            early_stop: None,
            ..LyapunovSettings::perturbation()
        };
        let h = 0.01;
        let e = estimate(
            &Linear,
            0.0,
            &[1.0, 1.0],
            &s,
            1e-4,
            h,
            FlowExtras::default(),
        )
        .unwrap();
        // The central difference of a linear map is exact up to rounding: ε |x| / δ per step,
        // with |x| ≤ e^{0.3 · 11} ≈ 27 here, i.e. ≲ 3e-11.
        assert!((e.exponents[0] - rk4_rate(0.3, h)).abs() < 1e-9, "{e:?}");
        assert!((e.exponents[1] - rk4_rate(-1.1, h)).abs() < 1e-9, "{e:?}");
        // RK4's amplification is within O(h⁴) of the flow's exponent.
        assert!((e.exponents[0] - 0.3).abs() < 1e-8);
        assert_eq!(e.stats.accepted, 1100);
        assert_eq!(e.stats.rhs_calls, 1100 * 4 * 5);
    }

    #[test]
    fn frame_stays_orthonormal() {
        let sys = Molaie { a: 3.40 };
        let mut map = AxisMap::new(&sys, 0.0, &Molaie::X0, 3, 1e-4, 0.01);
        let mut r = [0.0; 3];
        for step in 0..20_000 {
            map.step(&mut r).unwrap();
            if step % 1000 == 999 {
                let q = map.frame();
                for a in 0..3 {
                    for b in 0..3 {
                        let dot: f64 = (0..3).map(|i| q[a * 3 + i] * q[b * 3 + i]).sum();
                        let want = if a == b { 1.0 } else { 0.0 };
                        assert!(
                            (dot - want).abs() < 1e-12,
                            "step {step}: <q{a}, q{b}> = {dot}"
                        );
                    }
                }
            }
        }
        assert!((map.t() - 200.0).abs() < 1e-12);
    }

    #[test]
    fn durations_must_be_whole_steps() {
        assert_eq!(steps_of(200.0, 0.005, "t").unwrap(), 40_000);
        assert!(steps_of(1.0025, 0.005, "t").is_err());
        assert!(steps_of(0.001, 0.005, "t").is_err());
        assert_eq!(steps_of(0.0, 0.005, "t").unwrap(), 0);
    }

    // The oscillator with its specialised kernels hidden: the generic map path.
    use crate::system::Unspecialised as Generic;

    fn oscillator(set: &[(crate::params::ParamName, f64)]) -> crate::model::Oscillator {
        let mut r = crate::params::RawParams::default();
        for (n, v) in set {
            r.set(*n, *v);
        }
        crate::model::Oscillator::new(r.check().unwrap())
    }

    #[test]
    fn the_oscillator_lanes_are_the_generic_map_bit_for_bit() {
        use crate::params::ParamName::{Omega, ZBa, ZMax, K1, K2};
        // P2 points: regular, the centre (λ1 ≈ 0) and chaotic (docs/methods.md §8), one
        // with constant deflections; the largest exponent and the whole spectrum; a start
        // off rest at t0 ≠ 0; the early stop and fixed blocks.
        let points = [
            oscillator(&[(K1, 0.65), (K2, 0.35), (Omega, 0.6)]),
            oscillator(&[(K1, 0.75), (K2, 0.25), (Omega, 0.6)]),
            oscillator(&[(K1, 0.83125), (K2, 0.1283), (Omega, 0.6)]),
            oscillator(&[(K1, 1.0), (K2, 0.1), (ZMax, 0.003), (ZBa, 0.002)]),
        ];
        for (i, o) in points.iter().enumerate() {
            for (mode, t0, x0) in [
                (super::super::Mode::Largest, 0.0, [0.0; 3]),
                (super::super::Mode::Spectrum, 1.25, [0.01, -0.02, 0.0005]),
            ] {
                let s = LyapunovSettings {
                    mode,
                    t_transient: 20.0,
                    t_average: 60.0,
                    blocks: 6,
                    early_stop: if i % 2 == 0 {
                        None
                    } else {
                        LyapunovSettings::paper().early_stop
                    },
                    ..LyapunovSettings::paper()
                };
                let lanes = estimate(o, t0, &x0, &s, 1e-4, 0.005, FlowExtras::default()).unwrap();
                let generic = estimate(
                    &Generic(*o),
                    t0,
                    &x0,
                    &s,
                    1e-4,
                    0.005,
                    FlowExtras::default(),
                )
                .unwrap();
                let bits = |e: &LyapunovEstimate| {
                    (
                        e.exponents
                            .iter()
                            .chain(&e.uncertainty)
                            .map(|v| v.to_bits())
                            .collect::<Vec<_>>(),
                        e.t_averaged.to_bits(),
                        e.stats,
                    )
                };
                assert_eq!(bits(&lanes), bits(&generic), "point {i}, {mode:?}");
            }
        }
    }

    #[test]
    fn a_diverging_oscillator_fails_alike_on_both_paths() {
        // From a displacement whose cube overflows, the first step is not finite: both
        // paths name the same time.
        let o = oscillator(&[]);
        let s = LyapunovSettings {
            t_transient: 0.0,
            t_average: 50.0,
            blocks: 5,
            early_stop: None,
            ..LyapunovSettings::paper()
        };
        let x0 = [1e110, 0.0, 0.0];
        let a = estimate(&o, 0.0, &x0, &s, 1e-4, 0.005, FlowExtras::default()).unwrap_err();
        let b = estimate(
            &Generic(o),
            0.0,
            &x0,
            &s,
            1e-4,
            0.005,
            FlowExtras::default(),
        )
        .unwrap_err();
        assert_eq!(a.to_string(), b.to_string());
        assert!(a.to_string().contains("diverged at t = 0.005"), "{a}");
    }
}
