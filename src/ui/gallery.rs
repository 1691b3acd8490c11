//! [`Gallery`]: the runs served beside the page for the viewer — `runs/index.json`, which
//! `web/gallery.py` writes into the dist from the committed runs under `assets/results/`
//! (only the files the viewer reads), or natively the same list scanned from that directory;
//! and how the viewer shows them as an exhibition: a few [`FEATURED`] pairs first, then every
//! run grouped by task and by method under the paper's names.

use crate::config::{ExperimentConfig, Method};
use crate::metrics::RecordedRun;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// One served run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GalleryEntry {
    /// Its directory under the gallery root (`tabletop/viewer/tabletop-risc-s0`).
    pub path: String,
    /// Task.
    pub env: String,
    /// Method.
    pub method: String,
    /// Seed.
    pub seed: u64,
    /// Its configured length.
    pub train_steps: u64,
    /// Its files the viewer reads, relative to `path` (`eval.csv`, `snapshots/index.csv`).
    pub files: Vec<String>,
}

impl GalleryEntry {
    /// How many policy snapshots it has.
    pub fn snapshots(&self) -> usize {
        self.files.iter().filter(|f| f.ends_with(".bin")).count()
    }
}

/// The served runs, in path order.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Gallery {
    /// Every run.
    pub runs: Vec<GalleryEntry>,
}

impl Gallery {
    /// Parses `runs/index.json`.
    ///
    /// # Errors
    /// The parser's message, naming the file.
    pub fn from_json(bytes: &[u8]) -> Result<Self, String> {
        serde_json::from_slice(bytes).map_err(|e| format!("runs/index.json: {e}"))
    }

    /// The runs under `root` (every directory with a `config.toml` this build reads);
    /// empty where there is no file system (the browser).
    pub fn scan(root: &Path) -> Self {
        let mut runs = Vec::new();
        let mut stack = vec![root.to_path_buf()];
        while let Some(dir) = stack.pop() {
            let Ok(entries) = std::fs::read_dir(&dir) else {
                continue;
            };
            for p in entries.filter_map(|e| e.ok().map(|e| e.path())) {
                if p.is_dir() {
                    stack.push(p);
                }
            }
            let Ok(config) = ExperimentConfig::from_run_dir(&dir) else {
                continue;
            };
            let Ok(rel) = dir.strip_prefix(root) else {
                continue;
            };
            runs.push(GalleryEntry {
                path: rel.to_string_lossy().replace('\\', "/"),
                env: config.env.as_str().to_string(),
                method: config.method.as_str().to_string(),
                seed: config.seed,
                train_steps: config.train_steps,
                // The files the viewer reads (`web/gallery.py` copies the same).
                files: RecordedRun::file_names(&dir).unwrap_or_default(),
            });
        }
        runs.sort_by(|a, b| a.path.cmp(&b.path));
        Self { runs }
    }
}

/// A pair of committed runs the gallery shows first, side by side, with one line on what
/// to watch.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Featured {
    /// What the pair is.
    pub title: &'static str,
    /// What to watch in it, in plain words.
    pub watch: &'static str,
    /// The two runs' gallery paths, shown left and right.
    pub runs: [&'static str; 2],
}

/// The gallery's featured pairs (shown where both runs are served).
pub const FEATURED: &[Featured] = &[
    Featured {
        title: "Tabletop: RISC beside FBRL (interactive preset, seed 1)",
        watch: "Move the timeline to 200k: RISC's deployed policy carries the mug to its goal \
                in most episodes, FBRL's in none; RISC's phases end in switches, FBRL's at \
                the phase limit.",
        runs: [
            "interactive-search/viewer/tabletop-risc-paper-h64b64lr1e_3-s1",
            "interactive-search/viewer/tabletop-fbrl-paper-h64b64lr1e_3-s1",
        ],
    },
    Featured {
        title: "4rooms: RISC beside the reverse curriculum (tuned preset, seed 0)",
        watch: "Play the maps: RISC's Q-values spread over all four rooms while RC's stay \
                near the goal; at 50k RISC's deployed policy reaches the goal, RC's does not.",
        runs: [
            "four-rooms/viewer/four-rooms-risc-tuned-s0",
            "four-rooms/viewer/four-rooms-rc-tuned-s0",
        ],
    },
    Featured {
        title: "Door2D: RISC beside FBRL (interactive preset, seed 0)",
        watch: "At 50k RISC's policy closes the door and FBRL's does not; by 150k both do: \
                the 2D door is easy for every method.",
        runs: [
            "interactive-search/viewer/door-risc-paper-h64b64lr1e_3mrh2k-s0",
            "interactive-search/viewer/door-fbrl-paper-h64b64lr1e_3mrh2k-s0",
        ],
    },
];

