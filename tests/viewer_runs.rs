//! The viewer's reading of a run (`RecordedRun`) and its deployed policy (`Deployment`):
//! the committed tabletop RISC seed-0 run's snapshot at 150k succeeds and the one at 50k
//! fails, as its `eval.csv` says; damaged or mismatched files are refused with their name.
#![allow(clippy::unwrap_used)]

use risc::error::Error;
use risc::metrics::{RecordedRun, RunFile};
use risc::run::Deployment;
use std::path::Path;

const TABLETOP: &str = "assets/results/tabletop/viewer/tabletop-risc-s0";

fn files_of(dir: &str) -> Vec<RunFile> {
    let mut out = Vec::new();
    for sub in ["", "snapshots/"] {
        let d = Path::new(dir).join(sub);
        let mut names: Vec<String> = std::fs::read_dir(&d)
            .unwrap()
            .filter_map(|e| {
                let e = e.unwrap();
                e.path()
                    .is_file()
                    .then(|| e.file_name().to_string_lossy().into_owned())
            })
            .collect();
        names.sort();
        for n in names {
            out.push(RunFile {
                name: format!("{sub}{n}"),
                bytes: std::fs::read(d.join(&n)).unwrap(),
            });
        }
    }
    out
}

#[test]
fn the_committed_tabletop_run_reads_back_whole() {
    let run = RecordedRun::from_dir(Path::new(TABLETOP)).unwrap();
    assert_eq!(run.name, "tabletop-risc-s0");
    assert_eq!(run.config.env.as_str(), "tabletop");
    assert_eq!(run.evals.len(), 26);
    assert_eq!(run.evals[4].step, 50_000);
    assert_eq!(run.evals[14].success, 1.0);
    assert!(run.phases.len() > 1000, "{}", run.phases.len());
    let steps: Vec<u64> = run.snapshots.iter().map(|s| s.step).collect();
    assert_eq!(steps, [0, 50_000, 100_000, 150_000, 200_000, 250_000]);
    assert_eq!(run.last_step(), 250_000);
    assert_eq!(run.snapshot_near(140_000).unwrap().step, 150_000);
    assert_eq!(
        run.snapshot_near(125_000).unwrap().step,
        100_000,
        "a tie: the earlier"
    );
    assert_eq!(run.eval_at(155_000).unwrap().step, 150_000);
    // The same files given flat (as a browser's file picker gives them) read the same.
    let flat: Vec<RunFile> = files_of(TABLETOP)
        .into_iter()
        .map(|f| RunFile {
            name: f.name.rsplit('/').next().unwrap().to_string(),
            bytes: f.bytes,
        })
        .collect();
    let again = RecordedRun::from_files("flat", &flat).unwrap();
    assert_eq!(again.evals, run.evals);
    assert_eq!(again.phases, run.phases);
    assert_eq!(again.snapshots.len(), 6);
    assert_eq!(again.skipped, ["summary.json"]);
}

#[test]
fn the_deployed_policy_succeeds_at_150k_and_fails_at_50k_as_eval_csv_says() {
    let run = RecordedRun::from_dir(Path::new(TABLETOP)).unwrap();
    for (step, expect) in [(150_000, true), (50_000, false)] {
        let eval = run.eval_at(step).unwrap();
        assert_eq!(eval.success, if expect { 1.0 } else { 0.0 });
        for episode in 0..3 {
            let snap = run.snapshot_near(step).unwrap();
            let mut d = Deployment::new(&run.config, snap, episode).unwrap();
            assert_eq!(d.snapshot_step(), step);
            d.finish();
            assert_eq!(d.t(), 200);
            assert_eq!(
                d.reached_at().is_some(),
                expect,
                "step {step} episode {episode}: reached at {:?}",
                d.reached_at()
            );
            assert!(!d.step(), "nothing after the episode's end");
        }
    }
    // Episode k of a snapshot is the same each time.
    let snap = run.snapshot_near(150_000).unwrap();
    let mut a = Deployment::new(&run.config, snap, 7).unwrap();
    let mut b = Deployment::new(&run.config, snap, 7).unwrap();
    a.finish();
    b.finish();
    assert_eq!((a.reached_at(), a.ret()), (b.reached_at(), b.ret()));
    // The viewer's next episode reuses the loaded networks: the same as a fresh build.
    let mut fresh = Deployment::new(&run.config, snap, 8).unwrap();
    a.restart(8);
    assert_eq!(a.t(), 0);
    a.finish();
    fresh.finish();
    assert_eq!((a.reached_at(), a.ret()), (fresh.reached_at(), fresh.ret()));
}

