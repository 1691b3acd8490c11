//! [`RecordedRun`]: a run directory's outputs read back from named bytes — what the
//! playground's viewer opens from files a user picks or drops, from a run served beside the
//! page, or natively from a directory.
//!
//! | file | read as |
//! |---|---|
//! | `config.toml` (required) | the run's [`ExperimentConfig`] |
//! | `eval.csv` | [`EvalRecord`]s |
//! | `phases.csv` or `phases.csv.gz` | [`PhaseRecord`]s |
//! | `fig3.jsonl` | [`Fig3Record`]s (4rooms) |
//! | `snapshots/step-<step>.bin` | policy [`Snapshot`]s, checked against the config |
//! | `snapshots/index.csv` | the snapshot sizes the run wrote, checked against the files |
//! | `summary.json`, `checkpoint.bin`, `run.lock`, `slurm.*` | not needed: skipped |
//!
//! Files are matched by their base name, so a directory's files can arrive flat. Anything
//! else is an error naming the file and what was expected, as is every malformed line
//! (its number and field) and every damaged snapshot.

use super::records::{EvalRecord, Fig3Record, PhaseRecord};
use crate::config::ExperimentConfig;
use crate::env::{Direction, EpisodeEnd};
use crate::error::{Error, Result};
use crate::run::Snapshot;
use std::io::Read;

/// One named file of a run.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RunFile {
    /// Its name or path within the run directory (`eval.csv`, `snapshots/index.csv`).
    pub name: String,
    /// Its contents.
    pub bytes: Vec<u8>,
}

/// A run's outputs, parsed.
#[derive(Clone, Debug)]
pub struct RecordedRun {
    /// What the run is called (its directory name).
    pub name: String,
    /// The effective config it ran.
    pub config: ExperimentConfig,
    /// Its evaluations, in step order.
    pub evals: Vec<EvalRecord>,
    /// Its phase ends, in step order.
    pub phases: Vec<PhaseRecord>,
    /// Its Figure 3 records (4rooms), in step order.
    pub fig3: Vec<Fig3Record>,
    /// Its policy snapshots, in step order.
    pub snapshots: Vec<Snapshot>,
    /// Files given that the viewer does not read.
    pub skipped: Vec<String>,
}

/// Base names of the files a run directory holds that the viewer does not read.
const NOT_READ: [&str; 6] = [
    "summary.json",
    "checkpoint.bin",
    "run.lock",
    "slurm.log",
    "slurm.exit",
    "checkpoint.bin.tmp",
];

/// What a run's files may be called (for the error on any other).
const EXPECTED: &str = "a run directory's config.toml, eval.csv, phases.csv(.gz), fig3.jsonl, \
                        snapshots/index.csv or snapshots/step-<step>.bin";

fn base_name(name: &str) -> &str {
    name.rsplit(['/', '\\']).next().unwrap_or(name)
}

fn text(file: &RunFile) -> Result<&str> {
    std::str::from_utf8(&file.bytes).map_err(|_| Error::RunFile {
        file: file.name.clone(),
        reason: "not UTF-8 text".into(),
    })
}

fn bad_line(file: &str, line: usize, field: &str, message: impl Into<String>) -> Error {
    Error::Data {
        source_name: file.to_string(),
        line,
        field: field.to_string(),
        message: message.into(),
    }
}

/// The data rows of a CSV file whose header must be `header`, as `(line number, fields)`,
/// read by the `csv` crate (blank lines skipped, rows of any width: the fields name what is
/// missing).
fn csv_rows(name: &str, text: &str, header: &str) -> Result<Vec<(usize, csv::StringRecord)>> {
    let bad_csv = |e: csv::Error| {
        let line = e.position().map_or(0, |p| p.line() as usize);
        bad_line(name, line, "row", e.to_string())
    };
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(true)
        .flexible(true)
        .from_reader(text.as_bytes());
    let first = reader.headers().map_err(bad_csv)?;
    let found: Vec<&str> = first.iter().collect();
    if found.join(",") != header.trim_end() {
        return Err(Error::RunFile {
            file: name.to_string(),
            reason: format!(
                "expected the header `{}`, found `{}`",
                header.trim_end(),
                found.join(",")
            ),
        });
    }
    reader
        .records()
        .map(|r| {
            let r = r.map_err(bad_csv)?;
            let line = r.position().map_or(0, |p| p.line() as usize);
            Ok((line, r))
        })
        .collect()
}

