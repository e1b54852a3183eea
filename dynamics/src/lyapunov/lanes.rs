//! The paper's map estimator for the friction oscillator in SIMD lanes (issue 26): the
//! `2n + 1 = 7` states of one step component-major in 8 lanes (`x`, `ẋ` and `z` arrays; the
//! eighth lane repeats the main state), the four RK4 stages as straight-line lane
//! arithmetic (`Oscillator::rhs_lanes`: a branch is a select), the forcing
//! `U0 sin(Ω t)` once per stage time and the logarithms of the Gram–Schmidt diagonals once
//! per chunk of steps, both through the lane functions of [`crate::elementary`].
//!
//! Every operation on a lane is the operation the generic [`super::map::AxisMap`] does on
//! that state through `Oscillator::rhs_many`, in the same order, and the elementary functions
//! give the same bits in a lane as alone: the two paths agree bit for bit, whatever the lane
//! width the build uses (tests below; the lane width only changes speed).
//!
//! The lane width is chosen at run time: on x86-64 with AVX2 the chunk runs in a copy of
//! the same code compiled for AVX2 (4 × f64 per instruction), otherwise for the build's
//! baseline (SSE2 on x86-64: 2 × f64). At run time and not at build time because the
//! binaries must run on every node of a cluster, and a build for AVX2 stops with an illegal
//! instruction on a node without it; no FMA is enabled, so that both copies round alike.

use super::map::Stepper;
use super::{orthonormalise, LyapunovError};
use crate::elementary;
use crate::model::{Lanes, Oscillator, LANES};

/// Steps per chunk: the forcing of `3 · CHUNK` stage times and the logarithms of
/// `k · CHUNK` diagonals are computed together.
const CHUNK: usize = 64;

/// The map estimator's state for the oscillator (n = 3, k ≤ 3 columns).
pub(super) struct OscillatorMap<'a> {
    o: &'a Oscillator,
    k: usize,
    delta: f64,
    h: f64,
    t0: f64,
    steps: u64,
    /// Main trajectory.
    x: [f64; 3],
    /// Frame `Q`, `3 × k`, column-major.
    q: [f64; 9],
    next: [f64; 9],
    /// The forcing at the stage times `t`, `t + h/2`, `t + h` of each step of the chunk.
    forcing: [[f64; 3]; CHUNK],
    /// The Gram–Schmidt diagonals of each step of the chunk (1.0 where unused).
    norms: [f64; 3 * CHUNK],
}

impl<'a> OscillatorMap<'a> {
    pub(super) fn new(
        o: &'a Oscillator,
        t0: f64,
        x0: &[f64],
        k: usize,
        delta: f64,
        h: f64,
    ) -> Self {
        let mut q = [0.0; 9];
        for j in 0..k {
            q[j * 3 + j] = 1.0;
        }
        Self {
            o,
            k,
            delta,
            h,
            t0,
            steps: 0,
            x: [x0[0], x0[1], x0[2]],
            q,
            next: [0.0; 9],
            forcing: [[0.0; 3]; CHUNK],
            norms: [1.0; 3 * CHUNK],
        }
    }

    /// `m ≤ CHUNK` steps; their logarithms added to `acc` if given.
    #[inline(always)]
    fn chunk(&mut self, m: usize, acc: Option<&mut [f64]>) -> Result<(), LyapunovError> {
        // Stage times as the generic map computes them: t = t0 + steps·h, t + 0.5 h, t + h.
        let mut ts = [0.0; 3 * CHUNK];
        for s in 0..m {
            let t = self.t0 + (self.steps + s as u64) as f64 * self.h;
            ts[3 * s] = t;
            ts[3 * s + 1] = t + 0.5 * self.h;
            ts[3 * s + 2] = t + self.h;
        }
        for (s, stage) in ts.chunks_exact(LANES).enumerate() {
            let f = self
                .o
                .forcing_lanes(stage.try_into().expect("LANES stage times"));
            for (l, v) in f.iter().enumerate() {
                let i = s * LANES + l;
                self.forcing[i / 3][i % 3] = *v;
            }
        }
        for s in 0..m {
            self.step(s)?;
        }
        if let Some(acc) = acc {
            let mut logs = [0.0; 3 * CHUNK];
            for (out, r) in logs
                .chunks_exact_mut(LANES)
                .zip(self.norms.chunks_exact(LANES))
            {
                out.copy_from_slice(&elementary::ln_lanes::<LANES>(
                    r.try_into().expect("LANES diagonals"),
                ));
            }
            for s in 0..m {
                for (a, l) in acc.iter_mut().zip(&logs[3 * s..3 * s + self.k]) {
                    *a += l;
                }
            }
        }
        Ok(())
    }

