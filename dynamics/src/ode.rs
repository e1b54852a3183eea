//! Dormand–Prince 5(4) integrator with adaptive steps, dense output and step statistics.
//!
//! Step-wise API in the manner of diffsol: [`Dopri5::step`] advances by one accepted step and
//! says why it stopped; [`Dopri5::interpolate`] evaluates the fourth-order continuous
//! extension of Hairer, Nørsett & Wanner (*Solving ODEs I*, §II.6) anywhere in the last step.
//! Step-size control is the PI controller of Hairer's `DOPRI5` code. All buffers are
//! allocated once in [`Dopri5::new`]; stepping allocates nothing.

use crate::system::DynamicalSystem;

// Butcher tableau of Dormand & Prince (1980), as in Hairer's DOPRI5.
const C2: f64 = 1.0 / 5.0;
const C3: f64 = 3.0 / 10.0;
const C4: f64 = 4.0 / 5.0;
const C5: f64 = 8.0 / 9.0;
const A21: f64 = 1.0 / 5.0;
const A31: f64 = 3.0 / 40.0;
const A32: f64 = 9.0 / 40.0;
const A41: f64 = 44.0 / 45.0;
const A42: f64 = -56.0 / 15.0;
const A43: f64 = 32.0 / 9.0;
const A51: f64 = 19372.0 / 6561.0;
const A52: f64 = -25360.0 / 2187.0;
const A53: f64 = 64448.0 / 6561.0;
const A54: f64 = -212.0 / 729.0;
const A61: f64 = 9017.0 / 3168.0;
const A62: f64 = -355.0 / 33.0;
const A63: f64 = 46732.0 / 5247.0;
const A64: f64 = 49.0 / 176.0;
const A65: f64 = -5103.0 / 18656.0;
const A71: f64 = 35.0 / 384.0;
const A73: f64 = 500.0 / 1113.0;
const A74: f64 = 125.0 / 192.0;
const A75: f64 = -2187.0 / 6784.0;
const A76: f64 = 11.0 / 84.0;
// Difference between the fifth- and fourth-order weights.
const E1: f64 = 71.0 / 57600.0;
const E3: f64 = -71.0 / 16695.0;
const E4: f64 = 71.0 / 1920.0;
const E5: f64 = -17253.0 / 339200.0;
const E6: f64 = 22.0 / 525.0;
const E7: f64 = -1.0 / 40.0;
// Dense-output coefficients (Shampine 1986, as in Hairer's DOPRI5).
const D1: f64 = -12715105075.0 / 11282082432.0;
const D3: f64 = 87487479700.0 / 32700410799.0;
const D4: f64 = -10690763975.0 / 1880347072.0;
const D5: f64 = 701980252875.0 / 199316789632.0;
const D6: f64 = -1453857185.0 / 822651844.0;
const D7: f64 = 69997945.0 / 29380423.0;

// Step-size controller constants of Hairer's DOPRI5.
const SAFETY: f64 = 0.9;
const FAC_MIN: f64 = 0.2;
const FAC_MAX: f64 = 10.0;
const BETA: f64 = 0.04;

/// Integration options. Construct with [`SolverOptions::default`] and adjust fields.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SolverOptions {
    /// Relative tolerance of the local error estimate.
    pub rtol: f64,
    /// Absolute tolerance of the local error estimate.
    pub atol: f64,
    /// Largest step allowed.
    pub h_max: f64,
    /// Initial step; `None` picks one with Hairer's heuristic.
    pub h_init: Option<f64>,
    /// Steps (accepted plus rejected) after which integration gives up.
    pub max_steps: u64,
    /// Control the local error on the first `m` components only (`None`: all). Companions
    /// that ride along with a reference trajectory (Lyapunov estimators) then take exactly
    /// the steps the reference alone would take.
    pub error_components: Option<usize>,
}

impl Default for SolverOptions {
    fn default() -> Self {
        Self {
            rtol: 1e-8,
            atol: 1e-10,
            h_max: 1.0,
            h_init: None,
            max_steps: 50_000_000,
            error_components: None,
        }
    }
}

