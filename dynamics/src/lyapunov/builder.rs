//! The front door of the estimators: a builder over any [`DynamicalSystem`] with two
//! documented presets, the companions' frame kept accurate by the step-size control, and
//! the result's interval and verdict.

use super::{
    estimate_exponents, estimate_flow, Augmented, EarlyStop, ErrorControl, FlowExtras,
    LyapunovError, LyapunovEstimate, LyapunovSettings, Method, Mode, Precision,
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
    /// 500, i.e. 250 000 units), rtol 1e-9, atol 1e-11. Costs 10–400 × one sign-preset run
    /// (BENCHMARKS.md: 0.3–6.5 s on five literature flows).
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
            ..LyapunovSettings::default()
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
/// let (lo, hi) = e.interval(0.95);
/// assert!(lo < 0.0714 && 0.0714 < hi, "{e:?}"); // Sprott (2003): 0.0714
/// assert_eq!(e.verdict(), Verdict::Chaotic);
/// # Ok::<(), LyapunovError>(())
/// ```
#[derive(Debug, Clone)]
pub struct Lyapunov<S> {
    system: S,
    preset: Preset,
    set: Explicit,
    t0: f64,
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
}

impl<S: DynamicalSystem> Lyapunov<S> {
    /// The estimator of `system` with the [`Preset::Sign`] settings.
    pub fn new(system: S) -> Self {
        Self {
            system,
            preset: Preset::Sign,
            set: Explicit::default(),
            t0: 0.0,
        }
    }

    /// The defaults of `preset`. Settings given explicitly (`transient`, `average`,
    /// `blocks`, `rtol`, …) win over it whatever the order of the calls.
    pub fn preset(mut self, preset: Preset) -> Self {
        self.preset = preset;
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
        let (mut s, mut o, mut p) = self.preset.parts();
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
        let (settings, solver, _) = self.resolve();
        if let Method::AxisJacobian { .. } = settings.method {
            return estimate_exponents(&self.system, self.t0, x0, &settings, &solver);
        }
        self.run_observing(x0, 0.0, |_| {})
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
        estimate_flow(
            self.system,
            self.t0,
            x0,
            &settings,
            &solver,
            until,
            observe,
            FlowExtras {
                frame_control: true,
                precision,
            },
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lyapunov::Verdict;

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
        let calls: [(&str, Call); 11] = [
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
        ];
        let state = |b: &Lyapunov<Flow>| (b.settings(), b.solver_options(), b.resolve().2, b.t0);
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
}
