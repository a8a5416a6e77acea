//! Files that are never half-written: atomic, durable writes, and output directories made or
//! refused with a usage error.

use crate::error::CliError;
use anyhow::Context;
use std::path::Path;

/// Flush a file's data to the disk.
pub fn sync_file(path: &Path) -> anyhow::Result<()> {
    rs_settings::atomic::sync_file(path).with_context(|| format!("syncing {}", path.display()))
}

/// Flush a directory's entries (a rename inside it) to the disk.
pub fn sync_dir(dir: &Path) -> anyhow::Result<()> {
    rs_settings::atomic::sync_dir(dir)
        .with_context(|| format!("syncing the directory {}", dir.display()))
}

/// Write `bytes` to `path` atomically and durably (`rs_settings::atomic::write_atomic`: a
/// temporary file beside it, synced, renamed over `path`, the directory synced). A crash at any
/// moment leaves either the old file or the new one, never a part; every error names the file.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    rs_settings::atomic::write_atomic(path, bytes)
        .with_context(|| format!("writing {}", path.display()))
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

/// What a file read by a command is, and so the most bytes it may hold: every reader of the
/// command line goes through [`read_input`] or [`read_user_file`] with one of these, so the
/// caps live here (a checkpoint's `state.json` and network files are read by rs-agent, under
/// its `checkpoint::STATE_LIMIT` and `NETWORK_LIMIT`). Each is far above what rs-train writes
/// for the largest run its limits allow.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Input {
    /// A run's or a checkpoint's `config.json`, or `--config FILE`.
    Config,
    /// A run's or a population's `metrics.csv`.
    Metrics,
    /// A run's or population's JSON summaries: `summary.json`, `eval.json`, `diverged.json`,
    /// `perturb.json`.
    Summary,
    /// An experiment's manifests (`jobs.json`, `jobs-eval.json`).
    Manifest,
    /// `truth.json` and the files of `truth-tasks/`.
    Truth,
    /// A report's `report.json`.
    Report,
    /// `report --published FILE`: the published code's runs, JSON lines.
    Published,
    /// `report --blocks FILE`: a text file whose generated blocks the report rewrites.
    Blocks,
}

impl Input {
    /// The most bytes a file of this kind may hold.
    pub const fn limit(self) -> u64 {
        match self {
            Input::Config => 64 << 20,
            Input::Metrics => 4 << 30,
            Input::Summary => 256 << 20,
            Input::Manifest => 256 << 20,
            Input::Truth => 64 << 20,
            Input::Report => 256 << 20,
            Input::Published => 64 << 20,
            Input::Blocks => 16 << 20,
        }
    }
}

/// Read a file a command was pointed at by the user (`--config`, `--published`): a symbolic
/// link to a regular file is followed, but only a regular file is read (never a FIFO, a device
/// or a directory, so nothing blocks or reads without end), at most `kind`'s limit; the error
/// is a usage error naming `flag` and the file (exit 2).
pub fn read_user_file(path: &Path, kind: Input, flag: &str) -> Result<Vec<u8>, CliError> {
    let usage = |why: String| CliError::usage(format!("{flag} {}: {why}", path.display()));
    let mut options = std::fs::OpenOptions::new();
    options.read(true);
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt;
        options.custom_flags(libc::O_NONBLOCK);
    }
    if let Ok(meta) = std::fs::metadata(path) {
        check_regular(&meta).map_err(|w| usage(w.replace("run files", "inputs")))?;
    }
    let file = options.open(path).map_err(|e| usage(e.to_string()))?;
    let meta = file.metadata().map_err(|e| usage(e.to_string()))?;
    check_regular(&meta).map_err(|w| usage(w.replace("run files", "inputs")))?;
    let limit = kind.limit();
    read_capped(file, limit)
        .map_err(|e| usage(e.to_string()))?
        .ok_or_else(|| usage(format!("is larger than {limit} bytes")))
}

