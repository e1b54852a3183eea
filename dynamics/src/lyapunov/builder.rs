//! The front door of the estimators: a builder over any [`DynamicalSystem`] with two
//! documented presets, the companions' frame kept accurate by the step-size control, and
//! the result's interval and verdict.

use super::{
    estimate_exponents, estimate_flow, Augmented, EarlyStop, ErrorControl, EscapeBound, FlowExtras,
    LyapunovError, LyapunovEstimate, LyapunovSettings, Method, Mode, Precision, ESCAPE_FACTOR,
};
use crate::ode::{Dopri5, SolverOptions};
use crate::system::DynamicalSystem;

/// Ready-made settings. Times are in the system's own time unit; both assume a system whose
/// Lyapunov time (`1/λ1`) is between about 1 and 100 units (as for Lorenz, Rössler or the
/// friction oscillator); scale `transient` and `average` for slower systems.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Preset {
    /// Fast, for maps of the sign: perturbed trajectories (δ = 1e-6) along the frame,
    /// 200 units of transient, up to 2000 of averaging in 20 blocks; stops after 10 blocks
    /// or later once `|λ1|` exceeds 4 standard errors. Tolerances rtol 1e-7, atol 1e-9. Its
    /// 95 % Student-t interval ([`LyapunovEstimate::interval`]) is the stated uncertainty.
    Sign,
    /// The exponent itself to 1 %: 500 units of transient, then blocks of 500 units until
    /// the 95 % interval's half-width is below 1 % of `|λ1|` (at least 10 blocks, at most
    /// 500, i.e. 250 000 units), rtol 1e-9, atol 1e-11. Costs 11–700 × one sign-preset run
    /// (BENCHMARKS.md: 0.3–14 s on fourteen literature flows); where the cap comes first
    /// (3 of those flows) [`LyapunovEstimate::met_target`] says so. With the paper's map
    /// (`.method(Method::PAPER)`) there is no precision stop: the whole cap is averaged and
    /// `met_target()` is `None`.
    Value,
}

impl Preset {
    /// The estimator settings, the integrator options and the precision stop.
    fn parts(self) -> (LyapunovSettings, SolverOptions, Option<Precision>) {
        let base = LyapunovSettings {
            mode: Mode::Largest,
            method: Method::Perturbation { delta: 1e-6 },
            max_growth: 10.0,
            control: ErrorControl::Reference,
            ..LyapunovSettings::perturbation()
        };
        match self {
            Preset::Sign => (
                LyapunovSettings {
                    t_transient: 200.0,
                    t_average: 2000.0,
                    blocks: 20,
                    early_stop: Some(EarlyStop {
                        min_blocks: 10,
                        confidence: 4.0,
                    }),
                    ..base
                },
                SolverOptions {
                    rtol: 1e-7,
                    atol: 1e-9,
                    ..SolverOptions::default()
                },
                None,
            ),
            Preset::Value => (
                LyapunovSettings {
                    t_transient: 500.0,
                    t_average: 250_000.0,
                    blocks: 500,
                    early_stop: None,
                    ..base
                },
                SolverOptions {
                    rtol: 1e-9,
                    atol: 1e-11,
                    ..SolverOptions::default()
                },
                Some(Precision {
                    min_blocks: 10,
                    relative: 0.01,
                }),
            ),
        }
    }
}

impl std::fmt::Display for Preset {
    /// `sign` or `value`.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Preset::Sign => "sign",
            Preset::Value => "value",
        })
    }
}

