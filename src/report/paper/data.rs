//! The paper's raw result data: environments, methods, evaluation windows, curves, and
//! loading them from `risc.csv`, `baselines.csv` and `minigrid_optimal_pd.csv`.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::report::ReportError;

/// The method names used in the paper's CSVs.
pub mod methods {
    /// RISC.
    pub const RISC: &str = "RISC (ours)";
    /// Ablation: no learned switching (`BasicGoalSwitcher`).
    pub const RISC_NO_SWITCHING: &str = "RISC w/o switching";
    /// Ablation: timeouts bootstrapped as terminals.
    pub const RISC_NO_BOOTSTRAP: &str = "RISC w/o timeout aware bootstrapping";
    /// The episodic oracle (SAC with resets).
    pub const EPISODIC: &str = "Episodic";
    /// MEDAL.
    pub const MEDAL: &str = "MEDAL";
    /// VapRL.
    pub const VAPRL: &str = "VapRL";
    /// Forward–backward RL.
    pub const FBRL: &str = "FBRL";
    /// R3L.
    pub const R3L: &str = "R3L";
    /// Naive reset-free SAC.
    pub const NAIVE: &str = "Naive";
    /// The paper's name of our method on the EARL tasks (none for RC, a 4rooms method).
    pub fn of(method: crate::config::Method) -> Option<&'static str> {
        method.row().earl_name
    }

    /// Display order of the per-environment table (`assets/results/paper/paper.md`).
    pub const ORDER: [&str; 9] = [
        RISC,
        RISC_NO_SWITCHING,
        RISC_NO_BOOTSTRAP,
        EPISODIC,
        MEDAL,
        VAPRL,
        FBRL,
        R3L,
        NAIVE,
    ];
    /// The methods of Figure 6, RISC first.
    pub const FIG6: [&str; 4] = [RISC, RISC_NO_SWITCHING, RISC_NO_BOOTSTRAP, FBRL];
}

/// The four EARL environments of the paper's result CSVs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
pub enum PaperEnv {
    /// `Tabletop Manipulation` (success fraction).
    Tabletop,
    /// `Sawyer Door` (success fraction).
    SawyerDoor,
    /// `Sawyer Peg` (success fraction).
    SawyerPeg,
    /// `Minitaur` (1000-step return).
    Minitaur,
}

impl PaperEnv {
    /// Display order (the paper's figures).
    pub const ALL: [PaperEnv; 4] = [
        PaperEnv::Tabletop,
        PaperEnv::SawyerDoor,
        PaperEnv::SawyerPeg,
        PaperEnv::Minitaur,
    ];

    /// The order of rliable's task columns: environment names sorted alphabetically.
    pub(super) const RLIABLE_ORDER: [PaperEnv; 4] = [
        PaperEnv::Minitaur,
        PaperEnv::SawyerDoor,
        PaperEnv::SawyerPeg,
        PaperEnv::Tabletop,
    ];

    /// The name in the CSVs' `environment` column.
    pub fn csv_name(self) -> &'static str {
        match self {
            PaperEnv::Tabletop => "Tabletop Manipulation",
            PaperEnv::SawyerDoor => "Sawyer Door",
            PaperEnv::SawyerPeg => "Sawyer Peg",
            PaperEnv::Minitaur => "Minitaur",
        }
    }

    /// A short column label.
    pub fn label(self) -> &'static str {
        match self {
            PaperEnv::Tabletop => "Tabletop",
            other => other.csv_name(),
        }
    }

    /// The paper's environment that is the same task as ours (only the tasks ported as
    /// such; our 2D analogs of the others have none).
    pub fn of_task(task: crate::config::EnvName) -> Option<Self> {
        use crate::config::EnvName;
        match task {
            EnvName::Tabletop => Some(PaperEnv::Tabletop),
            EnvName::Door => Some(PaperEnv::SawyerDoor),
            EnvName::Peg => Some(PaperEnv::SawyerPeg),
            EnvName::Minitaur => Some(PaperEnv::Minitaur),
            EnvName::FourRooms | EnvName::TabletopPhysics | EnvName::PointMass => None,
        }
    }

    /// Parses a CSV `environment` value.
    pub fn from_csv_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|env| env.csv_name() == name)
    }

    /// Whether scores are success fractions (else returns).
    pub fn is_success_fraction(self) -> bool {
        self != PaperEnv::Minitaur
    }

    pub(super) fn index(self) -> usize {
        self as usize
    }
}