fn error_of(files: &[RunFile]) -> String {
    match RecordedRun::from_files("bad", files) {
        Ok(_) => panic!("accepted"),
        Err(e) => e.to_string(),
    }
}

fn replaced(files: &[RunFile], name: &str, bytes: Vec<u8>) -> Vec<RunFile> {
    files
        .iter()
        .map(|f| {
            if f.name == name {
                RunFile {
                    name: f.name.clone(),
                    bytes: bytes.clone(),
                }
            } else {
                f.clone()
            }
        })
        .collect()
}

#[test]
fn damaged_or_foreign_files_are_refused_with_their_name() {
    let files = files_of(TABLETOP);
    let snap = "snapshots/step-000050000.bin";
    let bytes = files.iter().find(|f| f.name == snap).unwrap().bytes.clone();

    // Cut off in transfer: the index knows its size.
    let e = error_of(&replaced(&files, snap, bytes[..1000].to_vec()));
    assert!(e.contains(snap) && e.contains("truncated"), "{e}");
    // Without the index, the snapshot's own header says so.
    let no_index: Vec<RunFile> = replaced(&files, snap, bytes[..1000].to_vec())
        .into_iter()
        .filter(|f| !f.name.ends_with("index.csv"))
        .collect();
    let e = error_of(&no_index);
    assert!(e.contains(snap) && e.contains("truncated"), "{e}");
    // Another build's snapshot format.
    let mut other = bytes.clone();
    other[8] = 99;
    let e = error_of(&replaced(&no_index, snap, other));
    assert!(e.contains("snapshot format 99"), "{e}");
    // A malformed line names its line and field.
    let e = error_of(&replaced(
        &files,
        "eval.csv",
        b"step,success,return,success_all_states\n10000,x,0,\n".to_vec(),
    ));
    assert!(e.contains("eval.csv:2") && e.contains("success"), "{e}");
    let e = error_of(&replaced(&files, "eval.csv", b"a,b\n".to_vec()));
    assert!(e.contains("eval.csv") && e.contains("header"), "{e}");
    // Not a run's file; no config.
    let mut odd = files.clone();
    odd.push(RunFile {
        name: "notes.txt".into(),
        bytes: vec![],
    });
    let e = error_of(&odd);
    assert!(e.contains("notes.txt") && e.contains("config.toml"), "{e}");
    let e = error_of(&files[1..]);
    assert!(e.contains("config.toml") && e.contains("missing"), "{e}");
    // A snapshot of another run.
    let seed1 = String::from_utf8(files[0].bytes.clone())
        .unwrap()
        .replace("seed = 0", "seed = 1");
    let e = error_of(&replaced(&files, "config.toml", seed1.into_bytes()));
    assert!(
        e.contains("step-000000000.bin") && e.contains("seed 1"),
        "{e}"
    );
    assert!(matches!(
        RecordedRun::from_files("bad", &replaced(&files, "config.toml", b"env = 3".to_vec())),
        Err(Error::ConfigParse { .. })
    ));
}

/// Every featured pair of the gallery is committed: both runs read back whole, with their
/// snapshots, and they are of one task with one seed.
#[test]
fn every_featured_pair_of_the_gallery_is_committed_and_reads_back() {
    for f in risc::ui::gallery::FEATURED {
        let [a, b] = f
            .runs
            .map(|p| RecordedRun::from_dir(&Path::new("assets/results").join(p)).unwrap());
        for r in [&a, &b] {
            assert!(
                r.snapshots.len() >= 2,
                "{}: {} snapshots",
                f.title,
                r.snapshots.len()
            );
            assert!(!r.evals.is_empty() && r.phases.len() > 100, "{}", f.title);
        }
        assert_eq!(a.config.env, b.config.env, "{}", f.title);
        assert_eq!(a.config.seed, b.config.seed, "{}", f.title);
        assert_ne!(a.config.method, b.config.method, "{}", f.title);
    }
}
