//! Quantiles for the uncertainty of the Lyapunov estimates: the standard normal
//! (P. J. Acklam's rational approximation, relative error below 1.2e-9) and
//! Student's t (exact for 1 and 2 degrees of freedom, the Cornish–Fisher expansion of
//! Abramowitz & Stegun 26.7.5 above: at 3 degrees of freedom within 0.2 % (95 %) and 0.8 %
//! (99 % two-sided), at 10 and more within 3e-5).

/// Quantile of the standard normal distribution at probability `p ∈ (0, 1)`.
pub fn normal_quantile(p: f64) -> f64 {
    const A: [f64; 6] = [
        -3.969_683_028_665_376e1,
        2.209_460_984_245_205e2,
        -2.759_285_104_469_687e2,
        1.383_577_518_672_69e2,
        -3.066_479_806_614_716e1,
        2.506_628_277_459_239,
    ];
    const B: [f64; 5] = [
        -5.447_609_879_822_406e1,
        1.615_858_368_580_409e2,
        -1.556_989_798_598_866e2,
        6.680_131_188_771_972e1,
        -1.328_068_155_288_572e1,
    ];
    const C: [f64; 6] = [
        -7.784_894_002_430_293e-3,
        -3.223_964_580_411_365e-1,
        -2.400_758_277_161_838,
        -2.549_732_539_343_734,
        4.374_664_141_464_968,
        2.938_163_982_698_783,
    ];
    const D: [f64; 4] = [
        7.784_695_709_041_462e-3,
        3.224_671_290_700_398e-1,
        2.445_134_137_142_996,
        3.754_408_661_907_416,
    ];
    if !(p > 0.0 && p < 1.0) {
        return f64::NAN;
    }
    let lo = 0.02425;
    if p < lo {
        let q = (-2.0 * crate::elementary::ln(p)).sqrt();
        (((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    } else if p <= 1.0 - lo {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    } else {
        let q = (-2.0 * crate::elementary::ln(1.0 - p)).sqrt();
        -(((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    }
}

/// Quantile of Student's t distribution with `dof` degrees of freedom at probability `p`.
pub fn student_t_quantile(p: f64, dof: f64) -> f64 {
    if !(p > 0.0 && p < 1.0 && dof >= 1.0) {
        return f64::NAN;
    }
    if dof == 1.0 {
        return (std::f64::consts::PI * (p - 0.5)).tan();
    }
    if dof == 2.0 {
        return (2.0 * p - 1.0) / (2.0 * p * (1.0 - p)).sqrt();
    }
    let z = normal_quantile(p);
    let (z2, n) = (z * z, dof);
    let g1 = (z2 + 1.0) * z / 4.0;
    let g2 = ((5.0 * z2 + 16.0) * z2 + 3.0) * z / 96.0;
    let g3 = (((3.0 * z2 + 19.0) * z2 + 17.0) * z2 - 15.0) * z / 384.0;
    let g4 = ((((79.0 * z2 + 776.0) * z2 + 1482.0) * z2 - 1920.0) * z2 - 945.0) * z / 92160.0;
    z + g1 / n + g2 / (n * n) + g3 / (n * n * n) + g4 / (n * n * n * n)
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    /// Against tabulated values (e.g. NIST/SEMATECH e-Handbook, table of the t distribution);
    /// the normal quantiles within Acklam's bound of 1.15e-9.
    #[test]
    fn quantiles_match_tables() {
        assert_relative_eq!(
            normal_quantile(0.975),
            1.959_963_984_540_054,
            max_relative = 1.2e-9
        );
        assert_relative_eq!(
            normal_quantile(0.995),
            2.575_829_303_548_901,
            max_relative = 1.2e-9
        );
        assert_relative_eq!(
            normal_quantile(0.001),
            -3.090_232_306_167_814,
            max_relative = 1e-8
        );
        for (dof, q975, q995) in [
            (1.0, 12.706_204_736, 63.656_741_162),
            (2.0, 4.302_652_730, 9.924_843_201),
            (3.0, 3.182_446_305, 5.840_909_309),
            (9.0, 2.262_157_163, 3.249_835_541),
            (19.0, 2.093_024_054, 2.860_934_606),
            (39.0, 2.022_690_901, 2.707_913_184),
        ] {
            let tol = if dof == 3.0 { 8e-3 } else { 1e-4 };
            assert_relative_eq!(student_t_quantile(0.975, dof), q975, max_relative = tol);
            assert_relative_eq!(student_t_quantile(0.995, dof), q995, max_relative = tol);
        }
        assert!(student_t_quantile(1.0, 5.0).is_nan());
    }
}