/// A method as the paper names it (`RISC`, `FBRL`, `MEDAL`, `RISC w/o switching`…; the
/// paper's "(ours)" left out), the reverse curriculum as `RC`, anything else as written.
pub fn paper_name(method: &str) -> String {
    match method.parse::<Method>() {
        Ok(Method::Rc) => "RC (reverse curriculum)".into(),
        Ok(m) => crate::report::paper::methods::of(m)
            .map_or(method.into(), |n| n.trim_end_matches(" (ours)").into()),
        Err(_) => method.into(),
    }
}

/// Runs of one method on one task.
pub type MethodGroup<'a> = (String, Vec<&'a GalleryEntry>);

impl Gallery {
    /// The featured pairs whose two runs are both served.
    pub fn featured(&self) -> Vec<&'static Featured> {
        let served = |p: &str| self.runs.iter().any(|r| r.path == p);
        FEATURED
            .iter()
            .filter(|f| f.runs.iter().all(|p| served(p)))
            .collect()
    }

    /// The runs whose path contains `filter`, grouped by task (in task order) and within a
    /// task by method under the paper's name (in the order of `Method::ALL`), each group's
    /// runs in path order.
    pub fn by_task_and_method(&self, filter: &str) -> Vec<(String, Vec<MethodGroup<'_>>)> {
        let mut tasks: Vec<(String, Vec<MethodGroup<'_>>)> = Vec::new();
        let rank = |m: &str| {
            Method::ALL
                .iter()
                .position(|x| x.as_str() == m)
                .unwrap_or(usize::MAX)
        };
        let mut runs: Vec<&GalleryEntry> = self
            .runs
            .iter()
            .filter(|r| r.path.contains(filter))
            .collect();
        runs.sort_by(|a, b| {
            (task_rank(&a.env), rank(&a.method), &a.path).cmp(&(
                task_rank(&b.env),
                rank(&b.method),
                &b.path,
            ))
        });
        for r in runs {
            if tasks.last().is_none_or(|(t, _)| *t != r.env) {
                tasks.push((r.env.clone(), Vec::new()));
            }
            let Some((_, methods)) = tasks.last_mut() else {
                continue;
            };
            let name = paper_name(&r.method);
            match methods.last_mut() {
                Some((m, entries)) if *m == name => entries.push(r),
                _ => methods.push((name, vec![r])),
            }
        }
        tasks
    }
}

/// Where a task comes in the gallery: the paper's tasks first, in `EnvName::ALL` order.
fn task_rank(env: &str) -> usize {
    crate::config::EnvName::ALL
        .iter()
        .position(|e| e.as_str() == env)
        .unwrap_or(usize::MAX)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn entry(path: &str, env: &str, method: &str) -> GalleryEntry {
        GalleryEntry {
            path: path.into(),
            env: env.into(),
            method: method.into(),
            seed: 0,
            train_steps: 1,
            files: vec!["eval.csv".into()],
        }
    }

    #[test]
    fn runs_group_by_task_then_method_under_the_papers_names() {
        let g = Gallery {
            runs: vec![
                entry("t/fbrl-s0", "tabletop", "fbrl"),
                entry("f/rc-s0", "four-rooms", "rc"),
                entry("t/risc-s1", "tabletop", "risc"),
                entry("t/risc-s0", "tabletop", "risc"),
                entry("f/risc-s0", "four-rooms", "risc"),
            ],
        };
        let groups = g.by_task_and_method("");
        type Shape<'a> = Vec<(String, Vec<(String, Vec<&'a str>)>)>;
        let shape: Shape<'_> = groups
            .iter()
            .map(|(t, ms)| {
                let ms = ms
                    .iter()
                    .map(|(m, es)| (m.clone(), es.iter().map(|e| e.path.as_str()).collect()))
                    .collect();
                (t.clone(), ms)
            })
            .collect();
        assert_eq!(
            shape,
            vec![
                (
                    "four-rooms".to_string(),
                    vec![
                        ("RISC".to_string(), vec!["f/risc-s0"]),
                        ("RC (reverse curriculum)".to_string(), vec!["f/rc-s0"]),
                    ]
                ),
                (
                    "tabletop".to_string(),
                    vec![
                        ("RISC".to_string(), vec!["t/risc-s0", "t/risc-s1"]),
                        ("FBRL".to_string(), vec!["t/fbrl-s0"]),
                    ]
                ),
            ]
        );
        assert_eq!(g.by_task_and_method("fbrl").len(), 1);
    }

    #[test]
    fn a_featured_pair_shows_only_when_both_runs_are_served() {
        let f = FEATURED[0];
        let mut g = Gallery {
            runs: vec![entry(f.runs[0], "tabletop", "risc")],
        };
        assert!(g.featured().is_empty());
        g.runs.push(entry(f.runs[1], "tabletop", "fbrl"));
        assert_eq!(g.featured(), vec![&FEATURED[0]]);
    }
}
