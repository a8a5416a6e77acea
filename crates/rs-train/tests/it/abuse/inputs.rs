//! Flags and messages: counts beyond the limits, negative numbers, non-physical constants,
//! duplicated or inapplicable flags; short messages, readable help.

use crate::common::{
    os, probe, refused, rs_train, spawn_endless, tiny_run, train_refused, wait_for_rows,
};
use predicates::prelude::*;
use std::ffi::OsStr;

#[test]
fn huge_counts_are_refused_up_front_with_the_limit() {
    let max = "18446744073709551615";
    train_refused(
        &["--episodes", max, "--seeds", "0..2"],
        "at most 1000000000 episodes",
    );
    train_refused(
        &["--eval-episodes", max, "--episodes", "2"],
        "at most 10000000 test episodes",
    );
    train_refused(&["--seeds", "0..100000000"], "at most 100000 agents");
    train_refused(
        &[
            "--seeds",
            "0..1000",
            "--beta",
            "0,1,2,3,4,5,6,7,8,9",
            "--lr",
            "1e-3,2e-3,3e-3,4e-3,5e-3,6e-3,7e-3,8e-3,9e-3,1e-2,2e-2",
        ],
        "110000 agents; at most 100000",
    );
    train_refused(
        &["--hidden", "100000,100000", "--seeds", "0..2"],
        "parameters; at most 50000000",
    );
    let tmp = tempfile::tempdir().unwrap();
    let x = tmp.path().join("x");
    refused(
        &[
            OsStr::new("experiment"),
            OsStr::new("fig1"),
            OsStr::new("--seeds"),
            OsStr::new("100000000"),
            OsStr::new("--out"),
            x.as_os_str(),
        ],
        "at most 100000 in one experiment",
    );
    assert!(!x.exists());
    let run = tmp.path().join("run");
    tiny_run(&run, &[]);
    for (flag, value, message) in [
        (
            "--episodes",
            "1000000000000",
            "at most 10000000 test episodes",
        ),
        ("--perturb", "length=0.2:0.8:1e-300", "at most 1000"),
        ("--perturb", "length=0:1e300:1e-300", "at most 1000"),
    ] {
        refused(
            &[
                OsStr::new("eval"),
                run.as_os_str(),
                OsStr::new(flag),
                OsStr::new(value),
            ],
            message,
        );
    }
}

#[test]
fn negative_numbers_parse_wherever_a_number_is_expected() {
    let tmp = tempfile::tempdir().unwrap();
    for (k, beta) in ["-0.001,0.001", "-1e-3", "-.5"].iter().enumerate() {
        let run = tmp.path().join(format!("r{k}"));
        tiny_run(&run, &["--beta", beta]);
        let config: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(run.join("config.json")).unwrap())
                .unwrap();
        let betas: Vec<f64> = config["agents"]
            .as_array()
            .unwrap()
            .iter()
            .map(|a| a["beta"].as_f64().unwrap())
            .collect();
        let want: Vec<f64> = beta.split(',').map(|b| b.parse().unwrap()).collect();
        assert_eq!(betas[..want.len()], want[..], "{beta}");
    }
    train_refused(
        &["--lr", "-1e-3"],
        "must be positive and finite, got -0.001",
    );
    train_refused(&["--gamma", "-0.5"], "--gamma must be in (0, 1]");
    train_refused(
        &["--reward-scale", "-0"],
        "--reward-scale must be finite and non-zero",
    );
    let x = tmp.path().join("x");
    refused(
        &[
            OsStr::new("experiment"),
            OsStr::new("fig1"),
            OsStr::new("--lrs"),
            OsStr::new("-1e-3,1e-3"),
            OsStr::new("--out"),
            x.as_os_str(),
        ],
        "--lrs: -0.001 is not a positive learning rate",
    );
}

