//! Concurrent writers: one writer per run directory, unique default names.

use crate::common::{first_population, refused, signal, spawn, spawn_endless, wait_for_rows};
use std::ffi::OsStr;
use std::path::Path;

#[cfg(unix)]
#[test]
fn one_writer_per_run_and_a_stale_lock_does_not_block() {
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("run");
    let mut first = spawn_endless(&run, "3");
    wait_for_rows(&mut first, &run, 5);
    refused(
        &[OsStr::new("resume"), run.as_os_str()],
        "is in use by another rs-train (pid",
    );
    signal(&first, "-9");
    let _ = first.wait();
    // the dead process's lock file is left, its lock is not
    assert!(run.join(".rs-train.lock").exists());
    let mut second = spawn(&[OsStr::new("resume"), run.as_os_str(), OsStr::new("--quiet")]);
    let rows = std::fs::read_to_string(run.join("metrics.csv"))
        .unwrap()
        .lines()
        .count();
    wait_for_rows(&mut second, &run, rows + 3);
    signal(&second, "-INT");
    let out = second.wait_with_output().unwrap();
    assert_eq!(out.status.code(), Some(130), "{:?}", out);

    // two experiments on one directory
    let exp = tmp.path().join("exp");
    let exp_args = |out: &Path| -> Vec<std::ffi::OsString> {
        let mut v: Vec<std::ffi::OsString> = [
            "experiment",
            "fig1",
            "--seeds",
            "1",
            "--lrs",
            "1e-3",
            "--episodes",
            "100000",
            "--quiet",
            "--out",
        ]
        .iter()
        .map(Into::into)
        .collect();
        v.push(out.into());
        v
    };
    let args = exp_args(&exp);
    let refs: Vec<&OsStr> = args.iter().map(|a| a.as_os_str()).collect();
    let mut first = spawn(&refs);
    wait_for_rows(&mut first, &first_population(&exp), 3);
    refused(&refs, "is in use by another rs-train");
    signal(&first, "-9");
    let _ = first.wait();
}

#[test]
fn default_run_names_are_unique() {
    let tmp = tempfile::tempdir().unwrap();
    let children: Vec<_> = (0..3)
        .map(|_| {
            std::process::Command::new(assert_cmd::cargo::cargo_bin("rs-train"))
                .args(["--episodes", "1", "--eval-episodes", "1", "--quiet"])
                .current_dir(tmp.path())
                .spawn()
                .unwrap()
        })
        .collect();
    for mut c in children {
        assert!(c.wait().unwrap().success());
    }
    let runs: Vec<_> = std::fs::read_dir(tmp.path().join("runs"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    assert_eq!(runs.len(), 3, "{runs:?}");
    for r in &runs {
        assert!(r.join("summary.json").exists(), "{}", r.display());
    }
}
