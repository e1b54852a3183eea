//! Models a worker evaluates besides the built-in oscillator: any type implementing
//! [`Model`] (a Rust model in a few lines), or an external program through
//! [`command::CommandModel`] (a Python script, a code that reads files).
//!
//! A model declares its parameters (in order) and its outputs by name ([`Spec`]); an
//! evaluation maps one parameter vector in that order to one [`Output`] per declared output,
//! or to a [`Failure`] that says why, with the last lines the program wrote to stderr.
//! [`evaluate_checked`] is the one entry every caller goes through: it checks the vector
//! against the spec and the model's own rules, and the outputs for count and finiteness, so
//! that no model can hand a NaN, a missing value or a wrong count to the coordinator.

pub mod command;
pub mod file;

use std::time::Duration;

/// Most parameters a model may declare (the coordinator's boxes allow 12 dimensions; the
/// rest are held fixed).
pub const MAX_PARAMS: usize = 256;

/// Most outputs a model may declare.
pub const MAX_OUTPUTS: usize = 64;

/// What a model declares: its name, its parameters in order and its outputs.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Spec {
    /// The model's name (for logs and provenance).
    pub name: String,
    /// Parameter names, in the order of the vectors the model evaluates.
    pub params: Vec<String>,
    /// Output names, in the order of the values it returns.
    pub outputs: Vec<String>,
}

/// A declaration that cannot be used.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum SpecError {
    /// A name of the wrong form.
    #[error(
        "{what} name {name:?} must start with a letter or _ and hold letters, digits, _ . - \
         only (at most 64 characters)"
    )]
    Name {
        /// Parameter, output or model.
        what: &'static str,
        /// The name given.
        name: String,
    },
    /// A name given twice.
    #[error("{what} {name:?} is declared twice")]
    Duplicate {
        /// Parameter or output.
        what: &'static str,
        /// The name given.
        name: String,
    },
    /// Too few or too many names.
    #[error("a model declares 1 to {max} {what}s; got {got}")]
    Count {
        /// Parameter or output.
        what: &'static str,
        /// How many were given.
        got: usize,
        /// The limit.
        max: usize,
    },
}

/// Whether `name` may name a model, a parameter or an output: what a TOML bare key, a CSV
/// header and a JSON key all take without quoting.
pub fn valid_name(name: &str) -> bool {
    let mut chars = name.chars();
    matches!(chars.next(), Some(c) if c.is_ascii_alphabetic() || c == '_')
        && name.len() <= 64
        && chars.all(|c| c.is_ascii_alphanumeric() || "_.-".contains(c))
}

impl Spec {
    /// A checked declaration.
    pub fn new(name: &str, params: &[&str], outputs: &[&str]) -> Result<Self, SpecError> {
        if !valid_name(name) {
            return Err(SpecError::Name {
                what: "model",
                name: name.into(),
            });
        }
        for (what, names, max) in [
            ("parameter", params, MAX_PARAMS),
            ("output", outputs, MAX_OUTPUTS),
        ] {
            if names.is_empty() || names.len() > max {
                return Err(SpecError::Count {
                    what,
                    got: names.len(),
                    max,
                });
            }
            for (i, n) in names.iter().enumerate() {
                if !valid_name(n) {
                    return Err(SpecError::Name {
                        what,
                        name: (*n).into(),
                    });
                }
                if names[..i].contains(n) {
                    return Err(SpecError::Duplicate {
                        what,
                        name: (*n).into(),
                    });
                }
            }
        }
        Ok(Self {
            name: name.into(),
            params: params.iter().map(|s| (*s).into()).collect(),
            outputs: outputs.iter().map(|s| (*s).into()).collect(),
        })
    }
}

/// One output of one evaluation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Output {
    /// The value.
    pub value: f64,
    /// Its standard error, when the model estimates one (an LLE does).
    pub uncertainty: Option<f64>,
}

impl Output {
    /// A value without an uncertainty.
    pub fn exact(value: f64) -> Self {
        Self {
            value,
            uncertainty: None,
        }
    }
}

