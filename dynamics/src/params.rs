//! Oscillator parameters: names, the defaults of docs/methods.md §1, and validation from raw values into the
//! checked [`Params`] type.

use std::fmt;
use std::str::FromStr;

/// The parameters of the mass-on-belt model (docs/methods.md §1), plus the bristle-deflection settings.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum ParamName {
    /// Mass `M` (kg).
    M,
    /// Belt velocity `V0` (m/s).
    V0,
    /// Viscous damping `D` (N·s/m).
    D,
    /// Static friction coefficient `μs`.
    MuS,
    /// Stribeck velocity `Vs` (m/s).
    Vs,
    /// Forcing amplitude `U0` (N).
    U0,
    /// Normal load `N0` (N).
    N0,
    /// Bristle stiffness `σ0` (N/m).
    Sigma0,
    /// Bristle damping `σ1` (N·s/m).
    Sigma1,
    /// Viscous friction `σ2` (N·s/m).
    Sigma2,
    /// Forcing frequency `Ω` (rad/s).
    Omega,
    /// Cubic stiffness `K1` (N/m³).
    K1,
    /// Linear stiffness `K2` (N/m).
    K2,
    /// Kinetic friction coefficient `μk`.
    MuK,
    /// Constant maximal bristle deflection `z_max` (m); setting it selects constant `z_max`.
    ZMax,
    /// Constant break-away deflection `z_ba` (m); needs `z_max`.
    ZBa,
    /// Ratio `z_ba / z_max` (default 0.7).
    ZBaRatio,
}

impl ParamName {
    /// Every parameter, in the order of the paper's Table 1 (docs/methods.md §1) followed by the deflection settings.
    pub const ALL: [ParamName; 17] = [
        ParamName::M,
        ParamName::V0,
        ParamName::D,
        ParamName::MuS,
        ParamName::Vs,
        ParamName::U0,
        ParamName::N0,
        ParamName::Sigma0,
        ParamName::Sigma1,
        ParamName::Sigma2,
        ParamName::Omega,
        ParamName::K1,
        ParamName::K2,
        ParamName::MuK,
        ParamName::ZMax,
        ParamName::ZBa,
        ParamName::ZBaRatio,
    ];

    /// Canonical ASCII name, as accepted on the command line and written in files.
    pub fn as_str(self) -> &'static str {
        match self {
            ParamName::M => "M",
            ParamName::V0 => "V0",
            ParamName::D => "D",
            ParamName::MuS => "mu_s",
            ParamName::Vs => "Vs",
            ParamName::U0 => "U0",
            ParamName::N0 => "N0",
            ParamName::Sigma0 => "sigma0",
            ParamName::Sigma1 => "sigma1",
            ParamName::Sigma2 => "sigma2",
            ParamName::Omega => "Omega",
            ParamName::K1 => "K1",
            ParamName::K2 => "K2",
            ParamName::MuK => "mu_k",
            ParamName::ZMax => "z_max",
            ParamName::ZBa => "z_ba",
            ParamName::ZBaRatio => "z_ba_ratio",
        }
    }

    /// Comma-separated list of the canonical names, for error messages and help.
    pub fn known_names() -> String {
        Self::ALL.map(Self::as_str).join(", ")
    }
}

