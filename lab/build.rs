//! Records what built the lab's binaries (`nnddp_lab::provenance`): the repository's
//! commit, whether the working tree differed from it, the profile and the compiler.

use std::process::Command;

fn output(program: &str, args: &[&str]) -> Option<String> {
    let out = Command::new(program).args(args).output().ok()?;
    out.status
        .success()
        .then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
}

fn main() {
    for path in [
        "../.git/HEAD",
        "../.git/index",
        "../src",
        "src",
        "../Cargo.toml",
        "Cargo.toml",
    ] {
        println!("cargo:rerun-if-changed={path}");
    }
    let commit = output("git", &["rev-parse", "HEAD"]).unwrap_or_else(|| "unknown".into());
    let dirty =
        output("git", &["status", "--porcelain", "--untracked-files=no"]).map(|s| !s.is_empty());
    let rustc = std::env::var("RUSTC").unwrap_or_else(|_| "rustc".into());
    let var = |name: &str| std::env::var(name).unwrap_or_default();
    let build = format!(
        "{{\"commit\":\"{commit}\",\"dirty\":{},\"profile\":\"{}\",\"opt_level\":\"{}\",\"debug_assertions\":{},\"target\":\"{}\",\"rustc\":\"{}\"}}",
        dirty.map_or("null".to_string(), |d| d.to_string()),
        var("PROFILE"),
        var("OPT_LEVEL"),
        std::env::var("CARGO_CFG_DEBUG_ASSERTIONS").is_ok(),
        var("TARGET"),
        output(&rustc, &["-V"])
            .unwrap_or_default()
            .replace('"', "'"),
    );
    println!("cargo:rustc-env=NNDDP_LAB_BUILD={build}");
}
