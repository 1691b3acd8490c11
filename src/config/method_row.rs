//! The method table: one row per method with everything that names, draws or configures
//! it. `Method::ALL`, `Method::as_str`, `Method::colour`, `Method::overlay`, the paper's
//! names in the reports and the viewer, and which config tables exist all read it; what a
//! method *is* (its parts) is [`super::MethodParts::of`].

use super::Method;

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
}

/// Every method, in `Method`'s declaration order (a const check below holds them in step).
pub const METHODS: [MethodRow; 10] = [
    row(
        Method::Risc,
        "risc",
        [31, 119, 180],
        Some("RISC (ours)"),
        Some("RISC"),
        None,
    ),
    row(
        Method::Fbrl,
        "fbrl",
        [44, 160, 44],
        Some("FBRL"),
        None,
        None,
    ),
    row(
        Method::Naive,
        "naive",
        [148, 103, 189],
        Some("Naive"),
        None,
        None,
    ),
    row(
        Method::Rc,
        "rc",
        [214, 39, 40],
        None,
        Some("Reverse Curriculum"),
        None,
    ),
    row(
        Method::Episodic,
        "episodic",
        [127, 127, 127],
        Some("Episodic"),
        None,
        None,
    ),
    row(
        Method::RiscNoSwitching,
        "risc_no_switching",
        [23, 190, 207],
        Some("RISC w/o switching"),
        None,
        None,
    ),
    row(
        Method::RiscNoBootstrap,
        "risc_no_bootstrap",
        [188, 189, 34],
        Some("RISC w/o timeout aware bootstrapping"),
        None,
        None,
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
    ),
];

const fn row(
    method: Method,
    name: &'static str,
    colour: [u8; 3],
    earl_name: Option<&'static str>,
    gap_name: Option<&'static str>,
    overlay: Option<(&'static str, &'static str)>,
) -> MethodRow {
    MethodRow {
        method,
        name,
        colour,
        earl_name,
        gap_name,
        overlay,
    }
}

/// Every method, from the table.
pub const ALL: [Method; METHODS.len()] = {
    let mut all = [Method::Risc; METHODS.len()];
    let mut i = 0;
    while i < METHODS.len() {
        // Row `i` is the method with discriminant `i`: `Method::row` indexes by it.
        assert!(
            METHODS[i].method as usize == i,
            "METHODS is out of Method's order"
        );
        all[i] = METHODS[i].method;
        i += 1;
    }
    all
};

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
