//! Files and directories that are never half-written: each is written under a temporary name
//! beside its place, synced, and renamed into place, and the directory synced, so a crash at
//! any moment leaves the old one or the new one, never a part.

use super::CheckpointError;
use std::path::Path;

pub(crate) fn io(path: &Path) -> impl FnOnce(std::io::Error) -> CheckpointError + '_ {
    move |source| CheckpointError::Io {
        path: path.to_path_buf(),
        source,
    }
}

pub use rs_settings::atomic::parent_and_name;

/// Read a checkpoint's file: only a regular file (never through a symbolic link, never a FIFO
/// or a device, which could block or read without end) of at most `limit` bytes.
pub fn read_file(path: &Path, limit: u64) -> Result<Vec<u8>, CheckpointError> {
    use std::io::Read;
    let invalid = |reason: String| CheckpointError::Invalid {
        path: path.to_path_buf(),
        reason,
    };
    let regular = |m: &std::fs::Metadata| -> Result<(), CheckpointError> {
        if m.file_type().is_file() {
            Ok(())
        } else if m.file_type().is_symlink() {
            Err(invalid(
                "is a symbolic link; checkpoint files must be regular files".into(),
            ))
        } else {
            Err(invalid("is not a regular file".into()))
        }
    };
    regular(&std::fs::symlink_metadata(path).map_err(io(path))?)?;
    let mut options = std::fs::OpenOptions::new();
    options.read(true);
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt;
        options.custom_flags(libc::O_NOFOLLOW | libc::O_NONBLOCK);
    }
    let file = options.open(path).map_err(io(path))?;
    regular(&file.metadata().map_err(io(path))?)?;
    let mut bytes = Vec::new();
    file.take(limit.saturating_add(1))
        .read_to_end(&mut bytes)
        .map_err(io(path))?;
    if bytes.len() as u64 > limit {
        return Err(invalid(format!(
            "is larger than {limit} bytes; not a checkpoint file"
        )));
    }
    Ok(bytes)
}

/// The SHA-256 of `bytes`, in lower-case hexadecimal.
pub fn digest(bytes: &[u8]) -> String {
    use sha2::Digest;
    format!("{:x}", sha2::Sha256::digest(bytes))
}

/// Flush a file's data to the disk.
pub fn sync_file(path: &Path) -> Result<(), CheckpointError> {
    rs_settings::atomic::sync_file(path).map_err(io(path))
}

/// Flush a directory's entries (a rename inside it) to the disk.
pub fn sync_dir(dir: &Path) -> Result<(), CheckpointError> {
    sync_file(dir)
}

/// Write `bytes` to `path` atomically and durably ([`rs_settings::atomic::write_atomic`]).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), CheckpointError> {
    rs_settings::atomic::write_atomic(path, bytes).map_err(io(path))
}

/// Write `bytes` as the new file `path` (in a directory not yet in place) and sync it.
pub fn write_synced(path: &Path, bytes: &[u8]) -> Result<(), CheckpointError> {
    std::fs::write(path, bytes).map_err(io(path))?;
    sync_file(path)
}

/// A fresh temporary directory `.tmp-NAME` beside `dest` (one left by a crashed save of the
/// same name is removed first).
pub fn temp_dir_for(dest: &Path, suffix: &str) -> Result<std::path::PathBuf, CheckpointError> {
    let (parent, name) = parent_and_name(dest, "checkpoint");
    let tmp = parent.join(format!(".tmp-{name}{suffix}"));
    if std::fs::symlink_metadata(&tmp).is_ok() {
        std::fs::remove_dir_all(&tmp).map_err(io(&tmp))?;
    }
    std::fs::create_dir_all(&tmp).map_err(io(&tmp))?;
    Ok(tmp)
}

/// Move the complete, synced directory `tmp` to `dest` (which must not exist, or be empty)
/// and sync the parent.
pub fn rename_dir_into_place(tmp: &Path, dest: &Path) -> Result<(), CheckpointError> {
    sync_dir(tmp)?;
    if std::fs::symlink_metadata(dest).is_ok() {
        // empty (checked by the callers): rename cannot replace a directory everywhere
        std::fs::remove_dir(dest).map_err(io(dest))?;
    }
    std::fs::rename(tmp, dest).map_err(io(dest))?;
    sync_dir(parent_and_name(dest, "checkpoint").0)
}
