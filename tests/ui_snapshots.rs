//! Snapshot tests of the egui views (egui_kittest on a software wgpu adapter): the heatmap
//! panel with its colour bar, a small Figure 3 sheet, from fixed synthetic data, and the
//! door, peg and walker scenes at fixed states with their goal ghosts, the viewer's timeline
//! on a committed run and two committed runs side by side.
//! Thresholds are in `kittest.toml`; accept intended changes with `UPDATE_SNAPSHOTS=1`.
#![cfg(not(target_arch = "wasm32"))]

use egui_kittest::Harness;
use risc::env::FourRoomsLayout;
use risc::ui::figure3::Figure3Sheet;
use risc::ui::grid_maps::{GridMaps, SIDE};
use risc::ui::heatmap::{HeatmapPanel, ValueRange};

/// A map that rises towards the goal corner, NaN on walls.
fn gradient(layout: &FourRoomsLayout, scale: f32) -> Vec<f32> {
    (0..SIDE * SIDE)
        .map(|i| {
            if layout.walls()[i] {
                f32::NAN
            } else {
                scale * ((i % SIDE) + (i / SIDE)) as f32 / (2 * SIDE) as f32
            }
        })
        .collect()
}

fn synthetic(step: u64, layout: &FourRoomsLayout) -> GridMaps {
    let mut m = GridMaps::empty();
    m.step = step;
    m.q_forward = gradient(layout, step as f32 / 4.0);
    m.visitation_local = gradient(layout, 25.0 * (4.0 - step as f32) / 4.0);
    m
}

#[test]
fn heatmap_panel_snapshot() {
    let layout = FourRoomsLayout::paper();
    let walls = layout.walls().to_vec();
    let mut values = gradient(&layout, 1.0);
    values[layout.start().index()] = f32::NAN; // the NaN colour appears once
    let panel = HeatmapPanel::new("max Q (forward)", ValueRange::Fixed(0.0, 1.0), 95.0);
    let mut harness = Harness::builder()
        .with_size(egui::vec2(170.0, 130.0))
        .with_theme(egui::Theme::Light)
        .wgpu()
        .build_ui(move |ui| {
            panel.ui(ui, &values, &walls, SIDE);
        });
    harness.run();
    harness.snapshot("heatmap_panel");
}

#[test]
fn figure3_sheet_snapshot() {
    let layout = FourRoomsLayout::paper();
    let walls = layout.walls().to_vec();
    let a: Vec<GridMaps> = (1..=3).map(|s| synthetic(s, &layout)).collect();
    let b: Vec<GridMaps> = (1..=3).map(|s| synthetic(s + 1, &layout)).collect();
    let sheet = Figure3Sheet::paper_rows(("RC", &a), ("RISC", &b), 48.0);
    let size = sheet.size();
    let mut harness = Harness::builder()
        .with_size(size)
        .with_theme(egui::Theme::Light)
        .wgpu()
        .build_ui(move |ui| sheet.ui(ui, &walls));
    harness.run();
    harness.snapshot("figure3_sheet");
}

#[test]
fn rapier_scenes_snapshot() {
    use risc::env::RewardType;
    use risc::env::continuous::{ContinuousTask, TaskKind};
    use risc::env::scene::Scene;
    use risc::env::{Direction, EpisodeEnd, Truncation};
    use risc::ui::scene_view::SceneView;
    use risc::ui::trail::Trail;
    // Door and peg after their first scripted forward demo (closing the door, inserting
    // the peg) replayed from its start, the walker after 60 steps of a fixed action (the
    // last 20 counted as backward). Each shows its object's trail with the phase ends the
    // demo would have: a phase limit a third of the way, a switch at two thirds, success at
    // the end. The ghosts are the closed door, the inserted peg and the walker at x = 0.4.
    let views: Vec<SceneView> = [TaskKind::Door, TaskKind::Peg, TaskKind::Minitaur]
        .into_iter()
        .map(|kind| {
            let mut t = ContinuousTask::new(kind, RewardType::Sparse);
            let goal = t.goal_states()[0].clone();
            let state_dim = t.state().len();
            let actions: Vec<Vec<f32>> = match kind {
                TaskKind::Door | TaskKind::Peg => {
                    let demos = if kind == TaskKind::Door {
                        risc::env::door::scripted_demos(0)
                    } else {
                        risc::env::peg::scripted_demos(0)
                    }
                    .expect("demos");
                    let first = demos.forward.episodes()[0].to_vec();
                    t.set_state(&first[0].obs[..state_dim]);
                    first.into_iter().map(|d| d.action).collect()
                }
                _ => vec![vec![0.6; 8]; 60],
            };
            let n = actions.len();
            let mut trail = Trail::new(n, 10);
            for (k, a) in actions.iter().enumerate() {
                t.step(a);
                let d = if 3 * k < 2 * n {
                    Direction::Forward
                } else {
                    Direction::Backward
                };
                trail.record_step(Scene::tracked_point(&t), d);
                let end = if k == n / 3 {
                    Some(EpisodeEnd::Truncated(Truncation::PhaseLimit))
                } else if k == 2 * n / 3 {
                    Some(EpisodeEnd::Truncated(Truncation::Switch))
                } else if k + 1 == n {
                    Some(EpisodeEnd::Terminated)
                } else {
                    None
                };
                if let Some(e) = end {
                    trail.record_phase_end(Scene::tracked_point(&t), e);
                }
            }
            SceneView {
                scene: Some(Scene::of(&t, Some(&goal))),
                trail,
            }
        })
        .collect();
    let mut harness = Harness::builder()
        .with_size(egui::vec2(3.0 * 204.0, 134.0))
        .with_theme(egui::Theme::Light)
        .wgpu()
        .build_ui(move |ui| {
            ui.horizontal(|ui| {
                for v in &views {
                    v.ui(ui, egui::vec2(200.0, 130.0));
                }
            });
        });
    harness.run();
    harness.snapshot("rapier_scenes");
}

