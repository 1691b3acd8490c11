//! Demonstrations in EARL's format (the `demo_data.pkl` files of
//! `earl_benchmark/demonstrations/`): transitions with the observation `state ⊕ goal`,
//! the action, the reward and terminal **as stored** (reward 1 and terminal only on each
//! episode's first success step) and the next observation.
//!
//! The EARL tabletop demos (`assets/demos/`, Apache-2.0, see its README) are embedded;
//! [`Demos::parse_csv`] reads that CSV layout (`obs,action,reward,terminal,next_obs`,
//! numbers separated by spaces).

use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};

/// One demonstration transition.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DemoTransition {
    /// Observation `state ⊕ goal`.
    pub obs: Vec<f32>,
    /// Action in `[−1, 1]^|A|`.
    pub action: Vec<f32>,
    /// Reward as recorded.
    pub reward: f32,
    /// Whether this step reached the goal (ends the episode).
    pub terminal: bool,
    /// Next observation `state' ⊕ goal`.
    pub next_obs: Vec<f32>,
}

/// Demonstration transitions of one direction, in order; an episode ends at each
/// terminal transition.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Demos {
    /// All transitions.
    pub transitions: Vec<DemoTransition>,
}

/// Forward and backward ("reverse") demonstrations of a task.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct DemoSet {
    /// Demonstrations of the task.
    pub forward: Demos,
    /// Demonstrations of undoing it.
    pub backward: Demos,
}

const EARL_FORWARD: &str = include_str!("../../assets/demos/tabletop_forward.csv");
const EARL_REVERSE: &str = include_str!("../../assets/demos/tabletop_reverse.csv");

/// EARL's recorded tabletop demonstrations (12 forward, 12 reverse episodes).
///
/// # Errors
/// Only if the embedded files were damaged ([`Error::Data`]).
pub fn earl_tabletop() -> Result<DemoSet> {
    Ok(DemoSet {
        forward: Demos::parse_csv(EARL_FORWARD, "assets/demos/tabletop_forward.csv")?,
        backward: Demos::parse_csv(EARL_REVERSE, "assets/demos/tabletop_reverse.csv")?,
    })
}

/// Parses whitespace-separated numbers of one CSV field.
///
/// # Errors
/// [`Error::Data`] naming `source_name`, the line, the field and the bad token.
pub fn parse_numbers(text: &str, source_name: &str, line: usize, field: &str) -> Result<Vec<f32>> {
    text.split_whitespace()
        .map(|tok| {
            tok.parse::<f32>().map_err(|e| Error::Data {
                source_name: source_name.to_string(),
                line,
                field: field.to_string(),
                message: format!("`{tok}` is not a number ({e})"),
            })
        })
        .collect()
}

impl Demos {
    /// Parses the EARL CSV layout (a header line, then
    /// `obs,action,reward,terminal,next_obs`).
    ///
    /// # Errors
    /// [`Error::Data`] naming the line and field of the first malformed entry.
    pub fn parse_csv(text: &str, source_name: &str) -> Result<Self> {
        let bad = |line: usize, field: &str, message: String| Error::Data {
            source_name: source_name.to_string(),
            line,
            field: field.to_string(),
            message,
        };
        let mut transitions = Vec::new();
        let mut widths: Option<(usize, usize)> = None;
        for (i, raw) in text.lines().enumerate().skip(1) {
            let line = i + 1;
            if raw.trim().is_empty() {
                continue;
            }
            let fields: Vec<&str> = raw.split(',').collect();
            if fields.len() != 5 {
                return Err(bad(
                    line,
                    "row",
                    format!("expected 5 comma-separated fields, found {}", fields.len()),
                ));
            }
            let obs = parse_numbers(fields[0], source_name, line, "obs")?;
            let action = parse_numbers(fields[1], source_name, line, "action")?;
            let scalar = |k: usize, name: &str| -> Result<f32> {
                let v = parse_numbers(fields[k], source_name, line, name)?;
                match v.as_slice() {
                    [x] => Ok(*x),
                    _ => Err(bad(
                        line,
                        name,
                        format!("expected 1 number, found {}", v.len()),
                    )),
                }
            };
            let reward = scalar(2, "reward")?;
            let terminal = scalar(3, "terminal")? != 0.0;
            let next_obs = parse_numbers(fields[4], source_name, line, "next_obs")?;
            let (o, a) = *widths.get_or_insert((obs.len(), action.len()));
            if obs.len() != o || next_obs.len() != o {
                return Err(bad(
                    line,
                    if obs.len() != o { "obs" } else { "next_obs" },
                    format!("expected {o} numbers like the first row"),
                ));
            }
            if action.len() != a {
                return Err(bad(
                    line,
                    "action",
                    format!("expected {a} numbers like the first row"),
                ));
            }
            transitions.push(DemoTransition {
                obs,
                action,
                reward,
                terminal,
                next_obs,
            });
        }
        Ok(Self { transitions })
    }

    /// The episodes (each ends at a terminal transition; a trailing unfinished run of
    /// transitions is an episode too).
    pub fn episodes(&self) -> Vec<&[DemoTransition]> {
        let mut out = Vec::new();
        let mut start = 0;
        for (i, t) in self.transitions.iter().enumerate() {
            if t.terminal {
                out.push(&self.transitions[start..=i]);
                start = i + 1;
            }
        }
        if start < self.transitions.len() {
            out.push(&self.transitions[start..]);
        }
        out
    }

    /// Appends the transitions of one episode.
    pub fn push_episode(&mut self, episode: Vec<DemoTransition>) {
        self.transitions.extend(episode);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn embedded_earl_demos_have_the_documented_shape() {
        let d = earl_tabletop().expect("embedded demos parse");
        assert_eq!(d.forward.transitions.len(), 1278);
        assert_eq!(d.backward.transitions.len(), 1256);
        assert_eq!(d.forward.episodes().len(), 12);
        assert_eq!(d.backward.episodes().len(), 12);
    }

    #[test]
    fn bad_rows_name_line_and_field() {
        let text = "obs,action,reward,terminal,next_obs\n0 0,1,0,0,0 0\n0 0,x,0,0,0 0\n";
        let e = Demos::parse_csv(text, "demo.csv")
            .expect_err("bad")
            .to_string();
        assert!(e.contains("demo.csv:3") && e.contains("action"), "{e}");
        let text = "h\n0 0,1,0,0,0\n";
        let e = Demos::parse_csv(text, "d.csv")
            .expect_err("bad")
            .to_string();
        assert!(e.contains("next_obs"), "{e}");
    }
}
