//! Embeds the commit this binary is built from as `RISC_COMMIT`, so that a checkpoint can
//! name the build that wrote it (the crate version alone is the same for every commit).

use std::process::Command;

fn git(args: &[&str]) -> Option<String> {
    // No optional locks: `git status` would otherwise write refreshed stat data into
    // .git/index, which this script watches, so the next cargo command after a fresh
    // clone's first build ran this script and rebuilt the crate (30 s in release).
    let out = Command::new("git")
        .env("GIT_OPTIONAL_LOCKS", "0")
        .args(args)
        .output()
        .ok()?;
    out.status
        .success()
        .then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
}

fn main() {
    // A new commit moves HEAD's branch ref and rewrites the index; an edit to the sources
    // makes the tree dirty (without these, a build after an edit kept the last commit's
    // clean name).
    for path in [
        "src",
        "shaders",
        "Cargo.toml",
        "Cargo.lock",
        "assets/configs",
        "assets/demos",
    ] {
        println!("cargo:rerun-if-changed={path}");
    }
    println!("cargo:rerun-if-changed=.git/HEAD");
    println!("cargo:rerun-if-changed=.git/index");
    if let Some(reference) = git(&["symbolic-ref", "-q", "HEAD"]) {
        println!("cargo:rerun-if-changed=.git/{reference}");
    }
    let commit = match git(&["rev-parse", "--short=12", "HEAD"]) {
        Some(c) if !c.is_empty() => {
            let dirty = git(&["status", "--porcelain", "--untracked-files=no"])
                .is_some_and(|s| !s.is_empty());
            if dirty { format!("{c}-dirty") } else { c }
        }
        _ => "unknown commit".to_string(),
    };
    println!("cargo:rustc-env=RISC_COMMIT={commit}");
}
