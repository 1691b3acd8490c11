//! The only library file that knows the target: clocks, the URL hash, WebGPU detection and
//! the playground's test hook, each with a native and a web implementation.
//!
//! * [`Instant`] is `web_time::Instant` (`std::time::Instant::now` panics on
//!   `wasm32-unknown-unknown`).
//! * The URL hash holds the playground's controls on the web; natively it is kept in
//!   memory, so the same code runs in both.
//! * The test hook lets a browser test press play and read the counters
//!   (`risc_test_play()`, `risc_test_status()` on the page's wasm module).
//! * [`TrainingWorker`] is the page's end of a web worker that trains the playground's run
//!   (`web/worker.js`); natively there are none and the run trains in the frame loop.

use std::cell::RefCell;
use std::collections::VecDeque;
use std::rc::Rc;
use std::sync::Mutex;

pub use web_time::Instant;

/// Shared state of the test hook (single-threaded on the web; a mutex natively).
struct Hook {
    play_requested: bool,
    /// Viewer requests from the test hook, oldest first.
    viewer: Vec<ViewerRequest>,
    status: String,
    /// The native stand-in for the URL hash (the web reads the real one).
    #[cfg_attr(target_arch = "wasm32", allow(dead_code))]
    hash: String,
}

static HOOK: Mutex<Hook> = Mutex::new(Hook {
    play_requested: false,
    viewer: Vec::new(),
    status: String::new(),
    hash: String::new(),
});

/// The app's context, so that a worker's message can ask for a frame ([`set_waker`]).
static WAKER: Mutex<Option<egui::Context>> = Mutex::new(None);

/// The shortest wait between frames that only show a worker's news: its updates come every
/// 50 ms (`web/worker.js`), so a frame per update and no more.
pub const DATA_FRAME: std::time::Duration = std::time::Duration::from_millis(50);

/// Whether a GPU readback may wait on this thread: natively yes (wgpu blocks until the
/// device is done); in the browser never, since its GPU answers only between turns of the
/// event loop, so a run training there polls ([`crate::run::Controller::poll_devices`]).
pub const GPU_READS_BLOCK: bool = cfg!(not(target_arch = "wasm32"));

/// Lets the training workers' messages wake `ctx` (the app calls this once).
pub fn set_waker(ctx: &egui::Context) {
    if let Ok(mut w) = WAKER.lock() {
        *w = Some(ctx.clone());
    }
}

/// Asks for a frame within [`DATA_FRAME`]: new data from a worker is drawn, and repeated
/// messages before that frame do not ask for more.
#[cfg_attr(not(target_arch = "wasm32"), allow(dead_code))]
fn wake() {
    if let Ok(w) = WAKER.lock()
        && let Some(ctx) = w.as_ref()
    {
        ctx.request_repaint_after(DATA_FRAME);
    }
}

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

/// What a browser test asks the viewer to do.
#[derive(Clone, Debug, PartialEq)]
pub enum ViewerRequest {
    /// Open the served run at this gallery path, beside the open one or instead of it.
    Open {
        /// Path under the gallery root.
        path: String,
        /// Keep the open run and show this one beside it.
        beside: bool,
    },
    /// Move the timeline to this train step.
    Seek(u64),
}

/// Queues a viewer request (the browser test's hook).
pub fn request_viewer(r: ViewerRequest) {
    with_hook(|h| h.viewer.push(r));
}

/// Takes the pending viewer requests (the app calls this every frame).
pub fn take_viewer_requests() -> Vec<ViewerRequest> {
    with_hook(|h| std::mem::take(&mut h.viewer))
}

/// Where natively served runs live (relative to the working directory): the committed
/// results. On the web the gallery is `runs/` beside the page (`web/gallery.py`).
pub const NATIVE_GALLERY_ROOT: &str = "assets/results";

