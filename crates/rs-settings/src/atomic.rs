//! Files that are never half-written: each is written under a temporary name beside its place,
//! synced, and renamed into place, and the directory synced, so that a crash at any moment
//! leaves the old file or the new one, never a part. (rs-agent's checkpoints and rs-report's
//! files are both written through these.)

use std::path::Path;

/// The directory `path` is in (`.` for a bare name) and its file name (`fallback` if it has
/// none): where a temporary sibling of `path` goes, and what it is called after.
pub fn parent_and_name<'a>(path: &'a Path, fallback: &str) -> (&'a Path, String) {
    let parent = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    let name = path
        .file_name()
        .map_or_else(|| fallback.into(), |n| n.to_string_lossy().into_owned());
    (parent, name)
}

/// Flush a file's data to the disk.
pub fn sync_file(path: &Path) -> std::io::Result<()> {
    std::fs::File::open(path).and_then(|f| f.sync_all())
}

/// Flush a directory's entries (a rename inside it) to the disk.
pub fn sync_dir(dir: &Path) -> std::io::Result<()> {
    sync_file(dir)
}

/// Write `bytes` to `path` atomically and durably: a temporary file beside it (created anew,
/// never through whatever a stale temporary name points at), synced, renamed over `path`, and
/// the directory synced.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let (dir, name) = parent_and_name(path, "file");
    let tmp = dir.join(format!(".{name}.{}.tmp", std::process::id()));
    let write = || -> std::io::Result<()> {
        use std::io::Write;
        let _ = std::fs::remove_file(&tmp);
        let mut f = std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()
    };
    if let Err(e) = write() {
        let _ = std::fs::remove_file(&tmp);
        return Err(e);
    }
    std::fs::rename(&tmp, path)?;
    sync_dir(dir)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_write_replaces_the_file_and_leaves_no_temporary() {
        let dir = std::env::temp_dir().join(format!("rs-settings-atomic-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("f.json");
        write_atomic(&path, b"old").unwrap();
        write_atomic(&path, b"new").unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"new");
        let names: Vec<_> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names, [std::ffi::OsString::from("f.json")]);
        // a file in a directory that does not exist: an error, and nothing written
        assert!(write_atomic(&dir.join("missing/f.json"), b"x").is_err());
        std::fs::remove_dir_all(&dir).unwrap();
        assert_eq!(
            parent_and_name(Path::new("bare"), "x"),
            (Path::new("."), "bare".into())
        );
    }
}
