//! Records the git commit pigoal is built from, for each run's provenance.json.

use std::process::Command;

fn main() {
    let git = |args: &[&str]| {
        Command::new("git")
            .args(args)
            .output()
            .ok()
            .filter(|o| o.status.success())
            .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
    };
    let commit = match git(&["rev-parse", "HEAD"]) {
        Some(commit) => {
            let dirty =
                git(&["status", "--porcelain", "--untracked-files=no"]).is_some_and(|s| !s.is_empty());
            if dirty { format!("{commit}-dirty") } else { commit }
        }
        None => "unknown".to_string(),
    };
    println!("cargo:rustc-env=PIGOAL_GIT_COMMIT={commit}");
    // The commit's "-dirty" mark must follow edits to the sources too, not only commits and
    // staging: a directory here is scanned for any changed file. target/ is left out, or every
    // build would run this again.
    if let Some(top) = git(&["rev-parse", "--show-toplevel"]) {
        for source in ["crates", "Cargo.toml", "Cargo.lock"] {
            println!("cargo:rerun-if-changed={top}/{source}");
        }
    }
    if let Some(git_dir) = git(&["rev-parse", "--absolute-git-dir"]) {
        println!("cargo:rerun-if-changed={git_dir}/HEAD");
        println!("cargo:rerun-if-changed={git_dir}/index");
        if let Some(reference) = git(&["symbolic-ref", "-q", "HEAD"]) {
            println!("cargo:rerun-if-changed={git_dir}/{reference}");
        }
    }
}
