//! A directory of checkpoints, as burn-train's `Checkpointer` keeps them: each save a new
//! directory `ep-NNNNNN` (NNNNNN = episodes done by the slowest agent still training;
//! `ep-NNNNNN.K` for a later one of the same count), `latest` naming the newest complete
//! one, and older ones pruned by a [`Retention`] strategy.
//!
//! A save writes its files into `.tmp-NAME`, syncs them, renames the directory to its own new
//! name (an existing checkpoint is never replaced), switches `latest` by an atomic rename, and
//! only then prunes. A crash at any point leaves `latest` naming a complete checkpoint, or the
//! newest complete one findable by [`CheckpointStore::checkpoints`].
//!
//! ```no_run
//! # use rs_agent::prelude::*;
//! # fn demo(trainer: &mut Trainer<Autodiff<DefaultBackend>>) -> Result<(), CheckpointError> {
//! let store = CheckpointStore::new("run/checkpoints").with_retention(Retention::keep_last(3));
//! let saved = trainer.save_to(&store)?; // run/checkpoints/ep-000100, `latest` names it
//! assert_eq!(store.latest(), Some(saved));
//! # Ok(()) }
//! ```

use super::atomic::{self, io};
use super::{CheckpointError, NETWORK_FILES, OPTIMIZER_FILE, STATE_FILE};
use std::path::{Path, PathBuf};

/// Which checkpoints a store keeps when it saves a new one.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub struct Retention {
    /// Keep the newest this many (0: keep every checkpoint; the newest, the one `latest`
    /// names, is never pruned). Default 0.
    pub keep_last: usize,
    /// Also keep every checkpoint whose episode count is a multiple of this. Default: none.
    pub keep_every: Option<u64>,
}

impl Retention {
    /// Keep every checkpoint.
    pub fn keep_all() -> Self {
        Retention::default()
    }

    /// Keep the newest `n` (at least 1).
    pub fn keep_last(n: usize) -> Self {
        Retention {
            keep_last: n.max(1),
            keep_every: None,
        }
    }
}

