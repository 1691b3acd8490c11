//! `risc figure3`: the paper's Figure 3 from two runs' `fig3.jsonl`, rendered through egui
//! offscreen (egui_kittest on whatever wgpu adapter exists; lavapipe in CI) to PNG: the map
//! sheet (Q-values and local visitation of both runs at the chosen steps) and the bottom
//! plot (optimal-Q gap vs step) as a second image.

use anyhow::{Context, Result, bail};
use egui::{Color32, Frame, Margin, Vec2};
use egui_kittest::Harness;
use risc::config::{ExperimentConfig, Method};
use risc::env::FourRoomsLayout;
use risc::figures::{pick_steps, read_fig3};
use risc::metrics::Fig3Record;
use risc::ui::env_view::{BACKWARD, FORWARD};
use risc::ui::figure3::{Figure3Sheet, gap_plot, gap_series};
use risc::ui::grid_maps::GridMaps;
use std::path::{Path, PathBuf};

/// Pixels per point of the written PNGs.
const PIXELS_PER_POINT: f32 = 2.0;

/// The variable that turns off Mesa's device-select Vulkan layer. The loader enables that
/// layer by default, and it connects to Wayland and X11 whenever adapters are enumerated,
/// which prints `XDG_RUNTIME_DIR is invalid` lines on a headless machine. It only orders
/// GPUs for a display, which an offscreen render on the software-first adapter does not
/// need.
const NO_DEVICE_SELECT: &str = "NODEVICE_SELECT";

/// Runs this very command again in a child process with the device-select layer off,
/// unless it is off already (or the user set the variable); returns the child's exit
/// status, or `None` in the process that should render. (The environment of a running
/// process cannot be changed safely, so the child gets it from the start.)
///
/// # Errors
/// The child could not be started.
pub fn in_quiet_child() -> Result<Option<i32>> {
    if std::env::var_os(NO_DEVICE_SELECT).is_some() {
        return Ok(None);
    }
    let exe = std::env::current_exe().context("locating the risc binary")?;
    let status = std::process::Command::new(exe)
        .args(std::env::args_os().skip(1))
        .env(NO_DEVICE_SELECT, "1")
        .status()
        .context("starting the renderer's process")?;
    Ok(Some(status.code().unwrap_or(1)))
}

/// The offscreen renderer's one wgpu instance: Vulkan where it has an adapter (lavapipe
/// on a machine without a GPU), else GL. Trying Vulkan alone first keeps wgpu's GL
/// backend from probing for a Wayland display (the `XDG_RUNTIME_DIR` lines again); one
/// instance serves both images.
pub struct Offscreen {
    instance: wgpu::Instance,
    setup: eframe::egui_wgpu::WgpuSetup,
    /// The adapter that renders, as [`Offscreen::adapter_name`] names it.
    adapter: String,
    /// The render state made to name the adapter, for the first image.
    spare: std::cell::Cell<Option<eframe::egui_wgpu::RenderState>>,
}

impl Offscreen {
    /// The first of Vulkan and GL with an adapter.
    ///
    /// # Errors
    /// Neither backend has an adapter.
    pub fn new() -> Result<Self> {
        for backends in [wgpu::Backends::VULKAN, wgpu::Backends::GL] {
            let eframe::egui_wgpu::WgpuSetup::CreateNew(mut setup) =
                egui_kittest::wgpu::default_wgpu_setup()
            else {
                bail!("egui_kittest's wgpu setup reuses an existing device; expected a new one")
            };
            setup.instance_descriptor.backends = backends;
            let setup = eframe::egui_wgpu::WgpuSetup::CreateNew(setup);
            let instance = pollster::block_on(setup.new_instance());
            if !pollster::block_on(instance.enumerate_adapters(backends)).is_empty() {
                let mut offscreen = Self {
                    instance,
                    setup,
                    adapter: String::new(),
                    spare: None.into(),
                };
                let state = offscreen.new_render_state()?;
                let info = state.adapter.get_info();
                let kind = match info.device_type {
                    wgpu::DeviceType::Cpu => ", a software rasterizer",
                    _ => "",
                };
                offscreen.adapter = format!("{}, {:?}{kind}", info.name, info.backend);
                offscreen.spare.set(Some(state));
                return Ok(offscreen);
            }
        }
        bail!("no wgpu adapter to render on (neither Vulkan nor GL has one)")
    }

    /// A fresh render state on this instance (kittest takes one per harness).
    fn render_state(&self) -> Result<eframe::egui_wgpu::RenderState> {
        match self.spare.take() {
            Some(state) => Ok(state),
            None => self.new_render_state(),
        }
    }