/// Counters of the work done so far.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Stats {
    /// Accepted steps.
    pub accepted: u64,
    /// Rejected step attempts.
    pub rejected: u64,
    /// Calls of the right-hand side.
    pub rhs_calls: u64,
}

/// Why [`Dopri5::step`] returned.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StepStatus {
    /// One step was accepted; the stop time lies ahead.
    Accepted,
    /// The step was accepted and landed exactly on the stop time.
    ReachedStop,
}

/// Integration failures.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum OdeError {
    /// An option is out of range.
    #[error("invalid solver option {name}: {reason}")]
    InvalidOption {
        /// Option name.
        name: &'static str,
        /// Rule that was broken.
        reason: &'static str,
    },
    /// The initial state has the wrong length.
    #[error("state has length {got}, the system has dimension {expected}")]
    DimensionMismatch {
        /// System dimension.
        expected: usize,
        /// Length supplied.
        got: usize,
    },
    /// The step size fell below what floating point can resolve at `t`.
    #[error("step size {h:e} too small at t = {t}")]
    StepSizeTooSmall {
        /// Time of failure.
        t: f64,
        /// Last attempted step.
        h: f64,
    },
    /// The step budget is exhausted: [`SolverOptions::max_steps`] from the start, or the
    /// stretch's since [`Dopri5::allow_steps`] (the Lyapunov estimators' blocks).
    #[error("more than {steps} steps (the budget of this stretch) before t = {t}")]
    MaxStepsExceeded {
        /// Time reached.
        t: f64,
        /// The budget that ran out.
        steps: u64,
    },
    /// The state left the finite numbers (a trajectory that diverged), or a non-finite
    /// start was given.
    #[error("non-finite state at t = {t}")]
    NonFinite {
        /// Time of failure.
        t: f64,
    },
    /// The right-hand side returned a NaN or an infinity at a finite state: a property of
    /// the system (a logarithm or square root outside its domain, a division by zero), not
    /// of the integration.
    #[error(
        "the right-hand side returned {value} for component {component} at t = {t} from a \
         finite state"
    )]
    NonFiniteRhs {
        /// Time of the evaluation.
        t: f64,
        /// Index of the first non-finite component of the derivative.
        component: usize,
        /// The value it returned.
        value: f64,
    },
}

/// The first non-finite component of `v` and its value.
pub(crate) fn first_non_finite(v: &[f64]) -> Option<(usize, f64)> {
    v.iter().position(|x| !x.is_finite()).map(|i| (i, v[i]))
}

/// Companions riding along with a reference trajectory of dimension `n` in the first `n`
/// components (the Lyapunov estimators' augmented system), whose frame the step-size
/// control is to keep accurate ([`Dopri5::control_companions`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CompanionControl {
    /// Dimension of the reference; the companions follow it, `n` components each.
    pub n: usize,
    /// Frame columns.
    pub columns: usize,
    /// `Some(δ)`: each column is a pair of perturbed copies `x ± δ q` (the column is their
    /// difference over `2δ`); `None`: the companions are the tangent columns themselves.
    pub paired_delta: Option<f64>,
}

/// An explicit Dormand–Prince 5(4) integrator owning its system and work buffers.
#[derive(Debug, Clone)]
pub struct Dopri5<S> {
    sys: S,
    opts: SolverOptions,
    n: usize,
    t: f64,
    t_prev: f64,
    t_stop: f64,
    h: f64,
    h_last: f64,
    y: Vec<f64>,
    y_prev: Vec<f64>,
    /// Stage derivatives; `k[0]` holds `f(t, y)` (first-same-as-last).
    k: [Vec<f64>; 7],
    ytmp: Vec<f64>,
    ynew: Vec<f64>,
    /// Dense-output coefficients of the last accepted step.
    cont: [Vec<f64>; 5],
    /// `ln(fac_old)` of Hairer's controller, `fac_old = max(err, 1e-4)` of the last accepted
    /// step, kept as its logarithm (taken there already): `pow_positive(fac_old, β)` is
    /// `exp(β ln fac_old)` bit for bit.
    ln_fac_old: f64,
    last_rejected: bool,
    stats: Stats,
    /// Step attempts after which [`Dopri5::step`] gives up (`max_steps` from the start
    /// unless [`Dopri5::allow_steps`] moved it).
    step_limit: u64,
    /// The budget `step_limit` was set from (`max_steps`, or the last `allow_steps`).
    step_budget: u64,
    companions: Option<CompanionControl>,
}