/// The playground's curves from their first point: one evaluation at step 10 000 spans
/// 0 … 10k (not 9 999.6 … 10 000.4), and a legend of several series sits in its own row
/// above the plot, never on its lines.
#[test]
fn curves_from_the_first_point_snapshot() {
    use risc::ui::curves::{LinePlot, Series};
    let one = vec![Series {
        label: String::new(),
        colour: egui::Color32::from_rgb(31, 119, 180),
        points: vec![(10_000.0, 0.4)],
    }];
    let series = |label: &str, colour: egui::Color32, y0: f64| Series {
        label: label.into(),
        colour,
        points: (0..=20)
            .map(|i| (f64::from(i) * 500.0, y0 + 0.02 * f64::from(i)))
            .collect(),
    };
    let many = vec![
        series("switched", egui::Color32::from_rgb(214, 39, 40), 0.55),
        series("p at end", egui::Color32::from_rgb(44, 160, 44), 0.6),
        series("forward", egui::Color32::from_rgb(31, 119, 180), 0.5),
        series("backward", egui::Color32::from_rgb(255, 127, 14), 0.65),
    ];
    let mut harness = Harness::builder()
        .with_size(egui::vec2(640.0, 220.0))
        .with_theme(egui::Theme::Light)
        .wgpu()
        .build_ui(move |ui| {
            ui.horizontal(|ui| {
                let size = egui::vec2(300.0, 200.0);
                LinePlot::new("Eval success", "step", "success")
                    .x_from_zero()
                    .y_range(0.0, 1.05)
                    .ui(ui, &one, size);
                LinePlot::new("Switching (smoothed)", "step", "fraction / prob.")
                    .x_from_zero()
                    .y_range(0.0, 1.05)
                    .ui(ui, &many, size);
            });
        });
    harness.run();
    harness.snapshot("curves_first_point");
}

/// A run's files as the viewer gets them (names relative to the run directory).
fn run_files(dir: &str) -> Vec<(String, Vec<u8>)> {
    let mut out = Vec::new();
    for sub in ["", "snapshots/"] {
        let d = std::path::Path::new(dir).join(sub);
        let mut names: Vec<String> = std::fs::read_dir(&d)
            .expect("a committed run")
            .filter_map(|e| e.ok())
            .filter(|e| e.path().is_file())
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        for n in names {
            let bytes = std::fs::read(d.join(&n)).expect("readable");
            out.push((format!("{sub}{n}"), bytes));
        }
    }
    out
}

fn viewer_harness(mut viewer: risc::ui::viewer::Viewer, size: egui::Vec2) -> Harness<'static> {
    Harness::builder()
        .with_size(size)
        .with_theme(egui::Theme::Light)
        .wgpu()
        .build_ui(move |ui| viewer.main_ui(ui))
}

/// The viewer's timeline on the committed tabletop RISC run at 150k: the marker on every
/// chart, the paper's 5-seed RISC curve beside ours, the deployed policy of the 150k
/// snapshot after its 200-step episode (the goal reached), and the success-critic slice at
/// its last state.
#[test]
fn viewer_timeline_snapshot() {
    let mut viewer = risc::ui::viewer::Viewer::new();
    let files = run_files("assets/results/tabletop/viewer/tabletop-risc-s0");
    viewer.open_files("tabletop-risc-s0", files, false);
    viewer.receive();
    viewer.seek(150_000);
    viewer.advance(200);
    let status = viewer.status();
    assert_eq!(status["runs"][0]["results"][0]["success"], true, "{status}");
    assert!(
        status["runs"][0]["paper_points"].as_u64() > Some(40),
        "the paper's RISC curve: {status}"
    );
    let mut harness = viewer_harness(viewer, egui::vec2(1000.0, 820.0));
    harness.run();
    harness.snapshot("viewer_timeline");
}

/// Two runs side by side on one timeline: 4rooms RC and RISC at 30k, each with its deployed
/// policy, the Figure 3 maps of that step and its curves with the marker.
#[test]
fn viewer_side_by_side_snapshot() {
    let mut viewer = risc::ui::viewer::Viewer::new();
    for (i, name) in ["four-rooms-rc-s0", "four-rooms-risc-s0"]
        .iter()
        .enumerate()
    {
        let files = run_files(&format!("assets/results/four-rooms/viewer/{name}"));
        viewer.open_files(name, files, i > 0);
    }
    viewer.seek(30_000);
    viewer.advance(100);
    let status = viewer.status();
    assert_eq!(status["runs"].as_array().map(Vec::len), Some(2), "{status}");
    for r in 0..2 {
        assert_eq!(status["runs"][r]["maps_step"], 30_000, "{status}");
        assert_eq!(status["runs"][r]["snapshot_step"], 30_000, "{status}");
    }
    let mut harness = viewer_harness(viewer, egui::vec2(1300.0, 1150.0));
    harness.run();
    harness.snapshot("viewer_side_by_side");
}