fn field<T: std::str::FromStr>(
    name: &str,
    line: usize,
    fields: &csv::StringRecord,
    k: usize,
    label: &str,
) -> Result<T> {
    let v = fields
        .get(k)
        .ok_or_else(|| bad_line(name, line, label, "missing"))?;
    v.parse()
        .map_err(|_| bad_line(name, line, label, format!("cannot read `{v}`")))
}

fn optional<T: std::str::FromStr>(
    name: &str,
    line: usize,
    fields: &csv::StringRecord,
    k: usize,
    label: &str,
) -> Result<Option<T>> {
    match fields.get(k) {
        None | Some("") => Ok(None),
        Some(_) => field(name, line, fields, k, label).map(Some),
    }
}

/// `eval.csv` ([`EvalRecord::HEADER`]).
pub fn parse_evals(name: &str, text: &str) -> Result<Vec<EvalRecord>> {
    csv_rows(name, text, EvalRecord::HEADER)?
        .into_iter()
        .map(|(line, f)| {
            Ok(EvalRecord {
                step: field(name, line, &f, 0, "step")?,
                success: field(name, line, &f, 1, "success")?,
                ret: field(name, line, &f, 2, "return")?,
                success_all_states: optional(name, line, &f, 3, "success_all_states")?,
            })
        })
        .collect()
}

/// `phases.csv` ([`PhaseRecord::HEADER`]).
pub fn parse_phases(name: &str, text: &str) -> Result<Vec<PhaseRecord>> {
    csv_rows(name, text, PhaseRecord::HEADER)?
        .into_iter()
        .map(|(line, f)| {
            let label = |k: usize| f.get(k).unwrap_or("");
            Ok(PhaseRecord {
                step: field(name, line, &f, 0, "step")?,
                direction: Direction::from_label(label(1)).ok_or_else(|| {
                    bad_line(name, line, "direction", "expected forward or backward")
                })?,
                length: field(name, line, &f, 2, "length")?,
                end: EpisodeEnd::from_label(label(3)).ok_or_else(|| {
                    bad_line(
                        name,
                        line,
                        "end",
                        "expected success, switch, phase_limit or env_horizon",
                    )
                })?,
                success_prob: optional(name, line, &f, 4, "success_prob")?,
            })
        })
        .collect()
}

/// `fig3.jsonl`: one [`Fig3Record`] per line.
pub fn parse_fig3(name: &str, text: &str) -> Result<Vec<Fig3Record>> {
    text.lines()
        .enumerate()
        .filter(|(_, l)| !l.is_empty())
        .map(|(i, l)| {
            serde_json::from_str(l).map_err(|e| bad_line(name, i + 1, "record", e.to_string()))
        })
        .collect()
}

/// The bytes of `file`, gunzipped when its name ends in `.gz`.
fn contents(file: &RunFile) -> Result<RunFile> {
    if !file.name.ends_with(".gz") {
        return Ok(file.clone());
    }
    let mut out = Vec::new();
    flate2::read::GzDecoder::new(&file.bytes[..])
        .read_to_end(&mut out)
        .map_err(|e| Error::RunFile {
            file: file.name.clone(),
            reason: format!("not a complete gzip file: {e}"),
        })?;
    Ok(RunFile {
        name: file.name.clone(),
        bytes: out,
    })
}

