//! Lyapunov exponents by the Benettin/Wolf method (docs/methods.md §3), with the Jacobian estimated from
//! perturbed trajectories (Balcerzak et al. 2018; valid across the non-smooth switches of the
//! friction model) or, for systems that provide one, from the exact variational equations.
//!
//! The reference trajectory and its companions (perturbed copies or tangent vectors) are one
//! augmented system, so every companion is advanced with exactly the integrator step of the
//! reference. After every accepted step the companions' frame is re-orthonormalised
//! (modified Gram–Schmidt, positive diagonal), `ln R_kk` is accumulated after the transient,
//! and the companions are reset around the reference.

use crate::ode::{Dopri5, OdeError, SolverOptions, StepStatus};
use crate::system::DynamicalSystem;

mod builder;
mod lanes;
mod map;
mod settings;
mod uncertainty;

pub use builder::{Lyapunov, Preset};
pub use settings::{
    EarlyStop, ErrorControl, LyapunovError, LyapunovSettings, Method, Mode, OverrideError,
    PAPER_DELTA, PAPER_MAP_STEP,
};
use uncertainty::BlockAverages;
pub use uncertainty::{interval, verdict, LyapunovEstimate, Verdict, NEUTRAL_GROWTH};

/// Largest state dimension supported by the exact tangent method (stack buffer for `J`).
pub const MAX_TANGENT_DIM: usize = 16;

/// Steps after which the frame is re-orthonormalised even if no column has grown much,
/// so that columns cannot drift towards each other unnoticed.
const MAX_STEPS_BETWEEN: usize = 32;

/// The reference trajectory plus its companions as one system of dimension `n (1 + m)`.
#[derive(Debug, Clone)]
pub struct Augmented<S> {
    sys: S,
    n: usize,
    /// Number of companions (perturbed copies, or tangent columns).
    m: usize,
    tangent: bool,
}

impl<S: DynamicalSystem> Augmented<S> {
    /// The wrapped system.
    pub fn inner(&self) -> &S {
        &self.sys
    }

    /// Dimension of the wrapped system; the reference occupies `y[..n]`.
    pub fn inner_dim(&self) -> usize {
        self.n
    }
}

impl<S: DynamicalSystem> DynamicalSystem for Augmented<S> {
    fn dim(&self) -> usize {
        self.n * (1 + self.m)
    }

    fn rhs(&self, t: f64, y: &[f64], dy: &mut [f64]) {
        let n = self.n;
        if !self.tangent {
            // Reference and perturbed copies are states of the same system.
            self.sys.rhs_many(t, y, dy);
            return;
        }
        let (x, rest) = y.split_at(n);
        let (dx, drest) = dy.split_at_mut(n);
        self.sys.rhs(t, x, dx);
        {
            let mut jac = [0.0; MAX_TANGENT_DIM * MAX_TANGENT_DIM];
            self.sys.jacobian(t, x, &mut jac[..n * n]);
            for (col, dcol) in rest.chunks_exact(n).zip(drest.chunks_exact_mut(n)) {
                for i in 0..n {
                    dcol[i] = (0..n).map(|j| jac[i * n + j] * col[j]).sum();
                }
            }
        }
    }
}

/// Drives an estimate with the integrator options `solver`. `observe` is called after every
/// accepted step with the integrator, before the companions are reset, so that other
/// quantities (the sticking time) can be measured on the reference trajectory `y[..n]` of
/// the same integration; integration runs at least until `t_min_end`. The oscillator's
/// evaluations (`crate::eval`) use it; users go through [`Lyapunov`], which adds the frame
/// control, the escape bound and the time-scale check.
pub(crate) fn estimate<S: DynamicalSystem>(
    sys: S,
    t0: f64,
    x0: &[f64],
    s: &LyapunovSettings,
    solver: &SolverOptions,
    t_min_end: f64,
    observe: impl FnMut(&Dopri5<Augmented<S>>),
) -> Result<LyapunovEstimate, LyapunovError> {
    estimate_flow(
        sys,
        t0,
        x0,
        s,
        solver,
        t_min_end,
        observe,
        FlowExtras::default(),
    )
}