impl<S: DynamicalSystem> Dopri5<S> {
    /// Prepares to integrate `sys` from `(t0, y0)`. The stop time starts at `+∞`.
    pub fn new(sys: S, t0: f64, y0: &[f64], opts: SolverOptions) -> Result<Self, OdeError> {
        validate(&opts)?;
        let n = sys.dim();
        if y0.len() != n {
            return Err(OdeError::DimensionMismatch {
                expected: n,
                got: y0.len(),
            });
        }
        if !t0.is_finite() || y0.iter().any(|v| !v.is_finite()) {
            return Err(OdeError::NonFinite { t: t0 });
        }
        let v = || vec![0.0; n];
        let mut s = Self {
            sys,
            opts,
            n,
            t: t0,
            t_prev: t0,
            t_stop: f64::INFINITY,
            h: 0.0,
            h_last: 0.0,
            y: y0.to_vec(),
            y_prev: y0.to_vec(),
            k: [v(), v(), v(), v(), v(), v(), v()],
            ytmp: v(),
            ynew: v(),
            cont: [y0.to_vec(), v(), v(), v(), v()],
            ln_fac_old: crate::elementary::ln(1e-4),
            last_rejected: false,
            stats: Stats::default(),
            step_limit: opts.max_steps,
            step_budget: opts.max_steps,
            companions: None,
        };
        s.sys.rhs(s.t, &s.y, &mut s.k[0]);
        s.stats.rhs_calls += 1;
        if let Some((component, value)) = first_non_finite(&s.k[0]) {
            return Err(OdeError::NonFiniteRhs {
                t: t0,
                component,
                value,
            });
        }
        s.h = match opts.h_init {
            Some(h) => h.min(opts.h_max),
            None => s.initial_step(),
        };
        Ok(s)
    }

    /// Sets the time that no step will pass; the step that reaches it returns
    /// [`StepStatus::ReachedStop`]. Must lie ahead of the current time.
    pub fn set_stop_time(&mut self, t_stop: f64) {
        self.t_stop = t_stop;
    }

    /// Allows `more` step attempts from now on (instead of `max_steps` from the start), so
    /// that a long run can budget its steps per stretch (the Lyapunov estimators do it per
    /// block).
    pub fn allow_steps(&mut self, more: u64) {
        self.step_limit = (self.stats.accepted + self.stats.rejected).saturating_add(more);
        self.step_budget = more;
    }

    /// Makes the local error control watch the frame of the companions too: for every frame
    /// component its error (for perturbed pairs the difference of the two copies' errors
    /// over `2δ`) against `atol + rtol |q_i|`, beside the components that
    /// [`SolverOptions::error_components`] selects. Without it, once the reference settles
    /// below `atol` (a decaying trajectory) the steps grow to `h_max` and nothing keeps the
    /// linearised flow accurate. Meant for `error_components = Some(c.n)` (the reference
    /// alone besides the frame); with all components controlled the raw companions count
    /// twice.
    pub fn control_companions(&mut self, c: CompanionControl) {
        self.companions = Some(c);
    }

    /// Current time (end of the last accepted step).
    pub fn t(&self) -> f64 {
        self.t
    }

    /// Start of the last accepted step.
    pub fn t_prev(&self) -> f64 {
        self.t_prev
    }

    /// Current state.
    pub fn y(&self) -> &[f64] {
        &self.y
    }

    /// State at the start of the last accepted step.
    pub fn y_prev(&self) -> &[f64] {
        &self.y_prev
    }

    /// Length of the last accepted step (0 before the first).
    pub fn last_step(&self) -> f64 {
        self.h_last
    }

    /// Work counters so far.
    pub fn stats(&self) -> Stats {
        self.stats
    }