impl fmt::Display for ParamName {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for ParamName {
    type Err = ParamError;
    fn from_str(s: &str) -> Result<Self, ParamError> {
        let alias = match s {
            "μs" | "mus" => Some(ParamName::MuS),
            "μk" | "muk" => Some(ParamName::MuK),
            "σ0" => Some(ParamName::Sigma0),
            "σ1" => Some(ParamName::Sigma1),
            "σ2" => Some(ParamName::Sigma2),
            "Ω" | "omega" => Some(ParamName::Omega),
            _ => None,
        };
        alias
            .or_else(|| Self::ALL.into_iter().find(|p| p.as_str() == s))
            .ok_or_else(|| ParamError::UnknownName {
                name: s.to_owned(),
                known: Self::known_names(),
            })
    }
}

/// Why raw parameters were rejected. Every variant names the parameter and the rule.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ParamError {
    /// The name is not a parameter of the model.
    #[error("unknown parameter '{name}' (known: {known})")]
    UnknownName {
        /// Name as given.
        name: String,
        /// The accepted names.
        known: String,
    },
    /// A parameter assigned twice (perhaps under two of its names).
    #[error("parameter {name} is set twice ('{first}' and '{second}'): give it once")]
    Repeated {
        /// Parameter.
        name: ParamName,
        /// The first assignment.
        first: String,
        /// The second.
        second: String,
    },
    /// A `NAME=VALUE` assignment without `=`.
    #[error("expected NAME=VALUE, got '{text}'")]
    Malformed {
        /// Text as given.
        text: String,
    },
    /// The value does not parse as a number.
    #[error("parameter {name}: '{value}' is not a number")]
    NotANumber {
        /// Parameter.
        name: ParamName,
        /// Text as given.
        value: String,
    },
    /// NaN or infinity.
    #[error("parameter {name} must be finite, got {value}")]
    NonFinite {
        /// Parameter.
        name: ParamName,
        /// Value given.
        value: f64,
    },
    /// A parameter that must be strictly positive is not.
    #[error("parameter {name} must be > 0, got {value}")]
    NotPositive {
        /// Parameter.
        name: ParamName,
        /// Value given.
        value: f64,
    },
    /// A parameter that must not be negative is.
    #[error("parameter {name} must be >= 0, got {value}")]
    Negative {
        /// Parameter.
        name: ParamName,
        /// Value given.
        value: f64,
    },
    /// A value that makes the oscillator meaningless to simulate (it diverges or has no
    /// forcing), with the reason.
    #[error("parameter {name} = {value}: {rule}")]
    Unphysical {
        /// Parameter.
        name: ParamName,
        /// Value given.
        value: f64,
        /// The rule and why it exists.
        rule: &'static str,
    },
    /// `μs < μk`: static friction below kinetic friction.
    #[error(
        "mu_s must be >= mu_k (static friction at least kinetic), got mu_s = {mu_s}, mu_k = {mu_k}"
    )]
    StaticBelowKinetic {
        /// Static coefficient.
        mu_s: f64,
        /// Kinetic coefficient.
        mu_k: f64,
    },
    /// `z_ba ≥ z_max`.
    #[error("z_ba must be < z_max, got z_ba = {z_ba}, z_max = {z_max}")]
    BreakawayNotBelowMax {
        /// Break-away deflection.
        z_ba: f64,
        /// Maximal deflection.
        z_max: f64,
    },
    /// The ratio `z_ba/z_max` outside `[0, 1)`.
    #[error("z_ba_ratio must lie in [0, 1) so that z_ba < z_max, got {value}")]
    RatioOutOfRange {
        /// Value given.
        value: f64,
    },
    /// `z_ba` without `z_max`.
    #[error("z_ba sets a constant break-away deflection and needs z_max as well")]
    BreakawayWithoutMax,
}

/// How the break-away and maximal bristle deflections are chosen (docs/methods.md §1, a project's choice).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ZConvention {
    /// `z_max(V_R) = g(V_R)/σ0` (Dupont et al. 2002 steady state), `z_ba = ratio · z_max`.
    SteadyState {
        /// `z_ba / z_max`, in `[0, 1)`.
        ratio: f64,
    },
    /// Constant deflections.
    Constant {
        /// Maximal deflection (m).
        z_max: f64,
        /// Break-away deflection (m), `< z_max`.
        z_ba: f64,
    },
}

/// Raw, unchecked parameter values, starting from the defaults of docs/methods.md §1 (problem P0's centre:
/// `K1 = 0.75`, `K2 = 0.3`, `Ω = 0.6`).
#[derive(Debug, Clone, PartialEq)]
pub struct RawParams {
    values: [Option<f64>; ParamName::ALL.len()],
}

impl Default for RawParams {
    fn default() -> Self {
        let mut r = Self {
            values: [None; ParamName::ALL.len()],
        };
        for p in ParamName::ALL {
            r.values[p as usize] = default_value(p);
        }
        r
    }
}

fn default_value(p: ParamName) -> Option<f64> {
    Some(match p {
        ParamName::M => 1.0,
        ParamName::V0 => 0.1,
        ParamName::D => 0.0,
        ParamName::MuS => 0.3,
        ParamName::Vs => 0.1,
        ParamName::U0 => 0.1,
        ParamName::N0 => 1.0,
        ParamName::Sigma0 => 100.0,
        ParamName::Sigma1 => 10.0,
        ParamName::Sigma2 => 0.1,
        ParamName::Omega => 0.6,
        ParamName::K1 => 0.75,
        ParamName::K2 => 0.3,
        ParamName::MuK => 0.15,
        ParamName::ZBaRatio => 0.7,
        ParamName::ZMax | ParamName::ZBa => return None,
    })
}

