//! What an estimate reports: the exponents with their batch-means standard errors, the
//! Student-t interval, the verdict with the neutral margin, and the block sums behind them
//! (with the early stops on them).

use super::{EarlyStop, Precision};
use crate::ode::Stats;

/// Exponents with their uncertainty.
#[derive(Debug, Clone, PartialEq)]
pub struct LyapunovEstimate {
    /// `λ1 ≥ λ2 ≥ …` (natural log, per unit of the system's time); one value in
    /// [`super::Mode::Largest`].
    pub exponents: Vec<f64>,
    /// Standard error of each exponent from the spread of the block estimates.
    pub uncertainty: Vec<f64>,
    /// The block estimates of `λ1`.
    pub blocks: Vec<f64>,
    /// Averaging time actually used (in the system's time unit); shorter than `t_average`
    /// after an early stop.
    pub t_averaged: f64,
    /// Integrator work for the augmented system.
    pub stats: Stats,
    /// Steps of the averaging phase (re-orthonormalisations).
    pub averaged_steps: u64,
    /// Whether the run met a precision target it had ([`super::Preset::Value`]: the 95 %
    /// half-width within 1 % of `|λ1|`): `Some(false)` when it stopped at its time cap
    /// without it, `None` for a run without a target. See [`LyapunovEstimate::met_target`].
    pub target_met: Option<bool>,
}

impl LyapunovEstimate {
    /// Largest exponent (NaN for an estimate without exponents, which the estimators never
    /// return but a hand-built value may be).
    pub fn lle(&self) -> f64 {
        self.exponents.first().copied().unwrap_or(f64::NAN)
    }

    /// Standard error of the largest exponent (NaN as for [`LyapunovEstimate::lle`]).
    fn lle_error(&self) -> f64 {
        self.uncertainty.first().copied().unwrap_or(f64::NAN)
    }

    /// Instability indicator `C = 1` if `λ1 ≥ 0`: the paper's rule, with no tolerance (the
    /// studies' a_p use it). [`LyapunovEstimate::verdict`] is the judgement with a margin.
    pub fn chaotic(&self) -> bool {
        self.lle() >= 0.0
    }

    /// The Student-t batch-means interval of `λ1` at two-sided `level` (e.g. 0.95): the mean
    /// of the block estimates ± `t_{(1+level)/2, b−1}` standard errors, `b` blocks. A level
    /// outside the open interval (0, 1) is an error.
    pub fn interval(&self, level: f64) -> Result<(f64, f64), super::LyapunovError> {
        interval(self.lle(), self.lle_error(), self.blocks.len(), level)
    }

    /// The 95 % interval ([`LyapunovEstimate::interval`] at 0.95), the stated uncertainty
    /// of the presets.
    pub fn interval95(&self) -> (f64, f64) {
        interval95(self.lle(), self.lle_error(), self.blocks.len())
    }

    /// `Some(true)` if the run met its precision target, `Some(false)` if it stopped at its
    /// time cap without it (the value is then less precise than the target said), `None` if
    /// it had none (the sign preset, the studies' settings).
    pub fn met_target(&self) -> Option<bool> {
        self.target_met
    }

    /// Chaotic, regular or undecided: see [`verdict`].
    pub fn verdict(&self) -> Verdict {
        verdict(
            self.lle(),
            self.lle_error(),
            self.blocks.len(),
            self.t_averaged,
        )
    }
}

/// Factor by which a perturbation may grow over the averaging time without the motion
/// being called chaotic: `|λ1| ≤ ln(NEUTRAL_GROWTH) / T` cannot tell an exponent from the
/// neutral one of an autonomous flow (a limit cycle's finite-time λ1 is `O(1/T)`, the
/// log-growth of a bounded tangent vector).
pub const NEUTRAL_GROWTH: f64 = 1e3;

/// The judgement on an exponent, with its uncertainty and a margin.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// The 95 % interval of `λ1` lies above the neutral margin.
    Chaotic,
    /// The 95 % interval of `λ1` lies below minus the neutral margin.
    Regular,
    /// Neither: `λ1` is within its uncertainty or the margin of zero.
    Undecided,
}

impl Verdict {
    /// Name in output files: `chaotic`, `regular`, `undecided`.
    pub fn name(self) -> &'static str {
        match self {
            Verdict::Chaotic => "chaotic",
            Verdict::Regular => "regular",
            Verdict::Undecided => "undecided",
        }
    }
}

/// The Student-t interval `λ ± t_{(1+level)/2, b−1} se` of a mean over `blocks` blocks
/// (infinite with fewer than 2), for a two-sided `level` in the open interval (0, 1).
pub fn interval(
    lle: f64,
    se: f64,
    blocks: usize,
    level: f64,
) -> Result<(f64, f64), super::LyapunovError> {
    if !(level > 0.0 && level < 1.0) {
        return Err(super::LyapunovError::InvalidSetting {
            name: "level",
            reason: "an interval's level must lie strictly between 0 and 1 (e.g. 0.95)",
        });
    }
    if blocks < 2 {
        return Ok((f64::NEG_INFINITY, f64::INFINITY));
    }
    let half = crate::stats::student_t_quantile(0.5 * (1.0 + level), (blocks - 1) as f64) * se;
    Ok((lle - half, lle + half))
}

/// [`interval`] at 0.95.
fn interval95(lle: f64, se: f64, blocks: usize) -> (f64, f64) {
    interval(lle, se, blocks, 0.95).unwrap_or((f64::NEG_INFINITY, f64::INFINITY))
}