    /// The system being integrated.
    pub fn system(&self) -> &S {
        &self.sys
    }

    /// Replaces the current state (for example to renormalise perturbed copies) and
    /// re-evaluates the derivative there. Dense output of the last step becomes invalid.
    pub fn reset_state(&mut self, y: &[f64]) {
        self.y.copy_from_slice(y);
        self.y_prev.copy_from_slice(y);
        self.t_prev = self.t;
        self.cont[0].copy_from_slice(y);
        for c in &mut self.cont[1..] {
            c.fill(0.0);
        }
        self.sys.rhs(self.t, &self.y, &mut self.k[0]);
        self.stats.rhs_calls += 1;
    }

    /// Advances by one accepted step, never passing the stop time.
    pub fn step(&mut self) -> Result<StepStatus, OdeError> {
        let expo = 0.2 - BETA * 0.75;
        loop {
            if self.stats.accepted + self.stats.rejected >= self.step_limit {
                return Err(OdeError::MaxStepsExceeded {
                    t: self.t,
                    steps: self.step_budget,
                });
            }
            let mut h = self.h.min(self.opts.h_max);
            let remaining = self.t_stop - self.t;
            let mut hits_stop = false;
            if h >= remaining {
                h = remaining;
                hits_stop = true;
            } else if h > 0.5 * remaining {
                // Split what is left evenly rather than leave a sliver for the last step.
                h = 0.5 * remaining;
            }
            if !(h > 0.0) || self.t + h == self.t {
                return Err(OdeError::StepSizeTooSmall { t: self.t, h });
            }
            self.stages(h);
            let err = self.error_norm();
            if !err.is_finite() {
                if self.ynew.iter().any(|v| !v.is_finite()) && h < 1e-12 * self.t.abs().max(1.0) {
                    return Err(self.non_finite_cause());
                }
                // A non-finite trial is treated as a failed step: shrink hard and retry.
                self.stats.rejected += 1;
                self.h = h * FAC_MIN;
                self.last_rejected = true;
                continue;
            }
            // `pow_positive(x, y)` is `exp(y ln x)`: the logarithm of `err` serves this
            // step's factor and, kept as `ln_fac_old`, the next step's.
            let ln_err = crate::elementary::ln(err);
            let fac11 = crate::elementary::exp(expo * ln_err);
            if err <= 1.0 {
                let mut fac = fac11 / crate::elementary::exp(BETA * self.ln_fac_old);
                fac = (fac / SAFETY).clamp(1.0 / FAC_MAX, 1.0 / FAC_MIN);
                let mut h_new = h / fac;
                if self.last_rejected {
                    h_new = h_new.min(h);
                }
                self.ln_fac_old = if err >= 1e-4 {
                    ln_err
                } else {
                    crate::elementary::ln(1e-4)
                };
                self.accept(h, hits_stop);
                self.h = h_new;
                self.last_rejected = false;
                self.stats.accepted += 1;
                return Ok(if hits_stop {
                    StepStatus::ReachedStop
                } else {
                    StepStatus::Accepted
                });
            }
            self.stats.rejected += 1;
            self.h = h / (fac11 / SAFETY).min(1.0 / FAC_MIN);
            self.last_rejected = true;
        }
    }

    /// Why a step failed with non-finite values at a vanishing step size: the derivative at
    /// the current (finite) state or at a stage point next to it is non-finite — the
    /// right-hand side's doing — or else the state itself ran off.
    fn non_finite_cause(&self) -> OdeError {
        if let Some((component, value)) = first_non_finite(&self.k[0]) {
            return OdeError::NonFiniteRhs {
                t: self.t,
                component,
                value,
            };
        }
        // The stage points k2..k6 are evaluated at lie within h (< 1e-12 |t|) of the state:
        // a non-finite derivative there is the right-hand side's too. Not k7: it is evaluated
        // at the new state, which is non-finite whenever this is asked.
        for k in &self.k[1..6] {
            if let Some((component, value)) = first_non_finite(k) {
                return OdeError::NonFiniteRhs {
                    t: self.t,
                    component,
                    value,
                };
            }
        }
        OdeError::NonFinite { t: self.t }
    }