/// What the builder adds to [`estimate`]: the companions' frame in the step-size control,
/// a stop once the exponent is known to a relative precision, the escape bound, and the
/// check of the blocks against the system's own time scale.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(crate) struct FlowExtras {
    /// Control the local error of the frame too ([`Dopri5::control_companions`]).
    pub frame_control: bool,
    /// Stop once the 95 % interval's half-width is below this fraction of `|λ1|`.
    pub precision: Option<Precision>,
    /// When the trajectory counts as escaped.
    pub escape: Option<EscapeBound>,
    /// Refuse blocks shorter than `1 / max_j |∂f/∂y_j|` at the start of the averaging.
    pub scale_check: bool,
    /// The paper's map: refuse a stretch (transient, block) of more steps than this.
    pub map_step_budget: Option<u64>,
    /// Refuse dimensions above [`MAX_DENSE_DIM`] for the paper's map and the spectrum.
    pub dim_check: bool,
    /// Name a right-hand side that returns NaN/∞ at a finite state (`RhsNotFinite`)
    /// instead of calling it a divergence; off for the oscillator's evaluations, whose
    /// errors keep their wording.
    pub name_rhs: bool,
}

/// Largest dimension the builder accepts for the paper's map (2n + 1 states of n) and for
/// the whole spectrum (n² frame entries): their memory grows as n², and an allocation that
/// fails aborts the process instead of returning an error.
pub const MAX_DENSE_DIM: usize = 1000;

/// A stop on the relative precision of `λ1`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Precision {
    /// Blocks always averaged.
    pub min_blocks: usize,
    /// Half-width of the 95 % Student-t interval over `|λ1|`.
    pub relative: f64,
}

/// The bound on `max |y_i|` of the trajectory past which it counts as escaped.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum EscapeBound {
    /// This factor times the largest `max |y_i|` of the start and the transient (at least
    /// 1), checked during the averaging: an orbit that grows a thousandfold beyond where it
    /// has been is leaving. The builder's default, with factor [`ESCAPE_FACTOR`].
    Relative(f64),
    /// A fixed bound, checked from the start (`f64::INFINITY`: never).
    Absolute(f64),
}

/// The default [`EscapeBound::Relative`] factor.
pub const ESCAPE_FACTOR: f64 = 1e3;

impl EscapeBound {
    /// The bound in force during the transient.
    fn during_transient(self) -> f64 {
        match self {
            EscapeBound::Relative(_) => f64::INFINITY,
            EscapeBound::Absolute(b) => b,
        }
    }

    /// The bound in force during the averaging, after a transient that reached `peak`.
    fn during_averaging(self, peak: f64) -> f64 {
        match self {
            EscapeBound::Relative(f) => f * peak.max(1.0),
            EscapeBound::Absolute(b) => b,
        }
    }
}

/// `max |y_i|`.
pub(crate) fn max_abs(y: &[f64]) -> f64 {
    y.iter().fold(0.0, |m: f64, v| m.max(v.abs()))
}

/// The system's own time scale at `(t, y)`: `1 / max_j |∂f/∂y_j|` (Euclidean norm of each
/// column of the Jacobian, by forward differences along the axes), the time in which the
/// fastest linearised motion there changes a perturbation by its own size. It does not
/// depend on where the state is (an offset of the state, or a fixed point away from the
/// origin, leaves it alone); `None` where the Jacobian vanishes or is not finite.
pub(crate) fn own_time_scale<S: DynamicalSystem>(sys: &S, t: f64, y: &[f64]) -> Option<f64> {
    let n = y.len();
    let mut f0 = vec![0.0; n];
    sys.rhs(t, y, &mut f0);
    let (mut shifted, mut f1) = (y.to_vec(), vec![0.0; n]);
    let mut rate: f64 = 0.0;
    for j in 0..n {
        let eps = 1e-7 * y[j].abs().max(1.0);
        shifted[j] = y[j] + eps;
        sys.rhs(t, &shifted, &mut f1);
        shifted[j] = y[j];
        let col = f1
            .iter()
            .zip(&f0)
            .map(|(a, b)| (a - b) * (a - b))
            .sum::<f64>()
            .sqrt()
            / eps;
        if !col.is_finite() {
            return None;
        }
        rate = rate.max(col);
    }
    (rate > 0.0).then(|| 1.0 / rate)
}