    /// Step `s` of the chunk.
    #[inline(always)]
    fn step(&mut self, s: usize) -> Result<(), LyapunovError> {
        let (d, h) = (self.delta, self.h);
        let o = self.o;
        // Lane 0 the main state, 1 + 2j and 2 + 2j the state ± δ on axis j, 7 a spare.
        let mut x: Lanes = [self.x[0]; LANES];
        let mut v: Lanes = [self.x[1]; LANES];
        let mut z: Lanes = [self.x[2]; LANES];
        x[1] += d;
        x[2] -= d;
        v[3] += d;
        v[4] -= d;
        z[5] += d;
        z[6] -= d;
        let f = self.forcing[s];
        let mut k1 = [[0.0; LANES]; 3];
        let mut k2 = [[0.0; LANES]; 3];
        let mut k3 = [[0.0; LANES]; 3];
        let mut k4 = [[0.0; LANES]; 3];
        o.rhs_lanes(f[0], [&x, &v, &z], &mut k1);
        let a = 0.5 * h;
        let t1 = [
            axpy(&x, a, &k1[0]),
            axpy(&v, a, &k1[1]),
            axpy(&z, a, &k1[2]),
        ];
        o.rhs_lanes(f[1], [&t1[0], &t1[1], &t1[2]], &mut k2);
        let t2 = [
            axpy(&x, a, &k2[0]),
            axpy(&v, a, &k2[1]),
            axpy(&z, a, &k2[2]),
        ];
        o.rhs_lanes(f[1], [&t2[0], &t2[1], &t2[2]], &mut k3);
        let t3 = [
            axpy(&x, h, &k3[0]),
            axpy(&v, h, &k3[1]),
            axpy(&z, h, &k3[2]),
        ];
        o.rhs_lanes(f[2], [&t3[0], &t3[1], &t3[2]], &mut k4);
        let w = h / 6.0;
        let mut y = [x, v, z];
        let mut finite = true;
        for (c, yc) in y.iter_mut().enumerate() {
            for i in 0..LANES {
                yc[i] += w * (k1[c][i] + 2.0 * (k2[c][i] + k3[c][i]) + k4[c][i]);
            }
            // All eight lanes: the spare repeats lane 0's operations, so it is finite
            // exactly when lane 0 is, and a whole vector's test is cheaper than seven.
            for yv in yc.iter() {
                finite &= yv.is_finite();
            }
        }
        let t_next = self.t0 + (self.steps + 1) as f64 * h;
        if !finite {
            return Err(LyapunovError::Diverged {
                t: t_next,
                so_far: None,
            });
        }
        // JG column j (axis j), row i (component i), as the generic map's `jg[j n + i]`.
        let mut jg = [0.0; 9];
        for j in 0..3 {
            for i in 0..3 {
                jg[j * 3 + i] = (y[i][1 + 2 * j] - y[i][2 + 2 * j]) / (2.0 * d);
            }
        }
        self.x = [y[0][0], y[1][0], y[2][0]];
        let k = self.k;
        for c in 0..k {
            let mut out = [0.0; 3];
            for j in 0..3 {
                let qj = self.q[c * 3 + j];
                for i in 0..3 {
                    out[i] += jg[j * 3 + i] * qj;
                }
            }
            self.next[c * 3..c * 3 + 3].copy_from_slice(&out);
        }
        let mut r = [0.0; 3];
        orthonormalise(&mut self.next[..3 * k], &mut r[..k], 3, k, t_next)?;
        std::mem::swap(&mut self.q, &mut self.next);
        self.norms[3 * s..3 * s + k].copy_from_slice(&r[..k]);
        self.steps += 1;
        Ok(())
    }
}

