//! The only library file that knows the target: clocks, the URL hash, WebGPU detection and
//! the playground's test hook, each with a native and a web implementation.
//!
//! * [`Instant`] is `web_time::Instant` (`std::time::Instant::now` panics on
//!   `wasm32-unknown-unknown`).
//! * The URL hash holds the playground's controls on the web; natively it is kept in
//!   memory, so the same code runs in both.
//! * The test hook lets a browser test press play and read the counters
//!   (`risc_test_play()`, `risc_test_status()` on the page's wasm module).

use std::sync::Mutex;

pub use web_time::Instant;

/// Shared state of the test hook (single-threaded on the web; a mutex natively).
struct Hook {
    play_requested: bool,
    status: String,
    /// The native stand-in for the URL hash (the web reads the real one).
    #[cfg_attr(target_arch = "wasm32", allow(dead_code))]
    hash: String,
}

static HOOK: Mutex<Hook> = Mutex::new(Hook {
    play_requested: false,
    status: String::new(),
    hash: String::new(),
});

fn with_hook<T>(f: impl FnOnce(&mut Hook) -> T) -> T {
    match HOOK.lock() {
        Ok(mut h) => f(&mut h),
        Err(poisoned) => f(&mut poisoned.into_inner()),
    }
}

/// Runs `fut`: natively to completion right here (it is only adapter set-up), on the web
/// on the browser's event loop, so nothing blocks a frame.
pub fn spawn(fut: impl std::future::Future<Output = ()> + 'static) {
    #[cfg(target_arch = "wasm32")]
    wasm_bindgen_futures::spawn_local(fut);
    #[cfg(not(target_arch = "wasm32"))]
    pollster::block_on(fut);
}

/// Asks the running app to start playing (the browser test's "press play").
pub fn request_play() {
    with_hook(|h| h.play_requested = true);
}

/// Takes a pending play request (the app calls this every frame).
pub fn take_play_request() -> bool {
    with_hook(|h| std::mem::take(&mut h.play_requested))
}

/// Publishes the app's status (JSON) for the test hook.
pub fn publish_status(json: String) {
    with_hook(|h| h.status = json);
}

/// The last published status.
pub fn status() -> String {
    with_hook(|h| h.status.clone())
}

/// Whether files can be written (native) or not (web).
pub fn has_filesystem() -> bool {
    !cfg!(target_arch = "wasm32")
}

/// The URL hash without the leading `#` (natively: the last one set).
pub fn url_hash() -> String {
    #[cfg(target_arch = "wasm32")]
    {
        let hash = web_sys::window()
            .and_then(|w| w.location().hash().ok())
            .unwrap_or_default();
        hash.strip_prefix('#').unwrap_or(&hash).to_string()
    }
    #[cfg(not(target_arch = "wasm32"))]
    {
        with_hook(|h| h.hash.clone())
    }
}

/// Replaces the URL hash (no new history entry).
pub fn set_url_hash(hash: &str) {
    #[cfg(target_arch = "wasm32")]
    {
        if let Some(history) = web_sys::window().and_then(|w| w.history().ok()) {
            let url = format!("#{hash}");
            let _ = history.replace_state_with_url(&wasm_bindgen::JsValue::NULL, "", Some(&url));
        }
    }
    #[cfg(not(target_arch = "wasm32"))]
    {
        with_hook(|h| h.hash = hash.to_string());
    }
}

/// Whether the browser exposes WebGPU (`navigator.gpu`); natively always true (wgpu picks
/// whatever adapter exists).
pub fn webgpu_exposed() -> bool {
    #[cfg(target_arch = "wasm32")]
    {
        web_sys::window()
            .map(|w| {
                let nav = w.navigator();
                js_sys::Reflect::get(&nav, &wasm_bindgen::JsValue::from_str("gpu"))
                    .map(|v| !v.is_undefined() && !v.is_null())
                    .unwrap_or(false)
            })
            .unwrap_or(false)
    }
    #[cfg(not(target_arch = "wasm32"))]
    {
        true
    }
}

/// The browser test's "press play" (exported to JavaScript on the web).
#[cfg_attr(target_arch = "wasm32", wasm_bindgen::prelude::wasm_bindgen)]
pub fn risc_test_play() {
    request_play();
}

/// The app's status as JSON (exported to JavaScript on the web).
#[cfg_attr(target_arch = "wasm32", wasm_bindgen::prelude::wasm_bindgen)]
pub fn risc_test_status() -> String {
    status()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn play_requests_are_taken_once_and_hash_round_trips() {
        request_play();
        assert!(take_play_request());
        assert!(!take_play_request());
        set_url_hash("abc");
        assert_eq!(url_hash(), "abc");
        publish_status("{}".into());
        assert_eq!(risc_test_status(), "{}");
    }
}