/// Classes of failed evaluations.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FailureKind {
    /// The parameters broke a rule of the spec or of the model.
    InvalidParams,
    /// The model (or its program) failed: it reported an error, exited, crashed, or could
    /// not be started.
    Model,
    /// No answer within the time allowed (the program was killed).
    Timeout,
    /// An answer that is not one: garbage, a wrong id, a missing or non-finite output.
    BadAnswer,
}

/// Why one evaluation failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{cause}")]
pub struct Failure {
    /// The class.
    pub kind: FailureKind,
    /// What happened, for the user.
    pub cause: String,
    /// The last lines the program wrote to stderr (empty for in-process models).
    pub stderr: Vec<String>,
}

impl Failure {
    /// A failure without stderr.
    pub fn new(kind: FailureKind, cause: impl Into<String>) -> Self {
        Self {
            kind,
            cause: cause.into(),
            stderr: Vec::new(),
        }
    }

    /// The cause followed by the stderr tail, on one line each, for logs and results.
    pub fn message(&self) -> String {
        if self.stderr.is_empty() {
            return self.cause.clone();
        }
        format!(
            "{}; last lines of its stderr:\n  {}",
            self.cause,
            self.stderr.join("\n  ")
        )
    }
}

/// A model: a spec, its own parameter rules, and an evaluation.
pub trait Model: Send {
    /// The declaration.
    fn spec(&self) -> &Spec;

    /// The model's own rules on a parameter vector of the right length (bounds, relations);
    /// the default accepts every finite vector.
    fn check(&self, _params: &[f64]) -> Result<(), String> {
        Ok(())
    }

    /// Evaluates one parameter vector; one output per declared output, in order. `timeout`
    /// is the time the coordinator allows (a program past it is killed); in-process models
    /// may ignore it.
    fn evaluate(
        &mut self,
        params: &[f64],
        timeout: Option<Duration>,
    ) -> Result<Vec<Output>, Failure>;
}

/// The `main` of a worker binary for a Rust model of your own: a few lines give the
/// coordinator a worker that evaluates `make()`'s model in-process, on the same bus as
/// `worker serve` (README, "Your own simulator"):
///
/// ```no_run
/// use worker::model::{Failure, Model, Output, Spec};
///
/// struct Paraboloid(Spec);
///
/// impl Model for Paraboloid {
///     fn spec(&self) -> &Spec {
///         &self.0
///     }
///     fn evaluate(
///         &mut self,
///         p: &[f64],
///         _timeout: Option<std::time::Duration>,
///     ) -> Result<Vec<Output>, Failure> {
///         Ok(vec![Output::exact(p[0] * p[0] + p[1] * p[1])])
///     }
/// }
///
/// fn main() {
///     worker::model::serve_model(|| {
///         Paraboloid(Spec::new("paraboloid", &["x", "y"], &["f"]).expect("a valid declaration"))
///     })
/// }
/// ```
///
/// The binary then has the subcommands `serve` (started by the coordinator for a problem
/// file whose `[model]` says `worker = "path/to/binary"`), `describe` (the declaration as
/// JSON, which the coordinator reads) and `eval --at X,Y` (one point, to check the model).
/// `make` is called once per study session, on the evaluation thread.
pub fn serve_model<M, F>(make: F) -> !
where
    M: Model + 'static,
    F: Fn() -> M + Send + Sync + 'static,
{
    crate::cli::own_model_main(std::sync::Arc::new(move || {
        Box::new(make()) as Box<dyn Model>
    }))
}