/// Reads a file of the gallery: on the web fetched from `runs/<path>` beside the page,
/// natively read from [`NATIVE_GALLERY_ROOT`]`/<path>`. The error names the file.
pub async fn read_served(path: String) -> Result<Vec<u8>, String> {
    #[cfg(target_arch = "wasm32")]
    {
        use wasm_bindgen::JsCast;
        let url = format!("runs/{path}");
        let window = web_sys::window().ok_or_else(|| format!("{url}: no window"))?;
        let js = |e: wasm_bindgen::JsValue| format!("{url}: {e:?}");
        let resp = wasm_bindgen_futures::JsFuture::from(window.fetch_with_str(&url))
            .await
            .map_err(js)?;
        let resp: web_sys::Response = resp.dyn_into().map_err(js)?;
        if !resp.ok() {
            return Err(format!(
                "{url}: HTTP {} (not served beside the page)",
                resp.status()
            ));
        }
        let buf = wasm_bindgen_futures::JsFuture::from(resp.array_buffer().map_err(js)?)
            .await
            .map_err(js)?;
        Ok(js_sys::Uint8Array::new(&buf).to_vec())
    }
    #[cfg(not(target_arch = "wasm32"))]
    {
        let p = std::path::Path::new(NATIVE_GALLERY_ROOT).join(&path);
        std::fs::read(&p).map_err(|e| format!("{}: {e}", p.display()))
    }
}

/// A file dropped on the window or the page.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Dropped {
    /// A file: its name and contents.
    File(String, Vec<u8>),
    /// A directory (natively only; the browser gives no directories).
    Dir(std::path::PathBuf),
}

/// Reads dropped files; a dropped directory (natively) is passed on as a path. The error
/// names the file.
pub async fn read_dropped(files: Vec<egui::DroppedFileHandle>) -> Result<Vec<Dropped>, String> {
    let mut out = Vec::new();
    for f in files {
        let p = f.path();
        let name = p.file_name().map_or_else(
            || p.display().to_string(),
            |n| n.to_string_lossy().into_owned(),
        );
        #[cfg(target_arch = "wasm32")]
        out.push(Dropped::File(
            name.clone(),
            f.bytes_async().await.map_err(|e| format!("{name}: {e}"))?,
        ));
        #[cfg(not(target_arch = "wasm32"))]
        if p.is_dir() {
            out.push(Dropped::Dir(p.to_path_buf()));
        } else {
            out.push(Dropped::File(
                name.clone(),
                f.bytes().map_err(|e| format!("{name}: {e}"))?,
            ));
        }
    }
    Ok(out)
}

/// Whether [`pick_files`] opens a dialog (the web: the browser's file picker).
pub fn can_pick_files() -> bool {
    cfg!(target_arch = "wasm32")
}

