//! Experiments stopped part way: what they print and what they train again.

use crate::common::{first_population, latest, rs_train, signal, spawn, wait_for_rows};
use predicates::prelude::*;
use std::ffi::OsStr;
use std::path::Path;

/// The truth preset killed after its second task (one worker; with every budget the same,
/// the tasks run in the file's order) keeps those two; run again, with two workers, it trains
/// the other 14 and writes the bytes of a preset never stopped, then drops the kept tasks.
#[test]
fn a_killed_truth_preset_trains_only_its_unfinished_tasks() {
    let tmp = tempfile::tempdir().unwrap();
    let (straight, killed) = (tmp.path().join("straight"), tmp.path().join("killed"));
    let run = |dir: &Path, workers: &str| {
        let mut c = rs_train();
        c.args([
            "experiment",
            "truth",
            "--episodes",
            "4",
            "--workers",
            workers,
        ])
        .arg("--out")
        .arg(dir);
        c
    };
    run(&straight, "1").arg("--quiet").assert().success();
    let crashed = run(&killed, "1")
        .arg("--quiet")
        .env("EXPTD_CRASH_AT", "truth-task-1")
        .assert()
        .failure();
    assert_eq!(crashed.get_output().status.code(), Some(137));
    let mut kept: Vec<String> = std::fs::read_dir(killed.join("truth-tasks"))
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    kept.sort();
    assert_eq!(kept, ["00-gamble-default.json", "01-gamble-linear.json"]);
    assert!(!killed.join("truth.json").exists());
    run(&killed, "2")
        .assert()
        .success()
        .stderr(predicate::str::contains(
            "(2 of its 16 tasks finished earlier)",
        ));
    assert_eq!(
        std::fs::read(killed.join("truth.json")).unwrap(),
        std::fs::read(straight.join("truth.json")).unwrap()
    );
    assert!(!killed.join("truth-tasks").exists());
}

#[cfg(unix)]
#[test]
fn an_interrupted_experiment_prints_the_experiment_command() {
    let tmp = tempfile::tempdir().unwrap();
    let exp = tmp.path().join("exp");
    let mut child = spawn(&[
        OsStr::new("experiment"),
        OsStr::new("fig1"),
        OsStr::new("--seeds"),
        OsStr::new("1"),
        OsStr::new("--lrs"),
        OsStr::new("1e-3"),
        OsStr::new("--episodes"),
        OsStr::new("100000"),
        OsStr::new("--workers"),
        OsStr::new("2"),
        OsStr::new("--quiet"),
        OsStr::new("--out"),
        exp.as_os_str(),
    ]);
    let pop = first_population(&exp);
    wait_for_rows(&mut child, &pop, 3);
    signal(&child, "-TERM");
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8(out.stderr).unwrap();
    assert_eq!(out.status.code(), Some(143), "{stderr}");
    assert!(
        stderr.contains("experiment fig1 --seeds 1 --lrs 1e-3 --episodes 100000"),
        "{stderr}"
    );
    assert!(!stderr.contains("rs-train resume"), "{stderr}");
    assert!(latest(&pop).join("state.json").exists());
}