/// [`LyapunovError::TooShort`] if blocks of `block` are shorter than the system's own
/// time scale at `(t, y)`.
pub(crate) fn check_block_scale<S: DynamicalSystem>(
    sys: &S,
    t: f64,
    y: &[f64],
    block: f64,
) -> Result<(), LyapunovError> {
    match own_time_scale(sys, t, y) {
        Some(scale) if block < scale => Err(LyapunovError::TooShort { block, scale }),
        _ => Ok(()),
    }
}

#[allow(clippy::too_many_arguments)]
pub(crate) fn estimate_flow<S: DynamicalSystem>(
    sys: S,
    t0: f64,
    x0: &[f64],
    s: &LyapunovSettings,
    solver: &SolverOptions,
    t_min_end: f64,
    mut observe: impl FnMut(&Dopri5<Augmented<S>>),
    extras: FlowExtras,
) -> Result<LyapunovEstimate, LyapunovError> {
    s.validate()?;
    let n = sys.dim();
    check_start(n, t0, x0)?;
    let k = s.columns(n);
    if extras.dim_check && k > 1 && n > MAX_DENSE_DIM {
        return Err(LyapunovError::InvalidSetting {
            name: "dimension",
            reason: "the whole spectrum supports dimensions up to MAX_DENSE_DIM = 1000 \
                     (its frame grows as n²); estimate the largest exponent instead",
        });
    }
    let (tangent, delta, m) = match s.method {
        Method::AxisJacobian { .. } => {
            return Err(LyapunovError::InvalidSetting {
                name: "method",
                reason: "the paper's map estimator has no adaptive integration to observe: \
                         use Lyapunov::run",
            })
        }
        Method::Perturbation { delta } => (false, delta, 2 * k),
        Method::Tangent => {
            if n > MAX_TANGENT_DIM {
                return Err(LyapunovError::TooLarge { dim: n });
            }
            let mut probe = vec![0.0; n * n];
            if !sys.jacobian(t0, x0, &mut probe) {
                return Err(LyapunovError::NoJacobian);
            }
            (true, 1.0, k)
        }
    };
    let aug = Augmented { sys, n, m, tangent };
    // Frame Q (n × k, column-major), starting from the first k unit vectors.
    let mut q = vec![0.0; n * k];
    for j in 0..k {
        q[j * n + j] = 1.0;
    }
    let mut y = vec![0.0; n * (1 + m)];
    y[..n].copy_from_slice(x0);
    place_companions(&mut y, &q, n, k, tangent, delta);
    let opts = SolverOptions {
        error_components: match s.control {
            ErrorControl::Reference => Some(n),
            ErrorControl::All => None,
        },
        ..*solver
    };
    let mut solver =
        Dopri5::new(aug, t0, &y, opts).map_err(|e| non_finite(e, n, tangent, extras.name_rhs))?;
    if extras.frame_control {
        solver.control_companions(crate::ode::CompanionControl {
            n,
            columns: k,
            paired_delta: (!tangent).then_some(delta),
        });
    }
    let max_steps = opts.max_steps;

    let t_avg_start = t0 + s.t_transient;
    let block_len = s.t_average / s.blocks as f64;
    let mut averages = BlockAverages::new(k, s.blocks, block_len);
    let mut r_diag = vec![0.0; k];
    let mut averaged_steps = 0;

    let max_growth2 = s.max_growth * s.max_growth;
    let watch_escape = extras.escape.is_some();
    // Advances to `stop`, re-orthonormalising as needed; accumulates ln R into `acc` (when
    // given) and the step count; `escape` bounds max |y_i| of the reference, whose largest
    // value goes into `peak`.
    let mut run_to = |solver: &mut Dopri5<Augmented<S>>,
                      stop: f64,
                      mut acc: Option<&mut [f64]>,
                      steps: &mut u64,
                      escape: f64,
                      peak: &mut f64|
     -> Result<(), LyapunovError> {
        solver.set_stop_time(stop);
        // The step budget is per stretch (transient, each block), not per run.
        solver.allow_steps(max_steps);
        let mut since = 0;
        loop {
            let status = solver.step().map_err(|e| match e {
                OdeError::MaxStepsExceeded { t, steps } => LyapunovError::StepBudget {
                    t,
                    steps,
                    norm: max_abs(&solver.y()[..n]),
                    step: solver.last_step(),
                    so_far: None,
                },
                e => non_finite(e, n, tangent, extras.name_rhs),
            })?;
            if solver.y()[..n].iter().any(|v| !v.is_finite()) {
                return Err(LyapunovError::Diverged {
                    t: solver.t(),
                    so_far: None,
                });
            }
            // Only runs with an escape bound watch max |y_i| (not the studies' evaluations).
            if watch_escape {
                let norm = max_abs(&solver.y()[..n]);
                *peak = peak.max(norm);
                if norm > escape {
                    return Err(LyapunovError::Escaped {
                        t: solver.t(),
                        norm,
                        bound: escape,
                        so_far: None,
                    });
                }
            }
            observe(solver);
            since += 1;
            if acc.is_some() {
                *steps += 1;
            }
            frame_from_companions(solver.y(), &mut q, n, k, tangent, delta);
            // Re-orthonormalise when a column has grown or shrunk by `max_growth`, after
            // MAX_STEPS_BETWEEN steps, and at every stop (block boundaries).
            let due = status == StepStatus::ReachedStop
                || since >= MAX_STEPS_BETWEEN
                || q.chunks_exact(n).any(|c| {
                    let r2: f64 = c.iter().map(|v| v * v).sum();
                    !(r2 <= max_growth2 && r2 * max_growth2 >= 1.0)
                });
            if due {
                since = 0;
                // Perturbed copies resolve the linearised flow to about ε|x|/δ: once that
                // passes 1e-4 the trajectory has outgrown what δ can measure.
                if !tangent {
                    let x_norm = solver.y()[..n].iter().map(|v| v * v).sum::<f64>().sqrt();
                    if x_norm * f64::EPSILON > 1e-4 * delta {
                        return Err(LyapunovError::Diverged {
                            t: solver.t(),
                            so_far: None,
                        });
                    }
                }
                orthonormalise(&mut q, &mut r_diag, n, k, solver.t())?;
                if let Some(acc) = acc.as_deref_mut() {
                    for (a, r) in acc.iter_mut().zip(&r_diag) {
                        *a += crate::elementary::ln(*r);
                    }
                }
                y.copy_from_slice(solver.y());
                place_companions(&mut y, &q, n, k, tangent, delta);
                solver.reset_state(&y);
            }
            if status == StepStatus::ReachedStop {
                return Ok(());
            }
        }
    };

    let escape = extras
        .escape
        .unwrap_or(EscapeBound::Absolute(f64::INFINITY));
    let mut peak = max_abs(x0);
    if s.t_transient > 0.0 {
        let bound = escape.during_transient();
        run_to(
            &mut solver,
            t_avg_start,
            None,
            &mut averaged_steps,
            bound,
            &mut peak,
        )?;
    }
    if extras.scale_check {
        let y = &solver.y()[..n];
        check_block_scale(solver.system().inner(), solver.t(), y, block_len)?;
    }
    let bound = escape.during_averaging(peak);
    while averages.used() < s.blocks {
        let steps_before = averaged_steps;
        let mut acc = vec![0.0; k];
        let stop = t_avg_start + (averages.used() + 1) as f64 * block_len;
        let step = run_to(
            &mut solver,
            stop,
            Some(&mut acc),
            &mut averaged_steps,
            bound,
            &mut peak,
        );
        if let Err(e) = step {
            return Err(if averages.used() > 0 {
                e.with_so_far(|| averages.snapshot(solver.stats(), steps_before))
            } else {
                e
            });
        }
        if averages.push(&acc, s.early_stop) || averages.precise(extras.precision) {
            break;
        }
    }
    // Keep integrating the reference (for other observers) if they need a longer run.
    let t_min_end = t_min_end.max(solver.t());
    if t_min_end > solver.t() {
        let mut ignore = 0;
        if let Err(e) = run_to(&mut solver, t_min_end, None, &mut ignore, bound, &mut peak) {
            // Every block is done: the error carries the whole estimate.
            return Err(e.with_so_far(|| averages.snapshot(solver.stats(), averaged_steps)));
        }
    }
    let target_met = extras.precision.map(|p| averages.precise(Some(p)));
    let mut e = averages.finish(solver.stats(), averaged_steps);
    e.target_met = target_met;
    Ok(e)
}

