//! Property-based fuzzing of every reader of outside bytes: configs (TOML, `--set`, the
//! original's YAML), sweep plans, run files (`eval.csv`, `phases.csv[.gz]`, `fig3.jsonl`, the snapshot
//! index), policy snapshots and checkpoints. Each case mutates a real, committed input (or
//! writes bytes from nothing) and hands it to the reader, which must return `Ok` or an
//! `Err`, never panic. Checkpoints and snapshots get their checksum recomputed after the
//! mutation, so that the decoder itself is reached, not only the CRC check.
//!
//! `PROPTEST_CASES` sets every test's case count (CI runs the defaults below, 3 800 cases in
//! all); a failure prints the shrunk input that panicked.

use proptest::prelude::*;
use risc::config::rlhive::from_rlhive_yaml;
use risc::config::{ConfigSources, EnvName, ExperimentConfig, PRESETS, SweepPlan};
use risc::metrics::{RecordedRun, RunFile, parse_evals, parse_fig3, parse_phases};
use risc::run::Snapshot;
use std::path::{Path, PathBuf};

/// A committed 4rooms run with every file kind (config, evals, phases.gz, fig3, snapshots).
const GRID_RUN: &str = "assets/results/four-rooms/viewer/four-rooms-risc-tuned-s0";
/// A committed SAC run (door), snapshots included.
const SAC_RUN: &str =
    "assets/results/interactive-search/viewer/door-risc-paper-h64b64lr1e_3mrh2k-s0";

