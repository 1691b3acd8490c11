//! The method table: one row per method with everything that names, draws, configures or
//! builds it. `Method::ALL`, `Method::as_str`, `Method::colour`, `Method::overlay`,
//! `MethodParts::of`, the paper's names in the reports and the viewer, and which config
//! tables exist all read it.
//!
//! The built-in methods are [`METHODS`]; [`Method::register`] adds a method made of
//! existing parts at run time (a library user's variant), which then runs, reports and
//! draws like a built-in one within that process.

use super::method::{Directions, GoalChoice, Parts, Relabel, Resets, Sharing, SwitchRule};
use super::{Bootstrap, Method, MethodParts};
use crate::error::{Error, Result};
use std::sync::RwLock;

use Directions::{ForwardBackward, ForwardOnly};

/// One method's row in [`METHODS`].
#[derive(Clone, Copy, Debug)]
pub struct MethodRow {
    /// The method.
    pub method: Method,
    /// Its CLI and config name (`--method`, `method = "…"`).
    pub name: &'static str,
    /// Its colour (sRGB) in every figure and the playground's curves.
    pub colour: [u8; 3],
    /// The paper's name of it in its EARL results (`risc.csv`, `baselines.csv`; see
    /// `report::paper::methods`), if the paper runs it there.
    pub earl_name: Option<&'static str>,
    /// The paper's name of its 4rooms optimal-Q-gap curve (`minigrid_optimal_pd.csv`), if
    /// the paper draws one.
    pub gap_name: Option<&'static str>,
    /// The settings it brings over any task's preset (`assets/configs/<name>.toml`, its
    /// file name and text). A method with an overlay has a config table of its own,
    /// `[<name>]`, which every other method refuses.
    pub overlay: Option<(&'static str, &'static str)>,
    /// What it is made of.
    pub parts: Parts,
}

/// Every built-in method, in `Method`'s declaration order.
pub const METHODS: [MethodRow; 10] = [
    row(
        Method::Risc,
        "risc",
        [31, 119, 180],
        Some("RISC (ours)"),
        Some("RISC"),
        None,
        |_| MethodParts::reset_free(ForwardBackward, SwitchRule::Risc, None),
    ),
    row(
        Method::Fbrl,
        "fbrl",
        [44, 160, 44],
        Some("FBRL"),
        None,
        None,
        |c| {
            MethodParts::reset_free(
                ForwardBackward,
                SwitchRule::Never,
                c.then_some(Bootstrap::Terminal),
            )
        },
    ),
    row(
        Method::Naive,
        "naive",
        [148, 103, 189],
        Some("Naive"),
        None,
        None,
        |_| MethodParts::reset_free(ForwardOnly, SwitchRule::Never, None),
    ),
    row(
        Method::Rc,
        "rc",
        [214, 39, 40],
        None,
        Some("Reverse Curriculum"),
        None,
        |_| MethodParts::reset_free(ForwardBackward, SwitchRule::ReverseCurriculum, None),
    ),
    row(
        Method::Episodic,
        "episodic",
        [127, 127, 127],
        Some("Episodic"),
        None,
        None,
        episodic,
    ),
    row(
        Method::RiscNoSwitching,
        "risc_no_switching",
        [23, 190, 207],
        Some("RISC w/o switching"),
        None,
        None,
        |_| MethodParts::reset_free(ForwardBackward, SwitchRule::Never, None),
    ),
    row(
        Method::RiscNoBootstrap,
        "risc_no_bootstrap",
        [188, 189, 34],
        Some("RISC w/o timeout aware bootstrapping"),
        None,
        None,
        |_| MethodParts::reset_free(ForwardBackward, SwitchRule::Risc, Some(Bootstrap::Terminal)),
    ),
    row(
        Method::Medal,
        "medal",
        [255, 127, 14],
        Some("MEDAL"),
        None,
        Some((
            "assets/configs/medal.toml",
            include_str!("../../assets/configs/medal.toml"),
        )),
        medal,
    ),
    row(
        Method::Vaprl,
        "vaprl",
        [140, 86, 75],
        Some("VapRL"),
        None,
        Some((
            "assets/configs/vaprl.toml",
            include_str!("../../assets/configs/vaprl.toml"),
        )),
        vaprl,
    ),
    row(
        Method::R3l,
        "r3l",
        [227, 119, 194],
        Some("R3L"),
        None,
        Some((
            "assets/configs/r3l.toml",
            include_str!("../../assets/configs/r3l.toml"),
        )),
        r3l,
    ),
];

const fn row(
    method: Method,
    name: &'static str,
    colour: [u8; 3],
    earl_name: Option<&'static str>,
    gap_name: Option<&'static str>,
    overlay: Option<(&'static str, &'static str)>,
    parts: fn(bool) -> MethodParts,
) -> MethodRow {
    MethodRow {
        method,
        name,
        colour,
        earl_name,
        gap_name,
        overlay,
        parts: Parts::Of(parts),
    }
}

/// The episodic oracle: forward only, the env reset after every phase.
fn episodic(_: bool) -> MethodParts {
    MethodParts {
        resets: Resets::EveryPhase,
        ..MethodParts::reset_free(ForwardOnly, SwitchRule::Never, None)
    }
}

