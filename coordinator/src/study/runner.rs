//! The study's state between the loops: construction, dispatch, observation of results,
//! scoring, progress, and the end (outputs and figures).

use super::figures::write_plots;
use super::outputs::write_outputs;
use super::{build_sampler, replay, Runner, Sample, Score, StudyError, StudyOutcome, StudyRun};
use crate::dispatch::{Completion, Dispatcher, Job};
use crate::journal::Journal;
use crate::metrics::{class_accuracy, regression_errors};
use crate::problem::{Mode, Problem};
use serde_json::{json, Value};
use std::collections::HashMap;
use std::time::Duration;
use worker::wire::{params_to_wire, settings_to_wire};

impl<'a> Runner<'a> {
    pub(super) fn new(
        p: &'a Problem,
        run: &'a StudyRun,
        journal: Journal,
    ) -> Result<Self, StudyError> {
        let bar = (!run.feedback.quiet).then(|| {
            let b = indicatif::ProgressBar::new(p.budget as u64);
            b.set_style(
                indicatif::ProgressStyle::with_template(
                    "{bar:30} {pos}/{len} samples  ETA {eta}  {msg}",
                )
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
            );
            b
        });
        Ok(Self {
            p,
            run,
            journal,
            sampler: build_sampler(p)?,
            dispatcher: None,
            outcome: StudyOutcome {
                samples: Vec::new(),
                convergence: Vec::new(),
                shares: Vec::new(),
                stopped_early: false,
                failed: 0,
                evaluated: 0,
            },
            bar,
            next_id: 0,
            batch_no: 0,
            last_failure: String::new(),
            failed_points: Vec::new(),
            failed_now: 0,
            fresh_ids: Default::default(),
            wire_settings: settings_to_wire(&p.eval),
            share_points: if p.classifies() {
                crate::sampling::share_points(&p.lower(), &p.upper())
            } else {
                Vec::new()
            },
            // The surrogate learns `y − level`: the reference is scored on the same scale.
            reference_y: run.reference.as_ref().map_or_else(Vec::new, |r| {
                let c = p.threshold();
                r.y.iter().map(|y| y - c).collect()
            }),
        })
    }

    pub(super) fn dispatcher(&mut self) -> Result<&mut Dispatcher, StudyError> {
        if self.dispatcher.is_none() {
            let mut cfg = self.run.dispatch.clone();
            if let Some(m) = &self.p.model {
                cfg.serve_model(&m.file, &m.path);
            }
            self.dispatcher = Some(Dispatcher::start(&self.run.ns, cfg)?);
        }
        self.dispatcher.as_mut().ok_or(StudyError::NoWorkers(0))
    }

    pub(super) fn observed(&self) -> usize {
        self.outcome.samples.len()
    }

    /// The main loop; `journal` holds the records of an interrupted run to replay.
    pub(super) fn main_loop(&mut self, journal: &[Value]) -> Result<(), StudyError> {
        let journaled =
            replay::Journaled::read(journal, self.p).map_err(|detail| StudyError::Resume {
                path: self.run.dir.join("journal.jsonl"),
                detail,
            })?;
        match self.p.mode {
            Mode::Sync => self.sync_loop(journaled),
            Mode::Async => self.async_loop(journaled),
        }
    }

    /// Hands the evaluation of point `x` under `id` to the workers.
    pub(super) fn submit(&mut self, id: u64, x: &[f64]) -> Result<(), StudyError> {
        if let Some(m) = &self.p.model {
            // Below the task timeout: a hung program costs its evaluation, not its worker.
            let timeout = self.run.dispatch.limits.task_timeout.mul_f64(0.9);
            let job = Job::model(id, m.file.id.clone(), m.file.vector(x), timeout);
            self.dispatcher()?.submit(job);
            return Ok(());
        }
        let params = self.p.params_at(x).map_err(|e| StudyError::Output {
            path: self.run.dir.clone(),
            detail: format!("proposal {id}: {e}"),
        })?;
        let job = Job::oscillator(id, params_to_wire(&params), self.wire_settings);
        self.dispatcher()?.submit(job);
        Ok(())
    }

    /// Numbers fresh proposals with the next ids.
    pub(super) fn number(&mut self, pts: Vec<Vec<f64>>) -> Vec<(u64, Vec<f64>)> {
        pts.into_iter()
            .map(|x| {
                let id = self.next_id;
                self.next_id += 1;
                (id, x)
            })
            .collect()
    }

    /// Journals a batch of proposals.
    pub(super) fn journal_proposal(&mut self, b: &[(u64, Vec<f64>)]) -> Result<(), StudyError> {
        let pts: Vec<Value> = b.iter().map(|(id, x)| json!({"id": id, "x": x})).collect();
        self.journal
            .append(&json!({"kind": "proposal", "batch": self.batch_no, "points": pts}))?;
        Ok(())
    }

    /// Journals the record of a completion of this run.
    pub(super) fn journal_completion(
        &mut self,
        c: &Completion,
        xs: &HashMap<u64, Vec<f64>>,
    ) -> Result<Value, StudyError> {
        let rec = self.record_of(c, xs);
        self.journal.append(&rec)?;
        self.outcome.evaluated += 1;
        self.fresh_ids.insert(c.id());
        Ok(rec)
    }

    pub(super) fn record_of(&self, c: &Completion, xs: &HashMap<u64, Vec<f64>>) -> Value {
        let x = xs.get(&c.id()).cloned().unwrap_or_default();
        match c {
            Completion::Done { result } => replay::result_record(
                result,
                &x,
                self.p.model.as_ref().map(|m| &m.file.spec.outputs[..]),
            ),
            Completion::Failed {
                id,
                attempts,
                reason,
            } => json!({
                "kind": "failed", "id": id, "x": x, "attempts": attempts, "reason": reason.to_string(),
            }),
        }
    }