/// Per-environment `train_step` limits (inclusive).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Windows {
    /// Tabletop limit.
    pub tabletop: f64,
    /// Sawyer Door limit.
    pub sawyer_door: f64,
    /// Sawyer Peg limit.
    pub sawyer_peg: f64,
    /// Minitaur limit (also the `train_step` of the synthetic baseline rows).
    pub minitaur: f64,
}

impl Windows {
    /// Figures 4 and 5 and the per-environment table (`create_figures.py:39-45`).
    pub const FIG4: Windows = Windows {
        tabletop: 3_000_000.0,
        sawyer_door: 5_000_000.0,
        sawyer_peg: 7_000_000.0,
        minitaur: 5_000_000.0,
    };
    /// Figure 6 (`create_figure_6`).
    pub const FIG6: Windows = Windows {
        tabletop: 500_000.0,
        sawyer_door: 1_000_000.0,
        sawyer_peg: 7_000_000.0,
        minitaur: 5_000_000.0,
    };

    /// The limit of `env`.
    pub fn limit(&self, env: PaperEnv) -> f64 {
        match env {
            PaperEnv::Tabletop => self.tabletop,
            PaperEnv::SawyerDoor => self.sawyer_door,
            PaperEnv::SawyerPeg => self.sawyer_peg,
            PaperEnv::Minitaur => self.minitaur,
        }
    }
}

/// A baseline whose Minitaur seeds the paper synthesises from a reported mean ± std.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SyntheticBaseline {
    /// The method.
    pub method: &'static str,
    /// The reported mean return.
    pub mean: f64,
    /// The reported standard deviation.
    pub std: f64,
}

impl SyntheticBaseline {
    /// `create_figures.py:86-100`, in the order the script adds them.
    pub const MINITAUR: [SyntheticBaseline; 4] = [
        SyntheticBaseline {
            method: methods::EPISODIC,
            mean: -41.5,
            std: 3.4,
        },
        SyntheticBaseline {
            method: methods::NAIVE,
            mean: -1041.10,
            std: 44.58,
        },
        SyntheticBaseline {
            method: methods::R3L,
            mean: -186.30,
            std: 34.79,
        },
        SyntheticBaseline {
            method: methods::FBRL,
            mean: -986.34,
            std: 67.95,
        },
    ];
}

/// Parameters of the pipeline; [`Default`] gives the paper's.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ReportConfig {
    /// Evaluations averaged per seed (5).
    pub num_to_average: usize,
    /// Stratified-bootstrap resamples for the aggregate CIs (2000).
    pub aggregate_reps: usize,
    /// Percentile-bootstrap resamples for the per-environment CIs (20 000).
    pub table_reps: usize,
    /// Confidence level of every interval (0.95).
    pub confidence: f64,
    /// Candidate draws per synthetic baseline (1000).
    pub synthetic_candidates: u64,
    /// Seeds per synthetic baseline (5).
    pub synthetic_seeds: usize,
    /// Seed of the bootstrap streams (`ChaCha8Rng`).
    pub seed: u64,
    /// Centred rolling window of the 4rooms curve (50).
    pub four_rooms_smoothing: usize,
}

impl Default for ReportConfig {
    fn default() -> Self {
        Self {
            num_to_average: 5,
            aggregate_reps: 2000,
            table_reps: 20_000,
            confidence: 0.95,
            synthetic_candidates: 1000,
            synthetic_seeds: 5,
            seed: 0,
            four_rooms_smoothing: 50,
        }
    }
}

/// One evaluation point of a run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct EvalPoint {
    /// Training step of the evaluation.
    pub train_step: f64,
    /// Success fraction (sparse tasks) or return (Minitaur).
    pub value: f64,
}

