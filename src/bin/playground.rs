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
