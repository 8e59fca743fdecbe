//! Writing output files whole: [`write_atomic`] is the one way every
//! radloc file that is not appended to (summaries, measurements, figures,
//! reports, study files) reaches the disk, so that a failed write (a full
//! disk, a size limit, a kill) leaves the old file or none, never a
//! truncated one.

use std::ffi::OsString;
use std::io::Write;
use std::path::{Path, PathBuf};

/// The temporary file [`write_atomic`] writes before renaming it over
/// `path`: `.NAME.tmp` beside it.
pub fn temporary_of(path: &Path) -> Option<PathBuf> {
    let name = path.file_name()?;
    let mut tmp_name = OsString::from(".");
    tmp_name.push(name);
    tmp_name.push(".tmp");
    Some(path.with_file_name(tmp_name))
}

/// Writes `bytes` to `path` so that a crash or a failed write leaves
/// either the old file or the new one, never a part: a temporary file
/// beside it ([`temporary_of`]), synced to the disk, renamed over `path`.
/// On an error the temporary file is removed.
///
/// ```
/// let dir = std::env::temp_dir().join(format!("radloc-doc-atomic-{}", std::process::id()));
/// std::fs::create_dir_all(&dir).unwrap();
/// let p = dir.join("summary.json");
/// radloc_core::files::write_atomic(&p, b"{}\n").unwrap();
/// assert_eq!(std::fs::read(&p).unwrap(), b"{}\n");
/// # std::fs::remove_dir_all(&dir).unwrap();
/// ```
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let tmp = temporary_of(path).ok_or_else(|| std::io::Error::other("not a file name"))?;
    let written = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        drop(f);
        std::fs::rename(&tmp, path)
    })();
    if let Err(e) = written {
        let _ = std::fs::remove_file(&tmp);
        return Err(e);
    }
    // The rename itself reaches the disk with the directory (best effort:
    // not every platform can open a directory).
    if let Some(dir) = path.parent()
        && let Ok(d) = std::fs::File::open(if dir.as_os_str().is_empty() {
            Path::new(".")
        } else {
            dir
        })
    {
        let _ = d.sync_all();
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tmp(tag: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("radloc-files-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    fn names(d: &Path) -> Vec<OsString> {
        let mut v: Vec<_> = std::fs::read_dir(d)
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        v.sort();
        v
    }

    #[test]
    fn replaces_the_whole_file_and_leaves_no_temporary() {
        let d = tmp("replace");
        let p = d.join("study.json");
        write_atomic(&p, b"first, a longer text\n").unwrap();
        write_atomic(&p, b"second\n").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"second\n");
        assert_eq!(names(&d), ["study.json"]);
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn a_failed_write_keeps_the_old_file_and_no_temporary() {
        let d = tmp("failed");
        let p = d.join("map.png");
        write_atomic(&p, b"old figure").unwrap();
        // The rename cannot replace a directory: the write fails after the
        // temporary file was written in full.
        let q = d.join("busy.png");
        std::fs::create_dir(&q).unwrap();
        std::fs::write(q.join("x"), b"x").unwrap();
        assert!(write_atomic(&q, b"new figure").is_err());
        assert_eq!(std::fs::read(&p).unwrap(), b"old figure");
        assert_eq!(names(&d), ["busy.png", "map.png"]);
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn temporaries_sit_beside_their_file() {
        assert_eq!(
            temporary_of(Path::new("out/run.3/map.png")).unwrap(),
            PathBuf::from("out/run.3/.map.png.tmp")
        );
        assert_eq!(temporary_of(Path::new("/")), None);
    }
}
