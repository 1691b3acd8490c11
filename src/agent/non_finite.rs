//! [`NonFinite`]: a gradient step whose loss (or SAC's α) came out NaN or infinite.

/// A gradient step gave a NaN or infinite value: the named loss (or α). The parameters it
/// updated are then non-finite too, so the run cannot go on learning.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct NonFinite(pub &'static str);

impl NonFinite {
    /// `Ok(learned)` when every named value of a step is finite, else the first that is not.
    ///
    /// # Errors
    /// The first value, in the given order, that is NaN or infinite.
    pub fn check(learned: bool, values: &[(&'static str, f32)]) -> Result<bool, NonFinite> {
        match values.iter().find(|(_, v)| !v.is_finite()) {
            Some(&(name, _)) => Err(NonFinite(name)),
            None => Ok(learned),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_first_non_finite_value_is_named() {
        assert_eq!(NonFinite::check(true, &[("a", 1.0), ("b", -2.0)]), Ok(true));
        assert_eq!(NonFinite::check(false, &[]), Ok(false));
        let bad = [("a", 1.0), ("b", f32::INFINITY), ("c", f32::NAN)];
        assert_eq!(NonFinite::check(true, &bad), Err(NonFinite("b")));
        assert_eq!(NonFinite::check(true, &bad[2..]), Err(NonFinite("c")));
    }
}