/// Evaluates `params` with `model`, checking the vector before and the outputs after: the
/// only way callers evaluate a model.
pub fn evaluate_checked(
    model: &mut dyn Model,
    params: &[f64],
    timeout: Option<Duration>,
) -> Result<Vec<Output>, Failure> {
    let spec = model.spec();
    let invalid = |why: String| Failure::new(FailureKind::InvalidParams, why);
    if params.len() != spec.params.len() {
        return Err(invalid(format!(
            "model {} takes {} parameters ({}); got {}",
            spec.name,
            spec.params.len(),
            spec.params.join(", "),
            params.len()
        )));
    }
    if let Some((name, v)) = spec.params.iter().zip(params).find(|(_, v)| !v.is_finite()) {
        return Err(invalid(format!("parameter {name} = {v} is not finite")));
    }
    model.check(params).map_err(invalid)?;
    let outputs = model.evaluate(params, timeout)?;
    let spec = model.spec();
    let bad = |why: String| Failure::new(FailureKind::BadAnswer, why);
    if outputs.len() != spec.outputs.len() {
        return Err(bad(format!(
            "model {} returned {} outputs; it declares {} ({})",
            spec.name,
            outputs.len(),
            spec.outputs.len(),
            spec.outputs.join(", ")
        )));
    }
    for (name, o) in spec.outputs.iter().zip(&outputs) {
        if !o.value.is_finite() {
            return Err(bad(format!("output {name} = {} is not finite", o.value)));
        }
        if let Some(u) = o.uncertainty {
            if !(u.is_finite() && u >= 0.0) {
                return Err(bad(format!(
                    "the uncertainty of output {name} = {u} is not a finite number >= 0"
                )));
            }
        }
    }
    Ok(outputs)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Branin's function (Dixon & Szegő's test set), minimum 0.397887 at (π, 2.275).
    struct Branin(Spec);

    impl Model for Branin {
        fn spec(&self) -> &Spec {
            &self.0
        }
        fn check(&self, p: &[f64]) -> Result<(), String> {
            if (-5.0..=10.0).contains(&p[0]) {
                Ok(())
            } else {
                Err(format!("x1 = {} outside [-5, 10]", p[0]))
            }
        }
        fn evaluate(&mut self, p: &[f64], _: Option<Duration>) -> Result<Vec<Output>, Failure> {
            use std::f64::consts::PI;
            let (x1, x2) = (p[0], p[1]);
            let b = 5.1 / (4.0 * PI * PI);
            let f = (x2 - b * x1 * x1 + 5.0 / PI * x1 - 6.0).powi(2)
                + 10.0 * (1.0 - 1.0 / (8.0 * PI)) * x1.cos()
                + 10.0;
            Ok(vec![Output::exact(if x2 < 0.0 { f64::NAN } else { f })])
        }
    }

    fn branin() -> Branin {
        Branin(Spec::new("branin", &["x1", "x2"], &["f"]).unwrap())
    }

    #[test]
    fn a_checked_evaluation_gives_the_published_minimum() {
        let v = evaluate_checked(&mut branin(), &[std::f64::consts::PI, 2.275], None).unwrap();
        assert!((v[0].value - 0.397887).abs() < 1e-6, "{v:?}");
    }

    #[test]
    fn bad_vectors_and_bad_outputs_are_named_failures() {
        let mut m = branin();
        let e = evaluate_checked(&mut m, &[1.0], None).unwrap_err();
        assert_eq!(e.kind, FailureKind::InvalidParams);
        assert!(
            e.cause.contains("takes 2 parameters (x1, x2); got 1"),
            "{e}"
        );
        let e = evaluate_checked(&mut m, &[1.0, f64::INFINITY], None).unwrap_err();
        assert!(e.cause.contains("x2 = inf is not finite"), "{e}");
        let e = evaluate_checked(&mut m, &[11.0, 1.0], None).unwrap_err();
        assert!(e.cause.contains("x1 = 11 outside"), "{e}");
        let e = evaluate_checked(&mut m, &[1.0, -1.0], None).unwrap_err();
        assert_eq!(e.kind, FailureKind::BadAnswer);
        assert!(e.cause.contains("output f = NaN is not finite"), "{e}");
    }

    #[test]
    fn specs_are_checked() {
        assert!(Spec::new("m", &["a", "b.c", "_d-1"], &["y"]).is_ok());
        for (params, outputs) in [
            (&["a", "a"][..], &["y"][..]),
            (&["1a"], &["y"]),
            (&["a b"], &["y"]),
            (&[], &["y"]),
            (&["a"], &[]),
            (&["a"], &["y", "y"]),
        ] {
            assert!(
                Spec::new("m", params, outputs).is_err(),
                "{params:?} {outputs:?}"
            );
        }
        assert!(Spec::new("", &["a"], &["y"]).is_err());
        assert!(!valid_name(&"a".repeat(65)));
    }
}