/// Lets the user pick files (web: the browser's file dialog; natively nothing, the viewer
/// takes a directory path or a drop). `None` when cancelled.
pub async fn pick_files() -> Option<Vec<(String, Vec<u8>)>> {
    #[cfg(target_arch = "wasm32")]
    {
        let handles = rfd::AsyncFileDialog::new().pick_files().await?;
        let mut out = Vec::with_capacity(handles.len());
        for h in handles {
            out.push((h.file_name(), h.read().await));
        }
        Some(out)
    }
    #[cfg(not(target_arch = "wasm32"))]
    {
        None
    }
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

/// What a [`TrainingWorker`] said.
#[derive(Clone, Debug, PartialEq)]
pub enum WorkerMessage {
    /// A message it posted (bytes).
    Bytes(Vec<u8>),
    /// It failed (a script error, or a message that could not be read).
    Failed(String),
}

/// The page's end of the training worker: a module worker running `script`, which loads
/// the same wasm module as the page and drives a `TrainWorker` (see `web/worker.js`).
/// Messages are bytes both ways; replies queue until [`TrainingWorker::drain`].
pub struct TrainingWorker {
    inbox: Rc<RefCell<VecDeque<WorkerMessage>>>,
    #[cfg(target_arch = "wasm32")]
    worker: web_sys::Worker,
    #[cfg(target_arch = "wasm32")]
    _handlers: [wasm_bindgen::closure::Closure<dyn FnMut(web_sys::Event)>; 3],
}

impl TrainingWorker {
    /// Whether this platform has web workers (the browser: yes; natively: no).
    pub fn available() -> bool {
        cfg!(target_arch = "wasm32")
    }

    /// Starts the worker.
    ///
    /// # Errors
    /// Natively always; on the web, when the browser refuses the script.
    pub fn spawn(script: &str) -> Result<Self, String> {
        let inbox: Rc<RefCell<VecDeque<WorkerMessage>>> = Rc::new(RefCell::new(VecDeque::new()));
        #[cfg(target_arch = "wasm32")]
        {
            use wasm_bindgen::JsCast;
            use wasm_bindgen::closure::Closure;
            let options = web_sys::WorkerOptions::new();
            options.set_type(web_sys::WorkerType::Module);
            let worker = web_sys::Worker::new_with_options(script, &options)
                .map_err(|e| format!("cannot start the training worker {script}: {e:?}"))?;
            let push = |inbox: &Rc<RefCell<VecDeque<WorkerMessage>>>, m| {
                inbox.borrow_mut().push_back(m);
                wake();
            };
            let q = Rc::clone(&inbox);
            let on_message = Closure::<dyn FnMut(web_sys::Event)>::new(move |e: web_sys::Event| {
                let m = match e.dyn_ref::<web_sys::MessageEvent>() {
                    Some(m) => match m.data().dyn_into::<js_sys::Uint8Array>() {
                        Ok(bytes) => WorkerMessage::Bytes(bytes.to_vec()),
                        Err(v) => WorkerMessage::Failed(format!("the worker said {v:?}")),
                    },
                    None => WorkerMessage::Failed("a message that is not a MessageEvent".into()),
                };
                push(&q, m);
            });
            let q = Rc::clone(&inbox);
            let on_error = Closure::<dyn FnMut(web_sys::Event)>::new(move |e: web_sys::Event| {
                let text = e
                    .dyn_ref::<web_sys::ErrorEvent>()
                    .map_or_else(|| "the training worker failed".to_string(), |e| e.message());
                push(&q, WorkerMessage::Failed(text));
            });
            let q = Rc::clone(&inbox);
            let on_message_error =
                Closure::<dyn FnMut(web_sys::Event)>::new(move |_e: web_sys::Event| {
                    push(
                        &q,
                        WorkerMessage::Failed("a worker message could not be read".into()),
                    );
                });
            worker.set_onmessage(Some(on_message.as_ref().unchecked_ref()));
            worker.set_onerror(Some(on_error.as_ref().unchecked_ref()));
            worker.set_onmessageerror(Some(on_message_error.as_ref().unchecked_ref()));
            Ok(Self {
                inbox,
                worker,
                _handlers: [on_message, on_error, on_message_error],
            })
        }
        #[cfg(not(target_arch = "wasm32"))]
        {
            drop(inbox);
            Err(format!(
                "no web workers outside the browser (asked for {script})"
            ))
        }
    }

    /// Sends bytes to the worker.
    pub fn post(&self, bytes: &[u8]) {
        #[cfg(target_arch = "wasm32")]
        {
            let array = js_sys::Uint8Array::from(bytes);
            if let Err(e) = self.worker.post_message(&array) {
                self.inbox
                    .borrow_mut()
                    .push_back(WorkerMessage::Failed(format!(
                        "posting to the worker: {e:?}"
                    )));
            }
        }
        #[cfg(not(target_arch = "wasm32"))]
        let _ = bytes;
    }

    /// Everything the worker said since the last call, oldest first.
    pub fn drain(&self) -> Vec<WorkerMessage> {
        self.inbox.borrow_mut().drain(..).collect()
    }
}

impl Drop for TrainingWorker {
    fn drop(&mut self) {
        #[cfg(target_arch = "wasm32")]
        self.worker.terminate();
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

/// The browser test's "open this served run in the viewer" (exported on the web).
#[cfg_attr(target_arch = "wasm32", wasm_bindgen::prelude::wasm_bindgen)]
pub fn risc_test_open(path: String, beside: bool) {
    request_viewer(ViewerRequest::Open { path, beside });
}

/// The browser test's "move the viewer's timeline to `step`" (exported on the web).
#[cfg_attr(target_arch = "wasm32", wasm_bindgen::prelude::wasm_bindgen)]
pub fn risc_test_seek(step: f64) {
    request_viewer(ViewerRequest::Seek(step.max(0.0) as u64));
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