impl RawParams {
    /// Sets one value.
    pub fn set(&mut self, name: ParamName, value: f64) -> &mut Self {
        self.values[name as usize] = Some(value);
        self
    }

    /// The value of `name`, if set (every model parameter has a default).
    pub fn get(&self, name: ParamName) -> Option<f64> {
        self.values[name as usize]
    }

    /// Parses `NAME=VALUE` and sets it.
    pub fn set_assignment(&mut self, text: &str) -> Result<&mut Self, ParamError> {
        let (name, value) = text.split_once('=').ok_or_else(|| ParamError::Malformed {
            text: text.to_owned(),
        })?;
        let name: ParamName = name.trim().parse()?;
        let v: f64 = value.trim().parse().map_err(|_| ParamError::NotANumber {
            name,
            value: value.to_owned(),
        })?;
        Ok(self.set(name, v))
    }

    /// The defaults with the `NAME=VALUE` assignments applied (names as
    /// [`RawParams::set_assignment`] takes them); a parameter assigned twice, under any of
    /// its names, is refused rather than the last value silently winning.
    pub fn from_assignments<S: AsRef<str>>(list: &[S]) -> Result<Self, ParamError> {
        let mut raw = Self::default();
        let mut given: Vec<(ParamName, String)> = Vec::new();
        for a in list {
            let a = a.as_ref();
            raw.set_assignment(a)?;
            let name: ParamName = a.split_once('=').map_or(a, |(n, _)| n).trim().parse()?;
            if let Some((_, first)) = given.iter().find(|(n, _)| *n == name) {
                return Err(ParamError::Repeated {
                    name,
                    first: first.clone(),
                    second: a.to_owned(),
                });
            }
            given.push((name, a.to_owned()));
        }
        Ok(raw)
    }

