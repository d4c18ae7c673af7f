//! Records which build this is, as `REACH_BUILD`: the git commit the binary was built from
//! (12 hex digits), `$REACH_BUILD` when a packager sets it, or `unknown` outside a git checkout.
//!
//! Why: a study's shards and its resumed runs must come from one build, and the package version
//! alone (0.1.0 on every commit) does not tell two builds apart (`study.json`'s `reach_build`).
//! Local edits that are not committed are not seen.

use std::path::PathBuf;
use std::process::Command;

fn git(args: &[&str]) -> Option<String> {
    let out = Command::new("git")
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .ok()?;
    let s = String::from_utf8(out.stdout).ok()?;
    (out.status.success() && !s.trim().is_empty()).then(|| s.trim().to_string())
}

fn main() {
    println!("cargo:rerun-if-env-changed=REACH_BUILD");
    let build = match std::env::var("REACH_BUILD") {
        Ok(b) if !b.trim().is_empty() => b.trim().to_string(),
        _ => {
            // Re-run when HEAD moves: HEAD itself (a branch switch), the branch's ref file and
            // packed-refs (a commit). The paths come from git, so a worktree's are right too.
            for p in ["HEAD", "packed-refs"] {
                if let Some(path) = git(&["rev-parse", "--git-path", p]) {
                    watch(&path);
                }
            }
            if let Some(r) = git(&["symbolic-ref", "-q", "HEAD"])
                && let Some(path) = git(&["rev-parse", "--git-path", &r])
            {
                watch(&path);
            }
            git(&["rev-parse", "--short=12", "HEAD"]).unwrap_or_else(|| "unknown".into())
        }
    };
    println!("cargo:rustc-env=REACH_BUILD={build}");
}

fn watch(path: &str) {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(path);
    // A path that does not exist yet (no packed-refs) would make cargo re-run every build.
    if p.exists() {
        println!("cargo:rerun-if-changed={}", p.display());
    }
}
