//! [`TensorBoardLog`]: what a run writes to its `tb/` event file, record by record as
//! [`super::super::RunFiles`] writes the CSVs, plus a periodic summary of the run's state.

use super::event_file::EventFile;
use super::map_image::MapImage;
use super::proto::{Datum, Image, Value};
use crate::env::{EpisodeEnd, Truncation};
use crate::error::{Error, Result};
use crate::metrics::{EvalRecord, Fig3Record, PhaseRecord};
use crate::run::Run;
use serde::{Deserialize, Serialize};
use std::path::Path;
use web_time::Instant;

/// Where a run's event file stands at a checkpoint: its length, and the phases counted
/// towards the next periodic `train/switch_rate`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct TensorBoardCursor {
    /// Bytes of the event file.
    pub bytes: u64,
    /// Phases ended since the last periodic summary.
    pub window_phases: u64,
    /// Of those, the ones a switch ended.
    pub window_switches: u64,
}

/// The phase ends, in the order of their `phases/<direction>/end_<label>` indicators.
const ENDS: [EpisodeEnd; 4] = [
    EpisodeEnd::Terminated,
    EpisodeEnd::Truncated(Truncation::Switch),
    EpisodeEnd::Truncated(Truncation::PhaseLimit),
    EpisodeEnd::Truncated(Truncation::EnvHorizon),
];

fn scalar(tag: String, v: f32) -> Value {
    Value {
        tag,
        value: Some(Datum::SimpleValue(v)),
    }
}

/// The numeric fields of a diagnostics struct as `prefix/<field>` scalars (absent fields
/// skipped).
fn fields_of(prefix: &str, value: Option<impl Serialize>) -> Vec<Value> {
    let Some(serde_json::Value::Object(map)) = value.and_then(|v| serde_json::to_value(v).ok())
    else {
        return Vec::new();
    };
    map.into_iter()
        .filter_map(|(k, v)| Some(scalar(format!("{prefix}/{k}"), v.as_f64()? as f32)))
        .collect()
}

/// A run's TensorBoard event file, with the state its periodic summary needs.
#[derive(Debug)]
pub struct TensorBoardLog {
    file: EventFile,
    window_phases: u64,
    window_switches: u64,
    /// The cells of the Figure 3 maps (4rooms).
    cells: Option<Vec<(u8, u8)>>,
    seconds: f64,
}

impl TensorBoardLog {
    /// A new log in `dir` (`tb/` of the run directory); `cells` places the Figure 3 maps.
    ///
    /// # Errors
    /// I/O errors with the path.
    pub fn create(dir: &Path, cells: Option<Vec<(u8, u8)>>) -> Result<Self> {
        Ok(Self::with(
            EventFile::create(dir)?,
            TensorBoardCursor::default(),
            cells,
        ))
    }

    /// The log in `dir` of a run being resumed, cut back to the checkpoint's `cursor`.
    ///
    /// # Errors
    /// What [`EventFile::resume`] fails with.
    pub fn resume(
        dir: &Path,
        cursor: TensorBoardCursor,
        cells: Option<Vec<(u8, u8)>>,
    ) -> Result<Self> {
        Ok(Self::with(
            EventFile::resume(dir, cursor.bytes)?,
            cursor,
            cells,
        ))
    }

    fn with(file: EventFile, cursor: TensorBoardCursor, cells: Option<Vec<(u8, u8)>>) -> Self {
        Self {
            file,
            window_phases: cursor.window_phases,
            window_switches: cursor.window_switches,
            cells,
            seconds: 0.0,
        }
    }

    /// What a checkpoint stores.
    pub fn cursor(&self) -> TensorBoardCursor {
        TensorBoardCursor {
            bytes: self.file.len(),
            window_phases: self.window_phases,
            window_switches: self.window_switches,
        }
    }

    /// Wall seconds this process spent writing the log (its cost).
    pub fn seconds(&self) -> f64 {
        self.seconds
    }

    fn timed(&mut self, f: impl FnOnce(&mut Self) -> Result<()>) -> Result<()> {
        let t0 = Instant::now();
        let out = f(self);
        self.seconds += t0.elapsed().as_secs_f64();
        out
    }

