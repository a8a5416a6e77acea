//! One writer per directory: an advisory lock on `DIR/.rs-train.lock`.
//!
//! `train`, `resume` and `experiment` hold the lock of the directory they write for as long as
//! they run; a second one on the same directory is refused (exit 2) instead of interleaving
//! checkpoints and `metrics.csv` rows. The lock is the operating system's (`flock`), so it ends
//! with the process however the process ends: a run killed with `kill -9` leaves a lock file
//! behind but no lock, and the next `resume` takes it.

use crate::error::CliError;
use anyhow::Context;
use std::fs::{File, OpenOptions, TryLockError};
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::Path;

/// The lock file's name inside a locked directory.
pub const LOCK_FILE: &str = ".rs-train.lock";

/// A held lock; dropping it releases the lock.
#[derive(Debug)]
pub struct DirLock {
    _file: File,
}

impl DirLock {
    /// Take the lock of `dir` (which must exist), or say who holds it.
    pub fn acquire(dir: &Path) -> anyhow::Result<DirLock> {
        let path = dir.join(LOCK_FILE);
        // Never through a link: a lock symlinked to another file would overwrite that file.
        let mut file = crate::files::open_for_write(
            &path,
            OpenOptions::new()
                .read(true)
                .write(true)
                .create(true)
                .truncate(false),
        )?;
        match file.try_lock() {
            Ok(()) => {}
            Err(TryLockError::WouldBlock) => {
                let mut pid = String::new();
                let _ = file.read_to_string(&mut pid);
                let pid = match pid.trim() {
                    "" => "unknown".to_string(),
                    p => p.to_string(),
                };
                return Err(CliError::Busy {
                    path: dir.to_path_buf(),
                    pid,
                }
                .into());
            }
            Err(TryLockError::Error(e)) => {
                return Err(e).with_context(|| format!("locking {}", path.display()));
            }
        }
        // Record who holds it, for the message a second writer gets.
        file.set_len(0)
            .and_then(|()| file.seek(SeekFrom::Start(0)).map(drop))
            .and_then(|()| write!(file, "{}", std::process::id()))
            .with_context(|| format!("writing {}", path.display()))?;
        Ok(DirLock { _file: file })
    }
}

/// The pid written in `dir`'s lock file while another process holds the lock; `None` when
/// nobody does (or there is no lock file).
pub fn holder(dir: &Path) -> Option<String> {
    let path = dir.join(LOCK_FILE);
    std::fs::symlink_metadata(&path).ok()?;
    let mut file = crate::files::open_regular(&path, OpenOptions::new().read(true)).ok()?;
    match file.try_lock_shared() {
        Ok(()) => None,
        Err(_) => {
            let mut pid = String::new();
            let _ = file.read_to_string(&mut pid);
            Some(match pid.trim() {
                "" => "unknown".to_string(),
                p => p.to_string(),
            })
        }
    }
}

/// True when `dir` holds nothing but (possibly) a lock file: an empty directory for a new run
/// or experiment. A directory that cannot be read counts as empty (creating in it will tell).
pub fn holds_only_lock(dir: &Path) -> bool {
    std::fs::read_dir(dir).map_or(true, |mut d| {
        d.all(|e| e.is_ok_and(|e| e.file_name() == LOCK_FILE))
    })
}
