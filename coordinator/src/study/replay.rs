//! The journal as the study reads it back: results and failures by id and the proposed
//! batches, and the record a worker's result is journaled as.

use crate::problem::Problem;
use protocol::messages::{Outcome, TaskResult};
use serde_json::{json, Value};
use std::collections::HashMap;

/// What an interrupted run's journal holds.
pub(super) struct Journaled {
    /// Results and failures, by id.
    pub known: HashMap<u64, Value>,
    /// The proposed batches, in order.
    pub proposals: Vec<Vec<(u64, Vec<f64>)>>,
}

impl Journaled {
    /// Reads and checks the records after the start record of a study of `dim` varying
    /// parameters learning `qoi`: every record of a known kind, proposals with fresh ids and
    /// points of `dim` numbers, every result or failure for a proposed id at exactly the
    /// proposed point, and a result's quantity a number. A journal edited or mixed from two
    /// studies is refused with the line at fault, not replayed into other samples.
    pub(super) fn read(journal: &[Value], p: &Problem) -> Result<Self, String> {
        let dim = p.dim();
        let mut known = HashMap::new();
        let mut proposals = Vec::new();
        let mut proposed: HashMap<u64, Vec<f64>> = HashMap::new();
        for (k, rec) in journal.iter().enumerate() {
            let line = k + 2;
            match rec["kind"].as_str() {
                Some("result") | Some("failed") => {
                    let id = rec["id"]
                        .as_u64()
                        .ok_or_else(|| format!("line {line}: a result without an id"))?;
                    let x = proposed.get(&id).ok_or_else(|| {
                        format!("line {line}: a result for id {id}, which was never proposed")
                    })?;
                    let same = rec["x"].as_array().is_some_and(|a| {
                        a.len() == x.len()
                            && a.iter().zip(x).all(|(v, p)| {
                                v.as_f64().is_some_and(|v| v.to_bits() == p.to_bits())
                            })
                    });
                    if !same {
                        return Err(format!(
                            "line {line}: the point of id {id} differs from its proposal"
                        ));
                    }
                    if rec["kind"] == "result" {
                        let field = p.output_name();
                        let v = learned(rec, p);
                        // `null`: a non-finite value as JSON writes it, which the live
                        // run observed as a failed evaluation, and so does the replay.
                        if !(v.is_number() || v.is_null()) {
                            return Err(format!(
                                "line {line}: the result of id {id} has {field} = {v}, not a \
                                 number",
                            ));
                        }
                    }
                    known.insert(id, rec.clone());
                }
                Some("proposal") => {
                    let points = parse_points(rec, dim)
                        .ok_or_else(|| format!("line {line}: a malformed proposal"))?;
                    for (id, x) in &points {
                        if proposed.insert(*id, x.clone()).is_some() {
                            return Err(format!("line {line}: id {id} is proposed twice"));
                        }
                    }
                    proposals.push(points);
                }
                Some("end") => {}
                Some("start") => return Err(format!("line {line}: a second start record")),
                _ => {
                    return Err(format!(
                        "line {line}: a record of unknown kind {}",
                        rec["kind"]
                    ))
                }
            }
        }
        Ok(Self { known, proposals })
    }
}

fn parse_points(rec: &Value, dim: usize) -> Option<Vec<(u64, Vec<f64>)>> {
    rec["points"]
        .as_array()?
        .iter()
        .map(|p| {
            let id = p["id"].as_u64()?;
            let x = p["x"]
                .as_array()?
                .iter()
                .map(|v| v.as_f64())
                .collect::<Option<Vec<_>>>()?;
            (x.len() == dim).then_some((id, x))
        })
        .collect()
}

/// The learned quantity of a result record: `lle` or `sticking_time` of the oscillator's,
/// `outputs.NAME` of a model's (`null` if absent).
pub(super) fn learned<'a>(rec: &'a Value, p: &Problem) -> &'a Value {
    match &p.model {
        Some(m) => &rec["outputs"][&m.output],
        None => &rec[p.qoi.as_str()],
    }
}