/// The verdict on `λ1` estimated over `blocks` blocks of total length `t_averaged`, with
/// standard error `se`: [`Verdict::Chaotic`] if its 95 % Student-t interval lies above
/// `m = ln(NEUTRAL_GROWTH) / t_averaged`, [`Verdict::Regular`] if below `−m`, else
/// [`Verdict::Undecided`]. A limit cycle is never chaotic by it; the paper's rule
/// (`λ1 ≥ 0`) is [`LyapunovEstimate::chaotic`].
pub fn verdict(lle: f64, se: f64, blocks: usize, t_averaged: f64) -> Verdict {
    let (lo, hi) = interval95(lle, se, blocks);
    let margin = crate::elementary::ln(NEUTRAL_GROWTH) / t_averaged;
    if lo > margin {
        Verdict::Chaotic
    } else if hi < -margin {
        Verdict::Regular
    } else {
        Verdict::Undecided
    }
}

/// The block sums of `ln R_jj` of an estimate (block-major: `sums[b k + j]`), the early
/// stop on them, and the exponents, standard errors and block estimates that follow.
pub(super) struct BlockAverages {
    k: usize,
    block_len: f64,
    sums: Vec<f64>,
}

impl BlockAverages {
    pub(super) fn new(k: usize, blocks: usize, block_len: f64) -> Self {
        Self {
            k,
            block_len,
            sums: Vec::with_capacity(blocks * k),
        }
    }

    /// Blocks so far.
    pub(super) fn used(&self) -> usize {
        self.sums.len() / self.k
    }

    /// Adds one block's sums; `true` once the early stop `es` ends the averaging.
    pub(super) fn push(&mut self, acc: &[f64], es: Option<EarlyStop>) -> bool {
        self.sums.extend_from_slice(acc);
        match es {
            Some(es) if self.used() >= es.min_blocks => {
                let (mean, se) = mean_and_error(&self.sums, self.k, 0, self.block_len);
                mean.abs() > es.confidence * se
            }
            _ => false,
        }
    }

    /// `true` once the precision stop `p` ends the averaging.
    pub(super) fn precise(&self, p: Option<Precision>) -> bool {
        match p {
            Some(p) if self.used() >= p.min_blocks.max(2) => {
                let (mean, se) = mean_and_error(&self.sums, self.k, 0, self.block_len);
                crate::stats::student_t_quantile(0.975, (self.used() - 1) as f64) * se
                    <= p.relative * mean.abs()
            }
            _ => false,
        }
    }

    /// The estimate from the blocks so far.
    pub(super) fn snapshot(&self, stats: Stats, averaged_steps: u64) -> LyapunovEstimate {
        BlockAverages {
            k: self.k,
            block_len: self.block_len,
            sums: self.sums.clone(),
        }
        .finish(stats, averaged_steps)
    }

    pub(super) fn finish(self, stats: Stats, averaged_steps: u64) -> LyapunovEstimate {
        let (k, used) = (self.k, self.used());
        let t_averaged = used as f64 * self.block_len;
        let exponents = (0..k)
            .map(|j| (0..used).map(|b| self.sums[b * k + j]).sum::<f64>() / t_averaged)
            .collect();
        let uncertainty = (0..k)
            .map(|j| mean_and_error(&self.sums, k, j, self.block_len).1)
            .collect();
        let blocks = (0..used)
            .map(|b| self.sums[b * k] / self.block_len)
            .collect();
        LyapunovEstimate {
            exponents,
            uncertainty,
            blocks,
            t_averaged,
            stats,
            averaged_steps,
            target_met: None,
        }
    }
}

impl std::fmt::Display for LyapunovEstimate {
    /// `λ1 = 0.0714 ± 0.0012 (95 % [0.0690, 0.0738]) over 1000 in 10 blocks: chaotic`, with
    /// the other exponents of a spectrum and a missed precision target named.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let (lo, hi) = self.interval95();
        write!(
            f,
            "λ1 = {:.6} ± {:.6} (95 % [{lo:.6}, {hi:.6}]) over {} in {} blocks: {}",
            self.lle(),
            self.lle_error(),
            self.t_averaged,
            self.blocks.len(),
            self.verdict()
        )?;
        if self.exponents.len() > 1 {
            write!(f, "; spectrum")?;
            for (l, u) in self.exponents.iter().zip(&self.uncertainty) {
                write!(f, " {l:.6}±{u:.6}")?;
            }
        }
        if self.target_met == Some(false) {
            write!(f, "; precision target NOT met (stopped at the time cap)")?;
        }
        Ok(())
    }
}

impl std::fmt::Display for Verdict {
    /// `chaotic`, `regular` or `undecided`.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Mean of the block estimates of exponent `j` and its standard error (standard deviation
/// of the blocks over the square root of their number).
fn mean_and_error(block_sums: &[f64], k: usize, j: usize, block_len: f64) -> (f64, f64) {
    let nb = block_sums.len() / k;
    let est = (0..nb).map(|b| block_sums[b * k + j] / block_len);
    let mean = est.clone().sum::<f64>() / nb as f64;
    if nb < 2 {
        return (mean, f64::INFINITY);
    }
    let var = est.map(|v| (v - mean).powi(2)).sum::<f64>() / (nb - 1) as f64;
    (mean, (var / nb as f64).sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A hand-built estimate without exponents (the fields are public) prints and judges
    /// without a panic.
    #[test]
    fn an_empty_estimate_does_not_panic() {
        let e = LyapunovEstimate {
            exponents: vec![],
            uncertainty: vec![],
            blocks: vec![],
            t_averaged: 0.0,
            stats: Stats::default(),
            averaged_steps: 0,
            target_met: None,
        };
        assert!(e.lle().is_nan());
        assert_eq!(e.verdict(), Verdict::Undecided);
        assert!(e.to_string().starts_with("λ1 = NaN"), "{e}");
        assert_eq!(e.interval95(), (f64::NEG_INFINITY, f64::INFINITY));
    }
}