/// Exponents of `sys` from `x0` at `t0` by any [`Method`]: the flow estimators integrate with
/// `solver` (adaptive Dormand–Prince), the paper's map estimator ignores it (fixed RK4 steps).
/// The builder's implementation, and the oscillator's for the paper's map.
pub(crate) fn estimate_exponents<S: DynamicalSystem>(
    sys: S,
    t0: f64,
    x0: &[f64],
    s: &LyapunovSettings,
    solver: &SolverOptions,
    extras: FlowExtras,
) -> Result<LyapunovEstimate, LyapunovError> {
    match s.method {
        Method::AxisJacobian { delta, step } => {
            s.validate()?;
            check_start(sys.dim(), t0, x0)?;
            if extras.dim_check && sys.dim() > MAX_DENSE_DIM {
                return Err(LyapunovError::InvalidSetting {
                    name: "dimension",
                    reason: "the paper's map supports dimensions up to MAX_DENSE_DIM = 1000 \
                             (its 2n + 1 states of n grow as n²)",
                });
            }
            map::estimate(&sys, t0, x0, s, delta, step, extras)
        }
        _ => estimate_flow(sys, t0, x0, s, solver, 0.0, |_| {}, extras),
    }
}

/// The estimator's error for an integrator error on the augmented system of `n`-dimensional
/// states: a non-finite state is `Diverged`, a non-finite right-hand side `RhsNotFinite` with
/// the component in the system's own numbering and whether it was a companion (with
/// `name_rhs`; else `Diverged`, the oscillator evaluations' wording).
fn non_finite(e: OdeError, n: usize, tangent: bool, name_rhs: bool) -> LyapunovError {
    match e {
        OdeError::NonFinite { t } => LyapunovError::Diverged { t, so_far: None },
        OdeError::NonFiniteRhs { t, .. } if !name_rhs => {
            LyapunovError::Diverged { t, so_far: None }
        }
        OdeError::NonFiniteRhs {
            t,
            component,
            value,
        } => LyapunovError::RhsNotFinite {
            t,
            component: component % n,
            value,
            companion: component >= n,
            tangent,
            so_far: None,
        },
        e => e.into(),
    }
}

