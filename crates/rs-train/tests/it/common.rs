//! Helpers shared by the command-line tests.
#![allow(dead_code)] // each test binary uses its own subset

use assert_cmd::Command;
use predicates::prelude::*;
use std::ffi::OsStr;
use std::path::{Path, PathBuf};

/// The `rs-train` binary, with colour off.
pub fn rs_train() -> Command {
    let mut c = Command::cargo_bin("rs-train").unwrap();
    c.env("NO_COLOR", "1");
    c
}

/// A short training run: 2 seeds, 30 episodes.
pub fn short_run(dir: &Path, extra: &[&str]) {
    rs_train()
        .args([
            "--env",
            "cartpole",
            "--beta",
            "0.001",
            "--seeds",
            "0..2",
            "--episodes",
            "30",
        ])
        .args([
            "--eval-episodes",
            "20",
            "--checkpoint-every",
            "10",
            "--quiet",
            "--out",
        ])
        .arg(dir)
        .args(extra)
        .assert()
        .success();
}

/// The rows of `metrics.csv` without its header, sorted.
pub fn sorted_metrics(dir: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(dir.join("metrics.csv")).unwrap();
    let mut rows: Vec<String> = text.lines().skip(1).map(String::from).collect();
    rows.sort();
    rows
}

/// Every actor parameter in a checkpoint, tensor by tensor as `actor.mpk` stores them (f32
/// values, all agents'), read without loading the network.
pub fn actor_weights(ckpt: &Path) -> Vec<Vec<f32>> {
    let bytes = std::fs::read(ckpt.join("actor.mpk")).unwrap();
    let tensors = rs_agent::checkpoint::mpk::tensors(&bytes).unwrap();
    assert!(!tensors.is_empty(), "{}: no tensors", ckpt.display());
    tensors
        .iter()
        .map(|t| {
            assert_eq!(t.dtype.as_deref(), Some("F32"));
            (bytes[t.bytes.clone().unwrap()].chunks_exact(4))
                .map(|b| f32::from_le_bytes(b.try_into().unwrap()))
                .collect()
        })
        .collect()
}

/// Start `rs-train ARGS` in the background with stderr captured.
pub fn spawn(args: &[&std::ffi::OsStr]) -> std::process::Child {
    std::process::Command::new(assert_cmd::cargo::cargo_bin("rs-train"))
        .args(args)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap()
}

/// An `rs-train` run of a million episodes into `out`, checkpointing every `checkpoint_every`
/// episodes (0: never), quiet: one that is still training whenever a test looks at it.
pub fn spawn_endless(out: &Path, checkpoint_every: &str) -> std::process::Child {
    use std::ffi::OsStr;
    spawn(&[
        OsStr::new("--episodes"),
        OsStr::new("1000000"),
        OsStr::new("--checkpoint-every"),
        OsStr::new(checkpoint_every),
        OsStr::new("--quiet"),
        OsStr::new("--out"),
        out.as_os_str(),
    ])
}

