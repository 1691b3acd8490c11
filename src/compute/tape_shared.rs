//! [`SharedTape`]: one [`TapeRunner`] whose seeds (slots) belong to different owners —
//! the agents of `K` runs training side by side — stepped together.
//!
//! An owner submits its slot's upload and goes on; the step runs when an owner needs a
//! result of its slot (or writes to it again), after waiting up to a short while for every
//! live slot to have submitted, so that one dispatch per operation serves them all. A slot
//! that has not submitted is inactive in that step (its tape's active flag is 0), so each
//! slot's steps run exactly once, in order, whatever the others do, and its results are
//! those of the slot alone (`tests/tape_parity.rs`).

use super::{ComputeError, Tape, TapeRead, TapeRunner};
use std::sync::{Condvar, Mutex, MutexGuard};
use std::time::{Duration, Instant};

/// A [`TapeRunner`] shared by the owners of its slots (see the module docs).
pub struct SharedTape {
    inner: Mutex<Inner>,
    submitted: Condvar,
    wait: Duration,
    name: String,
    tape: Tape,
}

struct Inner {
    runner: Box<dyn TapeRunner + Send>,
    /// Slots whose upload waits for the next step.
    pending: Vec<bool>,
    /// Slots whose owner still trains.
    live: Vec<bool>,
    /// Steps run.
    steps: u64,
}

impl std::fmt::Debug for SharedTape {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "SharedTape({}, {} slots)", self.name, self.tape.name)
    }
}

impl SharedTape {
    /// Shares `runner`'s seeds; a step waits at most `wait` for the other live slots.
    ///
    /// # Errors
    /// [`ComputeError::Program`] if the tape has no active flag (a step would run every
    /// slot, submitted or not).
    pub fn new(runner: Box<dyn TapeRunner + Send>, wait: Duration) -> Result<Self, ComputeError> {
        let tape = runner.tape().clone();
        if tape.active.is_none() && runner.seeds() > 1 {
            return Err(ComputeError::Program {
                name: tape.name,
                reason: "a shared tape of several slots needs an active flag".into(),
            });
        }
        let n = runner.seeds();
        Ok(Self {
            name: runner.name(),
            inner: Mutex::new(Inner {
                runner,
                pending: vec![false; n],
                live: vec![true; n],
                steps: 0,
            }),
            submitted: Condvar::new(),
            wait,
            tape,
        })
    }

    /// What runs the tape.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The tape.
    pub fn tape(&self) -> &Tape {
        &self.tape
    }

    /// Slots.
    pub fn slots(&self) -> usize {
        self.lock().pending.len()
    }

    /// Steps run so far (each for every slot that had submitted).
    pub fn steps(&self) -> u64 {
        self.lock().steps
    }

    fn lock(&self) -> MutexGuard<'_, Inner> {
        self.inner
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
    }

    /// Runs the pending step now.
    fn flush(&self, g: &mut Inner) -> Result<(), ComputeError> {
        g.runner.step()?;
        g.pending.fill(false);
        g.steps += 1;
        Ok(())
    }

    /// The guard, with slot `slot`'s pending step run (after waiting for the other live
    /// slots when `wait_for_others`).
    fn settled(
        &self,
        slot: usize,
        wait_for_others: bool,
    ) -> Result<MutexGuard<'_, Inner>, ComputeError> {
        let mut g = self.lock();
        if !g.pending[slot] {
            return Ok(g);
        }
        // No clock without a wait: a browser has no `std::time::Instant`, and one slot
        // (its runs) waits for nobody.
        if wait_for_others && !self.wait.is_zero() {
            let deadline = Instant::now() + self.wait;
            loop {
                let all = g.pending.iter().zip(&g.live).all(|(&p, &l)| p || !l);
                let now = Instant::now();
                if all || !g.pending[slot] || now >= deadline {
                    break;
                }
                g = self
                    .submitted
                    .wait_timeout(g, deadline - now)
                    .map(|(g, _)| g)
                    .unwrap_or_else(|e| e.into_inner().0);
            }
        }
        if g.pending[slot] {
            self.flush(&mut g)?;
            self.submitted.notify_all();
        }
        Ok(g)
    }

    /// Writes replay row `row` of slot `slot` (after its pending step, if any).
    ///
    /// # Errors
    /// A [`ComputeError`] from that step.
    pub fn write_replay(&self, slot: usize, row: usize, data: &[f32]) -> Result<(), ComputeError> {
        self.settled(slot, false)?
            .runner
            .write_replay(slot, row, data);
        Ok(())
    }

    /// Writes slot `slot`'s state at `offset` (after its pending step, if any).
    ///
    /// # Errors
    /// A [`ComputeError`] from that step.
    pub fn write_state(
        &self,
        slot: usize,
        offset: usize,
        data: &[f32],
    ) -> Result<(), ComputeError> {
        self.settled(slot, false)?
            .runner
            .write_state(slot, offset, data);
        Ok(())
    }

    /// Writes slot `slot`'s upload region (its active flag set) and marks it for the next
    /// step.
    ///
    /// # Errors
    /// A [`ComputeError`] from the slot's previous step, if it was still pending.
    pub fn submit(&self, slot: usize, upload: &[f32]) -> Result<(), ComputeError> {
        let mut g = self.settled(slot, false)?;
        g.runner.write_state(slot, self.tape.upload.start, upload);
        g.pending[slot] = true;
        drop(g);
        self.submitted.notify_all();
        Ok(())
    }

    /// Reads `len` floats of slot `slot`'s state from `offset`, after its pending step (for
    /// which the other live slots are given until the wait runs out to submit theirs).
    ///
    /// # Errors
    /// A [`ComputeError`] from the step or the readback.
    pub fn read_state(
        &self,
        slot: usize,
        offset: usize,
        len: usize,
    ) -> Result<Vec<f32>, ComputeError> {
        self.settled(slot, true)?
            .runner
            .read_state(slot, offset, len)
    }

    /// Starts reading `len` floats of slot `slot`'s state from `offset` after its pending
    /// step (run as [`SharedTape::read_state`] runs it) without waiting for the read itself;
    /// finish it with [`SharedTape::poll_read`].
    ///
    /// # Errors
    /// A [`ComputeError`] from the step.
    pub fn begin_read(
        &self,
        slot: usize,
        offset: usize,
        len: usize,
    ) -> Result<TapeRead, ComputeError> {
        Ok(self
            .settled(slot, true)?
            .runner
            .begin_read(slot, offset, len))
    }

    /// The floats of `read` once delivered ([`TapeRunner::poll_read`]); never blocks.
    pub fn poll_read(&self, read: &mut TapeRead) -> Option<Result<Vec<f32>, ComputeError>> {
        self.lock().runner.poll_read(read)
    }

    /// Slot `slot`'s owner stops training: steps no longer wait for it.
    pub fn retire(&self, slot: usize) {
        self.lock().live[slot] = false;
        self.submitted.notify_all();
    }
}