    fn new_render_state(&self) -> Result<eframe::egui_wgpu::RenderState> {
        let config = eframe::egui_wgpu::WgpuConfiguration {
            wgpu_setup: self.setup.clone(),
            ..Default::default()
        };
        pollster::block_on(eframe::egui_wgpu::RenderState::create(
            &config,
            &self.instance,
            None,
            eframe::egui_wgpu::RendererOptions::PREDICTABLE,
        ))
        .map_err(|e| anyhow::anyhow!("creating the offscreen renderer: {e}"))
    }

    /// `llvmpipe (LLVM 15.0.6, 256 bits), Vulkan, a software rasterizer`.
    pub fn adapter_name(&self) -> &str {
        &self.adapter
    }

    /// Renders `ui` at `size` points on a white background and writes it to `path`.
    ///
    /// # Errors
    /// Rendering or writing the PNG failed.
    pub fn render_png(
        &self,
        path: &Path,
        size: Vec2,
        mut draw: impl FnMut(&mut egui::Ui),
    ) -> Result<()> {
        let renderer =
            egui_kittest::wgpu::WgpuTestRenderer::from_render_state(self.render_state()?);
        let mut harness = Harness::builder()
            .with_size(size)
            .with_pixels_per_point(PIXELS_PER_POINT)
            .with_theme(egui::Theme::Light)
            .renderer(renderer)
            .build_ui(move |ui| {
                Frame::new()
                    .fill(Color32::WHITE)
                    .inner_margin(Margin::same(8))
                    .show(ui, |ui| draw(ui));
            });
        harness.run();
        let image = harness
            .render()
            .map_err(|e| anyhow::anyhow!("offscreen rendering failed: {e}"))?;
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        }
        image
            .save(path)
            .with_context(|| format!("writing {}", path.display()))?;
        Ok(())
    }
}

/// The sheet's row label of a run: the paper's names of RISC and RC, else the method.
fn label_of(dir: &Path) -> String {
    match ExperimentConfig::from_run_dir(dir).map(|c| c.method) {
        Ok(Method::Risc) => "RISC".into(),
        Ok(Method::Rc) => "RC".into(),
        Ok(m) => m.as_str().into(),
        Err(_) => "run".into(),
    }
}

/// The maps of `records` nearest to each of `steps`.
pub fn maps_at(records: &[Fig3Record], steps: &[u64]) -> Vec<GridMaps> {
    let layout = FourRoomsLayout::paper();
    pick_steps(records, steps)
        .into_iter()
        .map(|r| GridMaps::from_fig3(&layout, r))
        .collect()
}

/// The second image's path: `fig3.png` → `fig3_gap.png`.
pub fn gap_path(out: &Path) -> PathBuf {
    let stem = out
        .file_stem()
        .map_or("fig3".into(), |s| s.to_string_lossy().to_string());
    out.with_file_name(format!("{stem}_gap.png"))
}

/// Writes the sheet to `out` and the gap plot (over the steps both runs cover) beside it;
/// returns both paths.
pub fn run(runs: &[PathBuf], steps: &[u64], out: &Path) -> Result<Vec<PathBuf>> {
    let [a, b] = runs else {
        bail!("--runs takes exactly two run directories (RC first, then RISC)");
    };
    if steps.is_empty() {
        bail!("--steps must name at least one step");
    }
    let (ra, rb) = (read_fig3(a)?, read_fig3(b)?);
    if ra.is_empty() || rb.is_empty() {
        bail!("a run has no Figure 3 records (fig3.jsonl is empty)");
    }
    let (la, lb) = (label_of(a), label_of(b));
    let (ma, mb) = (maps_at(&ra, steps), maps_at(&rb, steps));
    let sheet = Figure3Sheet::paper_rows((&la, &ma), (&lb, &mb), 110.0);
    let walls = FourRoomsLayout::paper().walls().to_vec();
    let offscreen = Offscreen::new()?;
    eprintln!("rendering on {}", offscreen.adapter_name());
    offscreen.render_png(out, sheet.size() + Vec2::splat(16.0), |ui| {
        sheet.ui(ui, &walls)
    })?;
    // The gap plot covers the steps both runs have (a 100k run beside a 50k one is cut).
    let last = |recs: &[Fig3Record]| recs.iter().map(|r| r.step).max().unwrap_or(0);
    let common = last(&ra).min(last(&rb));
    let upto = |recs: &[Fig3Record]| -> Vec<Fig3Record> {
        recs.iter().filter(|r| r.step <= common).cloned().collect()
    };
    let (ga, gb) = (upto(&ra), upto(&rb));
    let series = gap_series(&[(&la, BACKWARD, &ga), (&lb, FORWARD, &gb)], 5);
    let plot = gap_plot();
    let size = egui::vec2(640.0, 320.0);
    let gap = gap_path(out);
    offscreen.render_png(&gap, size + Vec2::splat(16.0), |ui| {
        plot.ui(ui, &series, size)
    })?;
    Ok(vec![out.to_path_buf(), gap])
}