/// All of `file`, or `None` when it holds more than `limit` bytes (no more than one byte past
/// the limit is read).
fn read_capped(file: std::fs::File, limit: u64) -> std::io::Result<Option<Vec<u8>>> {
    use std::io::Read;
    let mut bytes = Vec::new();
    file.take(limit.saturating_add(1)).read_to_end(&mut bytes)?;
    Ok((bytes.len() as u64 <= limit).then_some(bytes))
}

/// Read a file of a run or an experiment directory (see [`open_regular`]: never through a
/// link, never a FIFO or a device) of at most `kind`'s limit.
pub fn read_input(path: &Path, kind: Input) -> Result<Vec<u8>, CliError> {
    read_regular(path, kind.limit())
}

/// [`read_input`] as UTF-8 text.
pub fn read_input_text(path: &Path, kind: Input) -> Result<String, CliError> {
    read_regular_text(path, kind.limit())
}

/// [`read_input`], or `None` when the file does not exist.
pub fn read_input_if_any(path: &Path, kind: Input) -> Result<Option<Vec<u8>>, CliError> {
    match std::fs::symlink_metadata(path) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        _ => read_input(path, kind).map(Some),
    }
}

/// Open a run file without following a symbolic link and without blocking on a FIFO, and
/// accept it only if it is a regular file: a run directory's files are read and written as the
/// run's own, never as whatever a link or a special file stands for. `options` says how (read,
/// append, create); the error is a bad-run error naming the file (exit 2). A file opened to be
/// written is opened with [`open_for_write`].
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

/// The first `n` bytes of the open file `f` (at most; fewer if it is shorter), read from its
/// start; the error names `path`.
pub fn read_prefix(f: &mut std::fs::File, n: u64, path: &Path) -> Result<Vec<u8>, CliError> {
    use std::io::{Read, Seek};
    let mut prefix = Vec::new();
    f.seek(std::io::SeekFrom::Start(0))
        .and_then(|_| f.take(n).read_to_end(&mut prefix))
        .map_err(|e| CliError::bad_run(path, e.to_string()))?;
    Ok(prefix)
}

/// [`open_regular`] for a file the command writes (a lock, `metrics.csv`): it must also have
/// no other name (a link count of 1) before anything is written, since a hard link would carry
/// the write to a file outside the run.
pub fn open_for_write(
    path: &Path,
    options: &mut std::fs::OpenOptions,
) -> Result<std::fs::File, CliError> {
    if let Ok(meta) = std::fs::symlink_metadata(path) {
        check_regular(&meta)
            .and_then(|()| check_single_link(&meta))
            .map_err(|why| CliError::bad_run(path, why))?;
    }
    let file = open_regular(path, options)?;
    let meta = file
        .metadata()
        .map_err(|e| CliError::bad_run(path, e.to_string()))?;
    check_single_link(&meta).map_err(|why| CliError::bad_run(path, why))?;
    Ok(file)
}

/// A file the command writes must have no second name (a hard link from outside the run).
pub fn check_single_link(meta: &std::fs::Metadata) -> Result<(), String> {
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        if meta.nlink() > 1 {
            return Err(format!(
                "has {} names (a hard link); a file rs-train writes must be the run's own",
                meta.nlink()
            ));
        }
    }
    let _ = meta;
    Ok(())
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
fn read_regular(path: &Path, limit: u64) -> Result<Vec<u8>, CliError> {
    let file = open_regular(path, std::fs::OpenOptions::new().read(true))?;
    read_capped(file, limit)
        .map_err(|e| CliError::bad_run(path, e.to_string()))?
        .ok_or_else(|| {
            CliError::bad_run(
                path,
                format!("is larger than {limit} bytes; not a file this program wrote"),
            )
        })
}

/// Read a run file as UTF-8 text (see [`read_regular`]).
fn read_regular_text(path: &Path, limit: u64) -> Result<String, CliError> {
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
                "is a symbolic link; it must be a directory inside the run or experiment"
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