/// Lyapunov exponents of a [`DynamicalSystem`], configured step by step.
///
/// ```
/// use dynamics::prelude::*;
///
/// /// The Rössler system (a = b = 0.2, c = 5.7).
/// struct Rossler;
/// impl DynamicalSystem for Rossler {
///     fn dim(&self) -> usize {
///         3
///     }
///     fn rhs(&self, _t: f64, y: &[f64], dy: &mut [f64]) {
///         dy[0] = -y[1] - y[2];
///         dy[1] = y[0] + 0.2 * y[1];
///         dy[2] = 0.2 + y[2] * (y[0] - 5.7);
///     }
/// }
///
/// let e = Lyapunov::new(&Rossler).average(1000.0).run(&[1.0, 1.0, 1.0])?;
/// let (lo, hi) = e.interval95();
/// assert!(lo < 0.0714 && 0.0714 < hi, "{e:?}"); // Sprott (2003): 0.0714
/// assert_eq!(e.verdict(), Verdict::Chaotic);
/// # Ok::<(), LyapunovError>(())
/// ```
#[derive(Debug, Clone)]
pub struct Lyapunov<S> {
    system: S,
    base: Base,
    set: Explicit,
    t0: f64,
}

/// What the explicit settings apply over.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Base {
    /// A preset's values.
    Preset(Preset),
    /// Whole settings and options given by the caller ([`Lyapunov::with_settings`]).
    Settings(LyapunovSettings, SolverOptions),
}

/// What the caller set explicitly: applied over the preset's values when the estimate runs,
/// so that the order of the calls never matters.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct Explicit {
    t_transient: Option<f64>,
    t_average: Option<f64>,
    blocks: Option<usize>,
    no_early_stop: bool,
    method: Option<Method>,
    spectrum: bool,
    solver: Option<SolverOptions>,
    rtol: Option<f64>,
    atol: Option<f64>,
    escape: Option<f64>,
    reference_control: bool,
}

impl<S: DynamicalSystem> Lyapunov<S> {
    /// The estimator of `system` with the [`Preset::Sign`] settings.
    pub fn new(system: S) -> Self {
        Self::from_base(system, Base::Preset(Preset::Sign))
    }

    /// The estimator of `system` from whole settings instead of a preset's (for example
    /// the oscillator studies' [`LyapunovSettings::paper`], or a spectrum with
    /// [`ErrorControl::All`]); explicit calls still win over them. The builder's checks
    /// (escape bound, time scale) and the frame control apply as with a preset.
    pub fn with_settings(system: S, settings: LyapunovSettings, solver: SolverOptions) -> Self {
        Self::from_base(system, Base::Settings(settings, solver))
    }

    fn from_base(system: S, base: Base) -> Self {
        Self {
            system,
            base,
            set: Explicit::default(),
            t0: 0.0,
        }
    }

    /// The defaults of `preset` (replacing settings given to [`Lyapunov::with_settings`]).
    /// Settings given explicitly (`transient`, `average`, `blocks`, `rtol`, …) win over it
    /// whatever the order of the calls.
    pub fn preset(mut self, preset: Preset) -> Self {
        self.base = Base::Preset(preset);
        self
    }

    /// The bound on `max |y_i|` past which the trajectory counts as escaped, from the start
    /// on: the estimate ends with [`LyapunovError::Escaped`] and the estimate of the blocks
    /// so far. Without it the bound is [`ESCAPE_FACTOR`] (10³) times the largest
    /// `max |y_i|` of the start and the transient (at least 1), checked during the averaging;
    /// `f64::INFINITY` turns the check off. The paper's map checks it at block ends and
    /// takes the transient's largest value from its start and its end.
    pub fn escape_bound(mut self, bound: f64) -> Self {
        self.set.escape = Some(bound);
        self
    }

    /// Step-size control on the reference trajectory alone, as the oscillator studies
    /// integrate (their shipped values were computed so), instead of the reference and the
    /// companions' frame together (the default, which keeps decaying flows accurate:
    /// `tests/literature_flows.rs`).
    pub fn reference_control_only(mut self) -> Self {
        self.set.reference_control = true;
        self
    }

    /// Transient discarded before averaging.
    pub fn transient(mut self, t: f64) -> Self {
        self.set.t_transient = Some(t);
        self
    }

    /// Longest averaging time. Unless [`Lyapunov::blocks`] fixes their number, the blocks
    /// keep the preset's length (100 units for [`Preset::Sign`], 500 for
    /// [`Preset::Value`]) and their number follows from `t` (at least 2).
    pub fn average(mut self, t: f64) -> Self {
        self.set.t_average = Some(t);
        self
    }