/// `default` cases, or `PROPTEST_CASES` when it is set (a longer hunt: `PROPTEST_CASES=20000`).
fn cases(default: u32) -> u32 {
    std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn run_files(dir: &str) -> Vec<RunFile> {
    RecordedRun::read_dir(&root().join(dir)).expect("a committed run reads back")
}

/// One edit of a byte string: what a damaged download, a hand edit or a truncated copy does.
#[derive(Clone, Debug)]
enum Edit {
    /// Overwrite `len` bytes at `at` (as a fraction of the length) with `with`.
    Overwrite { at: f64, with: Vec<u8> },
    /// Delete `len` bytes at `at`.
    Delete { at: f64, len: usize },
    /// Insert `with` at `at`.
    Insert { at: f64, with: Vec<u8> },
    /// Cut the input at `at`.
    Truncate { at: f64 },
    /// Copy a span of the input to another place (duplicated lines, repeated records).
    Duplicate { from: f64, len: usize, to: f64 },
}

/// Bytes that readers treat specially: separators, signs, digits, quotes, brackets, UTF-8.
fn token() -> impl Strategy<Value = Vec<u8>> {
    prop_oneof![
        proptest::collection::vec(any::<u8>(), 1..8),
        prop::sample::select(vec![
            &b","[..],
            b"\n",
            b"=",
            b"-",
            b"-1",
            b"0",
            b"1e309",
            b"nan",
            b"inf",
            b"18446744073709551616",
            b"\"",
            b"[",
            b"]",
            b"{",
            b"}",
            b"[[",
            b"\xc3\xa9",
            b"\xff",
            b"#",
            b" ",
            b"\"x\"",
            b"true",
            b"[]",
        ])
        .prop_map(<[u8]>::to_vec),
    ]
}

fn edit() -> impl Strategy<Value = Edit> {
    let frac = 0.0..1.0f64;
    prop_oneof![
        (frac.clone(), token()).prop_map(|(at, with)| Edit::Overwrite { at, with }),
        (frac.clone(), 1..64usize).prop_map(|(at, len)| Edit::Delete { at, len }),
        (frac.clone(), token()).prop_map(|(at, with)| Edit::Insert { at, with }),
        frac.clone().prop_map(|at| Edit::Truncate { at }),
        (frac.clone(), 1..200usize, frac).prop_map(|(from, len, to)| Edit::Duplicate {
            from,
            len,
            to
        }),
    ]
}

fn edits() -> impl Strategy<Value = Vec<Edit>> {
    proptest::collection::vec(edit(), 1..6)
}

fn apply(bytes: &[u8], edits: &[Edit]) -> Vec<u8> {
    let mut b = bytes.to_vec();
    let at = |b: &Vec<u8>, f: f64| ((b.len() as f64) * f) as usize;
    for e in edits {
        match e {
            Edit::Overwrite { at: f, with } => {
                let i = at(&b, *f);
                for (k, &c) in with.iter().enumerate() {
                    if let Some(slot) = b.get_mut(i + k) {
                        *slot = c;
                    }
                }
            }
            Edit::Delete { at: f, len } => {
                let i = at(&b, *f);
                let j = (i + len).min(b.len());
                b.drain(i..j);
            }
            Edit::Insert { at: f, with } => {
                let i = at(&b, *f);
                b.splice(i..i, with.iter().copied());
            }
            Edit::Truncate { at: f } => {
                let i = at(&b, *f);
                b.truncate(i);
            }
            Edit::Duplicate { from, len, to } => {
                let i = at(&b, *from);
                let j = (i + len).min(b.len());
                let span: Vec<u8> = b[i..j].to_vec();
                let k = at(&b, *to);
                b.splice(k..k, span);
            }
        }
    }
    b
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

/// The committed inputs the cases damage, read from disk once per process.
struct Fixtures {
    /// The committed runs' complete `config.toml`s.
    configs: Vec<String>,
    /// Every committed sweep plan.
    plans: Vec<String>,
    /// The original's five YAML configs.
    yamls: Vec<String>,
    /// The 4rooms run's files and the SAC run's.
    grid_run: Vec<RunFile>,
    sac_run: Vec<RunFile>,
    /// The 4rooms run's `phases.csv`, gunzipped.
    phases: String,
}

fn fixtures() -> &'static Fixtures {
    static F: std::sync::OnceLock<Fixtures> = std::sync::OnceLock::new();
    F.get_or_init(|| {
        let read = |p: PathBuf| std::fs::read_to_string(&p).expect("committed");
        let mut plans: Vec<String> = std::fs::read_dir(root().join("assets/sweeps"))
            .expect("committed plans")
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|x| x == "toml"))
            .map(read)
            .collect();
        plans.sort();
        assert!(plans.len() >= 5, "the committed sweep plans");
        let gz = std::fs::read(root().join(GRID_RUN).join("phases.csv.gz")).expect("committed");
        let mut phases = String::new();
        std::io::Read::read_to_string(&mut flate2::read::GzDecoder::new(&gz[..]), &mut phases)
            .expect("gzip");
        Fixtures {
            configs: [GRID_RUN, SAC_RUN]
                .iter()
                .map(|d| read(root().join(d).join("config.toml")))
                .collect(),
            plans,
            yamls: ["risc_4r", "risc_tm", "risc_sd", "risc_sp", "risc_minitaur"]
                .iter()
                .map(|n| read(root().join(format!("assets/rlhive/{n}.yaml"))))
                .collect(),
            grid_run: run_files(GRID_RUN),
            sac_run: run_files(SAC_RUN),
            phases,
        }
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(cases(400)))]

    /// A damaged `config.toml` (a run directory's, or `--config`'s) is read or refused.
    #[test]
    fn damaged_complete_configs(which in 0..2usize, e in edits()) {
        let cfg = &fixtures().configs[which];
        let _ = ExperimentConfig::from_toml(&text(&apply(cfg.as_bytes(), &e)), "fuzz.toml");
    }

    /// A damaged `--config` file over any shipped preset resolves or is refused.
    #[test]
    fn damaged_preset_files(which in 0..PRESETS.len(), e in edits()) {
        let p = &PRESETS[which];
        let file = text(&apply(p.toml.as_bytes(), &e));
        let _ = ExperimentConfig::resolve(&ConfigSources {
            env: Some(p.env),
            preset: Some(p.name.to_string()),
            file: Some(("fuzz.toml".into(), file)),
            ..ConfigSources::default()
        });
    }

    /// `--set KEY=VALUE` with any key of the config tree and any value.
    #[test]
    fn arbitrary_sets(
        env in prop::sample::select(EnvName::ALL.to_vec()),
        key in prop::sample::select(vec![
            "train_steps", "test_frequency", "test_episodes", "test_max_steps", "seed",
            "sac.hidden_units", "sac.batch_size", "sac.replay_capacity", "sac.discount_rate",
            "sac.min_replay_history", "sac.n_critics", "sac.trunk_dim", "agent.batch_size",
            "agent.representation_net", "switcher.phase_step_limit",
            "switcher.conservative_factor", "switcher.minimum_steps",
            "switcher.trajectory_proportion", "switcher.zeta_gate", "train_horizon",
            "reward_type", "method", "env", "peg.slot", "minitaur.randomize", "nonsense.key",
        ]),
        value in prop::sample::select(vec![
            "0", "-1", "1e40", "nan", "inf", "[]", "[0]", "[0, 0]", "[1e9, 1e9]", "\"\"",
            "\"per_step\"", "true", "2.5", "18446744073709551615", "[[1]]", "{}", "x",
        ]),
    ) {
        let _ = ExperimentConfig::resolve(&ConfigSources {
            env: Some(env),
            sets: vec![format!("{key}={value}")],
            ..ConfigSources::default()
        });
    }

    /// A damaged sweep plan (any committed one) parses and expands, or is refused.
    #[test]
    fn damaged_sweep_plans(which in any::<prop::sample::Index>(), e in edits()) {
        let plans = &fixtures().plans;
        let plan = &plans[which.index(plans.len())];
        if let Ok(p) = SweepPlan::parse(&text(&apply(plan.as_bytes(), &e)), "fuzz.toml") {
            prop_assert_eq!(p.expand().len() as u64, p.run_count().expect("checked"));
        }
    }

    /// The original's YAML configs, damaged, convert or are refused.
    #[test]
    fn damaged_rlhive_yaml(which in 0..5usize, e in edits()) {
        let y = &fixtures().yamls[which];
        let _ = from_rlhive_yaml(&text(&apply(y.as_bytes(), &e)), "fuzz.yaml");
    }

    /// Damaged run files parse or are refused, one reader at a time.
    #[test]
    fn damaged_run_records(e in edits()) {
        for f in &fixtures().grid_run {
            let damaged = text(&apply(&f.bytes, &e));
            match f.name.as_str() {
                "eval.csv" => { let _ = parse_evals(&f.name, &damaged); }
                "fig3.jsonl" => { let _ = parse_fig3(&f.name, &damaged); }
                _ => {}
            }
        }
        let _ = parse_phases("phases.csv", &text(&apply(fixtures().phases.as_bytes(), &e)));
    }

    /// A run whose files were damaged (any one of them, gzip and snapshots included) opens
    /// or is refused naming the file: what the viewer gets from a drop or a download.
    #[test]
    fn damaged_runs(sac in any::<bool>(), which in any::<prop::sample::Index>(), e in edits()) {
        let f = fixtures();
        let mut files = if sac { f.sac_run.clone() } else { f.grid_run.clone() };
        let i = which.index(files.len());
        files[i].bytes = apply(&files[i].bytes, &e);
        let _ = RecordedRun::from_files("fuzz", &files);
    }

    /// A damaged snapshot whose header and checksum were made to match reaches the decoder.
    #[test]
    fn damaged_snapshots(e in edits()) {
        let snap = fixtures().sac_run.iter().find(|f| f.name.ends_with(".bin")).expect("a snapshot");
        let bytes = reseal(&snap.bytes, SNAPSHOT_HEADER, &e);
        let _ = Snapshot::from_bytes(&bytes, "fuzz.bin");
    }

    /// Bytes from nothing, under every reader.
    #[test]
    fn arbitrary_bytes(bytes in proptest::collection::vec(any::<u8>(), 0..512)) {
        let t = text(&bytes);
        let _ = ExperimentConfig::from_toml(&t, "fuzz.toml");
        let _ = from_rlhive_yaml(&t, "fuzz.yaml");
        let _ = parse_evals("eval.csv", &t);
        let _ = parse_phases("phases.csv", &t);
        let _ = parse_fig3("fig3.jsonl", &t);
        let _ = SweepPlan::parse(&t, "fuzz.toml");
        let _ = Snapshot::from_bytes(&bytes, "fuzz.bin");
        let _ = RecordedRun::from_files("fuzz", &[RunFile { name: "phases.csv.gz".into(), bytes }]);
    }
}

