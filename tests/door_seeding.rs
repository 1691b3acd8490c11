//! The door's initial angle (ρ0) comes from the run's streams: different master seeds give
//! different training starts, and evaluation episodes draw their own angles.

#![allow(clippy::unwrap_used)]

use risc::env::RewardType;
use risc::env::continuous::{ContinuousTask, TaskKind};
use risc::seed::SeedStream;

#[test]
fn door_starts_depend_on_the_seed_and_on_the_stream() {
    let start = |seed| {
        ContinuousTask::with_seeds(TaskKind::Door, RewardType::Sparse, &SeedStream::new(seed))
            .reset()
    };
    assert_ne!(start(1), start(2), "two seeds, one start");
    assert_eq!(start(3), start(3), "not reproducible");
    let mut rng = SeedStream::new(4).rng("eval");
    let mut e = ContinuousTask::new(TaskKind::Door, RewardType::Sparse);
    let a = e.reset_with(&mut rng);
    let mut e = ContinuousTask::new(TaskKind::Door, RewardType::Sparse);
    let b = e.reset_with(&mut rng);
    assert_ne!(a, b, "evaluation episodes share their start");
    // The tabletop has one initial state and draws nothing.
    let mut rng2 = SeedStream::new(4).rng("eval");
    let mut t = ContinuousTask::new(TaskKind::Tabletop, RewardType::Sparse);
    t.reset_with(&mut rng2);
    assert_eq!(rng2, SeedStream::new(4).rng("eval"));
}
