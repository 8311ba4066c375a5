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
    for path in ["src", "shaders", "Cargo.toml", "Cargo.lock", "build.rs"] {
        println!("cargo:rerun-if-changed={path}");
    }
    if let Some(dir) = git(&["rev-parse", "--git-dir"]) {
        for file in ["HEAD", "index", "refs"] {
            println!("cargo:rerun-if-changed={dir}/{file}");
        }
    }
    let revision = match std::env::var("PANTOSWEEP_GIT_REVISION") {
        Ok(r) if !r.trim().is_empty() => r.trim().to_string(),
        _ => match git(&["rev-parse", "HEAD"]) {
            Some(rev) if !rev.is_empty() => {
                let dirty = git(&["status", "--porcelain", "--untracked-files=no"])
                    .is_some_and(|s| !s.is_empty());
                if dirty {
                    format!("{rev}+dirty")
                } else {
                    rev
                }
            }
            _ => "unknown".into(),
        },
    };
    println!("cargo:rustc-env=PANTOSWEEP_BUILD_REVISION={revision}");
}
