//! What every GPU test does without an adapter (`#[path = "common/gpu.rs"] mod gpu;` in each):
//! fail where one is expected, else say what went unchecked and pass.

/// For a test that found no GPU adapter: panics under `RISC_REQUIRE_GPU=1` (the README's
/// test command sets it after installing lavapipe), else prints that `what` was not checked
/// and why, so the caller can return.
pub fn no_adapter(what: &str, why: &dyn std::fmt::Display) {
    assert!(
        std::env::var("RISC_REQUIRE_GPU").as_deref() != Ok("1"),
        "RISC_REQUIRE_GPU=1 but no GPU adapter ({what}): {why}"
    );
    eprintln!("no GPU adapter, {what} not checked: {why}");
}
