//! [`Evaluator`]: the optional batched [`QEvaluator`] (a GPU, typically) that a task
//! evaluates its deployed policy and maps with instead of the agents' own CPU networks.

use crate::compute::QEvaluator;

/// An optional [`QEvaluator`]. It is not part of a run's state: checkpoints skip it and a
/// clone evaluates with the agents' own CPU networks. After an error it logs the error and
/// is empty from then on (the CPU networks take over).
#[derive(Default)]
pub struct Evaluator(Option<Box<dyn QEvaluator>>);

impl Evaluator {
    /// `evaluator`, or none.
    pub fn new(evaluator: Option<Box<dyn QEvaluator>>) -> Self {
        Self(evaluator)
    }

    /// The evaluator's name, or `None` for the agents' CPU networks.
    pub fn name(&self) -> Option<String> {
        self.0.as_ref().map(|e| e.name())
    }

    /// The evaluator, if there is one.
    pub fn get(&mut self) -> Option<&mut (dyn QEvaluator + 'static)> {
        self.0.as_deref_mut()
    }

    /// Takes the evaluator out (to call it while borrowing its owner); put it back with
    /// [`Evaluator::new`].
    pub fn take(&mut self) -> Option<Box<dyn QEvaluator>> {
        self.0.take()
    }

    /// Logs `e` and drops the evaluator: the CPU networks are used from now on.
    pub fn failed<T>(&mut self, e: &dyn std::fmt::Display) -> Option<T> {
        tracing::warn!("evaluator failed, using the CPU networks from now on: {e}");
        self.0 = None;
        None
    }
}

impl Clone for Evaluator {
    fn clone(&self) -> Self {
        Self(None)
    }
}

impl std::fmt::Debug for Evaluator {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match &self.0 {
            Some(e) => write!(f, "Evaluator({})", e.name()),
            None => write!(f, "Evaluator(agents' CPU networks)"),
        }
    }
}