/// A point of a save, handed to the store's hook (fault-injection tests stop the process
/// there): `checkpoint-files` (files synced, not renamed into place), `checkpoint-renamed`
/// (in place, `latest` not switched), `checkpoint-latest` (switched, not pruned).
pub type SaveHook = fn(&'static str);

/// The most bytes `latest` may hold (a checkpoint's name).
const LATEST_LIMIT: u64 = 4096;

/// A directory of checkpoints (see the module documentation).
#[derive(Debug, Clone)]
pub struct CheckpointStore {
    root: PathBuf,
    retention: Retention,
    extra_files: Vec<String>,
    hook: Option<SaveHook>,
}

/// (episodes, suffix) of a checkpoint directory name, for ordering; `None` for other names.
pub fn checkpoint_order(name: &str) -> Option<(u64, u64)> {
    let rest = name.strip_prefix("ep-")?;
    let (n, k) = match rest.split_once('.') {
        Some((n, k)) => (n, k.parse().ok()?),
        None => (rest, 0),
    };
    (n.len() >= 6 && n.bytes().all(|b| b.is_ascii_digit())).then_some((n.parse().ok()?, k))
}

fn is_regular(path: &Path) -> bool {
    std::fs::symlink_metadata(path).is_ok_and(|m| m.file_type().is_file())
}

impl CheckpointStore {
    /// The store in `root` (created on the first save), keeping every checkpoint.
    pub fn new(root: impl Into<PathBuf>) -> Self {
        CheckpointStore {
            root: root.into(),
            retention: Retention::default(),
            extra_files: Vec::new(),
            hook: None,
        }
    }

    /// Keep checkpoints by `retention`.
    pub fn with_retention(mut self, retention: Retention) -> Self {
        self.retention = retention;
        self
    }

    /// Files the caller's checkpoints hold besides the library's (written by the caller's
    /// save, required for a checkpoint to be complete, pruned with it).
    pub fn with_extra_files(mut self, names: &[&str]) -> Self {
        self.extra_files = names.iter().map(|n| n.to_string()).collect();
        self
    }

    /// Call `hook` at each point of a save (see [`SaveHook`]).
    pub fn with_hook(mut self, hook: SaveHook) -> Self {
        self.hook = Some(hook);
        self
    }

    /// The store's directory.
    pub fn root(&self) -> &Path {
        &self.root
    }

    /// The files every complete checkpoint of this store holds (`optimizer.mpk` besides, from
    /// format 2 on).
    pub fn files(&self) -> Vec<&str> {
        [NETWORK_FILES[0], NETWORK_FILES[1], STATE_FILE]
            .into_iter()
            .chain(self.extra_files.iter().map(String::as_str))
            .collect()
    }

    fn point(&self, name: &'static str) {
        if let Some(h) = self.hook {
            h(name);
        }
    }

    /// True for a checkpoint directory holding all of its files, each a regular file (not a
    /// link, a FIFO or a directory), `optimizer.mpk` too where there is one. A save gives a
    /// directory its `ep-` name only once every file is synced, so this holds by construction
    /// for every checkpoint a store moved into place.
    pub fn is_complete(&self, ckpt: &Path) -> bool {
        std::fs::symlink_metadata(ckpt).is_ok_and(|m| m.file_type().is_dir())
            && self.files().iter().all(|f| is_regular(&ckpt.join(f)))
            && (std::fs::symlink_metadata(ckpt.join(OPTIMIZER_FILE)).is_err()
                || is_regular(&ckpt.join(OPTIMIZER_FILE)))
    }

    /// Why `ckpt` is not complete, for messages (`actor.mpk is missing`).
    pub fn incompleteness(&self, ckpt: &Path) -> String {
        let mut why = Vec::new();
        for f in self.files().into_iter().chain([OPTIMIZER_FILE]) {
            match std::fs::symlink_metadata(ckpt.join(f)) {
                Err(_) if f == OPTIMIZER_FILE => {}
                Err(_) => why.push(format!("{f} is missing")),
                Ok(m) if m.file_type().is_symlink() => why.push(format!("{f} is a symbolic link")),
                Ok(m) if m.is_dir() => why.push(format!("{f} is a directory")),
                Ok(m) if !m.file_type().is_file() => {
                    why.push(format!("{f} is not a regular file"));
                }
                Ok(_) => {}
            }
        }
        why.join(", ")
    }

    /// The complete checkpoints, oldest first.
    pub fn checkpoints(&self) -> Vec<PathBuf> {
        let mut found: Vec<((u64, u64), PathBuf)> = self
            .entries()
            .into_iter()
            .filter(|(_, p)| self.is_complete(p))
            .collect();
        found.sort();
        found.into_iter().map(|(_, p)| p).collect()
    }

    /// Every directory entry with a checkpoint's name, complete or not.
    pub fn entries(&self) -> Vec<((u64, u64), PathBuf)> {
        std::fs::read_dir(&self.root)
            .into_iter()
            .flatten()
            .flatten()
            .filter_map(|e| {
                Some((
                    checkpoint_order(&e.file_name().to_string_lossy())?,
                    e.path(),
                ))
            })
            .collect()
    }

    /// The checkpoint `latest` names: only the name of a checkpoint directory inside this
    /// store is accepted (no path, no `..`, at most 4 KiB, a regular file); `Err` says what it
    /// holds instead, `Ok(None)` when there is no `latest`.
    pub fn named_latest(&self) -> Result<Option<PathBuf>, String> {
        let path = self.root.join("latest");
        let Ok(meta) = std::fs::symlink_metadata(&path) else {
            return Ok(None);
        };
        if !meta.file_type().is_file() {
            return Err(format!("{} is not a regular file", path.display()));
        }
        let bytes = atomic::read_file(&path, LATEST_LIMIT).map_err(|e| match e {
            CheckpointError::Invalid { reason, .. } if reason.contains("larger than") => {
                format!("{} holds more than {LATEST_LIMIT} bytes", path.display())
            }
            other => other.to_string(),
        })?;
        let text = String::from_utf8_lossy(&bytes);
        let name = text.trim();
        if checkpoint_order(name).is_none() || name.contains('/') {
            return Err(format!(
                "{} holds {:?}, which is not the name of a checkpoint in {}",
                path.display(),
                name.chars().take(80).collect::<String>(),
                self.root.display()
            ));
        }
        Ok(Some(self.root.join(name)))
    }

    /// The newest checkpoint: the one `latest` names if it is complete, else the newest
    /// complete one; `None` when there is none.
    pub fn latest(&self) -> Option<PathBuf> {
        match self.named_latest() {
            Ok(Some(c)) if self.is_complete(&c) => Some(c),
            _ => self.checkpoints().pop(),
        }
    }

    /// Make `latest` name `ckpt` (a run resumed from the newest complete checkpoint after
    /// `latest` was lost repairs it first).
    pub fn mark_latest(&self, ckpt: &Path) -> Result<(), CheckpointError> {
        let Some(name) = ckpt.file_name() else {
            return Ok(());
        };
        let name = name.to_string_lossy();
        let current = self.named_latest().ok().flatten();
        if current.as_deref() != Some(&self.root.join(&*name)) {
            atomic::write_atomic(&self.root.join("latest"), name.as_bytes())?;
        }
        Ok(())
    }

    /// The name a new checkpoint of `episodes` gets: `ep-NNNNNN`, or `ep-NNNNNN.K` when
    /// checkpoints of that many episodes exist (a run stopped and resumed before its slowest
    /// agent finished another episode), K one above the largest. A new checkpoint always
    /// sorts after every existing one, and never takes a name retention freed.
    fn fresh_name(&self, episodes: u64) -> Result<String, CheckpointError> {
        let base = format!("ep-{episodes:06}");
        let taken = self
            .entries()
            .into_iter()
            .filter(|((n, _), _)| *n == episodes)
            .map(|((_, k), _)| k)
            .max();
        Ok(match taken {
            None if std::fs::symlink_metadata(self.root.join(&base)).is_err() => base,
            None => format!("{base}.1"),
            Some(k) => {
                let next = k.checked_add(1).ok_or_else(|| CheckpointError::Invalid {
                    path: self.root.join(format!("{base}.{k}")),
                    reason: "its suffix is the largest there is, so no later checkpoint of \
                             this episode count can be named: not a checkpoint this store made"
                        .into(),
                })?;
                format!("{base}.{next}")
            }
        })
    }

    /// Save a checkpoint of `episodes`: `write` puts its files into the temporary directory
    /// it is given (each synced, e.g. by [`super::write_checkpoint`]); the store then moves
    /// it into place under a new name, switches `latest` and prunes. Returns its path.
    pub fn save_with(
        &self,
        episodes: u64,
        write: impl FnOnce(&Path) -> Result<(), CheckpointError>,
    ) -> Result<PathBuf, CheckpointError> {
        std::fs::create_dir_all(&self.root).map_err(io(&self.root))?;
        let name = self.fresh_name(episodes)?;
        // A `.tmp-` directory is an unfinished save of a crashed process.
        let dest = self.root.join(&name);
        let tmp = atomic::temp_dir_for(&dest, "")?;
        write(&tmp)?;
        atomic::sync_dir(&tmp)?;
        self.point("checkpoint-files");
        std::fs::rename(&tmp, &dest).map_err(io(&dest))?;
        atomic::sync_dir(&self.root)?;
        self.point("checkpoint-renamed");
        atomic::write_atomic(&self.root.join("latest"), name.as_bytes())?;
        self.point("checkpoint-latest");
        self.prune(&dest)?;
        Ok(dest)
    }

    /// Delete the checkpoints the retention does not keep. A checkpoint directory holding
    /// anything besides its own files (an evaluation written there, a user's notes) is kept
    /// whole: a store deletes only what it wrote. The checkpoint just written (`newest`) and
    /// the one `latest` names are never deleted, whatever the other directories are called
    /// (a copy of an old checkpoint under a later name sorts after them).
    fn prune(&self, newest: &Path) -> Result<(), CheckpointError> {
        if self.retention.keep_last == 0 {
            return Ok(());
        }
        let all = self.checkpoints();
        let Some(cut) = all.len().checked_sub(self.retention.keep_last.max(1)) else {
            return Ok(());
        };
        let own: Vec<&str> = self.files().into_iter().chain([OPTIMIZER_FILE]).collect();
        let named = self.named_latest().ok().flatten();
        for ckpt in &all[..cut] {
            if ckpt == newest || named.as_deref() == Some(ckpt.as_path()) {
                continue;
            }
            let name = ckpt.file_name().map(|n| n.to_string_lossy().into_owned());
            let episodes = name.as_deref().and_then(checkpoint_order).map(|o| o.0);
            if let (Some(every), Some(ep)) = (self.retention.keep_every, episodes)
                && every > 0
                && ep % every == 0
            {
                continue;
            }
            let foreign = std::fs::read_dir(ckpt)
                .map_err(io(ckpt))?
                .flatten()
                .any(|e| !own.contains(&e.file_name().to_string_lossy().as_ref()));
            if foreign {
                continue;
            }
            // The required files first: a directory left half-pruned by a crash is
            // incomplete, never used; the caller's files last.
            for f in [
                OPTIMIZER_FILE,
                STATE_FILE,
                NETWORK_FILES[0],
                NETWORK_FILES[1],
            ]
            .into_iter()
            .chain(self.extra_files.iter().map(String::as_str))
            {
                let path = ckpt.join(f);
                if std::fs::symlink_metadata(&path).is_ok() {
                    std::fs::remove_file(&path).map_err(io(&path))?;
                }
            }
            std::fs::remove_dir(ckpt).map_err(io(ckpt))?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_name_past_the_largest_suffix_is_an_error_not_a_wrap() {
        let tmp = tempfile::tempdir().unwrap();
        let store = CheckpointStore::new(tmp.path());
        assert_eq!(store.fresh_name(5).unwrap(), "ep-000005");
        std::fs::create_dir(tmp.path().join("ep-000005")).unwrap();
        assert_eq!(store.fresh_name(5).unwrap(), "ep-000005.1");
        std::fs::create_dir(tmp.path().join(format!("ep-000005.{}", u64::MAX))).unwrap();
        let err = store.fresh_name(5).unwrap_err().to_string();
        assert!(err.contains("largest there is"), "{err}");
        assert_eq!(store.fresh_name(6).unwrap(), "ep-000006");
    }
}