/// The start of an estimate: a system with a state, a finite start time, a finite state of
/// the system's dimension (typed errors, never a panic further in).
fn check_start(n: usize, t0: f64, x0: &[f64]) -> Result<(), LyapunovError> {
    if n == 0 {
        return Err(LyapunovError::InvalidSetting {
            name: "dimension",
            reason: "the system has no state variables (dim() = 0)",
        });
    }
    if !t0.is_finite() {
        return Err(LyapunovError::InvalidSetting {
            name: "start_time",
            reason: "must be finite",
        });
    }
    if x0.len() != n {
        return Err(LyapunovError::DimensionMismatch {
            expected: n,
            got: x0.len(),
        });
    }
    if x0.iter().any(|v| !v.is_finite()) {
        return Err(LyapunovError::InvalidSetting {
            name: "initial state",
            reason: "every component must be finite",
        });
    }
    Ok(())
}

/// Writes the companions for frame `q` around the reference `y[..n]`.
fn place_companions(y: &mut [f64], q: &[f64], n: usize, k: usize, tangent: bool, delta: f64) {
    let (x, rest) = y.split_at_mut(n);
    if tangent {
        rest.copy_from_slice(&q[..n * k]);
        return;
    }
    for j in 0..k {
        let col = &q[j * n..(j + 1) * n];
        let (plus, minus) = rest[2 * j * n..(2 * j + 2) * n].split_at_mut(n);
        for i in 0..n {
            plus[i] = x[i] + delta * col[i];
            minus[i] = x[i] - delta * col[i];
        }
    }
}