    /// Validates every rule of docs/methods.md §1.
    pub fn check(&self) -> Result<Params, ParamError> {
        for p in ParamName::ALL {
            if let Some(v) = self.get(p) {
                if !v.is_finite() {
                    return Err(ParamError::NonFinite { name: p, value: v });
                }
            }
        }
        let v = |p: ParamName| self.get(p).unwrap_or(0.0);
        for p in [
            ParamName::M,
            ParamName::Sigma0,
            ParamName::Vs,
            ParamName::MuK,
            ParamName::N0,
        ] {
            if v(p) <= 0.0 {
                return Err(ParamError::NotPositive {
                    name: p,
                    value: v(p),
                });
            }
        }
        let rules: [(ParamName, bool, &'static str); 6] = [
            (
                ParamName::Omega,
                v(ParamName::Omega) > 0.0,
                "the forcing frequency must be > 0",
            ),
            (
                ParamName::D,
                v(ParamName::D) >= 0.0,
                "must be >= 0: negative damping feeds energy into the motion, which then grows \
                 without bound",
            ),
            (
                ParamName::Sigma1,
                v(ParamName::Sigma1) >= 0.0,
                "must be >= 0: negative bristle damping feeds energy into the friction contact",
            ),
            (
                ParamName::Sigma2,
                v(ParamName::Sigma2) >= 0.0,
                "must be >= 0: negative viscous friction feeds energy into the motion",
            ),
            (
                ParamName::K1,
                v(ParamName::K1) >= 0.0,
                "must be >= 0: a negative cubic stiffness turns the spring repulsive at large \
                 deflection and the mass escapes",
            ),
            (
                ParamName::K2,
                v(ParamName::K1) > 0.0 || v(ParamName::K2) >= 0.0,
                "must be >= 0 when K1 = 0: the restoring force K1 X³ + K2 X is then repulsive \
                 at every deflection and the mass escapes",
            ),
        ];
        if let Some(&(name, _, rule)) = rules.iter().find(|r| !r.1) {
            return Err(ParamError::Unphysical {
                name,
                value: v(name),
                rule,
            });
        }
        if v(ParamName::MuS) < v(ParamName::MuK) {
            return Err(ParamError::StaticBelowKinetic {
                mu_s: v(ParamName::MuS),
                mu_k: v(ParamName::MuK),
            });
        }
        let ratio = v(ParamName::ZBaRatio);
        if !(0.0..1.0).contains(&ratio) {
            return Err(ParamError::RatioOutOfRange { value: ratio });
        }
        let z = match (self.get(ParamName::ZMax), self.get(ParamName::ZBa)) {
            (None, None) => ZConvention::SteadyState { ratio },
            (None, Some(_)) => return Err(ParamError::BreakawayWithoutMax),
            (Some(z_max), z_ba) => {
                if z_max <= 0.0 {
                    return Err(ParamError::NotPositive {
                        name: ParamName::ZMax,
                        value: z_max,
                    });
                }
                let z_ba = z_ba.unwrap_or(ratio * z_max);
                if z_ba < 0.0 {
                    return Err(ParamError::Negative {
                        name: ParamName::ZBa,
                        value: z_ba,
                    });
                }
                if z_ba >= z_max {
                    return Err(ParamError::BreakawayNotBelowMax { z_ba, z_max });
                }
                ZConvention::Constant { z_max, z_ba }
            }
        };
        Ok(Params {
            m: v(ParamName::M),
            v0: v(ParamName::V0),
            d: v(ParamName::D),
            mu_s: v(ParamName::MuS),
            vs: v(ParamName::Vs),
            u0: v(ParamName::U0),
            n0: v(ParamName::N0),
            sigma0: v(ParamName::Sigma0),
            sigma1: v(ParamName::Sigma1),
            sigma2: v(ParamName::Sigma2),
            omega: v(ParamName::Omega),
            k1: v(ParamName::K1),
            k2: v(ParamName::K2),
            mu_k: v(ParamName::MuK),
            z,
        })
    }
}

/// Validated parameters: every rule of docs/methods.md §1 holds. Build with [`RawParams::check`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Params {
    /// Mass `M`.
    pub m: f64,
    /// Belt velocity `V0`.
    pub v0: f64,
    /// Damping `D`.
    pub d: f64,
    /// Static friction coefficient `μs`.
    pub mu_s: f64,
    /// Stribeck velocity `Vs`.
    pub vs: f64,
    /// Forcing amplitude `U0`.
    pub u0: f64,
    /// Normal load `N0`.
    pub n0: f64,
    /// Bristle stiffness `σ0`.
    pub sigma0: f64,
    /// Bristle damping `σ1`.
    pub sigma1: f64,
    /// Viscous friction `σ2`.
    pub sigma2: f64,
    /// Forcing frequency `Ω`.
    pub omega: f64,
    /// Cubic stiffness `K1`.
    pub k1: f64,
    /// Linear stiffness `K2`.
    pub k2: f64,
    /// Kinetic friction coefficient `μk`.
    pub mu_k: f64,
    /// Deflection convention.
    pub z: ZConvention,
}

impl Default for Params {
    fn default() -> Self {
        // The defaults satisfy every rule; a failure here is a programming error.
        RawParams::default()
            .check()
            .expect("the documented defaults are valid")
    }
}

