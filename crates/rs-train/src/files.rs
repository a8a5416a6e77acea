//! Files that are never half-written: atomic, durable writes, and output directories made or
//! refused with a usage error.

use crate::error::CliError;
use anyhow::Context;
use std::path::Path;

/// Flush a file's data to the disk.
pub fn sync_file(path: &Path) -> anyhow::Result<()> {
    rs_agent::checkpoint::sync_file(path).context("syncing")
}

/// Flush a directory's entries (a rename inside it) to the disk.
pub fn sync_dir(dir: &Path) -> anyhow::Result<()> {
    rs_agent::checkpoint::sync_dir(dir).context("syncing a directory")
}

/// Write `bytes` to `path` atomically and durably: a temporary file beside it, synced, renamed
/// over `path`, and the directory synced. A crash at any moment leaves either the old file or
/// the new one, never a part; every error names the file.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    let (dir, name) = rs_agent::checkpoint::parent_and_name(path, "file");
    let tmp = dir.join(format!(".{name}.{}.tmp", std::process::id()));
    let write = || -> std::io::Result<()> {
        use std::io::Write;
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()
    };
    if let Err(e) = write() {
        let _ = std::fs::remove_file(&tmp);
        return Err(e).with_context(|| format!("writing {}", path.display()));
    }
    std::fs::rename(&tmp, path).with_context(|| format!("renaming into {}", path.display()))?;
    sync_dir(dir)
}

/// Make an output directory (`experiment --out`, `report --out`), as a usage error when it
/// cannot be: a path that is a file, or one that cannot be created.
pub fn prepare_out_dir(dir: &Path, flag: &str) -> Result<(), CliError> {
    if dir.exists() && !dir.is_dir() {
        return Err(CliError::usage(format!(
            "{flag} {} is a file, not a directory",
            dir.display()
        )));
    }
    std::fs::create_dir_all(dir)
        .map_err(|e| CliError::usage(format!("cannot create {flag} {}: {e}", dir.display())))
}
