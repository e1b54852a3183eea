//! Trajectories for plots: time response and phase-portrait samples, and stroboscopic
//! samples of `X` at `t0 + 2πk/Ω` for bifurcation diagrams.

use crate::eval::{EvalError, INITIAL_STATE};
use crate::model::Oscillator;
use crate::ode::{Dopri5, SolverOptions};
use crate::params::Params;

/// One sample of the time response.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// Time (s).
    pub t: f64,
    /// Position `X` (m).
    pub x: f64,
    /// Velocity `Ẋ` (m/s).
    pub xd: f64,
    /// Bristle deflection `z` (m).
    pub z: f64,
    /// Relative velocity `V_R` (m/s).
    pub vr: f64,
    /// Friction force `N0 f_R` (N).
    pub friction: f64,
}

/// What to sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TraceSettings {
    /// Integrator options.
    pub solver: SolverOptions,
    /// First output time (s).
    pub t_out_start: f64,
    /// Last time (s).
    pub t_end: f64,
    /// Output spacing (s).
    pub dt: f64,
}

impl Default for TraceSettings {
    fn default() -> Self {
        Self {
            solver: SolverOptions::default(),
            t_out_start: 0.0,
            t_end: 250.0,
            dt: 0.01,
        }
    }
}

/// Why trace settings were rejected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TraceError {
    /// Times out of order or not finite.
    #[error("need 0 <= t_out_start <= t_end < inf and dt > 0, got t_out_start = {t0}, t_end = {t1}, dt = {dt}")]
    Times {
        /// Start.
        t0: f64,
        /// End.
        t1: f64,
        /// Spacing.
        dt: f64,
    },
    /// The end time exceeds the longest integration a command runs.
    #[error("t_end = {t_end} s exceeds the longest integration of 1e5 s")]
    TooLong {
        /// End.
        t_end: f64,
    },
    /// More samples than a trajectory file should hold.
    #[error("{samples:.3e} samples exceed the limit of 1e7 (a larger spacing, or a shorter span)")]
    TooMany {
        /// The sample count asked for.
        samples: f64,
    },
    /// Stroboscopic sampling needs a forcing.
    #[error("stroboscopic samples need Omega > 0, got {omega}")]
    NoForcing {
        /// Ω given.
        omega: f64,
    },
    /// Integration failed.
    #[error(transparent)]
    Eval(#[from] EvalError),
}

/// The most samples one trajectory writes (about 0.5 GB of CSV).
pub const MAX_SAMPLES: f64 = 1e7;

fn check_times(t0: f64, t1: f64, dt: f64) -> Result<(), TraceError> {
    if !(t0 >= 0.0 && t0 <= t1 && t1.is_finite() && dt > 0.0 && dt.is_finite()) {
        return Err(TraceError::Times { t0, t1, dt });
    }
    if t1 > crate::sticking::MAX_HORIZON {
        return Err(TraceError::TooLong { t_end: t1 });
    }
    let n = (t1 - t0) / dt;
    if n > MAX_SAMPLES {
        return Err(TraceError::TooMany { samples: n });
    }
    Ok(())
}

/// Samples the time response on an even grid `t_out_start + k·dt ≤ t_end`.
pub fn time_response(p: &Params, s: &TraceSettings) -> Result<Vec<Sample>, TraceError> {
    check_times(s.t_out_start, s.t_end, s.dt)?;
    let osc = Oscillator::new(*p);
    let grid = (0..)
        .map(|k| s.t_out_start + k as f64 * s.dt)
        .take_while(|&t| t <= s.t_end * (1.0 + 1e-15));
    sample_at(osc, s.solver, grid, s.t_end)
}

/// Stroboscopic samples of the full state at `t0 + 2πk/Ω ≤ t_end` (k = 0, 1, …).
pub fn stroboscopic(
    p: &Params,
    solver: SolverOptions,
    t0: f64,
    t_end: f64,
) -> Result<Vec<Sample>, TraceError> {
    if !(p.omega > 0.0) {
        return Err(TraceError::NoForcing { omega: p.omega });
    }
    let period = 2.0 * std::f64::consts::PI / p.omega;
    check_times(t0, t_end, period)?;
    let osc = Oscillator::new(*p);
    let grid = (0..)
        .map(|k| t0 + k as f64 * period)
        .take_while(|&t| t <= t_end);
    sample_at(osc, solver, grid, t_end)
}

fn sample_at(
    osc: Oscillator,
    opts: SolverOptions,
    grid: impl Iterator<Item = f64>,
    t_end: f64,
) -> Result<Vec<Sample>, TraceError> {
    let mut solver = Dopri5::new(osc, 0.0, &INITIAL_STATE, opts).map_err(EvalError::from)?;
    solver.set_stop_time(t_end);
    let mut out = Vec::new();
    let mut y = [0.0; 3];
    for t in grid {
        if t == 0.0 {
            y = INITIAL_STATE;
        } else {
            while solver.t() < t {
                solver.step().map_err(EvalError::from)?;
            }
            solver.interpolate(t, &mut y);
        }
        out.push(Sample {
            t,
            x: y[0],
            xd: y[1],
            z: y[2],
            vr: osc.relative_velocity(&y),
            friction: osc.params().n0 * osc.friction(&y),
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn dense_samples_match_a_direct_integration() {
        let p = Params::default();
        let s = TraceSettings {
            t_end: 20.0,
            dt: 0.5,
            ..Default::default()
        };
        let tr = time_response(&p, &s).unwrap();
        assert_eq!(tr.len(), 41);
        // Independent check: integrate exactly to t = 13.5 with a tight tolerance.
        let tight = SolverOptions {
            rtol: 1e-12,
            atol: 1e-14,
            ..Default::default()
        };
        let mut d = Dopri5::new(Oscillator::new(p), 0.0, &INITIAL_STATE, tight).unwrap();
        let y = d.integrate_to(13.5).unwrap();
        let s27 = tr[27];
        assert_eq!(s27.t, 13.5);
        assert_relative_eq!(s27.x, y[0], epsilon = 1e-7);
        assert_relative_eq!(s27.xd, y[1], epsilon = 1e-7);
        assert_relative_eq!(s27.vr, p.v0 - s27.xd, epsilon = 1e-15);
    }

    #[test]
    fn stroboscopic_times_are_periods_apart() {
        let p = Params::default();
        let st = stroboscopic(&p, SolverOptions::default(), 100.0, 200.0).unwrap();
        let period = 2.0 * std::f64::consts::PI / p.omega;
        assert_eq!(st.len(), 10);
        assert_relative_eq!(st[3].t - st[2].t, period, max_relative = 1e-12);
        let mut q = p;
        q.omega = 0.0;
        assert!(stroboscopic(&q, SolverOptions::default(), 0.0, 1.0).is_err());
    }
}
