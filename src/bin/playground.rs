//! `playground`: the RISC playground, as a native window or in the browser.

#[cfg(not(target_arch = "wasm32"))]
fn main() -> eframe::Result {
    let options = eframe::NativeOptions {
        viewport: egui::ViewportBuilder::default()
            .with_inner_size([1280.0, 860.0])
            .with_title("RISC playground"),
        ..Default::default()
    };
    eframe::run_native(
        "RISC playground",
        options,
        Box::new(|_cc| Ok(Box::new(risc::ui::app::PlaygroundApp::new()))),
    )
}

#[cfg(target_arch = "wasm32")]
fn main() {
    use wasm_bindgen::JsCast;
    wasm_bindgen_futures::spawn_local(async {
        let document = web_sys::window().and_then(|w| w.document());
        let Some(document) = document else {
            return;
        };
        let show_error = |text: &str| {
            if let Some(el) = document.get_element_by_id("error_panel") {
                el.set_text_content(Some(text));
                let _ = el.set_attribute("style", "display:block");
            }
            if let Some(el) = document.get_element_by_id("loading_text") {
                el.remove();
            }
        };
        let canvas = document
            .get_element_by_id("the_canvas_id")
            .and_then(|c| c.dyn_into::<web_sys::HtmlCanvasElement>().ok());
        let Some(canvas) = canvas else {
            show_error("The page has no canvas with id `the_canvas_id`.");
            return;
        };
        let start = eframe::WebRunner::new()
            .start(
                canvas,
                eframe::WebOptions::default(),
                Box::new(|_cc| Ok(Box::new(risc::ui::app::PlaygroundApp::new()))),
            )
            .await;
        match start {
            Ok(()) => {
                if let Some(el) = document.get_element_by_id("loading_text") {
                    el.remove();
                }
            }
            Err(e) => show_error(&format!("The playground failed to start: {e:?}")),
        }
    });
}

/// The training worker's end (`web/worker.js` drives it): the page's run, in a
/// [`risc::ui::session::Session`] that trains between the messages.
#[cfg(target_arch = "wasm32")]
#[wasm_bindgen::prelude::wasm_bindgen]
#[derive(Default)]
pub struct TrainWorker {
    session: risc::ui::session::Session,
}

#[cfg(target_arch = "wasm32")]
#[wasm_bindgen::prelude::wasm_bindgen]
impl TrainWorker {
    /// No run until the page's first reset command.
    #[wasm_bindgen::prelude::wasm_bindgen(constructor)]
    pub fn new() -> TrainWorker {
        TrainWorker::default()
    }

    /// Carries out a command from the page; the error text if it is not one.
    pub fn command(&mut self, bytes: &[u8]) -> Option<String> {
        self.session.handle_bytes(bytes).err()
    }

    /// Trains for up to `budget_ms`; the update to post, if one is due.
    pub fn tick(&mut self, budget_ms: f64) -> Option<Vec<u8>> {
        self.session.tick_bytes(budget_ms)
    }

    /// Milliseconds to wait before the next tick.
    pub fn wait_ms(&self) -> f64 {
        self.session.wait_ms()
    }
}
