//! Captures the source revision this binary is built from, so that results name the code that
//! computed them (`pantosweep.git_revision` in every result file's metadata): `git rev-parse
//! HEAD`, with `+dirty` when tracked files differ from it, or `PANTOSWEEP_GIT_REVISION` when set
//! at build time (a build from a source archive), or `unknown`.

use std::process::Command;

fn git(args: &[&str]) -> Option<String> {
    let out = Command::new("git").args(args).output().ok()?;
    if !out.status.success() {
        return None;
    }
    String::from_utf8(out.stdout)
        .ok()
        .map(|s| s.trim().to_string())
}

fn main() {
    println!("cargo:rerun-if-env-changed=PANTOSWEEP_GIT_REVISION");
    // The revision and the dirty flag change with HEAD, the index and the tracked sources.
    // (sweeps/collector.toml is compiled in as the default collector.)
    for path in [
        "src",
        "shaders",
        "sweeps/collector.toml",
        "Cargo.toml",
        "Cargo.lock",
        "build.rs",
    ] {
        println!("cargo:rerun-if-changed={path}");
    }
    if let Some(dir) = git(&["rev-parse", "--git-dir"]) {
        for file in ["HEAD", "index"] {
            println!("cargo:rerun-if-changed={dir}/{file}");
        }
    }
    // Branch heads live in the common folder (shared by worktrees).
    if let Some(dir) = git(&["rev-parse", "--git-common-dir"]) {
        for file in ["refs", "packed-refs"] {
            println!("cargo:rerun-if-changed={dir}/{file}");
        }
    }
    let revision = match std::env::var("PANTOSWEEP_GIT_REVISION") {
        Ok(r) if !r.trim().is_empty() => r.trim().to_string(),
        _ => match git(&["rev-parse", "HEAD"]) {
            Some(rev) if !rev.is_empty() => {
                // --no-optional-locks: do not refresh (rewrite) the index this script watches.
                let status = git(&[
                    "--no-optional-locks",
                    "status",
                    "--porcelain",
                    "--untracked-files=no",
                ]);
                match status {
                    Some(s) if s.is_empty() => rev,
                    Some(_) => format!("{rev}+dirty"),
                    None => format!("{rev}+unknown-status"),
                }
            }
            _ => "unknown".into(),
        },
    };
    println!("cargo:rustc-env=PANTOSWEEP_BUILD_REVISION={revision}");
}