/// One (environment, method, seed) learning curve.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Run {
    /// Environment.
    pub env: PaperEnv,
    /// Method (CSV name).
    pub method: String,
    /// Seed.
    pub seed: u32,
    /// CSV `source` of the first row (`risc` or `baseline`).
    pub source: String,
    /// Evaluations, stably sorted by `train_step`.
    pub points: Vec<EvalPoint>,
}

/// The 4rooms optimal-Q percentage-gap curve of one method (Figure 3, bottom).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FourRoomsCurve {
    /// Method (`RISC` or `Reverse Curriculum`).
    pub method: String,
    /// Distinct training steps, increasing.
    pub steps: Vec<f64>,
    /// Mean `forward_agent/optimal_pd` (percent) at each step.
    pub values: Vec<f64>,
}

/// The paper's raw result data.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PaperData {
    /// Every EARL learning curve (`baselines.csv` then `risc.csv`).
    pub runs: Vec<Run>,
    /// The 4rooms curves, in order of first appearance.
    pub four_rooms: Vec<FourRoomsCurve>,
}

/// File names inside a paper-data directory.
impl PaperData {
    /// RISC and its ablations.
    pub const RISC_CSV: &'static str = "risc.csv";
    /// The baselines.
    pub const BASELINES_CSV: &'static str = "baselines.csv";
    /// The 4rooms optimal-Q gap.
    pub const FOUR_ROOMS_CSV: &'static str = "minigrid_optimal_pd.csv";

    /// Loads `baselines.csv`, `risc.csv` and `minigrid_optimal_pd.csv` from `dir`.
    ///
    /// # Errors
    /// Any [`ReportError`] of [`PaperData::load_runs_csv`] or
    /// [`PaperData::load_four_rooms_csv`].
    pub fn load(dir: impl AsRef<Path>) -> Result<Self, ReportError> {
        let dir = dir.as_ref();
        let mut runs = Vec::new();
        let mut index = HashMap::new();
        for name in [Self::BASELINES_CSV, Self::RISC_CSV] {
            Self::append_runs_csv(&dir.join(name), &mut runs, &mut index)?;
        }
        Self::sort_points(&mut runs);
        let four_rooms = Self::load_four_rooms_csv(dir.join(Self::FOUR_ROOMS_CSV))?;
        Ok(Self { runs, four_rooms })
    }

    /// Loads one EARL result CSV (columns `train_step, returns, method, seed, environment,
    /// source` in any order) into runs.
    ///
    /// # Errors
    /// [`ReportError::Io`], [`ReportError::Csv`], [`ReportError::MissingColumn`],
    /// [`ReportError::InvalidField`] (unparsable number, non-finite value, unknown
    /// environment, non-integral seed) or [`ReportError::EmptyFile`].
    pub fn load_runs_csv(path: impl AsRef<Path>) -> Result<Vec<Run>, ReportError> {
        let mut runs = Vec::new();
        Self::append_runs_csv(path.as_ref(), &mut runs, &mut HashMap::new())?;
        Self::sort_points(&mut runs);
        Ok(runs)
    }

    /// The runs of EARL result CSVs given as `(name, bytes)` (the playground's viewer,
    /// which fetches `risc.csv` and `baselines.csv` beside the page), as
    /// [`PaperData::load_runs_csv`] reads files.
    ///
    /// # Errors
    /// As [`PaperData::load_runs_csv`], naming the file.
    pub fn runs_from_csv_bytes(files: Vec<(String, Vec<u8>)>) -> Result<Vec<Run>, ReportError> {
        let (mut runs, mut index) = (Vec::new(), HashMap::new());
        for (name, bytes) in files {
            let path = PathBuf::from(name);
            let csv = CsvFile::from_bytes(&path, bytes)?;
            Self::append_runs(csv, &path, &mut runs, &mut index)?;
        }
        Self::sort_points(&mut runs);
        Ok(runs)
    }

    /// Puts every run's points in train-step order (the CSVs interleave them).
    fn sort_points(runs: &mut [Run]) {
        for run in runs {
            run.points
                .sort_by(|a, b| a.train_step.total_cmp(&b.train_step));
        }
    }