    pub(super) fn observe_record(
        &mut self,
        id: u64,
        x: &[f64],
        rec: Value,
    ) -> Result<(), StudyError> {
        let y = replay::learned(&rec, self.p).as_f64();
        let Some(y) = y.filter(|_| rec["kind"] == "result") else {
            return self.observe_failure(x, &rec);
        };
        // The samplers classify by sign: they see the value less the level (for the LLE,
        // the value itself: `y − 0` is `y`, bit for bit).
        self.sampler.observe(x, y - self.p.threshold())?;
        self.outcome.samples.push(Sample {
            id,
            batch: self.batch_no,
            x: x.to_vec(),
            y,
            record: rec,
        });
        if let Some(score) = self.score()? {
            self.outcome.convergence.push((self.observed(), score));
        }
        if self.p.classifies() {
            if let Some(model) = self.sampler.surrogate().model() {
                let share = crate::sampling::misclassified_share(model, &self.share_points)?;
                let ys = self.sampler.values();
                let both = ys.iter().any(|&v| v >= 0.0) && ys.iter().any(|&v| v < 0.0);
                self.outcome.shares.push((self.observed(), share, both));
            }
        }
        let live = self.dispatcher.as_ref().map_or(0, Dispatcher::live_workers);
        self.tick(live);
        Ok(())
    }

    /// A failed evaluation: journaled already, never shown to the surrogate; its point
    /// joins the pending points of every later proposal. Gives up once this run's failures
    /// exceed [`super::failure_allowance`].
    fn observe_failure(&mut self, x: &[f64], rec: &Value) -> Result<(), StudyError> {
        self.outcome.failed += 1;
        self.last_failure = rec["reason"]
            .as_str()
            .unwrap_or("evaluation failed")
            .to_owned();
        tracing::warn!(
            id = rec["id"].as_u64(),
            "evaluation failed: {}",
            self.last_failure
        );
        self.sampler.failed(x)?;
        self.failed_points.push(x.to_vec());
        if !rec["id"]
            .as_u64()
            .is_some_and(|id| self.fresh_ids.contains(&id))
        {
            return Ok(()); // replayed from the journal: counted by the run that had it
        }
        self.failed_now += 1;
        let allowed = super::failure_allowance(self.p.budget);
        if self.failed_now > allowed {
            return Err(StudyError::TooManyFailures {
                failed: self.failed_now,
                allowed,
                last: self.last_failure.clone(),
            });
        }
        Ok(())
    }

    /// Whether the stopping rule ends the study now: both classes sampled and the estimated
    /// misclassified share below `stop_at`.
    pub(super) fn stop_now(&mut self) -> bool {
        let stop = self.p.stop_at.is_some_and(|t| {
            self.outcome
                .shares
                .last()
                .is_some_and(|&(n, s, both)| n == self.observed() && both && s < t)
        });
        if stop && !self.outcome.stopped_early && self.observed() < self.p.budget {
            self.outcome.stopped_early = true;
            tracing::info!(
                samples = self.observed(),
                "stopping rule: estimated misclassified share below the threshold"
            );
        }
        stop
    }

    pub(super) fn score(&self) -> Result<Option<Score>, StudyError> {
        let Some(reference) = &self.run.reference else {
            return Ok(None);
        };
        let s = self.sampler.surrogate();
        if s.model().is_none() {
            return Ok(None);
        }
        let (mean, _) = s.predict_many(&reference.x)?;
        Ok(if self.p.classifies() {
            class_accuracy(&self.reference_y, &mean)
                .ok()
                .map(Score::Class)
        } else {
            regression_errors(&self.reference_y, &mean)
                .ok()
                .map(Score::Regression)
        })
    }

    pub(super) fn tick(&self, live: usize) {
        let score = self
            .outcome
            .convergence
            .last()
            .map(|c| c.1.short())
            .unwrap_or_default();
        if let Some(b) = &self.bar {
            b.set_position(self.observed() as u64);
            b.set_message(format!("{score}  {live} live workers"));
        }
        if self.run.feedback.json {
            let last = self.outcome.convergence.last().map(|c| c.1.to_json());
            println!(
                "{}",
                json!({"event": "progress", "samples": self.observed(), "budget": self.p.budget,
                       "failed": self.outcome.failed, "live_workers": live, "score": last})
            );
        }
    }

    /// On an error: stops the workers and removes the namespace's shared-memory files (what
    /// [`Runner::finish`] does on success); the journal keeps every completed evaluation.
    pub(super) fn abort(&mut self) {
        if let Some(b) = &self.bar {
            b.abandon();
        }
        if let Some(d) = self.dispatcher.take() {
            d.shutdown(Duration::from_secs(2));
        }
    }

    pub(super) fn finish(mut self) -> Result<StudyOutcome, StudyError> {
        self.journal.append(&json!({"kind": "end"}))?;
        if let Some(b) = &self.bar {
            b.finish();
        }
        if let Some(d) = self.dispatcher.take() {
            d.shutdown(Duration::from_secs(2));
        }
        write_outputs(
            self.p,
            &self.run.dir,
            &self.outcome,
            self.run.reference.as_ref(),
            self.sampler.as_ref(),
        )?;
        write_plots(
            self.p,
            &self.run.dir,
            &self.outcome,
            self.run.reference.as_ref(),
            self.sampler.as_ref(),
        )?;
        Ok(self.outcome)
    }
}