    /// Integrates up to `t_end` (setting it as the stop time), returning a copy of the final
    /// state (a copy, so that the integrator can be asked for `t()` or stepped on while the
    /// state is held).
    pub fn integrate_to(&mut self, t_end: f64) -> Result<Vec<f64>, OdeError> {
        self.set_stop_time(t_end);
        while self.t < t_end {
            self.step()?;
        }
        Ok(self.y.clone())
    }

    /// Writes the dense-output state at `t ∈ [t_prev, t]` into `out`.
    pub fn interpolate(&self, t: f64, out: &mut [f64]) {
        let (th, th1) = self.theta(t);
        for (i, o) in out.iter_mut().enumerate().take(self.n) {
            *o = self.dense(i, th, th1);
        }
    }

    /// Dense-output value of component `i` at `t ∈ [t_prev, t]`.
    pub fn interpolate_component(&self, t: f64, i: usize) -> f64 {
        let (th, th1) = self.theta(t);
        self.dense(i, th, th1)
    }

    fn theta(&self, t: f64) -> (f64, f64) {
        let h = self.t - self.t_prev;
        let th = if h > 0.0 { (t - self.t_prev) / h } else { 0.0 };
        (th, 1.0 - th)
    }

    #[inline]
    fn dense(&self, i: usize, th: f64, th1: f64) -> f64 {
        let c = &self.cont;
        c[0][i] + th * (c[1][i] + th1 * (c[2][i] + th * (c[3][i] + th1 * c[4][i])))
    }

    fn stages(&mut self, h: f64) {
        // Every buffer re-sliced to `n`, so that the loops carry no bounds checks; the
        // arithmetic is the textbook order of Hairer's DOPRI5, operation for operation.
        let (t, n) = (self.t, self.n);
        let y = &self.y[..n];
        let [k1, k2, k3, k4, k5, k6, k7] = &mut self.k;
        let (k1, k2, k3, k4, k5, k6, k7) = (
            &mut k1[..n],
            &mut k2[..n],
            &mut k3[..n],
            &mut k4[..n],
            &mut k5[..n],
            &mut k6[..n],
            &mut k7[..n],
        );
        let yt = &mut self.ytmp[..n];
        for i in 0..n {
            yt[i] = y[i] + h * A21 * k1[i];
        }
        self.sys.rhs(t + C2 * h, yt, k2);
        for i in 0..n {
            yt[i] = y[i] + h * (A31 * k1[i] + A32 * k2[i]);
        }
        self.sys.rhs(t + C3 * h, yt, k3);
        for i in 0..n {
            yt[i] = y[i] + h * (A41 * k1[i] + A42 * k2[i] + A43 * k3[i]);
        }
        self.sys.rhs(t + C4 * h, yt, k4);
        for i in 0..n {
            yt[i] = y[i] + h * (A51 * k1[i] + A52 * k2[i] + A53 * k3[i] + A54 * k4[i]);
        }
        self.sys.rhs(t + C5 * h, yt, k5);
        for i in 0..n {
            yt[i] =
                y[i] + h * (A61 * k1[i] + A62 * k2[i] + A63 * k3[i] + A64 * k4[i] + A65 * k5[i]);
        }
        self.sys.rhs(t + h, yt, k6);
        let yn = &mut self.ynew[..n];
        for i in 0..n {
            yn[i] =
                y[i] + h * (A71 * k1[i] + A73 * k3[i] + A74 * k4[i] + A75 * k5[i] + A76 * k6[i]);
        }
        self.sys.rhs(t + h, yn, k7);
        self.stats.rhs_calls += 6;
        // The error estimate goes into ytmp, no longer needed as a stage argument.
        for i in 0..n {
            yt[i] =
                h * (E1 * k1[i] + E3 * k3[i] + E4 * k4[i] + E5 * k5[i] + E6 * k6[i] + E7 * k7[i]);
        }
    }