    /// A phase end: `phases/<direction>/length`, `…/success_prob` (when the switcher
    /// computed one) and the 0/1 indicators `…/end_<label>` of the four ends (smoothed in
    /// TensorBoard, a rate).
    ///
    /// # Errors
    /// I/O errors with the path.
    pub fn phase(&mut self, r: &PhaseRecord) -> Result<()> {
        self.timed(|log| {
            let d = r.direction.as_str();
            let mut values = vec![scalar(format!("phases/{d}/length"), r.length as f32)];
            if let Some(p) = r.success_prob {
                values.push(scalar(format!("phases/{d}/success_prob"), p));
            }
            for end in ENDS {
                let hit = f32::from(u8::from(end == r.end));
                values.push(scalar(format!("phases/{d}/end_{}", end.as_str()), hit));
            }
            log.window_phases += 1;
            log.window_switches += u64::from(r.end == ENDS[1]);
            log.file.summary(r.step, values)
        })
    }

    /// An evaluation: `eval/success`, `eval/return`, and `eval/success_all_states` when
    /// the run evaluates from every state.
    ///
    /// # Errors
    /// I/O errors with the path.
    pub fn eval(&mut self, r: &EvalRecord) -> Result<()> {
        self.timed(|log| {
            let mut values = vec![
                scalar("eval/success".into(), r.success as f32),
                scalar("eval/return".into(), r.ret as f32),
            ];
            if let Some(all) = r.success_all_states {
                values.push(scalar("eval/success_all_states".into(), all as f32));
            }
            log.file.summary(r.step, values)
        })
    }

    /// The Figure 3 maps as images `fig3/<map>` (Q and success on `[0, 1]`, visitation on
    /// its own range) and `fig3/optimal_q_gap_pct`.
    ///
    /// # Errors
    /// I/O errors with the path.
    pub fn fig3(&mut self, r: &Fig3Record) -> Result<()> {
        self.timed(|log| {
            let Some(cells) = r.cells.as_ref().or(log.cells.as_ref()) else {
                return Ok(());
            };
            let local: Vec<f32> = r.visitation_local.iter().map(|&v| v as f32).collect();
            let global: Vec<f32> = r.visitation_global.iter().map(|&v| v as f32).collect();
            let unit = Some((0.0, 1.0));
            let maps = [
                ("q_forward", &r.q_forward, unit),
                ("success_forward", &r.success_forward, unit),
                ("q_backward", &r.q_backward, unit),
                ("visitation_local", &local, None),
                ("visitation_global", &global, None),
            ];
            let mut values = Vec::new();
            for (name, map, range) in maps.into_iter().filter(|m| !m.1.is_empty()) {
                let img = MapImage::render(cells, map, range)
                    .map_err(|e| Error::io(log.file.path(), std::io::Error::other(e)))?;
                values.push(image(format!("fig3/{name}"), img));
            }
            if let Some(gap) = r.optimal_q_gap_pct {
                values.push(scalar("fig3/optimal_q_gap_pct".into(), gap as f32));
            }
            log.file.summary(r.step, values)
        })
    }

    /// The periodic summary at `step`: `train/switch_rate` (switches per phase end since
    /// the last one), the running counts `train/{phases,switches,resets,interventions,
    /// updates}`, each agent's last gradient step `agent/<agent>/<name>` (losses, α,
    /// entropy), and the baselines' and the walker's diagnostics
    /// (`baseline/<field>`, `walker/<field>`).
    ///
    /// # Errors
    /// I/O errors with the path.
    pub fn periodic(&mut self, step: u64, run: &Run) -> Result<()> {
        self.timed(|log| {
            let mut values = Vec::new();
            if log.window_phases > 0 {
                let rate = log.window_switches as f64 / log.window_phases as f64;
                values.push(scalar("train/switch_rate".into(), rate as f32));
            }
            (log.window_phases, log.window_switches) = (0, 0);
            let c = run.counters();
            let counts = [
                ("phases", c.phases),
                ("switches", c.switches),
                ("resets", c.resets),
                ("interventions", run.num_interventions()),
                ("updates", c.updates),
            ];
            values.extend(counts.map(|(k, v)| scalar(format!("train/{k}"), v as f32)));
            let agents = run.agent_scalars().into_iter();
            values.extend(agents.map(|(k, v)| scalar(format!("agent/{k}"), v)));
            values.extend(fields_of("baseline", run.baseline()));
            values.extend(fields_of("walker", run.walker()));
            log.file.summary(step, values)
        })
    }

    /// Flushes the file to disk.
    ///
    /// # Errors
    /// I/O errors with the path.
    pub fn sync(&mut self) -> Result<()> {
        self.file.sync()
    }
}

fn image(tag: String, img: MapImage) -> Value {
    Value {
        tag,
        value: Some(Datum::Image(Image {
            height: img.height as i32,
            width: img.width as i32,
            colorspace: 3,
            encoded_image_string: img.png,
        })),
    }
}
