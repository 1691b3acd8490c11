//! The playground app, driven headlessly through egui_kittest: the URL-hash controls are
//! read, the test hook's "play" starts training, steps advance within the frame budget,
//! the maps refresh, and the status JSON the browser test reads reflects all of it.
#![cfg(not(target_arch = "wasm32"))]

use egui_kittest::Harness;
use egui_kittest::kittest::Queryable as _;
use risc::platform;
use risc::ui::app::PlaygroundApp;
use risc::ui::controls::Controls;

/// The playground as the page runs it, with the controls of the current URL hash.
fn playground() -> Harness<'static, PlaygroundApp> {
    Harness::builder()
        .with_size(egui::vec2(1280.0, 900.0))
        .build_ui_state(
            |ui, app: &mut PlaygroundApp| app.frame(ui),
            PlaygroundApp::new(),
        )
}

// One test: the hook and the (native) URL hash are process-wide.
#[test]
fn hash_controls_and_play_through_the_test_hook() {
    platform::set_url_hash("%7Bnot-json");
    let app = PlaygroundApp::new();
    assert_eq!(app.controls(), &Controls::default());
    assert!(app.hash_error().is_some_and(|e| e.contains("URL hash")));
    assert!(app.error().is_none(), "the default run exists");
    assert!(
        !app.in_worker(),
        "natively the run trains in the frame loop"
    );

    let controls = Controls {
        speed: 200,
        ..Controls::default()
    };
    platform::set_url_hash(&controls.to_hash());
    let mut harness = playground();
    harness.step();
    assert_eq!(
        harness.state().controls(),
        &controls,
        "controls come from the hash"
    );
    let status0: serde_json::Value =
        serde_json::from_str(&platform::status()).expect("status is JSON");
    assert_eq!(status0["step"], 0);
    assert_eq!(status0["playing"], false);
    platform::request_play();
    let t0 = std::time::Instant::now();
    while harness.state().steps_done() < 1500 {
        harness.step();
        assert!(t0.elapsed().as_secs() < 120, "training did not advance");
    }
    // The maps refresh on a 500 ms timer and the rates are per second of wall time, not
    // per so many steps: on a fast machine the 1500 steps take less. Wait for maps taken
    // after step 1500 (learning is on by then) and a first rate.
    let mut status: serde_json::Value;
    loop {
        harness.step();
        status = serde_json::from_str(&platform::status()).expect("status is JSON");
        if status["maps_step"].as_u64().unwrap_or(0) >= 1500
            && status["env_steps_per_s"].as_f64().unwrap_or(0.0) > 0.0
        {
            break;
        }
        assert!(
            t0.elapsed().as_secs() < 120,
            "no refreshed maps or rate: {status}"
        );
    }
    assert_eq!(status["playing"], true);
    assert!(status["step"].as_u64().unwrap_or(0) >= 1500, "{status}");
    assert!(status["evals"].as_u64().unwrap_or(0) >= 1, "{status}");
    assert_ne!(
        status["q_forward_sum"], status0["q_forward_sum"],
        "maps refreshed"
    );
    assert!(
        status["env_steps_per_s"].as_f64().unwrap_or(0.0) > 0.0,
        "{status}"
    );
    // The paper's contrast trains beside it: RC on 4rooms, same seed and preset.
    assert_eq!(status["compare"]["method"], "rc", "{status}");
    assert!(
        status["compare"]["step"].as_u64().unwrap_or(0) > 0,
        "the run beside it trains too: {status}"
    );
    assert!(
        platform::url_hash().contains("compare%22%3A%22rc"),
        "the run beside it is in the hash: {}",
        platform::url_hash()
    );
    assert!(
        platform::url_hash().contains("playing%22%3Atrue"),
        "the play state is in the hash: {}",
        platform::url_hash()
    );

    drop(harness);

    // A rapier task: the door's bodies with the closed door as a ghost, and the success
    // critic over the hand's position, from a link.
    let door = Controls {
        speed: 20,
        ..Controls::default().with_env(risc::config::EnvName::Door)
    };
    platform::set_url_hash(&door.to_hash());
    let mut harness = playground();
    harness.step();
    assert!(
        harness.state().error().is_none(),
        "{:?}",
        harness.state().error()
    );
    platform::request_play();
    let t0 = std::time::Instant::now();
    while harness.state().steps_done() < 40 {
        harness.step();
        assert!(
            t0.elapsed().as_secs() < 120,
            "door training did not advance"
        );
    }
    harness.step();
    let status: serde_json::Value =
        serde_json::from_str(&platform::status()).expect("status is JSON");
    assert_eq!(status["task"], "door", "{status}");
    assert!(
        status["scene_shapes"].as_u64().unwrap_or(0) >= 8,
        "{status}"
    );
    assert!(status["slice_step"].as_u64().is_some(), "{status}");
    // The handle's trail, one point per step so far.
    let trail = status["scene_trail"].as_u64().unwrap_or(0);
    assert!(
        trail >= 40 && trail <= status["step"].as_u64().unwrap_or(0),
        "{status}"
    );
    // Two runs side by side: RISC's scene and critic slice, and FBRL's scene, which has no
    // success critic to show.
    assert_eq!(status["compare"]["method"], "fbrl", "{status}");
    assert_eq!(harness.query_all_by_label("Environment").count(), 2);
    assert_eq!(harness.query_all_by_label("goal (ghost)").count(), 2);
    let _ = harness.get_by_label("Success critic (forward)");
    let _ = harness.get_by_label_contains("fbrl trains no success critic");
    drop(harness);

    // One run alone when nothing is beside it.
    let alone = Controls {
        compare: None,
        ..door
    };
    platform::set_url_hash(&alone.to_hash());
    let mut harness = playground();
    harness.step();
    let status: serde_json::Value =
        serde_json::from_str(&platform::status()).expect("status is JSON");
    assert!(status["compare"].is_null(), "{status}");
    assert_eq!(harness.query_all_by_label("Environment").count(), 1);
}