#[test]
fn non_physical_constants_are_refused_and_a_nan_names_its_cause() {
    train_refused(&["--set", "length=1e300"], "at most 1e6 in magnitude");
    train_refused(&["--set", "masscart=1e-300"], "at least 1e-6");
    train_refused(&["--set", "force_mag=-1e7"], "must be positive");
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("run");
    let a = rs_train()
        .args(["--lr", "1e30", "--episodes", "50", "--eval-episodes", "2"])
        .args(["--quiet", "--out"])
        .arg(&run)
        .assert()
        .failure();
    let stderr = String::from_utf8(a.get_output().stderr.clone()).unwrap();
    assert!(stderr.contains("non-finite loss"), "{stderr}");
    assert!(stderr.contains("learning rate 1e30 is large"), "{stderr}");
    assert!(!stderr.contains("  "), "no runs of spaces: {stderr}");
    assert!(!stderr.contains("relative critic loss"), "{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    // the stranded run is restartable: resume starts it from its config (and meets the same
    // NaN, since the run is deterministic)
    let a = rs_train()
        .arg("resume")
        .arg(&run)
        .assert()
        .failure()
        .stderr(predicate::str::contains(
            "starting the run from its config.json",
        ));
    assert_ne!(a.get_output().status.code(), Some(2));
}

#[test]
fn people_read_info_and_help() {
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("run");
    tiny_run(&run, &["--variant", "authors"]);
    let a = rs_train().arg("info").arg(&run).assert().success();
    let stdout = String::from_utf8(a.get_output().stdout.clone()).unwrap();
    for debug in ["Some(", "Variant {", "Ac", "Ndarray"] {
        assert!(!stdout.contains(debug), "{debug} in {stdout}");
    }
    assert!(stdout.contains("time limit 200 steps"), "{stdout}");
    assert!(stdout.contains("terminal value 0 (authors)"), "{stdout}");
    let a = rs_train().args(["train", "--help"]).assert().success();
    let help = String::from_utf8(a.get_output().stdout.clone()).unwrap();
    for name in rs_envs::CartPoleConfig::PARAMS
        .iter()
        .chain(rs_envs::AcrobotConfig::PARAMS)
    {
        assert!(help.contains(name), "--set help lacks {name}");
    }
}

#[test]
fn messages_are_short_and_say_what_is_wrong() {
    let (_, stderr) = probe(&os(&[
        "--set",
        "length=1e-320",
        "--quiet",
        "--out",
        "/nonexistent/x",
    ]));
    let line = stderr.lines().find(|l| l.starts_with("error:")).unwrap();
    assert!(line.len() < 250, "{line}");
    assert!(line.contains("1e-320"), "{line}");
    let big = tempfile::tempdir().unwrap();
    let out = big.path().join("r");
    let mut args = os(&["--reward-scale", "1e308", "--beta", "1", "--episodes", "3"]);
    args.extend([OsStr::new("--quiet"), OsStr::new("--out"), out.as_os_str()]);
    let (_, stderr) = probe(&args);
    assert!(stderr.contains("non-finite loss"), "{stderr}");
    assert!(stderr.lines().all(|l| l.len() < 400), "{stderr}");
    let (code, stderr) = probe(&os(&["--episodes", "-0"]));
    assert_eq!(code, Some(2), "{stderr}");
    assert!(stderr.contains("invalid value '-0'"), "{stderr}");
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("ev");
    tiny_run(&run, &[]);
    let cfg = run.join("config.json");
    let (code, stderr) = probe(&[OsStr::new("eval"), cfg.as_os_str()]);
    assert_eq!(code, Some(2), "{stderr}");
    assert!(
        stderr.contains("is a file; give a run directory"),
        "{stderr}"
    );
    // a run still training before its first checkpoint: said to be running, with its pid
    let live = tmp.path().join("live");
    let mut child = spawn_endless(&live, "0");
    wait_for_rows(&mut child, &live, 2);
    let (code, stderr) = probe(&[OsStr::new("eval"), live.as_os_str()]);
    let _ = child.kill();
    let _ = child.wait();
    assert_eq!(code, Some(2), "{stderr}");
    assert!(
        stderr.contains(&format!("the run is training (pid {})", child.id())),
        "{stderr}"
    );
}

#[test]
fn duplicates_and_flags_that_do_not_apply_are_refused() {
    train_refused(&["--seeds", "1,1,1"], "appears more than once");
    train_refused(&["--beta", "0,0"], "appears more than once");
    train_refused(&["--lr", "1e-3,1e-3"], "appears more than once");
    train_refused(
        &["--hidden", "5", "--hidden", "7"],
        "cannot be used multiple times",
    );
    train_refused(
        &["--beta", "0", "--beta", "1"],
        "cannot be used multiple times",
    );
    train_refused(
        &["--baseline"],
        "--baseline applies to --algo reinforce only",
    );
    let tmp = tempfile::tempdir().unwrap();
    let x = tmp.path().join("x");
    refused(
        &[
            OsStr::new("experiment"),
            OsStr::new("fig1"),
            OsStr::new("--lrs"),
            OsStr::new("1e-3,1e-3"),
            OsStr::new("--out"),
            x.as_os_str(),
        ],
        "--lrs lists 0.001 twice",
    );
    for (bad, why) in [
        ("cartpole=0", "a count must be at least 1"),
        ("pong=3", "unknown environment 'pong'"),
        ("30,40", "two counts for every environment"),
    ] {
        refused(
            &[
                OsStr::new("experiment"),
                OsStr::new("fig1"),
                OsStr::new("--eval-seeds"),
                OsStr::new(bad),
                OsStr::new("--out"),
                x.as_os_str(),
            ],
            why,
        );
    }
}
