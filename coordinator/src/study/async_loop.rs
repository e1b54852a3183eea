//! The asynchronous loop: a new proposal as soon as a worker is free (pending points
//! enter the sampler's proposals), observations in arrival order; on resume the journaled
//! results are observed in journal order and the rest re-dispatched.

use super::replay::Journaled;
use super::{Runner, StudyError};
use std::collections::{BTreeMap, HashMap};
use std::time::Duration;

impl Runner<'_> {
    /// Keeps every live worker busy until the budget or the stopping rule.
    pub(super) fn async_loop(&mut self, journaled: Journaled) -> Result<(), StudyError> {
        let Journaled {
            mut known,
            proposals,
        } = journaled;
        let mut pending: BTreeMap<u64, Vec<f64>> = BTreeMap::new();
        for (id, x) in proposals.into_iter().flatten() {
            self.next_id = self.next_id.max(id + 1);
            match known.remove(&id) {
                Some(rec) => self.observe_record(id, &x, rec)?,
                None => {
                    pending.insert(id, x);
                }
            }
        }
        for (id, x) in pending.clone() {
            self.submit(id, &x)?;
        }
        loop {
            super::check_signals()?;
            let k = self.room(pending.len())?;
            if k > 0 {
                let pend: Vec<Vec<f64>> = pending
                    .values()
                    .chain(&self.failed_points)
                    .cloned()
                    .collect();
                let pts = self.sampler.propose(k, &pend)?;
                let b = self.number(pts);
                if !b.is_empty() {
                    self.journal_proposal(&b)?;
                    self.batch_no += 1;
                }
                for (id, x) in b {
                    self.submit(id, &x)?;
                    pending.insert(id, x);
                }
            }
            if pending.is_empty() {
                return Ok(());
            }
            let xs: HashMap<u64, Vec<f64>> = pending.clone().into_iter().collect();
            let done = self.dispatcher()?.poll(Duration::from_millis(250))?;
            // Every completion journaled before any is observed: an observation that ends
            // the run (too many failures) loses none of this poll's results.
            let recs = done
                .iter()
                .map(|c| Ok((c.id(), self.journal_completion(c, &xs)?)))
                .collect::<Result<Vec<_>, StudyError>>()?;
            for (id, rec) in recs {
                if let Some(x) = pending.remove(&id) {
                    self.observe_record(id, &x, rec)?;
                }
            }
            let live = self.dispatcher()?.live_workers();
            self.tick(live);
        }
    }

    /// How many new points to propose with `pending` in flight: the rest of the initial
    /// design first, then one per free worker within the budget, none once the stopping
    /// rule holds.
    fn room(&mut self, pending: usize) -> Result<usize, StudyError> {
        let live = self.dispatcher()?.live_workers().max(1);
        let in_hand = self.observed() + pending;
        Ok(if in_hand < self.p.initial {
            self.p.initial - in_hand
        } else if self.stop_now() {
            0
        } else {
            self.p
                .budget
                .saturating_sub(in_hand)
                .min(live.saturating_sub(pending))
        })
    }
}
