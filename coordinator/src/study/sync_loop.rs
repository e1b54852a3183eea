//! The synchronous loop: fixed-size batches, each evaluated in full and observed in
//! proposal order, so the result depends on neither the number of workers nor their timing
//! or failures; on resume the journaled batches are checked against the sampler's.

use super::replay::Journaled;
use super::{Runner, StudyError};
use serde_json::Value;
use std::collections::HashMap;
use std::time::{Duration, Instant};

impl Runner<'_> {
    /// Proposes, evaluates and observes batch after batch until the budget or the stopping
    /// rule; journaled batches are replayed first.
    pub(super) fn sync_loop(&mut self, journaled: Journaled) -> Result<(), StudyError> {
        let Journaled {
            mut known,
            proposals,
        } = journaled;
        let mut replay = proposals.into_iter();
        loop {
            super::check_signals()?;
            let remaining = self.p.budget.saturating_sub(self.observed());
            if remaining == 0 || self.stop_now() {
                return Ok(());
            }
            let k = if self.batch_no == 0 {
                self.p.initial
            } else {
                self.p.batch.min(remaining)
            };
            let pts = self.sampler.propose(k, &self.failed_points)?;
            if pts.is_empty() {
                // A one-shot design is used up, or too few points of the initial design
                // succeeded to fit a model: `StudyOutcome::shortfall` says which.
                return Ok(());
            }
            let batch = match replay.next() {
                Some(journaled) => self.check_replayed(journaled, &pts)?,
                None => {
                    let b = self.number(pts);
                    self.journal_proposal(&b)?;
                    b
                }
            };
            self.complete_batch(&batch, &mut known)?;
            self.batch_no += 1;
        }
    }

    /// A journaled batch, which must equal the sampler's proposal bit for bit.
    fn check_replayed(
        &mut self,
        journaled: Vec<(u64, Vec<f64>)>,
        pts: &[Vec<f64>],
    ) -> Result<Vec<(u64, Vec<f64>)>, StudyError> {
        let same = journaled.len() == pts.len()
            && journaled
                .iter()
                .zip(pts)
                .all(|((_, a), b)| a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits()));
        if !same {
            return Err(StudyError::Resume {
                path: self.run.dir.join("journal.jsonl"),
                detail: format!(
                    "batch {} differs from the journal (another build or seed?)",
                    self.batch_no
                ),
            });
        }
        self.next_id = journaled.iter().map(|(id, _)| id + 1).max().unwrap_or(0);
        Ok(journaled)
    }

    /// Evaluates what is missing of a batch, then observes it in proposal order.
    fn complete_batch(
        &mut self,
        batch: &[(u64, Vec<f64>)],
        known: &mut HashMap<u64, Value>,
    ) -> Result<(), StudyError> {
        let missing: Vec<&(u64, Vec<f64>)> = batch
            .iter()
            .filter(|(id, _)| !known.contains_key(id))
            .collect();
        if !missing.is_empty() {
            let xs: HashMap<u64, Vec<f64>> = batch.iter().cloned().collect();
            for (id, x) in &missing {
                self.submit(*id, x)?;
            }
            self.await_results(missing.len(), &xs, known)?;
        }
        for (id, x) in batch {
            super::check_signals()?;
            let rec = known.get(id).cloned().unwrap_or(Value::Null);
            self.observe_record(*id, x, rec)?;
        }
        Ok(())
    }

    /// Waits for `count` results of the points `xs`, journaling each; gives up after
    /// `worker_wait` without a live worker.
    fn await_results(
        &mut self,
        count: usize,
        xs: &HashMap<u64, Vec<f64>>,
        known: &mut HashMap<u64, Value>,
    ) -> Result<(), StudyError> {
        let mut left = count;
        let mut no_worker_since: Option<Instant> = None;
        while left > 0 {
            let done = self.dispatcher()?.poll(Duration::from_millis(250))?;
            for c in done {
                let rec = self.journal_completion(&c, xs)?;
                known.insert(c.id(), rec);
                left -= 1;
            }
            super::check_signals()?;
            let live = self.dispatcher()?.live_workers();
            self.tick(live);
            if live == 0 {
                let since = *no_worker_since.get_or_insert_with(Instant::now);
                if since.elapsed() > self.run.worker_wait {
                    return Err(StudyError::NoWorkers(self.run.worker_wait.as_secs()));
                }
            } else {
                no_worker_since = None;
            }
        }
        Ok(())
    }
}
