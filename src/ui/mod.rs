//! The egui views, shared by the playground (native window and web) and the headless
//! figures of the `risc` CLI.
//!
//! * [`heatmap`]: pure `values → ColorImage` (viridis, walls, NaN colour) and the panel
//!   with its colour bar;
//! * [`trail`]: the recent steps by direction and the phase ends by reason, for drawing;
//! * [`env_view`]: the live grid with the agent, a fading trail and phase-end markers;
//! * [`curves`]: line plots drawn with the `Painter` (ticks, labels, legend);
//! * [`grid_maps`]: the per-cell maps and the one function that reads them off a run;
//! * [`figure3`]: the paper's Figure 3 sheet and bottom plot;
//! * [`session`]: the playground's run behind commands and updates, in the page or in a
//!   web worker; [`train_device`], where its SAC agents train (the CPU or a GPU tape);
//! * [`run_charts`]: a run's learning charts (live, and per viewed run with the timeline's
//!   marker);
//! * [`gallery`], [`viewed_run`] and [`viewer`]: the "Watch a run" tab — runs opened from
//!   the gallery served beside the page or from the user's files, on one timeline, with
//!   the nearest snapshot's policy deployed live;
//! * [`controls`] and [`app`]: the playground (an `eframe::App`).
//!
//! The UI only reads from [`crate::run`], [`crate::config`] and [`crate::metrics`].

pub mod app;
pub mod controls;
pub mod curves;
pub mod env_view;
pub mod figure3;
pub mod gallery;
pub mod grid_maps;
pub mod heatmap;
pub mod live_run;
pub mod run_charts;
pub mod scene_view;
pub mod session;
pub mod slice_map;
pub mod trail;
pub mod train_device;
pub mod viewed_run;
pub mod viewer;