/// Reads the linearised images `J q_j` of the frame from the companions.
fn frame_from_companions(y: &[f64], q: &mut [f64], n: usize, k: usize, tangent: bool, delta: f64) {
    let rest = &y[n..];
    if tangent {
        q.copy_from_slice(&rest[..n * k]);
        return;
    }
    for j in 0..k {
        let plus = &rest[2 * j * n..(2 * j + 1) * n];
        let minus = &rest[(2 * j + 1) * n..(2 * j + 2) * n];
        for i in 0..n {
            q[j * n + i] = (plus[i] - minus[i]) / (2.0 * delta);
        }
    }
}

/// Modified Gram–Schmidt on the columns of `q` (in place), `r` receives the diagonal of `R`
/// (positive by construction).
#[inline(always)]
fn orthonormalise(
    q: &mut [f64],
    r: &mut [f64],
    n: usize,
    k: usize,
    t: f64,
) -> Result<(), LyapunovError> {
    for j in 0..k {
        for p in 0..j {
            let (done, cur) = q.split_at_mut(j * n);
            let qp = &done[p * n..(p + 1) * n];
            let cj = &mut cur[..n];
            let dot: f64 = qp.iter().zip(cj.iter()).map(|(a, b)| a * b).sum();
            for (c, a) in cj.iter_mut().zip(qp) {
                *c -= dot * a;
            }
        }
        let col = &mut q[j * n..(j + 1) * n];
        let norm = col.iter().map(|v| v * v).sum::<f64>().sqrt();
        if !norm.is_finite() {
            return Err(LyapunovError::Diverged { t, so_far: None });
        }
        if !(norm > 0.0) {
            return Err(LyapunovError::Degenerate { t, column: j });
        }
        col.iter_mut().for_each(|v| *v /= norm);
        r[j] = norm;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gram_schmidt_gives_orthonormal_columns() {
        let mut q = vec![3.0, 0.0, 4.0, 1.0, 1.0, 0.0];
        let mut r = vec![0.0; 2];
        orthonormalise(&mut q, &mut r, 3, 2, 0.0).unwrap();
        assert!((r[0] - 5.0).abs() < 1e-15);
        let dot: f64 = (0..3).map(|i| q[i] * q[3 + i]).sum();
        assert!(dot.abs() < 1e-15);
        let n1: f64 = (0..3).map(|i| q[3 + i] * q[3 + i]).sum();
        assert!((n1 - 1.0).abs() < 1e-15);
    }

    /// `ẋ = a x, ẏ = b y`: exponents are exactly `a` and `b`.
    struct Diagonal;
    impl DynamicalSystem for Diagonal {
        fn dim(&self) -> usize {
            2
        }
        fn rhs(&self, _t: f64, y: &[f64], dy: &mut [f64]) {
            dy[0] = 0.3 * y[0];
            dy[1] = -1.1 * y[1];
        }
        fn jacobian(&self, _t: f64, _y: &[f64], j: &mut [f64]) -> bool {
            j.copy_from_slice(&[0.3, 0.0, 0.0, -1.1]);
            true
        }
    }

    #[test]
    fn linear_system_exponents_are_exact() {
        for method in [Method::Tangent, Method::Perturbation { delta: 1e-6 }] {
            let s = LyapunovSettings {
                mode: Mode::Spectrum,
                method,
                t_transient: 1.0,
                t_average: 20.0,
                ..LyapunovSettings::perturbation()
            };
            let o = SolverOptions::default();
            let e = estimate(Diagonal, 0.0, &[1e-3, 1e-3], &s, &o, 0.0, |_| {}).unwrap();
            assert!((e.exponents[0] - 0.3).abs() < 1e-6, "{method:?} {e:?}");
            assert!((e.exponents[1] + 1.1).abs() < 1e-6, "{method:?} {e:?}");
            assert!(e.uncertainty[0] < 1e-6);
        }
    }

    #[test]
    fn rejects_bad_settings() {
        let s = LyapunovSettings {
            blocks: 1,
            ..LyapunovSettings::perturbation()
        };
        let o = SolverOptions::default();
        assert!(estimate(Diagonal, 0.0, &[0.0, 0.0], &s, &o, 0.0, |_| {}).is_err());
        let s = LyapunovSettings {
            method: Method::Perturbation { delta: 0.0 },
            ..LyapunovSettings::perturbation()
        };
        assert!(matches!(
            s.validate(),
            Err(LyapunovError::InvalidSetting { name: "delta", .. })
        ));
    }
}
