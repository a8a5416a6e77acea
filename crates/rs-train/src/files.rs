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

/// Write `bytes` to `path` atomically and durably (`rs_agent::checkpoint::write_atomic`: a
/// temporary file beside it, synced, renamed over `path`, the directory synced). A crash at any
/// moment leaves either the old file or the new one, never a part; every error names the file.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    rs_agent::checkpoint::write_atomic(path, bytes).map_err(|e| match e {
        rs_agent::checkpoint::CheckpointError::Io { path, source } => {
            anyhow::Error::new(source).context(format!("writing {}", path.display()))
        }
        other => anyhow::Error::new(other),
    })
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

/// Open a run file without following a symbolic link and without blocking on a FIFO, and
/// accept it only if it is a regular file: a run directory's files are read and written as the
/// run's own, never as whatever a link or a special file stands for. `options` says how (read,
/// append, create); the error is a bad-run error naming the file (exit 2).
pub fn open_regular(
    path: &Path,
    options: &mut std::fs::OpenOptions,
) -> Result<std::fs::File, CliError> {
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt;
        options.custom_flags(libc::O_NOFOLLOW | libc::O_NONBLOCK);
    }
    let refuse = |why: String| CliError::bad_run(path, why);
    if let Ok(meta) = std::fs::symlink_metadata(path) {
        check_regular(&meta).map_err(refuse)?;
    }
    let file = options.open(path).map_err(|e| match e.raw_os_error() {
        #[cfg(unix)]
        Some(libc::ELOOP) => refuse("is a symbolic link; run files must be regular files".into()),
        _ => refuse(e.to_string()),
    })?;
    let meta = file.metadata().map_err(|e| refuse(e.to_string()))?;
    check_regular(&meta).map_err(refuse)?;
    Ok(file)
}

/// "is a symbolic link", "is a directory", … for anything but a regular file.
pub fn check_regular(meta: &std::fs::Metadata) -> Result<(), String> {
    let t = meta.file_type();
    if t.is_file() {
        return Ok(());
    }
    let what = if t.is_symlink() {
        "is a symbolic link"
    } else if t.is_dir() {
        "is a directory"
    } else {
        "is not a regular file (a FIFO, socket or device)"
    };
    Err(format!("{what}; run files must be regular files"))
}

/// Read a run file (see [`open_regular`]) of at most `limit` bytes.
pub fn read_regular(path: &Path, limit: u64) -> Result<Vec<u8>, CliError> {
    use std::io::Read;
    let file = open_regular(path, std::fs::OpenOptions::new().read(true))?;
    let mut bytes = Vec::new();
    file.take(limit.saturating_add(1))
        .read_to_end(&mut bytes)
        .map_err(|e| CliError::bad_run(path, e.to_string()))?;
    if bytes.len() as u64 > limit {
        return Err(CliError::bad_run(
            path,
            format!("is larger than {limit} bytes; not a file this program wrote"),
        ));
    }
    Ok(bytes)
}

/// Read a run file as UTF-8 text (see [`read_regular`]).
pub fn read_regular_text(path: &Path, limit: u64) -> Result<String, CliError> {
    String::from_utf8(read_regular(path, limit)?)
        .map_err(|_| CliError::bad_run(path, "is not UTF-8 text"))
}

/// A run directory's sub-directory (`checkpoints/`), refused unless it is a real directory
/// (not a file, not a link to somewhere else) or absent.
pub fn check_run_subdir(dir: &Path) -> Result<(), CliError> {
    match std::fs::symlink_metadata(dir) {
        Err(_) => Ok(()),
        Ok(m) if m.file_type().is_dir() => Ok(()),
        Ok(m) => Err(CliError::bad_run(
            dir,
            if m.file_type().is_symlink() {
                "is a symbolic link; a run's checkpoints must be a directory inside the run"
            } else {
                "is not a directory"
            },
        )),
    }
}

/// The files a run writes (`config.json`, `metrics.csv`, `summary.json`, `eval.json`,
/// `checkpoints/latest`): each must be a regular file or absent before a command writes into
/// the run, so that nothing fails half-way (exit 2 at the start instead).
pub const RUN_FILES: [&str; 5] = [
    "config.json",
    "metrics.csv",
    "summary.json",
    "eval.json",
    "checkpoints/latest",
];

/// Refuse a run directory whose [`RUN_FILES`] include a link, a FIFO or a directory.
pub fn check_run_files(run_dir: &Path) -> Result<(), CliError> {
    check_run_subdir(&run_dir.join("checkpoints"))?;
    for f in RUN_FILES {
        let path = run_dir.join(f);
        if let Ok(meta) = std::fs::symlink_metadata(&path) {
            check_regular(&meta).map_err(|why| CliError::bad_run(&path, why))?;
        }
    }
    Ok(())
}
