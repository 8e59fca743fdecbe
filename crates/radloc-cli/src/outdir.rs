//! The `--out DIR` of the single-run commands (`survey`, `localize`,
//! `online`, `sim-robot`) and how a directory is reused.
//!
//! Every file a command writes into DIR is listed in DIR/[`MANIFEST`]
//! (with the command's name) *before* it is written, and written whole
//! ([`radloc_core::files::write_atomic`]). When a later command writes into
//! the same DIR:
//!
//! * the same command first removes the files the earlier run listed (and
//!   only those), so DIR never mixes the figures of two runs (a GIF or a
//!   snapshot the new run does not draw);
//! * another command is refused, unless `--force` (then the listed files
//!   are removed as above);
//! * a study's directory (holding `spec.json`) is refused: a study is
//!   resumed, never written over;
//! * files radloc did not list are never touched, nor is any input of the
//!   command (a `measurements.csv` read from DIR stays).

use anyhow::{Context, Result, bail};
use radloc_core::files::{temporary_of, write_atomic};
use serde::{Deserialize, Serialize};
use std::cell::RefCell;
use std::collections::BTreeSet;
use std::path::{Component, Path, PathBuf};

/// The list of files radloc wrote into an output directory.
pub const MANIFEST: &str = ".radloc-outputs.json";

#[derive(Debug, Default, Serialize, Deserialize)]
struct Manifest {
    command: String,
    files: BTreeSet<String>,
}

fn read_manifest(dir: &Path) -> Result<Option<Manifest>> {
    let p = dir.join(MANIFEST);
    match std::fs::read_to_string(&p) {
        Ok(t) => Ok(Some(serde_json::from_str(&t).with_context(|| {
            format!(
                "{}: not a list of radloc's outputs (remove it if DIR holds nothing of radloc's)",
                p.display()
            )
        })?)),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(e) => Err(e).with_context(|| format!("cannot read {}", p.display())),
    }
}

/// A plain file name (no directory part, no `..`): the only names a
/// manifest may make radloc remove.
fn plain_name(name: &str) -> bool {
    let mut c = Path::new(name).components();
    matches!((c.next(), c.next()), (Some(Component::Normal(_)), None))
}

fn same_file(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    }
}

/// Removes the files `manifest` lists in `dir` (and their temporaries),
/// except `inputs`.
fn remove_listed(dir: &Path, manifest: &Manifest, inputs: &[&Path]) -> Result<()> {
    for name in manifest.files.iter().filter(|n| plain_name(n)) {
        let p = dir.join(name);
        if inputs.iter().any(|i| same_file(i, &p)) {
            continue;
        }
        for q in [Some(p.clone()), temporary_of(&p)].into_iter().flatten() {
            match std::fs::remove_file(&q) {
                Ok(()) => {}
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
                Err(e) => {
                    return Err(e)
                        .with_context(|| format!("cannot remove the earlier {}", q.display()));
                }
            }
        }
    }
    Ok(())
}

fn describe(dir: &Path, m: &Manifest) -> String {
    let example = m
        .files
        .iter()
        .find(|f| dir.join(f).exists())
        .map(|f| format!(", e.g. {f}"))
        .unwrap_or_default();
    format!(
        "{} holds the output of `radloc {}` ({} files{example})",
        dir.display(),
        m.command,
        m.files.iter().filter(|f| dir.join(f).exists()).count()
    )
}

/// The output directory of a single-run command (module docs).
pub struct OutDir {
    dir: PathBuf,
    manifest: RefCell<Manifest>,
}

impl OutDir {
    /// Creates or takes over `dir` for `command` (module docs); `inputs`
    /// are files the command reads, never removed.
    pub fn open(dir: &Path, command: &str, force: bool, inputs: &[&Path]) -> Result<Self> {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("cannot create the output directory {}", dir.display()))?;
        if dir.join("spec.json").exists() {
            bail!(
                "{} holds a study (spec.json): give `radloc {command}` another --out directory",
                dir.display()
            );
        }
        if let Some(old) = read_manifest(dir)? {
            if old.command != command && !force {
                bail!(
                    "{}: give another --out directory, or --force to replace them",
                    describe(dir, &old)
                );
            }
            remove_listed(dir, &old, inputs)?;
        }
        let out = Self {
            dir: dir.to_path_buf(),
            manifest: RefCell::new(Manifest {
                command: command.into(),
                files: BTreeSet::new(),
            }),
        };
        out.save()?;
        Ok(out)
    }

    pub fn dir(&self) -> &Path {
        &self.dir
    }

    fn save(&self) -> Result<()> {
        let p = self.dir.join(MANIFEST);
        let text = serde_json::to_string_pretty(&*self.manifest.borrow())? + "\n";
        write_atomic(&p, text.as_bytes()).with_context(|| format!("cannot write {}", p.display()))
    }

    fn record(&self, names: &[String]) -> Result<()> {
        let mut changed = false;
        for n in names {
            changed |= self.manifest.borrow_mut().files.insert(n.clone());
        }
        if changed { self.save() } else { Ok(()) }
    }

    /// The path of file `name` in the directory, listed as this run's
    /// output before it is written.
    pub fn file(&self, name: &str) -> Result<PathBuf> {
        self.record(&[name.to_string()])?;
        Ok(self.dir.join(name))
    }

    /// The stem of figure `name` (written as `name.png` and `name.svg`),
    /// both listed before they are written.
    pub fn figure(&self, name: &str) -> Result<PathBuf> {
        self.record(&[format!("{name}.png"), format!("{name}.svg")])?;
        Ok(self.dir.join(name))
    }

    /// Writes `bytes` to file `name`, listed first, replaced whole.
    pub fn write(&self, name: &str, bytes: &[u8]) -> Result<PathBuf> {
        let p = self.file(name)?;
        write_atomic(&p, bytes).with_context(|| format!("cannot write {}", p.display()))?;
        Ok(p)
    }
}

/// Takes `dir` over for a study (`study --out`, `study merge --out`): the
/// output of a single-run command there is refused, unless `force` (then
/// removed as [`OutDir::open`] does).
pub fn prepare_study_dir(dir: &Path, force: bool) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    if let Some(old) = read_manifest(dir)? {
        if !force {
            bail!(
                "{}: give the study another directory, or --force to replace them",
                describe(dir, &old)
            );
        }
        remove_listed(dir, &old, &[])?;
        let p = dir.join(MANIFEST);
        std::fs::remove_file(&p).with_context(|| format!("cannot remove {}", p.display()))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tmp(tag: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("radloc-outdir-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn only_plain_names_are_removed() {
        assert!(plain_name("map.png"));
        assert!(!plain_name("../map.png"));
        assert!(!plain_name("/etc/passwd"));
        assert!(!plain_name("a/b.png"));
        assert!(!plain_name(".."));
        assert!(!plain_name(""));
    }

    #[test]
    fn a_crafted_manifest_removes_nothing_outside() {
        let d = tmp("crafted");
        let outside = d.join("precious.txt");
        std::fs::write(&outside, "keep").unwrap();
        let out = d.join("out");
        std::fs::create_dir_all(&out).unwrap();
        std::fs::write(
            out.join(MANIFEST),
            r#"{"command":"survey","files":["../precious.txt","map.png"]}"#,
        )
        .unwrap();
        std::fs::write(out.join("map.png"), "old").unwrap();
        OutDir::open(&out, "survey", false, &[]).unwrap();
        assert!(outside.exists());
        assert!(!out.join("map.png").exists());
        std::fs::remove_dir_all(&d).unwrap();
    }
}