    fn error_norm(&self) -> f64 {
        let m = self.opts.error_components.unwrap_or(self.n).min(self.n);
        let (atol, rtol) = (self.opts.atol, self.opts.rtol);
        let mut sum = 0.0;
        for ((&y, &yn), &err) in self.y[..m].iter().zip(&self.ynew[..m]).zip(&self.ytmp[..m]) {
            let sk = atol + rtol * y.abs().max(yn.abs());
            let e = err / sk;
            sum += e * e;
        }
        let Some(c) = self.companions else {
            return (sum / m as f64).sqrt();
        };
        let (n, mut count) = (c.n, m);
        for j in 0..c.columns {
            for i in 0..n {
                let (e, v, v_old) = match c.paired_delta {
                    Some(d) => {
                        let (p, q) = (n + 2 * j * n + i, n + (2 * j + 1) * n + i);
                        let w = 0.5 / d;
                        (
                            (self.ytmp[p] - self.ytmp[q]) * w,
                            (self.ynew[p] - self.ynew[q]) * w,
                            (self.y[p] - self.y[q]) * w,
                        )
                    }
                    None => {
                        let p = n + j * n + i;
                        (self.ytmp[p], self.ynew[p], self.y[p])
                    }
                };
                let sk = self.opts.atol + self.opts.rtol * v.abs().max(v_old.abs());
                sum += (e / sk).powi(2);
                count += 1;
            }
        }
        (sum / count as f64).sqrt()
    }

    fn accept(&mut self, h: f64, hits_stop: bool) {
        let n = self.n;
        let [k1, _, k3, k4, k5, k6, k7] = &self.k;
        let (k1, k3, k4, k5, k6, k7) = (&k1[..n], &k3[..n], &k4[..n], &k5[..n], &k6[..n], &k7[..n]);
        let [c0, c1, c2, c3, c4] = &mut self.cont;
        let (c0, c1, c2, c3, c4) = (
            &mut c0[..n],
            &mut c1[..n],
            &mut c2[..n],
            &mut c3[..n],
            &mut c4[..n],
        );
        let (y, ynew) = (&self.y[..n], &self.ynew[..n]);
        for i in 0..n {
            let ydiff = ynew[i] - y[i];
            let bspl = h * k1[i] - ydiff;
            c0[i] = y[i];
            c1[i] = ydiff;
            c2[i] = bspl;
            c3[i] = ydiff - h * k7[i] - bspl;
            c4[i] =
                h * (D1 * k1[i] + D3 * k3[i] + D4 * k4[i] + D5 * k5[i] + D6 * k6[i] + D7 * k7[i]);
        }
        // y_prev ← y ← ynew by swapping the buffers (ynew's old contents are overwritten
        // by the next step's stages before anything reads them).
        std::mem::swap(&mut self.y_prev, &mut self.y);
        std::mem::swap(&mut self.y, &mut self.ynew);
        self.t_prev = self.t;
        self.t = if hits_stop { self.t_stop } else { self.t + h };
        self.h_last = h;
        self.k.swap(0, 6);
    }

    fn initial_step(&mut self) -> f64 {
        // Hairer, Nørsett & Wanner, Solving ODEs I, §II.4 (routine HINIT).
        let n = self.opts.error_components.unwrap_or(self.n).min(self.n);
        let (atol, rtol) = (self.opts.atol, self.opts.rtol);
        let (mut dnf, mut dny) = (0.0, 0.0);
        for i in 0..n {
            let sk = atol + rtol * self.y[i].abs();
            dnf += (self.k[0][i] / sk).powi(2);
            dny += (self.y[i] / sk).powi(2);
        }
        let mut h = if dnf <= 1e-10 || dny <= 1e-10 {
            1e-6
        } else {
            (dny / dnf).sqrt() * 0.01
        };
        h = h.min(self.opts.h_max);
        for i in 0..self.n {
            self.ytmp[i] = self.y[i] + h * self.k[0][i];
        }
        let [k1, k2, ..] = &mut self.k;
        self.sys.rhs(self.t + h, &self.ytmp, k2);
        self.stats.rhs_calls += 1;
        let mut der2: f64 = 0.0;
        for i in 0..n {
            let sk = atol + rtol * self.y[i].abs();
            der2 += ((k2[i] - k1[i]) / sk).powi(2);
        }
        let der2 = der2.sqrt() / h;
        let der12 = der2.abs().max(dnf.sqrt());
        let h1 = if der12 <= 1e-15 {
            (h * 1e-3).max(1e-6)
        } else {
            crate::elementary::pow_positive(0.01 / der12, 0.2)
        };
        (100.0 * h).min(h1).min(self.opts.h_max)
    }
}