/// Wait until `dir/metrics.csv` has at least `rows` rows (the run is training).
pub fn wait_for_rows(child: &mut std::process::Child, dir: &Path, rows: usize) {
    let t0 = std::time::Instant::now();
    while std::fs::read_to_string(dir.join("metrics.csv")).map_or(0, |s| s.lines().count()) <= rows
    {
        if t0.elapsed().as_secs() > 60 || child.try_wait().unwrap().is_some() {
            let _ = child.kill();
            panic!("training did not get under way in {}", dir.display());
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
}

/// Send a signal (`-TERM`, `-9`, …) to a child.
pub fn signal(child: &std::process::Child, sig: &str) {
    let status = std::process::Command::new("kill")
        .args([sig, &child.id().to_string()])
        .status()
        .unwrap();
    assert!(status.success());
}

/// Run `rs-train ARGS` and expect exit 2, `message` on stderr in one `error:` line (clap adds
/// a usage hint below its own), and no panic.
pub fn refused(args: &[&OsStr], message: &str) {
    let a = rs_train()
        .args(args)
        .assert()
        .code(2)
        .stderr(predicate::str::contains(message));
    let stderr = String::from_utf8(a.get_output().stderr.clone()).unwrap();
    assert!(!stderr.contains("panicked"), "{stderr}");
    let errors: Vec<&str> = stderr.lines().filter(|l| l.starts_with("error:")).collect();
    assert_eq!(errors.len(), 1, "one error line: {stderr}");
    assert!(errors[0].contains(message), "{stderr}");
}

/// `args` as `OsStr`s.
pub fn os<'a>(args: &'a [&'a str]) -> Vec<&'a OsStr> {
    args.iter().map(OsStr::new).collect()
}

/// `train ARGS --quiet --out TMP/run`, expected refused with `message`.
pub fn train_refused(args: &[&str], message: &str) {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("run");
    let mut all = os(args);
    all.extend(os(&["--quiet", "--out"]));
    all.push(out.as_os_str());
    refused(&all, message);
    assert!(
        !out.join("config.json").exists(),
        "nothing written for {args:?}"
    );
}

/// Two agents, 3 episodes, one checkpoint at the end; `extra` flags replace these defaults.
pub fn tiny_run(dir: &Path, extra: &[&str]) {
    let defaults = [
        ("--seeds", "0..2"),
        ("--episodes", "3"),
        ("--eval-episodes", "2"),
        ("--checkpoint-every", "0"),
    ];
    let mut c = rs_train();
    for (flag, value) in defaults {
        if !extra.contains(&flag) {
            c.args([flag, value]);
        }
    }
    c.args(extra)
        .args(["--quiet", "--out"])
        .arg(dir)
        .assert()
        .success();
}

/// The checkpoint `checkpoints/latest` of `run` names.
pub fn latest(run: &Path) -> PathBuf {
    let name = std::fs::read_to_string(run.join("checkpoints/latest")).unwrap();
    run.join("checkpoints").join(name.trim())
}

/// Write `bytes` as the checkpoint's network file `file` and record their SHA-256 in its
/// `state.json`, as a forger would: what the checks behind the digest see.
pub fn write_with_digest(ckpt: &Path, file: &str, bytes: &[u8]) {
    std::fs::write(ckpt.join(file), bytes).unwrap();
    let path = ckpt.join("state.json");
    let mut s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    s["digests"][file] = rs_agent::checkpoint::atomic::digest(bytes).into();
    std::fs::write(&path, serde_json::to_vec(&s).unwrap()).unwrap();
}

/// The first population directory of an experiment, once it exists.
pub fn first_population(exp: &Path) -> PathBuf {
    let t0 = std::time::Instant::now();
    loop {
        if let Some(p) = std::fs::read_dir(exp)
            .into_iter()
            .flatten()
            .flatten()
            .find(|e| e.file_name().to_string_lossy().starts_with("pop-00000"))
        {
            return p.path();
        }
        assert!(
            t0.elapsed().as_secs() < 60,
            "no population in {}",
            exp.display()
        );
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
}

/// `eval` and `resume` (`info` reads no network file).
pub fn all_commands_but_info(run: &Path, message: &str) {
    for cmd in ["eval", "resume"] {
        refused(&[OsStr::new(cmd), run.as_os_str()], message);
    }
}

// ---------------------------------------------------------------------------------------
// Every file rs-train reads is untrusted: no panic, no write outside the run, no silent damage.
// `R` is the probes' run: 2 agents, 6 episodes, checkpoints at 2 and 4 (the one at 6 removed,
// `latest` back at 4), so `resume` has two episodes left to train.

/// Make `R` in `dir`.
pub fn make_r(dir: &Path) {
    rs_train()
        .args(["--seeds", "0..2", "--episodes", "6", "--eval-episodes", "3"])
        .args([
            "--checkpoint-every",
            "2",
            "--keep-checkpoints",
            "0",
            "--quiet",
            "--out",
        ])
        .arg(dir)
        .assert()
        .success();
    std::fs::remove_dir_all(dir.join("checkpoints/ep-000006")).unwrap();
    std::fs::write(dir.join("checkpoints/latest"), "ep-000004").unwrap();
}

/// A copy of the directory tree `from` at `to` (regular files and directories).
pub fn copy_tree(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap().flatten() {
        let (src, dst) = (e.path(), to.join(e.file_name()));
        if e.file_type().unwrap().is_dir() {
            copy_tree(&src, &dst);
        } else {
            std::fs::copy(&src, &dst).unwrap();
        }
    }
}

/// Every file under `dir` with its bytes, sorted by path (what "nothing touched" compares).
pub fn tree_bytes(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).into_iter().flatten().flatten() {
            let p = e.path();
            let t = std::fs::symlink_metadata(&p).unwrap().file_type();
            if t.is_dir() {
                stack.push(p);
            } else if t.is_file() {
                out.push((p.clone(), std::fs::read(&p).unwrap()));
            } else {
                out.push((p, Vec::new()));
            }
        }
    }
    out.sort();
    out
}

/// Run `rs-train ARGS` with a time limit; (exit code, stderr). A panic fails the test.
pub fn probe(args: &[&OsStr]) -> (Option<i32>, String) {
    let a = rs_train()
        .args(args)
        .timeout(std::time::Duration::from_secs(60))
        .assert();
    let out = a.get_output();
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(!stderr.contains("panicked"), "{args:?}: {stderr}");
    (out.status.code(), stderr)
}

/// [`tree_bytes`] without the lock file (which every writer takes, and writes its pid into).
pub fn run_files(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut files = tree_bytes(dir);
    files.retain(|(p, _)| !p.ends_with(".rs-train.lock"));
    files
}

pub fn json(path: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap()
}

pub fn write_json(path: &Path, v: &serde_json::Value) {
    std::fs::write(path, serde_json::to_vec_pretty(v).unwrap()).unwrap();
}

/// Start `rs-train ARGS`, wait `after` for it to get under way, send `signals` 200 ms apart,
/// and return (exit code, stderr), failing if it is still running 20 s after the first.
pub fn stopped_by(args: &[&OsStr], after: std::time::Duration, signals: &[&str]) -> (i32, String) {
    let mut child = spawn(args);
    std::thread::sleep(after);
    assert!(child.try_wait().unwrap().is_none(), "{args:?} ended early");
    for s in signals {
        signal(&child, s);
        std::thread::sleep(std::time::Duration::from_millis(200));
    }
    let t0 = std::time::Instant::now();
    while child.try_wait().unwrap().is_none() {
        if t0.elapsed().as_secs() > 20 {
            let _ = child.kill();
            panic!("{args:?} did not stop within 20 s of {signals:?}");
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let out = child.wait_with_output().unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}
