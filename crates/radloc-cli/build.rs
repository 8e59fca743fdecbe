//! Build script: the commit the binary is built from, for `radloc
//! --version`. `RADLOC_COMMIT` in the environment wins (builds from a
//! source archive); otherwise `git rev-parse --short HEAD`, and "unknown"
//! when there is no git or no repository. Never fails.

use std::path::PathBuf;
use std::process::Command;

fn git(args: &[&str]) -> Option<String> {
    let out = Command::new("git").args(args).output().ok()?;
    if !out.status.success() {
        return None;
    }
    let s = String::from_utf8(out.stdout).ok()?.trim().to_string();
    (!s.is_empty()).then_some(s)
}

fn main() {
    println!("cargo:rerun-if-env-changed=RADLOC_COMMIT");
    println!("cargo:rerun-if-changed=build.rs");
    // Git installed (or removed) later: look again.
    println!("cargo:rerun-if-env-changed=PATH");
    let commit = std::env::var("RADLOC_COMMIT")
        .ok()
        .filter(|s| !s.trim().is_empty())
        .or_else(|| {
            // Build again when HEAD moves: HEAD itself, the branch it names
            // and the packed refs (in a worktree, the refs live in the
            // common directory).
            if let Some(dir) = git(&["rev-parse", "--git-dir"]) {
                println!(
                    "cargo:rerun-if-changed={}",
                    PathBuf::from(&dir).join("HEAD").display()
                );
            }
            if let Some(common) = git(&["rev-parse", "--git-common-dir"]) {
                let common = PathBuf::from(common);
                println!(
                    "cargo:rerun-if-changed={}",
                    common.join("packed-refs").display()
                );
                if let Some(r) = git(&["symbolic-ref", "-q", "HEAD"]) {
                    println!("cargo:rerun-if-changed={}", common.join(r).display());
                }
            }
            git(&["rev-parse", "--short", "HEAD"])
        })
        .unwrap_or_else(|| "unknown".into());
    println!("cargo:rustc-env=RADLOC_COMMIT={commit}");
}