    /// Number of blocks of the averaging time (at least 2); the early stops count them.
    pub fn blocks(mut self, blocks: usize) -> Self {
        self.set.blocks = Some(blocks);
        self
    }

    /// Average the whole averaging time: no early stop.
    pub fn no_early_stop(mut self) -> Self {
        self.set.no_early_stop = true;
        self
    }

    /// The Jacobian estimate (perturbation, tangent, or the paper's map).
    pub fn method(mut self, method: Method) -> Self {
        self.set.method = Some(method);
        self
    }

    /// All exponents instead of the largest only.
    pub fn spectrum(mut self) -> Self {
        self.set.spectrum = true;
        self
    }

    /// Integrator tolerances and limits (`max_steps` counts per block), all at once;
    /// [`Lyapunov::rtol`] and [`Lyapunov::atol`] change one field and win over this.
    pub fn solver(mut self, solver: SolverOptions) -> Self {
        self.set.solver = Some(solver);
        self
    }

    /// The integrator's relative tolerance, the other options kept.
    pub fn rtol(mut self, rtol: f64) -> Self {
        self.set.rtol = Some(rtol);
        self
    }

    /// The integrator's absolute tolerance, the other options kept.
    pub fn atol(mut self, atol: f64) -> Self {
        self.set.atol = Some(atol);
        self
    }

    /// Time of the initial state (default 0; matters for forced systems).
    pub fn start_time(mut self, t0: f64) -> Self {
        self.t0 = t0;
        self
    }

    /// The estimator settings the run will use: the preset's, with the explicit ones over
    /// them.
    pub fn settings(&self) -> LyapunovSettings {
        self.resolve().0
    }

    /// The integrator options the run will use.
    pub fn solver_options(&self) -> SolverOptions {
        self.resolve().1
    }

    /// The preset's values with the explicit settings applied over them, in one fixed order.
    fn resolve(&self) -> (LyapunovSettings, SolverOptions, Option<Precision>) {
        let (mut s, mut o, mut p) = match self.base {
            Base::Preset(preset) => preset.parts(),
            Base::Settings(s, o) => (s, o, None),
        };
        let e = &self.set;
        if let Some(v) = e.solver {
            o = v;
        }
        if let Some(v) = e.rtol {
            o.rtol = v;
        }
        if let Some(v) = e.atol {
            o.atol = v;
        }
        if let Some(t) = e.t_transient {
            s.t_transient = t;
        }
        let block_len = s.t_average / s.blocks as f64;
        if let Some(t) = e.t_average {
            s.t_average = t;
            if e.blocks.is_none() {
                // The preset's block length, as many blocks as fit (at least 2; the number
                // is checked against MAX_BLOCKS when the run validates).
                let n = (t / block_len).round();
                s.blocks = if n.is_finite() && n >= 2.0 {
                    n.min(usize::MAX as f64) as usize
                } else {
                    2
                };
            }
        }
        if let Some(b) = e.blocks {
            s.blocks = b;
        }
        let scale = |m: usize| m.min(s.blocks.max(2));
        if let Some(es) = &mut s.early_stop {
            es.min_blocks = scale(es.min_blocks);
        }
        if let Some(pr) = &mut p {
            pr.min_blocks = scale(pr.min_blocks);
        }
        if e.no_early_stop {
            s.early_stop = None;
            p = None;
        }
        if let Some(m) = e.method {
            s.method = m;
        }
        if e.spectrum {
            s.mode = Mode::Spectrum;
        }
        (s, o, p)
    }

    /// Runs the estimate from `x0`. With the paper's map (`Method::AxisJacobian`) the
    /// integrator options and the value preset's precision stop do not apply (fixed RK4
    /// steps, the sign early stop only).
    pub fn run(self, x0: &[f64]) -> Result<LyapunovEstimate, LyapunovError> {
        let (settings, solver, precision) = self.resolve();
        if let Method::AxisJacobian { .. } = settings.method {
            let extras = FlowExtras {
                precision: None,
                ..self.extras(precision, &solver)?
            };
            return estimate_exponents(&self.system, self.t0, x0, &settings, &solver, extras);
        }
        self.run_observing(x0, 0.0, |_| {})
    }

