//! Progress and cancellation of a long computation (a flight, the grasp search), shared with
//! whoever waits for it.
//!
//! The computation counts its work units with [`Progress::advance`] and polls
//! [`Progress::check`] (one relaxed atomic load); the caller, on another thread, reads
//! [`Progress::fraction`] to draw a progress bar and calls [`Progress::cancel`] to stop it, e.g.
//! on Ctrl-C. Neither changes what the computation computes: a run that is not cancelled is
//! bit-identical with or without a watcher.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

use crate::error::{HydrusError, Result};

/// Work done, work expected and a cancellation flag, all atomic.
#[derive(Debug, Default)]
pub struct Progress {
    done: AtomicU64,
    total: AtomicU64,
    cancelled: AtomicBool,
}

impl Progress {
    /// A fresh tracker: nothing done, nothing expected, not cancelled.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds `units` to the work expected (a computation with several stages adds each).
    pub fn expect(&self, units: u64) {
        self.total.fetch_add(units, Ordering::Relaxed);
    }

    /// Counts `units` of work as done.
    pub fn advance(&self, units: u64) {
        self.done.fetch_add(units, Ordering::Relaxed);
    }

    /// (done, expected) so far.
    pub fn counts(&self) -> (u64, u64) {
        (self.done.load(Ordering::Relaxed), self.total.load(Ordering::Relaxed))
    }

    /// Fraction done in [0, 1] (0 while nothing is expected).
    pub fn fraction(&self) -> f64 {
        let (d, t) = self.counts();
        if t == 0 { 0.0 } else { (d as f64 / t as f64).min(1.0) }
    }

    /// Asks the computation to stop at its next check.
    pub fn cancel(&self) {
        self.cancelled.store(true, Ordering::Relaxed);
    }

    /// Whether [`Progress::cancel`] was called.
    pub fn is_cancelled(&self) -> bool {
        self.cancelled.load(Ordering::Relaxed)
    }

    /// `Err(HydrusError::Interrupted)` once cancelled: the computation returns it and nothing
    /// partial.
    pub fn check(&self) -> Result<()> {
        if self.is_cancelled() { Err(HydrusError::Interrupted) } else { Ok(()) }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_and_cancels() {
        let p = Progress::new();
        assert_eq!(p.fraction(), 0.0);
        p.expect(4);
        p.advance(1);
        assert_eq!(p.counts(), (1, 4));
        assert_eq!(p.fraction(), 0.25);
        assert!(p.check().is_ok());
        p.cancel();
        assert_eq!(p.check(), Err(HydrusError::Interrupted));
    }
}