impl Params {
    /// The raw values these parameters came from (inverse of [`RawParams::check`]).
    pub fn to_raw(&self) -> RawParams {
        let mut r = RawParams::default();
        r.set(ParamName::M, self.m)
            .set(ParamName::V0, self.v0)
            .set(ParamName::D, self.d)
            .set(ParamName::MuS, self.mu_s)
            .set(ParamName::Vs, self.vs)
            .set(ParamName::U0, self.u0)
            .set(ParamName::N0, self.n0)
            .set(ParamName::Sigma0, self.sigma0)
            .set(ParamName::Sigma1, self.sigma1)
            .set(ParamName::Sigma2, self.sigma2)
            .set(ParamName::Omega, self.omega)
            .set(ParamName::K1, self.k1)
            .set(ParamName::K2, self.k2)
            .set(ParamName::MuK, self.mu_k);
        match self.z {
            ZConvention::SteadyState { ratio } => {
                r.set(ParamName::ZBaRatio, ratio);
            }
            ZConvention::Constant { z_max, z_ba } => {
                r.set(ParamName::ZMax, z_max).set(ParamName::ZBa, z_ba);
            }
        }
        r
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn err_of(assignments: &[&str]) -> String {
        let mut r = RawParams::default();
        for a in assignments {
            if let Err(e) = r.set_assignment(a) {
                return e.to_string();
            }
        }
        r.check().unwrap_err().to_string()
    }

    /// Issue 23, items 7 and 8: `--set Omega=0.6 --set Ω=0.9` kept the last value; a
    /// spring with K1 = 0 and K2 < 0 (repulsive everywhere) ran until its step budget.
    #[test]
    fn repeated_assignments_and_repulsive_springs_are_refused() {
        let e = RawParams::from_assignments(&["Omega=0.6", "K1=1", "Ω=0.9"]).unwrap_err();
        assert!(
            matches!(
                e,
                ParamError::Repeated {
                    name: ParamName::Omega,
                    ..
                }
            ),
            "{e}"
        );
        assert!(e.to_string().contains("'Omega=0.6' and 'Ω=0.9'"), "{e}");
        let r = RawParams::from_assignments(&["Omega=0.6", "K1=1"]).unwrap();
        assert_eq!(r.get(ParamName::Omega), Some(0.6));
        let msg = err_of(&["K1=0", "K2=-0.1"]);
        assert!(msg.contains("K2") && msg.contains("repulsive"), "{msg}");
        // A double well (K1 > 0, K2 < 0) confines the mass: accepted.
        let mut r = RawParams::default();
        r.set(ParamName::K1, 1.0).set(ParamName::K2, -0.1);
        assert!(r.check().is_ok());
    }

    #[test]
    fn defaults_are_valid_and_round_trip() {
        let p = Params::default();
        assert_eq!(p.k1, 0.75);
        assert_eq!(p.z, ZConvention::SteadyState { ratio: 0.7 });
        assert_eq!(p.to_raw().check().unwrap(), p);
    }

    #[test]
    fn each_rule_has_its_message() {
        let cases: &[(&[&str], &str)] = &[
            (&["M=0"], "parameter M must be > 0, got 0"),
            (&["M=-1"], "parameter M must be > 0, got -1"),
            (&["sigma0=0"], "parameter sigma0 must be > 0"),
            (&["Vs=-0.1"], "parameter Vs must be > 0"),
            (&["mu_k=0"], "parameter mu_k must be > 0"),
            (&["N0=0"], "parameter N0 must be > 0"),
            (&["mu_s=0.1"], "mu_s must be >= mu_k"),
            (&["K1=nan"], "parameter K1 must be finite, got NaN"),
            (&["Omega=inf"], "parameter Omega must be finite, got inf"),
            (&["z_max=0.002", "z_ba=0.002"], "z_ba must be < z_max"),
            (&["z_max=0.002", "z_ba=0.003"], "z_ba must be < z_max"),
            (&["z_max=0"], "parameter z_max must be > 0"),
            (&["z_max=0.002", "z_ba=-1"], "parameter z_ba must be >= 0"),
            (&["z_ba=0.001"], "needs z_max"),
            (&["z_ba_ratio=1"], "z_ba_ratio must lie in [0, 1)"),
            (&["K3=1"], "unknown parameter 'K3' (known: M, V0,"),
            (&["K1"], "expected NAME=VALUE, got 'K1'"),
            (&["K1=abc"], "parameter K1: 'abc' is not a number"),
            (
                &["Omega=0"],
                "parameter Omega = 0: the forcing frequency must be > 0",
            ),
            (&["Omega=-1"], "parameter Omega = -1: the forcing frequency"),
            (
                &["D=-1"],
                "parameter D = -1: must be >= 0: negative damping",
            ),
            (&["sigma1=-0.5"], "parameter sigma1 = -0.5: must be >= 0"),
            (&["sigma2=-0.5"], "parameter sigma2 = -0.5: must be >= 0"),
            (
                &["K1=-1"],
                "parameter K1 = -1: must be >= 0: a negative cubic stiffness",
            ),
        ];
        for (args, msg) in cases {
            let e = err_of(args);
            assert!(e.contains(msg), "{args:?}: '{e}' lacks '{msg}'");
        }
    }

    #[test]
    fn aliases_and_constant_convention() {
        let mut r = RawParams::default();
        r.set_assignment("μk=0.1").unwrap();
        r.set_assignment("Ω = 0.9").unwrap();
        r.set_assignment("z_max=0.003").unwrap();
        let p = r.check().unwrap();
        assert_eq!((p.mu_k, p.omega), (0.1, 0.9));
        match p.z {
            ZConvention::Constant { z_max, z_ba } => {
                assert_eq!(z_max, 0.003);
                approx::assert_relative_eq!(z_ba, 0.0021, max_relative = 1e-12);
            }
            other => panic!("expected constant convention, got {other:?}"),
        }
    }
}