/// `y + a k` on every lane.
#[inline(always)]
fn axpy(y: &Lanes, a: f64, k: &Lanes) -> Lanes {
    let mut out = [0.0; LANES];
    for i in 0..LANES {
        out[i] = y[i] + a * k[i];
    }
    out
}

impl Stepper for OscillatorMap<'_> {
    fn run(&mut self, steps: u64, mut acc: Option<&mut [f64]>) -> Result<(), LyapunovError> {
        let mut left = steps;
        while left > 0 {
            let m = left.min(CHUNK as u64) as usize;
            run_chunk(self, m, acc.as_deref_mut())?;
            left -= m as u64;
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

/// One chunk in the widest lanes the processor has (see the module).
fn run_chunk(
    map: &mut OscillatorMap<'_>,
    m: usize,
    acc: Option<&mut [f64]>,
) -> Result<(), LyapunovError> {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: `chunk_avx2` needs AVX2, which the processor was just found to have;
            // it is the same safe code as `chunk`, compiled for AVX2.
            #[allow(unsafe_code)]
            return unsafe { chunk_avx2(map, m, acc) };
        }
    }
    map.chunk(m, acc)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn chunk_avx2(
    map: &mut OscillatorMap<'_>,
    m: usize,
    acc: Option<&mut [f64]>,
) -> Result<(), LyapunovError> {
    map.chunk(m, acc)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::{ParamName, RawParams};

    fn chaotic_p2() -> Oscillator {
        let mut r = RawParams::default();
        r.set(ParamName::K1, 0.83125)
            .set(ParamName::K2, 0.1283)
            .set(ParamName::Omega, 0.6);
        Oscillator::new(r.check().unwrap())
    }

    /// The state after `parts` of steps, the logarithms summed.
    fn after(o: &Oscillator, parts: &[u64], k: usize) -> (Vec<u64>, Vec<u64>) {
        let mut map = OscillatorMap::new(o, 0.0, &[0.0; 3], k, 1e-4, 0.005);
        let mut acc = vec![0.0; k];
        for &p in parts {
            map.run(p, Some(&mut acc)).unwrap();
        }
        (
            map.x.iter().chain(&map.q).map(|v| v.to_bits()).collect(),
            acc.iter().map(|v| v.to_bits()).collect(),
        )
    }

    #[test]
    fn results_do_not_depend_on_how_steps_are_chunked() {
        // A chaotic point, where any difference in the last bit grows to O(1) within the
        // run: 3000 steps in one call, in chunk-straddling pieces and one step at a time.
        let o = chaotic_p2();
        for k in [1, 3] {
            let whole = after(&o, &[3000], k);
            assert_eq!(whole, after(&o, &[1, 63, 64, 65, 127, 1680, 1000], k));
            assert_eq!(whole, after(&o, &[1; 3000], k));
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn the_avx2_copy_and_the_baseline_copy_agree_bit_for_bit() {
        if !std::arch::is_x86_feature_detected!("avx2") {
            eprintln!("no AVX2 here: only the baseline copy exists at run time");
            return;
        }
        let o = chaotic_p2();
        let mut a = OscillatorMap::new(&o, 0.0, &[0.0; 3], 3, 1e-4, 0.005);
        let mut b = OscillatorMap::new(&o, 0.0, &[0.0; 3], 3, 1e-4, 0.005);
        let (mut acc_a, mut acc_b) = (vec![0.0; 3], vec![0.0; 3]);
        for _ in 0..50 {
            a.chunk(CHUNK, Some(&mut acc_a)).unwrap();
            // SAFETY: AVX2 was detected above.
            #[allow(unsafe_code)]
            unsafe {
                chunk_avx2(&mut b, CHUNK, Some(&mut acc_b)).unwrap()
            };
        }
        let bits = |m: &OscillatorMap, acc: &[f64]| -> Vec<u64> {
            m.x.iter()
                .chain(&m.q)
                .chain(acc)
                .map(|v| v.to_bits())
                .collect()
        };
        assert_eq!(bits(&a, &acc_a), bits(&b, &acc_b));
    }
}