/// The journal record of a worker's result; `outputs` names a model's outputs (`None`: the
/// oscillator).
pub fn result_record(r: &TaskResult, x: &[f64], outputs: Option<&[String]>) -> Value {
    if let (Some(names), Outcome::Outputs(o)) = (outputs, &r.outcome) {
        if o.len() != names.len() {
            return json!({
                "kind": "failed", "id": r.task_id, "x": x, "attempts": r.attempt,
                "reason": format!("{} outputs where the model has {}", o.len(), names.len()),
            });
        }
        let values: serde_json::Map<String, Value> = names
            .iter()
            .zip(o)
            .map(|(n, v)| (n.clone(), json!(v.value)))
            .collect();
        let se: serde_json::Map<String, Value> = names
            .iter()
            .zip(o)
            .filter_map(|(n, v)| v.uncertainty.map(|u| (n.clone(), json!(u))))
            .collect();
        return json!({
            "kind": "result", "id": r.task_id, "x": x, "outputs": values, "uncertainty": se,
            "attempt": r.attempt, "worker": r.worker_id, "seconds": r.seconds,
        });
    }
    match &r.outcome {
        Outcome::Values(_) if outputs.is_some() => json!({
            "kind": "failed", "id": r.task_id, "x": x, "attempts": r.attempt,
            "reason": "the oscillator's values for a model's point",
        }),
        Outcome::Values(v) => {
            let l = v.lyapunov.as_ref();
            json!({
                "kind": "result", "id": r.task_id, "x": x,
                "sticking_time": v.sticking_time,
                "lle": l.map(|l| l.exponents[0]),
                "lle_uncertainty": l.map(|l| l.uncertainty[0]),
                "t_averaged": l.map(|l| l.t_averaged),
                "attempt": r.attempt, "worker": r.worker_id, "seconds": r.seconds,
                "rhs_calls": r.stats.rhs_calls,
            })
        }
        Outcome::Failed(e) => json!({
            "kind": "failed", "id": r.task_id, "x": x, "attempts": r.attempt,
            "reason": format!("{:?}: {}", e.kind, e.message),
        }),
        // Only the oscillator's workers are admitted to an oscillator study, and a model's
        // answer its outputs.
        Outcome::Outputs(_) => json!({
            "kind": "failed", "id": r.task_id, "x": x, "attempts": r.attempt,
            "reason": "a model's outputs for an oscillator point",
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Issue 23, item 7 and the sweep: an edited journal resumed into other samples (an
    /// edited point, a result for an id never proposed, a value that is not a number, a
    /// second start record). Each is refused naming the line.
    #[test]
    fn edited_journals_are_refused() {
        let proposal = json!({"kind": "proposal", "batch": 0,
                              "points": [{"id": 0, "x": [0.5, 0.1]}, {"id": 1, "x": [0.7, 0.2]}]});
        let result = |id: u64, x: Value, lle: Value| json!({"kind": "result", "id": id, "x": x, "lle": lle, "sticking_time": 1.0});
        let ok = [proposal.clone(), result(0, json!([0.5, 0.1]), json!(-0.1))];
        let j = Journaled::read(&ok, &crate::problem::preset("P2").unwrap()).unwrap();
        assert_eq!((j.known.len(), j.proposals.len()), (1, 1));
        for (records, cause) in [
            (
                vec![proposal.clone(), result(0, json!([0.5, 0.2]), json!(-0.1))],
                "differs from its proposal",
            ),
            (
                vec![proposal.clone(), result(9, json!([0.5, 0.1]), json!(-0.1))],
                "never proposed",
            ),
            (
                vec![
                    proposal.clone(),
                    result(0, json!([0.5, 0.1]), json!("bogus")),
                ],
                "not a number",
            ),
            (
                vec![proposal.clone(), json!({"kind": "start"})],
                "second start record",
            ),
            (vec![proposal.clone(), proposal.clone()], "proposed twice"),
            (
                vec![json!({"kind": "proposal", "points": [{"id": 0, "x": [0.5]}]})],
                "malformed proposal",
            ),
            (vec![json!({"kind": "oops"})], "unknown kind"),
        ] {
            let e = Journaled::read(&records, &crate::problem::preset("P2").unwrap())
                .err()
                .unwrap_or_default();
            assert!(e.contains(cause), "{cause}: {e}");
        }
    }
}