    pub(super) fn append_runs_csv(
        path: &Path,
        runs: &mut Vec<Run>,
        index: &mut HashMap<(PaperEnv, String, u32), usize>,
    ) -> Result<(), ReportError> {
        Self::append_runs(CsvFile::open(path)?, path, runs, index)
    }

    fn append_runs(
        mut csv: CsvFile,
        path: &Path,
        runs: &mut Vec<Run>,
        index: &mut HashMap<(PaperEnv, String, u32), usize>,
    ) -> Result<(), ReportError> {
        let step_col = csv.column("train_step")?;
        let returns_col = csv.column("returns")?;
        let method_col = csv.column("method")?;
        let seed_col = csv.column("seed")?;
        let env_col = csv.column("environment")?;
        let source_col = csv.column("source")?;
        let mut rows = 0usize;
        while let Some((line, record)) = csv.next_record()? {
            rows += 1;
            let field = |col: (usize, &'static str)| -> Result<&str, ReportError> {
                record.get(col.0).ok_or_else(|| ReportError::InvalidField {
                    path: path.to_path_buf(),
                    line,
                    column: col.1,
                    value: String::new(),
                    reason: "missing field",
                })
            };
            let train_step = parse_finite(path, line, step_col.1, field(step_col)?)?;
            let value = parse_finite(path, line, returns_col.1, field(returns_col)?)?;
            let seed = parse_seed(path, line, seed_col.1, field(seed_col)?)?;
            let env_text = field(env_col)?;
            let env =
                PaperEnv::from_csv_name(env_text).ok_or_else(|| ReportError::InvalidField {
                    path: path.to_path_buf(),
                    line,
                    column: env_col.1,
                    value: env_text.to_string(),
                    reason: "unknown environment (expected Tabletop Manipulation, Sawyer Door, \
                         Sawyer Peg or Minitaur)",
                })?;
            let method = field(method_col)?.to_string();
            let key = (env, method, seed);
            let slot = match index.get(&key) {
                Some(&slot) => slot,
                None => {
                    runs.push(Run {
                        env,
                        method: key.1.clone(),
                        seed,
                        source: field(source_col)?.to_string(),
                        points: Vec::new(),
                    });
                    index.insert(key, runs.len() - 1);
                    runs.len() - 1
                }
            };
            runs[slot].points.push(EvalPoint { train_step, value });
        }
        if rows == 0 {
            return Err(ReportError::EmptyFile {
                path: path.to_path_buf(),
            });
        }
        Ok(())
    }

    /// Loads `minigrid_optimal_pd.csv` (columns `train_step, forward_agent/optimal_pd,
    /// method`): one curve per method, duplicate steps averaged (pandas'
    /// `groupby("train_step").mean()`).
    ///
    /// # Errors
    /// As [`PaperData::load_runs_csv`].
    pub fn load_four_rooms_csv(path: impl AsRef<Path>) -> Result<Vec<FourRoomsCurve>, ReportError> {
        let path = path.as_ref();
        let mut csv = CsvFile::open(path)?;
        let step_col = csv.column("train_step")?;
        let value_col = csv.column("forward_agent/optimal_pd")?;
        let method_col = csv.column("method")?;
        let mut order: Vec<String> = Vec::new();
        let mut points: HashMap<String, Vec<(f64, f64)>> = HashMap::new();
        while let Some((line, record)) = csv.next_record()? {
            let field = |col: (usize, &'static str)| -> Result<&str, ReportError> {
                record.get(col.0).ok_or_else(|| ReportError::InvalidField {
                    path: path.to_path_buf(),
                    line,
                    column: col.1,
                    value: String::new(),
                    reason: "missing field",
                })
            };
            let step = parse_finite(path, line, step_col.1, field(step_col)?)?;
            let value = parse_finite(path, line, value_col.1, field(value_col)?)?;
            let method = field(method_col)?.to_string();
            if !points.contains_key(&method) {
                order.push(method.clone());
            }
            points.entry(method).or_default().push((step, value));
        }
        if order.is_empty() {
            return Err(ReportError::EmptyFile {
                path: path.to_path_buf(),
            });
        }
        let curves = order
            .into_iter()
            .map(|method| {
                let mut pts = points.remove(&method).unwrap_or_default();
                pts.sort_by(|a, b| a.0.total_cmp(&b.0));
                let mut steps: Vec<f64> = Vec::new();
                let mut values: Vec<f64> = Vec::new();
                let mut i = 0;
                while i < pts.len() {
                    let step = pts[i].0;
                    let mut j = i;
                    let mut sum = 0.0;
                    while j < pts.len() && pts[j].0 == step {
                        sum += pts[j].1;
                        j += 1;
                    }
                    steps.push(step);
                    values.push(sum / (j - i) as f64);
                    i = j;
                }
                FourRoomsCurve {
                    method,
                    steps,
                    values,
                }
            })
            .collect();
        Ok(curves)
    }
}