/// MEDAL: the discriminator's backward reward, two agents; `medal.py` marks a switch `LAST`,
/// so `not_done = 0` in the target on the SAC tasks.
fn medal(continuous: bool) -> MethodParts {
    MethodParts {
        backward_reward: super::method::BackwardReward::Discriminator,
        sharing: Sharing::Separate,
        ..MethodParts::reset_free(
            ForwardBackward,
            SwitchRule::Never,
            continuous.then_some(Bootstrap::Terminal),
        )
    }
}

/// VaPRL: the curriculum's subgoals, hindsight relabelling, one shared agent.
fn vaprl(_: bool) -> MethodParts {
    MethodParts {
        goals: GoalChoice::Curriculum,
        relabel: Relabel::Hindsight,
        sharing: Sharing::Shared,
        ..MethodParts::reset_free(ForwardBackward, SwitchRule::Never, None)
    }
}

/// R3L: the novelty backward reward, two agents.
fn r3l(_: bool) -> MethodParts {
    MethodParts {
        backward_reward: super::method::BackwardReward::Novelty,
        sharing: Sharing::Separate,
        ..MethodParts::reset_free(ForwardBackward, SwitchRule::Never, None)
    }
}

/// Every built-in method, from the table.
pub const ALL: [Method; METHODS.len()] = {
    let mut all = [Method::Risc; METHODS.len()];
    let mut i = 0;
    while i < METHODS.len() {
        all[i] = METHODS[i].method;
        i += 1;
    }
    all
};

/// The rows added with [`Method::register`], `Method::Registered(i)` being row `i`.
static REGISTERED: RwLock<Vec<&'static MethodRow>> = RwLock::new(Vec::new());

/// A method made of existing parts, for [`Method::register`]: the columns of a
/// [`MethodRow`] (a registered method has no config table of its own).
#[derive(Clone, Debug)]
pub struct NewMethod {
    /// Its name in configs, `--method`, run directories and reports (lower case, digits and
    /// `_`).
    pub name: String,
    /// Its colour in figures.
    pub colour: [u8; 3],
    /// What it is made of: `Parts::Of(|continuous| …)`, or another method's parts with
    /// some replaced (`Parts::Based`).
    pub parts: Parts,
}

/// The row of a method (built-in or registered).
pub(super) fn row_of(method: Method) -> &'static MethodRow {
    if let Method::Registered(i) = method {
        let rows = REGISTERED
            .read()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        if let Some(row) = rows.get(usize::from(i)) {
            return row;
        }
    }
    METHODS
        .iter()
        .find(|r| r.method == method)
        .unwrap_or(&METHODS[0])
}

/// The registered methods, in the order of registration.
pub(super) fn registered() -> Vec<Method> {
    let rows = REGISTERED
        .read()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    rows.iter().map(|r| r.method).collect()
}

/// Adds `new` to the method table (see [`Method::register`]).
pub(super) fn register(new: NewMethod) -> Result<Method> {
    let valid = !new.name.is_empty()
        && new
            .name
            .chars()
            .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_');
    if !valid {
        return Err(Error::config(
            "method",
            &new.name,
            "a name of lower-case letters, digits and `_`",
        ));
    }
    let mut rows = REGISTERED
        .write()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    let taken = METHODS
        .iter()
        .chain(rows.iter().copied())
        .any(|r| r.name == new.name);
    if taken {
        return Err(Error::config(
            "method",
            &new.name,
            "a name no other method has",
        ));
    }
    let index = u16::try_from(rows.len())
        .map_err(|_| Error::config("method", &new.name, "fewer than 65 536 methods"))?;
    let method = Method::Registered(index);
    let name: &'static str = Box::leak(new.name.into_boxed_str());
    rows.push(Box::leak(Box::new(MethodRow {
        method,
        name,
        colour: new.colour,
        earl_name: None,
        gap_name: None,
        overlay: None,
        parts: new.parts,
    })));
    Ok(method)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::paper::methods;

    /// The table agrees with what else names a method: serde's spelling, the paper's CSV
    /// vocabulary, the overlay files' names; names and colours are distinct.
    #[test]
    fn the_method_table_is_consistent() {
        for (i, r) in METHODS.iter().enumerate() {
            assert_eq!(r.method.row().name, r.name);
            assert_eq!(
                serde_json::to_string(&r.method).expect("serialises"),
                format!("\"{}\"", r.name)
            );
            if let Some(name) = r.earl_name {
                assert!(
                    methods::ORDER.contains(&name),
                    "{name} is not a paper method"
                );
            }
            if let Some((file, text)) = r.overlay {
                assert_eq!(file, format!("assets/configs/{}.toml", r.name));
                assert!(
                    text.contains(&format!("[{}]", r.name)),
                    "{file} sets [{}]",
                    r.name
                );
            }
            for other in &METHODS[i + 1..] {
                assert_ne!(r.name, other.name);
                assert_ne!(r.colour, other.colour, "{} and {}", r.name, other.name);
            }
        }
        assert_eq!(ALL.len(), METHODS.len());
    }
}