    /// The checks and controls the builder adds to the estimators.
    fn extras(
        &self,
        precision: Option<Precision>,
        solver: &SolverOptions,
    ) -> Result<FlowExtras, LyapunovError> {
        let escape = match self.set.escape {
            Some(b) if !(b > 0.0) => {
                return Err(LyapunovError::InvalidSetting {
                    name: "escape_bound",
                    reason: "must be > 0 (f64::INFINITY turns the check off)",
                })
            }
            Some(b) => EscapeBound::Absolute(b),
            None => EscapeBound::Relative(ESCAPE_FACTOR),
        };
        Ok(FlowExtras {
            frame_control: !self.set.reference_control,
            precision,
            escape: Some(escape),
            scale_check: true,
            map_step_budget: Some(solver.max_steps),
            dim_check: true,
            name_rhs: true,
        })
    }

    /// Runs the estimate from `x0` with a hook called after every accepted step of the
    /// adaptive integration (before the companions are reset), to measure other quantities
    /// on the reference trajectory `y[..n]` of the same run — the friction oscillator's
    /// sticking time is measured this way — integrating at least until `until`. Flow
    /// methods only (the paper's map has no adaptive integration to observe: use
    /// [`Lyapunov::run`] for it).
    pub fn run_observing(
        self,
        x0: &[f64],
        until: f64,
        observe: impl FnMut(&Dopri5<Augmented<S>>),
    ) -> Result<LyapunovEstimate, LyapunovError> {
        let (settings, solver, precision) = self.resolve();
        let extras = self.extras(precision, &solver)?;
        estimate_flow(
            self.system,
            self.t0,
            x0,
            &settings,
            &solver,
            until,
            observe,
            extras,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lyapunov::{Verdict, MAX_DENSE_DIM};

    struct Flow;
    impl DynamicalSystem for Flow {
        fn dim(&self) -> usize {
            2
        }
        fn rhs(&self, _t: f64, y: &[f64], dy: &mut [f64]) {
            dy[0] = y[1];
            dy[1] = -y[0];
        }
    }

    type Call = fn(Lyapunov<Flow>) -> Lyapunov<Flow>;

    /// Every pair of builder calls gives the same settings in either order (a preset sets
    /// defaults, an explicit setting always wins).
    #[test]
    fn explicit_settings_win_whatever_the_order() {
        let calls: [(&str, Call); 13] = [
            ("transient", |b| b.transient(123.0)),
            ("average", |b| b.average(1500.0)),
            ("blocks", |b| b.blocks(7)),
            ("no_early_stop", |b| b.no_early_stop()),
            ("method", |b| b.method(Method::Perturbation { delta: 1e-5 })),
            ("spectrum", |b| b.spectrum()),
            ("solver", |b| {
                b.solver(SolverOptions {
                    rtol: 1e-5,
                    atol: 1e-7,
                    max_steps: 1000,
                    ..SolverOptions::default()
                })
            }),
            ("rtol", |b| b.rtol(1e-8)),
            ("atol", |b| b.atol(1e-12)),
            ("start_time", |b| b.start_time(2.5)),
            ("preset value", |b| b.preset(Preset::Value)),
            ("escape_bound", |b| b.escape_bound(50.0)),
            ("reference_control_only", |b| b.reference_control_only()),
        ];
        let state = |b: &Lyapunov<Flow>| {
            (
                b.settings(),
                b.solver_options(),
                b.resolve().2,
                b.t0,
                b.extras(b.resolve().2, &b.solver_options()).ok(),
            )
        };
        for (i, (na, a)) in calls.iter().enumerate() {
            for (nb, b) in &calls[i + 1..] {
                let ab = b(a(Lyapunov::new(Flow)));
                let ba = a(b(Lyapunov::new(Flow)));
                assert_eq!(state(&ab), state(&ba), "{na} then {nb}, or the reverse");
            }
        }
        // The traps of issue 28, each now what the calls say.
        let b = Lyapunov::new(Flow).transient(1000.0).preset(Preset::Value);
        assert_eq!(b.settings().t_transient, 1000.0);
        let b = Lyapunov::new(Flow).preset(Preset::Value).average(1000.0);
        assert_eq!((b.settings().t_average, b.settings().blocks), (1000.0, 2));
        let b = Lyapunov::new(Flow).average(1000.0);
        assert_eq!(b.settings().blocks, 10, "the sign preset's blocks of 100");
        let b = Lyapunov::new(Flow).rtol(1e-5);
        assert_eq!(
            (b.solver_options().rtol, b.solver_options().atol),
            (1e-5, 1e-9)
        );
        let b = Lyapunov::new(Flow).blocks(5).average(1000.0);
        assert_eq!(
            b.settings().blocks,
            5,
            "explicit blocks win over the preset's length"
        );
        assert_eq!(b.settings().early_stop.unwrap().min_blocks, 5);
    }

    #[test]
    fn the_enums_display_their_names() {
        assert_eq!(Preset::Sign.to_string(), "sign");
        assert_eq!(Preset::Value.to_string(), "value");
        assert_eq!(Verdict::Undecided.to_string(), "undecided");
        assert_eq!(Method::Tangent.to_string(), "tangent");
        assert_eq!(
            Method::Perturbation { delta: 1e-6 }.to_string(),
            "perturbation (δ = 1e-6)"
        );
        assert_eq!(
            Method::AxisJacobian {
                delta: 1e-4,
                step: 0.005
            }
            .to_string(),
            "paper's map (δ = 0.0001, h = 0.005)"
        );
    }

    /// A centre (λ1 = 0): no relative precision is reachable, so the value preset stops at
    /// its cap and says so; the sign preset has no target.
    #[test]
    fn the_value_preset_says_when_it_missed_its_target() {
        let e = Lyapunov::new(Flow)
            .preset(Preset::Value)
            .average(1000.0)
            .run(&[1.0, 0.0])
            .unwrap();
        assert_eq!(e.met_target(), Some(false), "{e}");
        assert!(e.to_string().contains("precision target NOT met"), "{e}");
        // A damped oscillator (λ1 = −0.25 exactly): the target is met, and said so.
        struct Damped;
        impl DynamicalSystem for Damped {
            fn dim(&self) -> usize {
                2
            }
            fn rhs(&self, _t: f64, y: &[f64], dy: &mut [f64]) {
                dy[0] = y[1];
                dy[1] = -0.5 * y[1] - y[0];
            }
        }
        let e = Lyapunov::new(Damped)
            .preset(Preset::Value)
            .run(&[1.0, 0.0])
            .unwrap();
        assert_eq!(e.met_target(), Some(true), "{e}");
        assert!((e.lle() + 0.25).abs() < 0.01 * 0.25, "{e}");
        assert!(!e.to_string().contains("target"), "{e}");
        let e = Lyapunov::new(Flow).average(400.0).run(&[1.0, 0.0]).unwrap();
        assert_eq!(e.met_target(), None);
        assert!(!e.to_string().contains("target"), "{e}");
    }

    /// A system without state, a non-finite start time or state: typed errors naming the
    /// input, on every method, never a panic.
    #[test]
    fn bad_starts_are_typed_errors() {
        struct Empty;
        impl DynamicalSystem for Empty {
            fn dim(&self) -> usize {
                0
            }
            fn rhs(&self, _t: f64, _y: &[f64], _dy: &mut [f64]) {}
        }
        let paper = Method::AxisJacobian {
            delta: 1e-4,
            step: 0.005,
        };
        for m in [Method::Perturbation { delta: 1e-6 }, paper] {
            let e = Lyapunov::new(Empty).method(m).run(&[]).unwrap_err();
            assert!(e.to_string().contains("dim() = 0"), "{e}");
            let e = Lyapunov::new(Flow)
                .method(m)
                .start_time(f64::NAN)
                .run(&[1.0, 0.0])
                .unwrap_err();
            assert!(e.to_string().contains("start_time: must be finite"), "{e}");
            let e = Lyapunov::new(Flow)
                .method(m)
                .run(&[f64::INFINITY, 0.0])
                .unwrap_err();
            assert!(e.to_string().contains("initial state"), "{e}");
        }
    }

    /// Interval levels outside (0, 1) are typed errors; 0.95 is the 95 % interval.
    #[test]
    fn an_interval_level_outside_zero_one_is_an_error() {
        let e = Lyapunov::new(Flow).average(400.0).run(&[1.0, 0.0]).unwrap();
        for level in [1.5, 1.0, 0.0, -0.5, f64::NAN] {
            let err = e.interval(level).unwrap_err();
            assert!(
                err.to_string()
                    .contains("level: an interval's level must lie strictly between 0 and 1"),
                "{level}: {err}"
            );
        }
        assert_eq!(e.interval(0.95).unwrap(), e.interval95());
        let (lo, hi) = e.interval(0.5).unwrap();
        assert!(lo <= e.lle() && e.lle() <= hi && lo < hi);
    }

    /// Blocks shorter than the system's own time scale (`1/max_j |∂f/∂y_j|` = 1 for the
    /// centre) are refused on both estimators, naming the lengths; `average(1e-9)` no longer
    /// returns a value with a tight interval. A regular system resting at a fixed point far
    /// from the origin is not refused (its time scale is its relaxation time).
    #[test]
    fn averaging_shorter_than_the_systems_time_scale_is_refused() {
        let e = Lyapunov::new(Flow)
            .average(1e-9)
            .run(&[1.0, 0.0])
            .unwrap_err();
        assert!(
            matches!(e, LyapunovError::TooShort { block, scale }
            if block == 5e-10 && (scale - 1.0).abs() < 1e-6),
            "{e}"
        );
        assert!(
            e.to_string().starts_with(
                "averaging blocks of 5e-10 time units are shorter than the system's own time \
                 scale at the start of the averaging, 1/max_j |∂f/∂y_j| = 1.0000e0"
            ),
            "{e}"
        );
        // ẋ = −(x − 1000), ẏ = −2 (y + 500): at rest at (1000, −500) after the transient,
        // where f = 0 (a scale |y|/|f| would be infinite); the rates are 1 and 2.
        struct Rest;
        impl DynamicalSystem for Rest {
            fn dim(&self) -> usize {
                2
            }
            fn rhs(&self, _t: f64, y: &[f64], dy: &mut [f64]) {
                dy[0] = -(y[0] - 1000.0);
                dy[1] = -2.0 * (y[1] + 500.0);
            }
        }
        let e = Lyapunov::new(Rest)
            .average(100.0)
            .blocks(10)
            .run(&[999.0, -499.0])
            .unwrap();
        assert!((e.lle() + 1.0).abs() < 1e-3, "{e}");
        let e = Lyapunov::new(Rest)
            .average(0.4)
            .blocks(2)
            .run(&[999.0, -499.0])
            .unwrap_err();
        assert!(
            matches!(e, LyapunovError::TooShort { scale, .. } if (scale - 0.5).abs() < 1e-6),
            "{e}"
        );
        let paper = Lyapunov::new(Flow)
            .method(Method::PAPER)
            .average(0.01)
            .blocks(2)
            .run(&[1.0, 0.0])
            .unwrap_err();
        assert!(matches!(paper, LyapunovError::TooShort { .. }), "{paper}");
        // Blocks of twice the time scale are accepted.
        assert!(Lyapunov::new(Flow)
            .average(4.0)
            .blocks(2)
            .run(&[1.0, 0.0])
            .is_ok());
    }

    /// `ẋ = y, ẏ = −x + 0·√(x + ½)`: the right-hand side is NaN once `x < −½`, first at
    /// `t = 2π/3` from `(1, 0)`. Both estimators name the right-hand side, the component
    /// and the time, not "diverged".
    #[test]
    fn nan_from_the_right_hand_side_is_named() {
        struct Root;
        impl DynamicalSystem for Root {
            fn dim(&self) -> usize {
                2
            }
            fn rhs(&self, _t: f64, y: &[f64], dy: &mut [f64]) {
                dy[0] = y[1];
                dy[1] = -y[0] + 0.0 * (y[0] + 0.5).sqrt();
            }
        }
        // `ẋ = √x, ẏ = −y` from (0, 1): the trajectory is fine (√0 = 0), its copy at
        // x − δ is not, at the very start: named with the system's component, as a copy.
        struct Edge;
        impl DynamicalSystem for Edge {
            fn dim(&self) -> usize {
                2
            }
            fn rhs(&self, _t: f64, y: &[f64], dy: &mut [f64]) {
                dy[0] = y[0].sqrt();
                dy[1] = -y[1];
            }
        }
        for m in [Method::Perturbation { delta: 1e-6 }, Method::PAPER] {
            let e = Lyapunov::new(Edge).method(m).run(&[0.0, 1.0]).unwrap_err();
            assert!(
                matches!(e, LyapunovError::RhsNotFinite { t, component: 0, companion: true, .. }
                    if t == 0.0),
                "{m}: {e:?}"
            );
            assert!(
                e.to_string().contains("(at a perturbed copy of the state)"),
                "{e}"
            );
        }
        let third = 2.0 * std::f64::consts::PI / 3.0;
        for m in [Method::Perturbation { delta: 1e-6 }, Method::PAPER] {
            let e = Lyapunov::new(Root).method(m).run(&[1.0, 0.0]).unwrap_err();
            match &e {
                LyapunovError::RhsNotFinite {
                    t,
                    component: 1,
                    value,
                    ..
                } => assert!(value.is_nan() && (t - third).abs() < 0.01, "{m}: {e}"),
                _ => panic!("{m}: {e}"),
            }
            assert!(
                e.to_string()
                    .starts_with("the right-hand side returned NaN for component 1 at t = 2.09"),
                "{e}"
            );
        }
    }

    /// `ẋ = εx − y, ẏ = x + εy`: an orbit spiralling out as `e^{εt}` (λ1 = ε = 0.01). The
    /// default bound (10³ × the transient's largest |y_i|, e² here) stops it at
    /// `t = ln(10³ e²)/ε ≈ 891` with the estimate of the blocks before; an explicit bound
    /// applies from the start, `∞` turns the check off.
    #[test]
    fn an_escaping_orbit_is_stopped_with_its_estimate_so_far() {
        struct Spiral;
        impl DynamicalSystem for Spiral {
            fn dim(&self) -> usize {
                2
            }
            fn rhs(&self, _t: f64, y: &[f64], dy: &mut [f64]) {
                dy[0] = 0.01 * y[0] - y[1];
                dy[1] = y[0] + 0.01 * y[1];
            }
        }
        let e = Lyapunov::new(Spiral).run(&[1.0, 0.0]).unwrap_err();
        let LyapunovError::Escaped { t, norm, bound, .. } = &e else {
            panic!("{e}")
        };
        assert!((t - 891.0).abs() < 2.0 && norm > bound, "{e}");
        // The transient's largest max |y_i| is at most |y| = e² at its end (0.995 e² here).
        assert!(
            *bound <= 1e3 * 2.0f64.exp() && *bound > 0.99 * 1e3 * 2.0f64.exp(),
            "{e}"
        );
        let so_far = e.so_far().expect("blocks were done");
        assert_eq!(so_far.blocks.len(), 6, "{e}");
        assert!((so_far.lle() - 0.01).abs() < 1e-4, "{e}");
        assert!(
            e.to_string().contains("estimate so far: λ1 = 0.0100"),
            "{e}"
        );

        let e = Lyapunov::new(Spiral)
            .escape_bound(5.0)
            .run(&[1.0, 0.0])
            .unwrap_err();
        assert!(
            matches!(e, LyapunovError::Escaped { t, bound: 5.0, ref so_far, .. }
                if (t - 5.0f64.ln() / 0.01).abs() < 1.0 && so_far.is_none()),
            "{e}"
        );
        let free = Lyapunov::new(Spiral)
            .escape_bound(f64::INFINITY)
            .average(500.0)
            .run(&[1.0, 0.0])
            .unwrap();
        assert!((free.lle() - 0.01).abs() < 1e-4, "{free}");
        for bad in [0.0, -1.0, f64::NAN] {
            let e = Lyapunov::new(Spiral).escape_bound(bad).run(&[1.0, 0.0]);
            assert!(
                e.unwrap_err()
                    .to_string()
                    .contains("escape_bound: must be > 0"),
                "{bad}"
            );
        }
    }

    /// A rotation that speeds up (`ω = 1 + t/50`) needs more steps in each block: with a
    /// budget between the first block's steps and the second's, the estimate stops in the
    /// second block, saying where, at what state and step size, with block 1's estimate.
    #[test]
    fn a_spent_step_budget_says_where_with_the_estimate_so_far() {
        struct Chirp;
        impl DynamicalSystem for Chirp {
            fn dim(&self) -> usize {
                2
            }
            fn rhs(&self, t: f64, y: &[f64], dy: &mut [f64]) {
                let w = 1.0 + t / 50.0;
                dy[0] = -w * y[1];
                dy[1] = w * y[0];
            }
        }
        let runs = |budget: u64| {
            Lyapunov::new(Chirp)
                .transient(0.0)
                .average(200.0)
                .blocks(2)
                .no_early_stop()
                .solver(SolverOptions {
                    max_steps: budget,
                    ..Lyapunov::new(Chirp).solver_options()
                })
                .run(&[1.0, 0.0])
        };
        let whole = runs(1_000_000).unwrap();
        let steps = whole.stats.accepted + whole.stats.rejected;
        // Block 2 (ω from 3 to 5) takes about twice the steps of block 1 (ω from 1 to 3).
        let e = runs(steps / 2).unwrap_err();
        let LyapunovError::StepBudget {
            t,
            norm,
            step,
            so_far,
            ..
        } = &e
        else {
            panic!("{e}")
        };
        assert!(*t > 100.0 && *t < 200.0, "{e}");
        assert!((norm - 1.0).abs() < 0.5 && *step > 0.0, "{e}");
        assert_eq!(so_far.as_ref().map(|s| s.blocks.len()), Some(1), "{e}");
        assert!(
            e.to_string().starts_with(&format!(
                "more than {} integrator steps in one stretch before t = ",
                steps / 2
            )),
            "{e}"
        );
        assert!(e.to_string().contains("; estimate so far: λ1 = "), "{e}");
    }

    /// What would run for days or exhaust memory is refused up front: a map transient of
    /// more steps than the step budget, a spectrum or a map of a huge dimension.
    #[test]
    fn runs_beyond_the_budget_or_the_memory_are_refused() {
        let e = Lyapunov::new(Flow)
            .method(Method::PAPER)
            .transient(1e9)
            .run(&[1.0, 0.0])
            .unwrap_err();
        assert!(
            e.to_string()
                .contains("needs more map steps in one stretch than the solver's"),
            "{e}"
        );
        struct Big;
        impl DynamicalSystem for Big {
            fn dim(&self) -> usize {
                MAX_DENSE_DIM + 1
            }
            fn rhs(&self, _t: f64, y: &[f64], dy: &mut [f64]) {
                dy.iter_mut().zip(y).for_each(|(d, v)| *d = -v);
            }
        }
        let x0 = vec![1.0; MAX_DENSE_DIM + 1];
        for b in [
            Lyapunov::new(Big).spectrum(),
            Lyapunov::new(Big).method(Method::PAPER),
        ] {
            let e = b.run(&x0).unwrap_err();
            assert!(e.to_string().contains("MAX_DENSE_DIM = 1000"), "{e}");
        }
    }
}