/// The snapshot header: magic (8), format (4), payload length (8), CRC-32 (4).
const SNAPSHOT_HEADER: usize = 24;
/// The checkpoint header: magic (8), format (4), payload length (8), CRC-32 (4).
const CHECKPOINT_HEADER: usize = 24;

/// `bytes` with its payload (after `header` bytes) edited and the length and CRC-32 fields
/// (bytes 12..20 and 20..24 in both formats) rewritten to match.
fn reseal(bytes: &[u8], header: usize, e: &[Edit]) -> Vec<u8> {
    let payload = apply(&bytes[header..], e);
    let mut out = bytes[..header].to_vec();
    out[12..20].copy_from_slice(&(payload.len() as u64).to_le_bytes());
    out[20..24].copy_from_slice(&crc32fast::hash(&payload).to_le_bytes());
    out.extend_from_slice(&payload);
    out
}

/// A small real checkpoint: a 4rooms run stopped after 300 steps (a stop writes one),
/// made once per process.
fn checkpoint_bytes() -> &'static [u8] {
    static BYTES: std::sync::OnceLock<Vec<u8>> = std::sync::OnceLock::new();
    BYTES.get_or_init(|| {
        let dir = std::env::temp_dir().join(format!("risc-fuzz-ckpt-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let cfg = ExperimentConfig::resolve(&ConfigSources {
            env: Some(EnvName::FourRooms),
            preset: Some("interactive".into()),
            train_steps: Some(10_000),
            ..ConfigSources::default()
        })
        .expect("a valid config");
        let mut run = risc::metrics::RunDir::create(cfg, &dir).expect("a run directory");
        let stop = std::sync::atomic::AtomicBool::new(false);
        run.drive(&stop, &mut |r, _| {
            if r.steps_done() >= 300 {
                stop.store(true, std::sync::atomic::Ordering::SeqCst);
            }
        })
        .expect("the run trains");
        let bytes = std::fs::read(dir.join(risc::metrics::CHECKPOINT)).expect("a checkpoint");
        let _ = std::fs::remove_dir_all(&dir);
        bytes
    })
}

fn load(bytes: &[u8], path: &Path) -> risc::Result<()> {
    std::fs::write(path, bytes).expect("a scratch file");
    risc::run::load_checkpoint(path).map(|_| ())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(cases(200)))]

    /// A damaged checkpoint loads or is refused: with its checksum stale (the CRC says so)
    /// and with its header made to match (the decoder and `after_load` must cope).
    #[test]
    fn damaged_checkpoints(e in edits()) {
        let bytes = checkpoint_bytes();
        let path = std::env::temp_dir().join(format!("risc-fuzz-{}.bin", std::process::id()));
        let stale = apply(bytes, &e);
        let _ = load(&stale, &path);
        let sealed = reseal(bytes, CHECKPOINT_HEADER, &e);
        let _ = load(&sealed, &path);
        let _ = std::fs::remove_file(&path);
    }
}
