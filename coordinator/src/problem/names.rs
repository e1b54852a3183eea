//! The names of a study's choices — quantity, sampler, batch mode, crowding rule, nugget,
//! fit objective, kernel — in problem files, journals, metrics and on command lines. There is
//! one source for them: the serde names of the enums (`#[serde(rename…)]` on each type);
//! `parse_name` and `name_of` read and write them, and the `parse_*` functions below only
//! name the setting for the error message.

use super::{setting, Crowding, Mode, ProblemError, Qoi};
use crate::kriging::{FitObjective, Kernel, Nugget};
use crate::sampling::SamplerKind;
use serde::de::value::{Error as ValueError, StrDeserializer};
use serde::de::{DeserializeOwned, IntoDeserializer};
use serde::{Deserialize, Serialize};

/// The value named `s` (its serde name) of a setting `field`, or an error listing the
/// names.
pub fn parse_name<T: DeserializeOwned>(field: &'static str, s: &str) -> Result<T, ProblemError> {
    let de: StrDeserializer<'_, ValueError> = s.into_deserializer();
    T::deserialize(de).map_err(|e| setting(field, format!("'{s}': {e}")))
}

/// The serde name of a unit variant.
pub fn name_of<T: Serialize>(v: &T) -> String {
    match serde_json::to_value(v) {
        Ok(serde_json::Value::String(s)) => s,
        other => format!("{other:?}"),
    }
}

/// The kriging nugget of a study (issue 13).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum KrigingNugget {
    /// Interpolating kriging with the conditioning nugget rule (docs/methods.md §4).
    #[default]
    Rule,
    /// Regression kriging: the nugget fitted as a hyperparameter ([`Nugget::estimated`]).
    Estimated,
}

impl KrigingNugget {
    /// The kriging library's setting.
    pub fn setting(self) -> Nugget {
        match self {
            KrigingNugget::Rule => Nugget::default(),
            KrigingNugget::Estimated => Nugget::estimated(),
        }
    }
}

/// The kriging correlation function of a study of `qoi` unless it names one: the radial
/// Matérn 3/2 for both quantities (issue 13, measured in BENCHMARKS.md "Kriging variants and
/// peers"). On P0's Table 3 samples it has the higher likelihood at every size and the
/// lower MAE (0.348 … 0.103 s against 0.360 … 0.408 s), and it makes EIGF-60 and MEPE-60
/// beat TPLHD-60; on the LLE problems it raises the guided MiVor's a_p(≥ 0) on P4 and P5.
/// The paper's product form stays available (`kernel = "matern32"`, and `coordinator paper`
/// uses it for the paper's rows).
pub fn default_kernel(qoi: Qoi) -> Kernel {
    match qoi {
        Qoi::StickingTime | Qoi::Lle | Qoi::Model => Kernel::Matern32Radial,
    }
}

/// Parses a quantity of interest: `lle`, `sticking_time`.
pub fn parse_qoi(s: &str) -> Result<Qoi, ProblemError> {
    parse_name("qoi", s)
}

/// Parses a sampler name (case-insensitive; `lhs` is an alias of `random`).
pub fn parse_sampler(s: &str) -> Result<SamplerKind, ProblemError> {
    parse_name("sampler", &s.to_ascii_lowercase())
}

/// The name of a sampler in files and on the command line.
pub fn sampler_name(k: SamplerKind) -> String {
    name_of(&k)
}

/// Parses a batch mode: `sync`, `async`.
pub fn parse_mode(s: &str) -> Result<Mode, ProblemError> {
    parse_name("mode", s)
}

/// Parses a crowding rule: `authors`, `spec`.
pub fn parse_crowding(s: &str) -> Result<Crowding, ProblemError> {
    parse_name("crowding", s)
}

/// Parses a kriging nugget choice: `rule`, `estimated`.
pub fn parse_nugget(s: &str) -> Result<KrigingNugget, ProblemError> {
    parse_name("nugget", s)
}

/// Parses a kriging fit objective: `likelihood`, `loo`.
pub fn parse_fit_objective(s: &str) -> Result<FitObjective, ProblemError> {
    parse_name("fit_objective", s)
}

/// The name of a fit objective in problem files, journals and on the command line.
pub fn fit_objective_name(o: FitObjective) -> String {
    name_of(&o)
}

/// Parses a kriging correlation function: `matern32`, `matern32-radial`, `matern52`,
/// `squared-exponential`.
pub fn parse_kernel(s: &str) -> Result<Kernel, ProblemError> {
    parse_name("kernel", s)
}

/// The name of a kernel in problem files, journals and on the command line.
pub fn kernel_name(k: Kernel) -> String {
    name_of(&k)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every variant's name reads back as itself, and the names are the documented ones.
    #[test]
    fn names_round_trip() {
        for k in [
            SamplerKind::MiVor,
            SamplerKind::GuidedMiVor,
            SamplerKind::GuidedMiVorU,
            SamplerKind::GuidedMiVorUv,
            SamplerKind::U,
            SamplerKind::Eff,
            SamplerKind::Straddle,
            SamplerKind::Sur,
            SamplerKind::SurBalanced,
            SamplerKind::Eigf,
            SamplerKind::Mepe,
            SamplerKind::Tplhd,
            SamplerKind::RandomLhs,
        ] {
            assert_eq!(parse_sampler(&sampler_name(k)).unwrap(), k);
        }
        let names: Vec<String> = [
            Kernel::Matern32,
            Kernel::Matern32Radial,
            Kernel::Matern52,
            Kernel::SquaredExponential,
        ]
        .iter()
        .map(|k| kernel_name(*k))
        .collect();
        assert_eq!(
            names,
            [
                "matern32",
                "matern32-radial",
                "matern52",
                "squared-exponential"
            ]
        );
        assert_eq!(sampler_name(SamplerKind::GuidedMiVor), "mivor-guided");
        assert_eq!(sampler_name(SamplerKind::RandomLhs), "random");
        assert_eq!(parse_sampler("LHS").unwrap(), SamplerKind::RandomLhs);
        assert_eq!(fit_objective_name(FitObjective::LeaveOneOut), "loo");
        assert_eq!(name_of(&KrigingNugget::Estimated), "estimated");
        assert_eq!(name_of(&Qoi::StickingTime), "sticking_time");
        assert_eq!(name_of(&Mode::Async), "async");
        assert_eq!(name_of(&Crowding::Authors), "authors");
        let e = parse_kernel("rbf").unwrap_err().to_string();
        assert!(e.contains("'rbf'") && e.contains("matern32-radial"), "{e}");
    }
}
