//! Core behaviour compiled to wasm and run in a real browser (headless Chromium through
//! `wasm-bindgen-test-runner`); the same tests run natively under `cargo test`:
//! the 4rooms dynamics, the RISC switcher's decision table, and a short seeded training run
//! whose digest equals a committed reference of its target. The DQN toy MDP runs in the
//! browser from its own file, `tests/dqn_learns_chain.rs`.
//!
//! ```text
//! CARGO_TARGET_WASM32_UNKNOWN_UNKNOWN_RUNNER=wasm-bindgen-test-runner \
//! CHROMEDRIVER=/usr/bin/chromedriver cargo test --target wasm32-unknown-unknown --test web
//! ```

use risc::config::{ConfigSources, EnvName, ExperimentConfig, Method, SwitcherConfig};
use risc::env::{Cell, Direction, FourRooms, FourRoomsLayout};
use risc::run::Trainer;
use risc::seed::SeedStream;
use risc::switcher::RiscSwitcher;
#[cfg(target_arch = "wasm32")]
use wasm_bindgen_test::wasm_bindgen_test;

#[cfg(target_arch = "wasm32")]
wasm_bindgen_test::wasm_bindgen_test_configure!(run_in_browser);

/// Digest of the seeded run in [`short_seeded_run_matches_the_reference`], per target
/// (float results may differ in the last bit between native libm and wasm's).
const REFERENCE_NATIVE: u64 = 0xbb96_8707_40f8_0031;
/// The same on wasm32 (produced in headless Chromium; the build uses simd128).
const REFERENCE_WASM32: u64 = 0xe3e7_dd06_32a3_eacf;

#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn four_rooms_dynamics() {
    let layout = FourRoomsLayout::paper();
    assert_eq!(layout.free_cells().len(), 260);
    assert_eq!(layout.start(), Cell::new(1, 1));
    assert_eq!(layout.goal(), Cell::new(17, 17));
    assert_eq!(
        layout.distances_to(layout.goal())[layout.start().index()],
        32
    );
    let mut env = FourRooms::new(layout.clone());
    assert_eq!(env.reset(), Cell::new(1, 1));
    // Up and left are walls at the start; right and down move.
    assert_eq!(env.step(3).0, Cell::new(1, 1));
    assert_eq!(env.step(2).0, Cell::new(1, 1));
    assert_eq!(env.step(0).0, Cell::new(2, 1));
    assert_eq!(env.step(1).0, Cell::new(2, 2));
    // Through the door at (9, 7).
    env.reset_to(Cell::new(8, 7));
    assert_eq!(env.step(0).0, Cell::new(9, 7));
    assert_eq!(env.step(0).0, Cell::new(10, 7));
    assert!(FourRooms::success(layout.goal(), layout.goal()));
    assert_eq!(FourRooms::reward(layout.goal(), layout.goal()), 1.0);
    assert_eq!(FourRooms::reward(Cell::new(16, 17), layout.goal()), 0.0);
}

#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn switcher_decision_table() {
    let make = |f: &dyn Fn(&mut SwitcherConfig)| {
        let mut cfg = SwitcherConfig::default();
        f(&mut cfg);
        RiscSwitcher::new(&cfg, SeedStream::new(0).rng("switcher"))
    };
    let mut s = make(&|c| {
        c.conservative_factor = 0.0;
        c.minimum_steps = 5;
    });
    assert!(!s.should_switch(Direction::Forward, 4, 1.0), "t < m");
    assert!(
        s.should_switch(Direction::Forward, 5, 1.0),
        "t = m, hazard 1"
    );
    assert!(!s.should_switch(Direction::Forward, 10, 0.0), "p = 0");
    let mut s = make(&|c| {
        c.conservative_factor = 0.0;
        c.switch_on_backward = false;
    });
    assert!(
        !s.should_switch(Direction::Backward, 50, 1.0),
        "backward off"
    );
    let mut s = make(&|c| {
        c.conservative_factor = 0.0;
        c.trajectory_proportion = 0.0;
    });
    assert!(
        (1..100).all(|t| !s.should_switch(Direction::Forward, t, 1.0)),
        "ζ = 0"
    );
    let s = make(&|_| {});
    assert!((s.hazard(10, 1.0) - (1.0 - 0.95f64.powi(10))).abs() < 1e-12);
}

/// FNV-1a over bytes.
fn fnv(hash: &mut u64, bytes: &[u8]) {
    for &b in bytes {
        *hash ^= u64::from(b);
        *hash = hash.wrapping_mul(0x0000_0100_0000_01b3);
    }
}

#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn short_seeded_run_matches_the_reference() {
    let cfg = ExperimentConfig::resolve(&ConfigSources {
        env: Some(EnvName::FourRooms),
        preset: Some("interactive".into()),
        method: Some(Method::Risc),
        seed: Some(5),
        train_steps: Some(1_200),
        sets: vec!["test_frequency=600".into(), "vis_frequency=600".into()],
        ..Default::default()
    })
    .expect("valid config");
    let mut trainer = Trainer::new(cfg).expect("builds");
    let mut h = 0xcbf2_9ce4_8422_2325u64;
    while !trainer.finished() {
        let r = trainer.step();
        if let Some(p) = r.phase_end {
            fnv(&mut h, p.csv().as_bytes());
        }
        if let Some(e) = r.eval {
            fnv(&mut h, e.csv().as_bytes());
        }
        if let Some(f) = r.fig3 {
            for v in f
                .q_forward
                .iter()
                .chain(&f.success_forward)
                .chain(&f.q_backward)
            {
                fnv(&mut h, &v.to_bits().to_le_bytes());
            }
        }
    }
    let c = trainer.counters();
    fnv(&mut h, format!("{c:?}").as_bytes());
    assert!(c.updates > 100, "learning ran: {c:?}");
    let want = if cfg!(target_arch = "wasm32") {
        REFERENCE_WASM32
    } else {
        REFERENCE_NATIVE
    };
    assert_eq!(h, want, "digest {h:#018x} (counters {c:?})");
}