/// A CSV file with a header, read record by record.
pub(super) struct CsvFile {
    path: PathBuf,
    headers: csv::StringRecord,
    reader: csv::Reader<Box<dyn std::io::Read>>,
    record: csv::StringRecord,
}

impl CsvFile {
    pub(super) fn open(path: &Path) -> Result<Self, ReportError> {
        let file = std::fs::File::open(path).map_err(|source| ReportError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_reader(path, Box::new(file))
    }

    /// The CSV in `bytes`, named `path` in errors.
    pub(super) fn from_bytes(path: &Path, bytes: Vec<u8>) -> Result<Self, ReportError> {
        Self::from_reader(path, Box::new(std::io::Cursor::new(bytes)))
    }

    fn from_reader(path: &Path, source: Box<dyn std::io::Read>) -> Result<Self, ReportError> {
        let mut reader = csv::ReaderBuilder::new()
            .has_headers(true)
            .from_reader(source);
        let headers = reader
            .headers()
            .map_err(|source| ReportError::Csv {
                path: path.to_path_buf(),
                source,
            })?
            .clone();
        Ok(Self {
            path: path.to_path_buf(),
            headers,
            reader,
            record: csv::StringRecord::new(),
        })
    }

    pub(super) fn column(&self, name: &'static str) -> Result<(usize, &'static str), ReportError> {
        self.headers
            .iter()
            .position(|h| h.trim() == name)
            .map(|i| (i, name))
            .ok_or_else(|| ReportError::MissingColumn {
                path: self.path.clone(),
                column: name,
            })
    }

    /// The next record with its 1-based line number, or `None` at the end.
    pub(super) fn next_record(&mut self) -> Result<Option<(u64, &csv::StringRecord)>, ReportError> {
        let more = self
            .reader
            .read_record(&mut self.record)
            .map_err(|source| ReportError::Csv {
                path: self.path.clone(),
                source,
            })?;
        if !more {
            return Ok(None);
        }
        let line = self.record.position().map_or(0, csv::Position::line);
        Ok(Some((line, &self.record)))
    }
}

pub(super) fn parse_finite(
    path: &Path,
    line: u64,
    column: &'static str,
    text: &str,
) -> Result<f64, ReportError> {
    match text.trim().parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        _ => Err(ReportError::InvalidField {
            path: path.to_path_buf(),
            line,
            column,
            value: text.to_string(),
            reason: "expected a finite number",
        }),
    }
}

pub(super) fn parse_seed(
    path: &Path,
    line: u64,
    column: &'static str,
    text: &str,
) -> Result<u32, ReportError> {
    let trimmed = text.trim();
    if let Ok(seed) = trimmed.parse::<u32>() {
        return Ok(seed);
    }
    match trimmed.parse::<f64>() {
        Ok(v) if v.fract() == 0.0 && (0.0..=f64::from(u32::MAX)).contains(&v) => Ok(v as u32),
        _ => Err(ReportError::InvalidField {
            path: path.to_path_buf(),
            line,
            column,
            value: text.to_string(),
            reason: "expected a non-negative integer seed",
        }),
    }
}