/// Checks the snapshot files against `index.csv` (`step,file,bytes`): a listed file that
/// was given must have the listed size (a shorter one was cut off in transfer).
fn check_index(index: &RunFile, bins: &[&RunFile]) -> Result<()> {
    let name = &index.name;
    for (line, f) in csv_rows(name, text(index)?, super::SNAPSHOT_INDEX_HEADER)? {
        let file: String = field(name, line, &f, 1, "file")?;
        let bytes: usize = field(name, line, &f, 2, "bytes")?;
        if let Some(bin) = bins.iter().find(|b| base_name(&b.name) == file)
            && bin.bytes.len() != bytes
        {
            return Err(Error::RunFile {
                file: bin.name.clone(),
                reason: format!(
                    "{} bytes, but the run's snapshots/index.csv says it wrote {bytes}: \
                     the file is truncated or from another run",
                    bin.bytes.len()
                ),
            });
        }
    }
    Ok(())
}

/// Decodes the snapshots, each checked against the run's task and method.
fn read_snapshots(config: &ExperimentConfig, bins: &[&RunFile]) -> Result<Vec<Snapshot>> {
    let mut out = Vec::with_capacity(bins.len());
    for bin in bins {
        let snap = Snapshot::from_bytes(&bin.bytes, &bin.name)?;
        let (env, method) = (config.env.as_str(), config.method.as_str());
        if snap.env != env || snap.method != method || snap.seed != config.seed {
            return Err(Error::RunFile {
                file: bin.name.clone(),
                reason: format!(
                    "a snapshot of {} × {} seed {}, but config.toml is {env} × {method} seed {}",
                    snap.env, snap.method, snap.seed, config.seed
                ),
            });
        }
        out.push(snap);
    }
    out.sort_by_key(|s| s.step);
    Ok(out)
}

/// Which role a file plays, by its base name.
enum Role {
    Config,
    Evals,
    Phases,
    Fig3,
    Index,
    Snapshot,
    Skipped,
}

fn role(name: &str) -> Result<Role> {
    let base = base_name(name);
    Ok(match base {
        "config.toml" => Role::Config,
        "eval.csv" => Role::Evals,
        "phases.csv" | "phases.csv.gz" => Role::Phases,
        "fig3.jsonl" => Role::Fig3,
        "index.csv" => Role::Index,
        b if b.starts_with("step-") && b.ends_with(".bin") => Role::Snapshot,
        b if NOT_READ.contains(&b) => Role::Skipped,
        _ => {
            return Err(Error::RunFile {
                file: name.to_string(),
                reason: format!("not a file of a run: expected {EXPECTED}"),
            });
        }
    })
}

impl RecordedRun {
    /// Parses a run's files.
    ///
    /// # Errors
    /// [`Error::RunFile`] for a missing `config.toml`, a file of an unknown name, a file
    /// given twice, a snapshot of another run or one whose size disagrees with the index;
    /// [`Error::Data`] for a malformed line; [`Error::Snapshot`] for a damaged snapshot;
    /// the config's own errors for a config this build cannot run.
    pub fn from_files(name: &str, files: &[RunFile]) -> Result<Self> {
        let mut config = None;
        let (mut evals, mut phases, mut fig3) = (Vec::new(), Vec::new(), Vec::new());
        let (mut index, mut bins, mut skipped) = (None, Vec::new(), Vec::new());
        let mut seen: Vec<&str> = Vec::new();
        for f in files {
            let base = base_name(&f.name);
            if seen.contains(&base) {
                return Err(Error::RunFile {
                    file: f.name.clone(),
                    reason: "given twice: open one run's files at a time".into(),
                });
            }
            seen.push(base);
            match role(&f.name)? {
                Role::Config => config = Some(ExperimentConfig::from_toml(text(f)?, &f.name)?),
                Role::Evals => evals = parse_evals(&f.name, text(f)?)?,
                Role::Phases => phases = parse_phases(&f.name, text(&contents(f)?)?)?,
                Role::Fig3 => fig3 = parse_fig3(&f.name, text(f)?)?,
                Role::Index => index = Some(f),
                Role::Snapshot => bins.push(f),
                Role::Skipped => skipped.push(f.name.clone()),
            }
        }
        let config = config.ok_or_else(|| Error::RunFile {
            file: format!("{name}/config.toml"),
            reason: "missing: a run is opened with its config.toml (and its other files)".into(),
        })?;
        if let Some(index) = index {
            check_index(index, &bins)?;
        }
        let snapshots = read_snapshots(&config, &bins)?;
        Ok(Self {
            name: name.to_string(),
            config,
            evals,
            phases,
            fig3,
            snapshots,
            skipped,
        })
    }

