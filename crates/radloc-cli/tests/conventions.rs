//! The conventions of a well-made command-line tool: shell completions, a
//! manual page, `--version` with the commit and the SIMD build, and
//! `radloc scenario --defaults`.

use std::path::PathBuf;
use std::process::{Command, Output};

fn radloc(args: &[&str]) -> Output {
    let out = Command::new(env!("CARGO_BIN_EXE_radloc"))
        .args(args)
        .output()
        .expect("runs");
    assert!(
        out.status.success(),
        "radloc {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

fn stdout(args: &[&str]) -> String {
    String::from_utf8(radloc(args).stdout).unwrap()
}

const COMMANDS: [&str; 8] = [
    "survey",
    "localize",
    "study",
    "scenario",
    "online",
    "sim-robot",
    "completions",
    "man",
];

#[test]
fn completions_for_every_shell_name_the_commands_and_options() {
    for shell in ["bash", "zsh", "fish", "elvish", "powershell"] {
        let text = stdout(&["completions", shell]);
        assert!(text.len() > 1000, "{shell}: {} bytes", text.len());
        for c in COMMANDS.iter().chain(&["merge"]) {
            assert!(text.contains(c), "{shell}: no {c}");
        }
        // Options, as each shell spells them (fish: `-l planner`).
        for o in ["planner", "no-sources", "fsync", "defaults"] {
            assert!(text.contains(o), "{shell}: no {o}");
        }
    }
    let bad = Command::new(env!("CARGO_BIN_EXE_radloc"))
        .args(["completions", "tcsh"])
        .output()
        .unwrap();
    assert_eq!(bad.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("tcsh"));
}

#[test]
fn man_page_printed_and_one_page_per_command_written() {
    let page = stdout(&["man"]);
    assert!(page.contains(".TH radloc 1"), "{page:.300}");
    assert!(page.contains(".SH NAME") && page.contains(".SH SYNOPSIS"));
    for c in COMMANDS {
        assert!(page.contains(&c.replace('-', "\\-")), "no {c} in radloc(1)");
    }
    let dir = std::env::temp_dir().join(format!("radloc-cli-man-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let listed = stdout(&["man", "--out", dir.to_str().unwrap()]);
    let listed: Vec<PathBuf> = listed.lines().map(PathBuf::from).collect();
    let mut want: Vec<PathBuf> = std::iter::once("radloc".to_string())
        .chain(COMMANDS.iter().map(|c| format!("radloc-{c}")))
        .chain(["radloc-study-merge", "radloc-scenario-generate"].map(String::from))
        .map(|n| dir.join(format!("{n}.1")))
        .collect();
    want.sort();
    let mut sorted = listed.clone();
    sorted.sort();
    assert_eq!(sorted, want);
    for p in &listed {
        let text = std::fs::read_to_string(p).unwrap();
        let name = p.file_stem().unwrap().to_str().unwrap();
        assert!(text.contains(&format!(".TH {name} 1")), "{}", p.display());
    }
    let survey = std::fs::read_to_string(dir.join("radloc-survey.1")).unwrap();
    assert!(survey.contains("\\-\\-planner") && survey.contains("\\-\\-no\\-sources"));
    std::fs::remove_dir_all(&dir).unwrap();
}

/// "0.1.0 (commit abc1234, AVX2)" split into (version, commit, SIMD build).
fn version_parts(line: &str, prog: &str) -> (String, String, String) {
    let rest = line
        .strip_prefix(&format!("{prog} "))
        .unwrap_or_else(|| panic!("{line:?}"));
    let (version, rest) = rest.split_once(" (commit ").expect("(commit ...)");
    let (commit, rest) = rest.split_once(", ").expect("commit, SIMD");
    let simd = rest.strip_suffix(')').expect("closing parenthesis");
    (version.into(), commit.into(), simd.into())
}

#[test]
fn version_names_the_commit_and_the_simd_build() {
    let text = stdout(&["--version"]);
    assert_eq!(text.lines().count(), 1, "{text}");
    let (version, commit, simd) = version_parts(text.trim_end(), "radloc");
    assert_eq!(version, env!("CARGO_PKG_VERSION"));
    // This test is compiled with the binary's flags.
    let want_simd = if cfg!(target_feature = "avx2") {
        "AVX2"
    } else {
        "without AVX2"
    };
    assert_eq!(simd, want_simd);
    if commit != "unknown" {
        assert!(
            commit.len() >= 7 && commit.chars().all(|c| c.is_ascii_hexdigit()),
            "{commit}"
        );
        // Built from a checkout: the commit is one of its own.
        let known = Command::new("git")
            .args(["cat-file", "-e", &format!("{commit}^{{commit}}")])
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .status();
        if let Ok(status) = known {
            assert!(
                status.success(),
                "{commit} is not a commit of this repository"
            );
        }
    }
    // Subcommands carry the same version.
    let sub = stdout(&["survey", "--version"]);
    assert_eq!(
        version_parts(sub.trim_end(), "radloc-survey"),
        (version, commit, simd)
    );
}

#[test]
fn scenario_defaults_print_every_key_and_read_back_as_the_defaults() {
    let text = stdout(&["scenario", "--defaults"]);
    assert_eq!(text, radloc_core::scenario::defaults::defaults_toml());
    let t: toml::Table = toml::from_str(&text).unwrap();
    assert_eq!(t["filter"]["particles"].as_integer(), Some(10_000));
    assert_eq!(t["planner"]["switch_threshold"].as_float(), Some(0.35));
    // With a region added it is a scenario file with every default.
    let dir = std::env::temp_dir().join(format!("radloc-cli-defaults-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("site.toml");
    std::fs::write(
        &file,
        format!("{text}\n[region]\nboundary = [[0,0],[12,0],[12,12],[0,12]]\n"),
    )
    .unwrap();
    let desc: serde_json::Value = serde_json::from_str(&stdout(&[
        "scenario",
        "--scenario",
        file.to_str().unwrap(),
        "--json",
    ]))
    .unwrap();
    assert_eq!(desc["free_cells"], 16);
    assert_eq!(desc["cell_size_m"], 3.0);
    std::fs::remove_dir_all(&dir).unwrap();
    // --defaults describes no scenario: it refuses one.
    let e = Command::new(env!("CARGO_BIN_EXE_radloc"))
        .args(["scenario", "--defaults", "--json"])
        .output()
        .unwrap();
    assert_eq!(e.status.code(), Some(2));
}