fn validate(o: &SolverOptions) -> Result<(), OdeError> {
    let bad = |name, reason| Err(OdeError::InvalidOption { name, reason });
    if !(o.rtol > 0.0 && o.rtol < 1.0) {
        return bad("rtol", "must lie in (0, 1)");
    }
    if !(o.atol > 0.0 && o.atol.is_finite()) {
        return bad("atol", "must be positive and finite");
    }
    if !(o.h_max > 0.0) {
        return bad("h_max", "must be positive");
    }
    if let Some(h) = o.h_init {
        if !(h > 0.0 && h.is_finite()) {
            return bad("h_init", "must be positive and finite");
        }
    }
    if o.max_steps == 0 {
        return bad("max_steps", "must be at least 1");
    }
    if o.error_components == Some(0) {
        return bad("error_components", "must be at least 1");
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    /// `ẏ = −y` and the harmonic oscillator `x'' = −x`, both with exact solutions.
    struct Linear;
    impl DynamicalSystem for Linear {
        fn dim(&self) -> usize {
            3
        }
        fn rhs(&self, _t: f64, y: &[f64], dy: &mut [f64]) {
            dy[0] = -y[0];
            dy[1] = y[2];
            dy[2] = -y[1];
        }
    }

    /// Non-autonomous scalar problem `y' = y cos t`, `y = exp(sin t)`.
    struct ExpSin;
    impl DynamicalSystem for ExpSin {
        fn dim(&self) -> usize {
            1
        }
        fn rhs(&self, t: f64, y: &[f64], dy: &mut [f64]) {
            dy[0] = y[0] * t.cos();
        }
    }

    fn fixed_step_error(h: f64) -> f64 {
        let opts = SolverOptions {
            rtol: 0.5,
            atol: 1e3,
            h_max: h,
            h_init: Some(h),
            ..Default::default()
        };
        let mut s = Dopri5::new(ExpSin, 0.0, &[1.0], opts).unwrap();
        s.integrate_to(2.0).unwrap();
        (s.y()[0] - 2f64.sin().exp()).abs()
    }

    #[test]
    fn observed_order_is_five() {
        // Huge tolerances make every step accepted at h = h_max: a fixed-step run.
        let e1 = fixed_step_error(0.1);
        let e2 = fixed_step_error(0.05);
        let e3 = fixed_step_error(0.025);
        let p1 = (e1 / e2).log2();
        let p2 = (e2 / e3).log2();
        assert!((p1 - 5.0).abs() < 0.35, "order {p1}");
        assert!((p2 - 5.0).abs() < 0.35, "order {p2}");
    }

    #[test]
    fn global_error_is_a_small_multiple_of_tolerance() {
        for &tol in &[1e-6, 1e-8, 1e-10] {
            let opts = SolverOptions {
                rtol: tol,
                atol: tol,
                ..Default::default()
            };
            let mut s = Dopri5::new(Linear, 0.0, &[1.0, 0.0, 1.0], opts).unwrap();
            let t_end = 10.0;
            s.integrate_to(t_end).unwrap();
            let exact = [(-t_end).exp(), t_end.sin(), t_end.cos()];
            let err = s
                .y()
                .iter()
                .zip(exact)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            // Local error per step is ≤ tol; over ~10 oscillation radians the global error
            // of a tolerance-proportional controller stays within a small multiple.
            assert!(err < 20.0 * tol, "tol {tol}: error {err}");
            assert_eq!(s.t(), t_end);
        }
    }

    #[test]
    fn dense_output_is_accurate_inside_steps() {
        let opts = SolverOptions {
            rtol: 1e-10,
            atol: 1e-12,
            ..Default::default()
        };
        let mut s = Dopri5::new(ExpSin, 0.0, &[1.0], opts).unwrap();
        s.set_stop_time(5.0);
        let mut worst: f64 = 0.0;
        while s.step().unwrap() == StepStatus::Accepted {
            for j in 1..10 {
                let t = s.t_prev() + (s.t() - s.t_prev()) * j as f64 / 10.0;
                worst = worst.max((s.interpolate_component(t, 0) - t.sin().exp()).abs());
            }
        }
        assert!(worst < 1e-8, "dense output error {worst}");
    }

    #[test]
    fn stats_count_every_rhs_call() {
        let mut s = Dopri5::new(Linear, 0.0, &[1.0, 0.0, 1.0], SolverOptions::default()).unwrap();
        s.integrate_to(3.0).unwrap();
        let st = s.stats();
        // 1 initial derivative + 1 for the initial-step heuristic + 6 per attempt (FSAL).
        assert_eq!(st.rhs_calls, 2 + 6 * (st.accepted + st.rejected));
        // Snapshot of the step controller on this problem: a change here is a change of
        // step-size control and should be reviewed.
        assert_eq!((st.accepted, st.rejected), (41, 1), "{st:?}");
    }

    #[test]
    fn rejects_bad_options_and_states() {
        let o = SolverOptions {
            rtol: 0.0,
            ..Default::default()
        };
        assert!(matches!(
            Dopri5::new(Linear, 0.0, &[0.0; 3], o),
            Err(OdeError::InvalidOption { name: "rtol", .. })
        ));
        assert!(matches!(
            Dopri5::new(Linear, 0.0, &[0.0; 2], SolverOptions::default()),
            Err(OdeError::DimensionMismatch { .. })
        ));
        assert!(matches!(
            Dopri5::new(Linear, 0.0, &[f64::NAN, 0.0, 0.0], SolverOptions::default()),
            Err(OdeError::NonFinite { .. })
        ));
    }

    /// `ẋ = √y, ẏ = −1` from `y = 1`: the square root's domain ends at `t = 1`; the error
    /// names the right-hand side, the component and the time, at the start as on the way.
    #[test]
    fn a_right_hand_side_that_returns_nan_is_named() {
        struct Root;
        impl DynamicalSystem for Root {
            fn dim(&self) -> usize {
                2
            }
            fn rhs(&self, _t: f64, y: &[f64], dy: &mut [f64]) {
                dy[0] = y[1].sqrt();
                dy[1] = -1.0;
            }
        }
        let e = Dopri5::new(Root, 0.0, &[0.0, -1.0], SolverOptions::default())
            .err()
            .unwrap();
        assert_eq!(
            e.to_string(),
            "the right-hand side returned NaN for component 0 at t = 0 from a finite state"
        );
        let mut s = Dopri5::new(Root, 0.0, &[0.0, 1.0], SolverOptions::default()).unwrap();
        match s.integrate_to(10.0) {
            Err(OdeError::NonFiniteRhs {
                t,
                component: 0,
                value,
            }) => assert!(value.is_nan() && (t - 1.0).abs() < 1e-6, "t = {t}"),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn max_steps_is_enforced() {
        let o = SolverOptions {
            max_steps: 5,
            h_max: 0.01,
            ..Default::default()
        };
        let mut s = Dopri5::new(Linear, 0.0, &[1.0, 0.0, 1.0], o).unwrap();
        assert!(matches!(
            s.integrate_to(1.0),
            Err(OdeError::MaxStepsExceeded { .. })
        ));
    }

    #[test]
    fn reset_state_restarts_cleanly() {
        let mut s = Dopri5::new(Linear, 0.0, &[1.0, 0.0, 1.0], SolverOptions::default()).unwrap();
        s.integrate_to(1.0).unwrap();
        s.reset_state(&[2.0, 0.0, 1.0]);
        s.integrate_to(2.0).unwrap();
        assert_relative_eq!(s.y()[0], 2.0 * (-1.0f64).exp(), max_relative = 1e-7);
    }
}