    /// Reads the run in `dir` (its files and `snapshots/`).
    ///
    /// # Errors
    /// [`Error::Io`] for an unreadable file, else as [`RecordedRun::from_files`].
    pub fn from_dir(dir: &std::path::Path) -> Result<Self> {
        let files = Self::read_dir(dir)?;
        let name = dir.file_name().map_or_else(
            || dir.display().to_string(),
            |n| n.to_string_lossy().into_owned(),
        );
        Self::from_files(&name, &files)
    }

    /// The files of the run in `dir` that [`RecordedRun::from_files`] reads (from `dir`
    /// and `dir/snapshots`), named relative to `dir`.
    ///
    /// # Errors
    /// [`Error::Io`] for an unreadable directory.
    pub fn file_names(dir: &std::path::Path) -> Result<Vec<String>> {
        file_names(dir)
    }

    /// Those files, read.
    ///
    /// # Errors
    /// [`Error::Io`] for an unreadable directory or file.
    pub fn read_dir(dir: &std::path::Path) -> Result<Vec<RunFile>> {
        file_names(dir)?
            .into_iter()
            .map(|name| {
                let p = dir.join(&name);
                let bytes = std::fs::read(&p).map_err(|e| Error::io(&p, e))?;
                Ok(RunFile { name, bytes })
            })
            .collect()
    }

    /// The last step the run recorded anything at (its length so far).
    pub fn last_step(&self) -> u64 {
        let eval = self
            .evals
            .last()
            .map_or(0, |e| e.step.min(self.config.train_steps));
        let phase = self.phases.last().map_or(0, |p| p.step);
        let snap = self.snapshots.last().map_or(0, |s| s.step);
        let fig3 = self.fig3.last().map_or(0, |r| r.step);
        eval.max(phase).max(snap).max(fig3)
    }

    /// The snapshot nearest to `step` (the earlier one on a tie).
    pub fn snapshot_near(&self, step: u64) -> Option<&Snapshot> {
        self.snapshots.iter().min_by_key(|s| s.step.abs_diff(step))
    }

    /// The last Figure 3 record at or before `step` (else the first).
    pub fn fig3_at(&self, step: u64) -> Option<&Fig3Record> {
        self.fig3
            .iter()
            .rev()
            .find(|r| r.step <= step)
            .or_else(|| self.fig3.first())
    }

    /// The last evaluation at or before `step`.
    pub fn eval_at(&self, step: u64) -> Option<&EvalRecord> {
        self.evals.iter().rev().find(|e| e.step <= step)
    }
}

/// The names, relative to `dir`, of the files in `dir` and `dir/snapshots` that the viewer
/// reads, in name order (the rest of a run directory left out).
fn file_names(dir: &std::path::Path) -> Result<Vec<String>> {
    let mut names = Vec::new();
    for sub in [None, Some("snapshots")] {
        let d = sub.map_or_else(|| dir.to_path_buf(), |s| dir.join(s));
        if sub.is_some() && !d.is_dir() {
            continue;
        }
        let mut bases: Vec<String> = std::fs::read_dir(&d)
            .map_err(|e| Error::io(&d, e))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.is_file())
            .filter_map(|p| p.file_name().map(|n| n.to_string_lossy().into_owned()))
            .filter(|b| !NOT_READ.contains(&b.as_str()) && role(b).is_ok())
            .collect();
        bases.sort();
        names.extend(
            bases
                .into_iter()
                .map(|b| sub.map_or(b.clone(), |s| format!("{s}/{b}"))),
        );
    }
    Ok(names)
}
