//! `rs-train` under abuse: every probe that once crashed, stranded a run or lost a file, kept
//! as a test. Crashes and exit codes (no input may panic: one line and exit 2), stops by
//! signal, kills at every point of a checkpoint save, concurrent writers, retention and
//! never deleting or overwriting what the program did not write.

use crate::common::{
    actor_weights, latest, os, refused, rs_train, short_run, signal, sorted_metrics, spawn,
    tiny_run, train_refused, wait_for_rows, write_with_digest,
};
use predicates::prelude::*;
use std::ffi::OsStr;
use std::path::{Path, PathBuf};

/// The first population directory of an experiment, once it exists.
fn first_population(exp: &Path) -> PathBuf {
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
fn broken_checkpoints_are_refused_never_panic() {
    let tmp = tempfile::tempdir().unwrap();
    let (run, deep) = (tmp.path().join("run"), tmp.path().join("deep"));
    tiny_run(&run, &[]);
    tiny_run(&deep, &["--hidden", "16,16"]);
    let ckpt = latest(&run);
    let pristine: Vec<(String, Vec<u8>)> = ["actor.mpk", "state.json"]
        .iter()
        .map(|f| (f.to_string(), std::fs::read(ckpt.join(f)).unwrap()))
        .collect();
    let restore = || {
        for (f, b) in &pristine {
            std::fs::write(ckpt.join(f), b).unwrap();
        }
    };
    let all_commands = |message: &str| {
        for cmd in ["eval", "resume", "info"] {
            refused(&[OsStr::new(cmd), run.as_os_str()], message);
        }
    };

    // a network of another depth: refused by its digest, and with the digest forged, by
    // its shapes
    let deep_actor = std::fs::read(latest(&deep).join("actor.mpk")).unwrap();
    std::fs::write(ckpt.join("actor.mpk"), &deep_actor).unwrap();
    all_commands_but_info(&run, "its SHA-256 is not the one state.json records");
    write_with_digest(&ckpt, "actor.mpk", &deep_actor);
    all_commands_but_info(&run, "another env or architecture");
    restore();

    // a truncated network file: this project's message, not Burn's format hint
    let actor = &pristine[0].1;
    write_with_digest(&ckpt, "actor.mpk", &actor[..actor.len() / 3]);
    let a = rs_train().arg("eval").arg(&run).assert().code(2);
    let stderr = String::from_utf8(a.get_output().stderr.clone()).unwrap();
    assert!(stderr.contains("not a complete network record"), "{stderr}");
    assert!(!stderr.contains("0.14"), "{stderr}");

    // a corrupted size field: a byte string claiming 65535 bytes
    let mut corrupt = actor.clone();
    let at = corrupt
        .windows(6)
        .position(|w| w == b"\xa5bytes")
        .expect("a tensor's bytes")
        + 6;
    assert!([0xc4, 0xc5, 0xc6].contains(&corrupt[at]), "a bin marker");
    corrupt[at] = 0xc5;
    corrupt[at + 1] = 0xff;
    corrupt[at + 2] = 0xff;
    write_with_digest(&ckpt, "actor.mpk", &corrupt);
    all_commands_but_info(&run, "runs past the end of the file");
    restore();

    // state.json: a missing progress entry, another algorithm, unknown versions
    let state: serde_json::Value = serde_json::from_slice(&pristine[1].1).unwrap();
    type Edit = Box<dyn Fn(&mut serde_json::Value)>;
    let edits: Vec<(Edit, &str)> = vec![
        (
            Box::new(|s| {
                s["driver"]["progress"].as_array_mut().unwrap().pop();
            }),
            "driver.progress has 1 entries",
        ),
        (
            Box::new(|s| s["config"]["algo"] = "reinforce".into()),
            "not that of the config's algorithm",
        ),
        (
            Box::new(|s| s["format"] = 99.into()),
            "checkpoint format version 99",
        ),
        (
            Box::new(|s| s["config"]["exptd_version"] = "9.9.0".into()),
            "written by exptd \"9.9.0\"",
        ),
        (
            Box::new(|s| s["config"]["hidden"] = serde_json::json!([8])),
            "parameter shapes",
        ),
    ];
    for (edit, message) in edits {
        let mut s = state.clone();
        edit(&mut s);
        std::fs::write(ckpt.join("state.json"), serde_json::to_vec(&s).unwrap()).unwrap();
        all_commands(message);
    }
    restore();
    // config.json of the run edited to another algorithm: the checkpoint does not belong
    let config_path = run.join("config.json");
    let config = std::fs::read_to_string(&config_path).unwrap();
    std::fs::write(&config_path, config.replace("\"ac\"", "\"reinforce\"")).unwrap();
    all_commands("its algorithm differs");
    std::fs::write(&config_path, config).unwrap();
    rs_train().arg("info").arg(&run).assert().success();
}

/// `eval` and `resume` (`info` reads no network file).
fn all_commands_but_info(run: &Path, message: &str) {
    for cmd in ["eval", "resume"] {
        refused(&[OsStr::new(cmd), run.as_os_str()], message);
    }
}

#[cfg(unix)]
#[test]
fn a_closed_stdout_is_a_quiet_exit() {
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("run");
    tiny_run(&run, &[]);
    let new_run = tmp.path().join("new");
    let new = new_run.to_string_lossy().into_owned();
    let runs = run.to_string_lossy().into_owned();
    for args in [
        vec!["eval", &runs, "--episodes", "3"],
        vec!["eval", &runs, "--episodes", "3", "--json"],
        vec!["info", &runs],
        vec![
            "--episodes",
            "2",
            "--eval-episodes",
            "2",
            "--json",
            "--out",
            &new,
        ],
    ] {
        let mut child = std::process::Command::new(assert_cmd::cargo::cargo_bin("rs-train"))
            .args(&args)
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        // Close the reading end at once, before the program prints anything.
        drop(child.stdout.take());
        let out = child.wait_with_output().unwrap();
        let stderr = String::from_utf8(out.stderr).unwrap();
        assert_eq!(out.status.code(), Some(0), "{args:?}: {stderr}");
        assert!(!stderr.contains("panicked"), "{args:?}: {stderr}");
    }
    // the files are the product: written in full although nobody read the output
    assert!(new_run.join("summary.json").exists());
}

#[test]
fn output_paths_that_cannot_be_used_exit_2() {
    let tmp = tempfile::tempdir().unwrap();
    let file = tmp.path().join("a-file");
    std::fs::write(&file, "x").unwrap();
    let experiment = |out: &Path, message: &str| {
        refused(
            &[
                OsStr::new("experiment"),
                OsStr::new("fig1"),
                OsStr::new("--seeds"),
                OsStr::new("1"),
                OsStr::new("--out"),
                out.as_os_str(),
            ],
            message,
        );
    };
    experiment(Path::new("/proc/x"), "cannot create --out /proc/x");
    experiment(&file, "is a file, not a directory");
    // a non-empty directory that is not an experiment is never written into
    let notes = tmp.path().join("notes");
    std::fs::create_dir(&notes).unwrap();
    std::fs::write(notes.join("thesis.tex"), "precious").unwrap();
    experiment(&notes, "is not an experiment directory");
    assert_eq!(std::fs::read_dir(&notes).unwrap().count(), 1);
    // a jobs.json that is not an experiment's
    let other = tmp.path().join("other");
    std::fs::create_dir(&other).unwrap();
    std::fs::write(other.join("jobs.json"), "{\"jobs\": 3}").unwrap();
    experiment(&other, "not the jobs.json of an rs-train experiment");
    assert_eq!(
        std::fs::read_to_string(other.join("jobs.json")).unwrap(),
        "{\"jobs\": 3}"
    );
    // report --out
    let exp = tmp.path().join("exp");
    rs_train()
        .args(["experiment", "fig1", "--seeds", "1", "--lrs", "1e-3"])
        .args([
            "--episodes",
            "2",
            "--eval-episodes",
            "2",
            "--perturb-episodes",
            "2",
            "--quiet",
            "--out",
        ])
        .arg(&exp)
        .assert()
        .success();
    for (out, message) in [
        (Path::new("/proc/x"), "cannot create --out /proc/x"),
        (file.as_path(), "is a file, not a directory"),
    ] {
        refused(
            &[
                OsStr::new("report"),
                exp.as_os_str(),
                OsStr::new("--out"),
                out.as_os_str(),
            ],
            message,
        );
    }
    // a train --out that is a file
    refused(
        &[
            OsStr::new("--episodes"),
            OsStr::new("2"),
            OsStr::new("--out"),
            file.as_os_str(),
        ],
        "is a file, not a directory",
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
fn a_run_stopped_before_its_first_checkpoint_resumes_from_its_config() {
    let tmp = tempfile::tempdir().unwrap();
    let (straight, killed) = (tmp.path().join("straight"), tmp.path().join("killed"));
    let args = [
        "--seeds",
        "0..2",
        "--episodes",
        "12",
        "--eval-episodes",
        "5",
        "--quiet",
        "--out",
    ];
    rs_train().args(args).arg(&straight).assert().success();
    rs_train()
        .args(args)
        .arg(&killed)
        .env("EXPTD_CRASH_AT", "episode-7")
        .assert()
        .failure();
    assert!(!killed.join("checkpoints/latest").exists());
    refused(
        &[OsStr::new("eval"), killed.as_os_str()],
        "no checkpoint yet",
    );
    refused(
        &[OsStr::new("--out"), killed.as_os_str()],
        "already a run directory; continue it with `rs-train resume",
    );
    rs_train()
        .arg("resume")
        .arg(&killed)
        .arg("--quiet")
        .assert()
        .success();
    assert_eq!(sorted_metrics(&straight), sorted_metrics(&killed));
    assert_eq!(
        actor_weights(&latest(&straight)),
        actor_weights(&latest(&killed))
    );
}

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

/// Kill a run at every point of a checkpoint save (and between checkpoints, with rows of
/// `metrics.csv` written after the last one); `resume` continues bit-identically each time.
#[test]
fn kills_at_every_point_of_a_save_lose_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    let args = |dir: &Path| -> Vec<std::ffi::OsString> {
        let mut v: Vec<std::ffi::OsString> = [
            "--beta",
            "0.001,0",
            "--episodes",
            "24",
            "--eval-episodes",
            "5",
            "--checkpoint-every",
            "8",
            "--keep-checkpoints",
            "2",
            "--quiet",
            "--out",
        ]
        .iter()
        .map(Into::into)
        .collect();
        v.push(dir.into());
        v
    };
    let straight = tmp.path().join("straight");
    rs_train().args(args(&straight)).assert().success();
    let want_metrics = sorted_metrics(&straight);
    let want_weights = actor_weights(&latest(&straight));
    let want_eval = std::fs::read(straight.join("eval.json")).unwrap();
    let mut faults = 0;
    for point in [
        "checkpoint-files",
        "checkpoint-renamed",
        "checkpoint-latest",
        "episode-4",
        "episode-13",
    ] {
        let run = tmp.path().join(point);
        rs_train()
            .args(args(&run))
            .env("EXPTD_CRASH_AT", point)
            .assert()
            .failure();
        faults += 1;
        // resume until done: a crash point fires in the resumed run too, once per save
        let mut tries = 0;
        loop {
            tries += 1;
            let status = rs_train()
                .arg("resume")
                .arg(&run)
                .arg("--quiet")
                .env("EXPTD_CRASH_AT", if tries < 3 { point } else { "" })
                .output()
                .unwrap()
                .status;
            if status.success() {
                break;
            }
            faults += 1;
            assert!(tries < 4, "{point}: resume keeps failing");
        }
        assert_eq!(sorted_metrics(&run), want_metrics, "{point}");
        assert!(
            run.join("checkpoints/latest").exists(),
            "{point}: latest repaired"
        );
        assert_eq!(actor_weights(&latest(&run)), want_weights, "{point}");
        let eval: serde_json::Value =
            serde_json::from_slice(&std::fs::read(run.join("eval.json")).unwrap()).unwrap();
        let mut want: serde_json::Value = serde_json::from_slice(&want_eval).unwrap();
        want["checkpoint"] = eval["checkpoint"].clone();
        assert_eq!(eval, want, "{point}");
    }
    assert!(faults >= 5);
    // docs/cli.md's reliability figures: `cargo test --release -p rs-train --test it -- --nocapture abuse::kills`
    println!("faults injected: {faults} crashes at 5 points; runs lost: 0");
}

/// SIGKILL at arbitrary moments of a real run, then `resume`: the same rows and weights.
#[cfg(unix)]
#[test]
fn sigkill_mid_run_then_resume_is_bit_identical() {
    let tmp = tempfile::tempdir().unwrap();
    let flags = [
        "--seeds",
        "0..2",
        "--episodes",
        "400",
        "--eval-episodes",
        "5",
        "--checkpoint-every",
        "25",
        "--quiet",
        "--out",
    ];
    let straight = tmp.path().join("straight");
    rs_train().args(flags).arg(&straight).assert().success();
    let run = tmp.path().join("run");
    let mut all = os(&flags);
    all.push(run.as_os_str());
    let mut child = spawn(&all);
    for rows in [100, 400] {
        wait_for_rows(&mut child, &run, rows);
        signal(&child, "-9");
        let _ = child.wait();
        child = spawn(&[OsStr::new("resume"), run.as_os_str(), OsStr::new("--quiet")]);
    }
    assert!(child.wait().unwrap().success());
    assert_eq!(sorted_metrics(&run), sorted_metrics(&straight));
    assert_eq!(
        actor_weights(&latest(&run)),
        actor_weights(&latest(&straight))
    );
}

#[cfg(unix)]
#[test]
fn sigterm_and_sighup_checkpoint_like_ctrl_c() {
    for (sig, code) in [("-TERM", 143), ("-HUP", 129)] {
        let tmp = tempfile::tempdir().unwrap();
        let run = tmp.path().join("run");
        let mut child = spawn(&[
            OsStr::new("--episodes"),
            OsStr::new("1000000"),
            OsStr::new("--checkpoint-every"),
            OsStr::new("0"),
            OsStr::new("--quiet"),
            OsStr::new("--out"),
            run.as_os_str(),
        ]);
        wait_for_rows(&mut child, &run, 5);
        signal(&child, sig);
        let out = child.wait_with_output().unwrap();
        let stderr = String::from_utf8(out.stderr).unwrap();
        assert_eq!(out.status.code(), Some(code), "{stderr}");
        assert!(
            stderr.contains("Continue with: rs-train resume"),
            "{stderr}"
        );
        assert!(latest(&run).join("state.json").exists());
    }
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

#[cfg(unix)]
#[test]
fn one_writer_per_run_and_a_stale_lock_does_not_block() {
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("run");
    let mut first = spawn(&[
        OsStr::new("--episodes"),
        OsStr::new("1000000"),
        OsStr::new("--checkpoint-every"),
        OsStr::new("3"),
        OsStr::new("--quiet"),
        OsStr::new("--out"),
        run.as_os_str(),
    ]);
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
fn resume_never_deletes_or_rewrites_what_it_did_not_write() {
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("run");
    short_run(&run, &[]);
    let ckpt = latest(&run);
    std::fs::write(ckpt.join("notes.txt"), "mine").unwrap();
    rs_train()
        .arg("eval")
        .arg(&ckpt)
        .args(["--episodes", "3", "--perturb", "length=0.4:0.6:0.2"])
        .assert()
        .success();
    let before: Vec<_> = std::fs::read_dir(&ckpt)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(before.len(), 5 + 1 + 2, "{before:?}");
    let config = std::fs::read(run.join("config.json")).unwrap();
    // a finished run resumed: nothing to train, the checkpoint is kept as it is
    rs_train()
        .arg("resume")
        .arg(&run)
        .arg("--quiet")
        .assert()
        .success();
    assert_eq!(latest(&run), ckpt);
    assert_eq!(
        std::fs::read_to_string(ckpt.join("notes.txt")).unwrap(),
        "mine"
    );
    let after: Vec<_> = std::fs::read_dir(&ckpt)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(before, after);
    // a budget below what was trained is refused and config.json stays as it was
    refused(
        &[
            OsStr::new("resume"),
            run.as_os_str(),
            OsStr::new("--episodes"),
            OsStr::new("3"),
        ],
        "below what the run has trained (30 episodes)",
    );
    assert_eq!(std::fs::read(run.join("config.json")).unwrap(), config);
    // evaluations never overwrite each other nor training's eval.json
    let trained = std::fs::read(run.join("eval.json")).unwrap();
    for seed in ["1", "2"] {
        rs_train()
            .arg("eval")
            .arg(&run)
            .args(["--episodes", "3", "--seed", seed, "--set", "length=0.6"])
            .assert()
            .success();
    }
    for seed in ["1", "2"] {
        assert!(
            run.join(format!("eval-ep-000030-n3-s{seed}-ndarray-length=0.6.json"))
                .exists()
        );
    }
    assert_eq!(std::fs::read(run.join("eval.json")).unwrap(), trained);
}

#[test]
fn checkpoint_retention_keeps_the_newest_and_the_asked_for() {
    let tmp = tempfile::tempdir().unwrap();
    let names = |run: &Path| -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(run.join("checkpoints"))
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| n.starts_with("ep-"))
            .collect();
        v.sort();
        v
    };
    let run = tmp.path().join("run");
    tiny_run(
        &run,
        &[
            "--episodes",
            "12",
            "--checkpoint-every",
            "2",
            "--keep-checkpoints",
            "2",
            "--keep-every",
            "4",
        ],
    );
    assert_eq!(
        names(&run),
        ["ep-000004", "ep-000008", "ep-000010", "ep-000012"]
    );
    // a checkpoint holding a user's file is never pruned
    std::fs::write(run.join("checkpoints/ep-000010/keep-me"), "x").unwrap();
    rs_train()
        .arg("resume")
        .arg(&run)
        .args(["--episodes", "16", "--keep-checkpoints", "1", "--quiet"])
        .assert()
        .success();
    assert_eq!(
        names(&run),
        [
            "ep-000004",
            "ep-000008",
            "ep-000010",
            "ep-000012",
            "ep-000016"
        ]
    );
    let config: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("config.json")).unwrap()).unwrap();
    assert_eq!(config["keep_checkpoints"], 1);
    // the default keeps three
    let default = tmp.path().join("default");
    tiny_run(&default, &["--episodes", "10", "--checkpoint-every", "2"]);
    assert_eq!(names(&default), ["ep-000006", "ep-000008", "ep-000010"]);
}

#[test]
fn a_broken_latest_falls_back_to_the_newest_complete_checkpoint() {
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("run");
    short_run(&run, &[]);
    std::fs::write(run.join("checkpoints/latest"), "ep-000099").unwrap();
    std::fs::remove_file(run.join("checkpoints/ep-000030/state.json")).unwrap();
    rs_train()
        .arg("info")
        .arg(&run)
        .assert()
        .success()
        .stderr(predicate::str::contains(
            "using the newest complete checkpoint",
        ))
        .stdout(predicate::str::contains("ep-000020"));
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

/// A write that fails (here: over the file-size limit, as a full disk would) names the file.
#[cfg(target_os = "linux")]
#[test]
fn a_failed_write_names_its_file() {
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("run");
    let bin = assert_cmd::cargo::cargo_bin("rs-train");
    // ulimit -f counts 512-byte blocks; SIGXFSZ ignored so the write returns an error instead
    let script = format!(
        "trap '' XFSZ; ulimit -f 4; exec '{}' --seeds 0..2 --episodes 5 --eval-episodes 2 \
         --checkpoint-every 1 --quiet --out '{}'",
        bin.display(),
        run.display()
    );
    let out = std::process::Command::new("sh")
        .args(["-c", &script])
        .output()
        .unwrap();
    let stderr = String::from_utf8(out.stderr).unwrap();
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("File too large"), "{stderr}");
    assert!(
        stderr.contains(&format!("writing {}", run.display())),
        "{stderr}"
    );
    assert!(!stderr.contains("panicked"), "{stderr}");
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

/// Found by `experiment all`: in a population of mixed budgets the agents that finished early
/// held every later checkpoint's name at their episode count (`ep-002000`, `.1`, `.2`, …);
/// retention then freed `ep-002000`, the next save took the freed name, sorted oldest, and was
/// pruned at once, so `latest` named a deleted checkpoint. Names now follow the slowest agent
/// still training, a suffix is always one above the largest, and the newest checkpoint is
/// never pruned.
#[test]
fn mixed_budgets_keep_their_newest_checkpoint() {
    use burn::backend::{Autodiff, NdArray};
    use rs_agent::{AgentSpec, EnvKind};
    use rs_train::RunConfig;
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("run");
    std::fs::create_dir(&run).unwrap();
    let short = AgentSpec {
        episodes: Some(2),
        ..AgentSpec::new(0, 0.001, 1e-3)
    };
    let config = RunConfig {
        hidden: vec![8],
        episodes: 6,
        checkpoint_every: 1,
        keep_checkpoints: 2,
        eval_episodes: 2,
        ..RunConfig::paper(
            EnvKind::Cartpole,
            vec![short, AgentSpec::new(1, 0.001, 1e-3)],
        )
    };
    std::fs::write(
        run.join("config.json"),
        serde_json::to_vec_pretty(&config).unwrap(),
    )
    .unwrap();
    let quiet = rs_train::run_dir::Output {
        quiet: true,
        ..Default::default()
    };
    rs_train::run_dir::train::<Autodiff<NdArray<f32>>>(&run, &config, None, quiet).unwrap();
    let mut names: Vec<String> = std::fs::read_dir(run.join("checkpoints"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with("ep-"))
        .collect();
    names.sort();
    assert_eq!(names, ["ep-000005", "ep-000006"]);
    assert_eq!(latest(&run), run.join("checkpoints/ep-000006"));
    let a = rs_train().arg("info").arg(&run).assert().success();
    assert!(a.get_output().stderr.is_empty(), "no fallback warning");
}

// ---------------------------------------------------------------------------------------
// Every file rs-train reads is untrusted: no panic, no write outside the run, no silent damage.
// `R` is the probes' run: 2 agents, 6 episodes, checkpoints at 2 and 4 (the one at 6 removed,
// `latest` back at 4), so `resume` has two episodes left to train.

/// Make `R` in `dir`.
fn make_r(dir: &Path) {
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
fn copy_tree(from: &Path, to: &Path) {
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
fn tree_bytes(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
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
fn probe(args: &[&OsStr]) -> (Option<i32>, String) {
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
fn run_files(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut files = tree_bytes(dir);
    files.retain(|(p, _)| !p.ends_with(".rs-train.lock"));
    files
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap()
}

fn write_json(path: &Path, v: &serde_json::Value) {
    std::fs::write(path, serde_json::to_vec_pretty(v).unwrap()).unwrap();
}

#[test]
fn resume_holds_config_json_to_the_command_lines_checks() {
    let tmp = tempfile::tempdir().unwrap();
    let r = tmp.path().join("R");
    make_r(&r);
    let pristine = json(&r.join("config.json"));
    type Edit = fn(&mut serde_json::Value);
    let edits: [(Edit, &str); 10] = [
        (
            |c| c["hidden"] = serde_json::json!([0]),
            "field hidden sizes must be positive",
        ),
        (
            |c| c["hidden"] = serde_json::json!([]),
            "field hidden sizes must be positive",
        ),
        (
            |c| c["agents"] = serde_json::json!([]),
            "the population is empty",
        ),
        (
            |c| c["eval_episodes"] = 0.into(),
            "field eval_episodes must be at least 1",
        ),
        (
            |c| c["hidden"] = serde_json::json!([100000, 100000]),
            "parameters; at most 50000000",
        ),
        (
            |c| c["eval_episodes"] = serde_json::json!(1_000_000_000_000u64),
            "at most 10000000 test episodes",
        ),
        (
            |c| c["episodes"] = serde_json::json!(1_000_000_000_000_000u64),
            "field episodes 1000000000000000: at most 1000000000 episodes",
        ),
        (
            |c| c["gamma"] = 5.into(),
            "field gamma must be in (0, 1], got 5",
        ),
        (
            |c| c["agents"][0]["lr_actor"] = (-1).into(),
            "field agents[].lr_actor must be positive and finite, got -1",
        ),
        (
            |c| c["episodes"] = 0.into(),
            "field episodes must be at least 1",
        ),
    ];
    // With only config.json (a run stopped before its first checkpoint) and with R's
    // checkpoint: refused before anything is trained or allocated, naming file and field.
    for with_checkpoint in [false, true] {
        for (edit, message) in &edits {
            let run = tmp.path().join("probe");
            let _ = std::fs::remove_dir_all(&run);
            copy_tree(&r, &run);
            if !with_checkpoint {
                std::fs::remove_dir_all(run.join("checkpoints")).unwrap();
            }
            let mut c = pristine.clone();
            edit(&mut c);
            write_json(&run.join("config.json"), &c);
            let before = run_files(&run);
            let (code, stderr) = probe(&[OsStr::new("resume"), run.as_os_str()]);
            assert_eq!(code, Some(2), "{message}: {stderr}");
            assert!(stderr.contains("config.json"), "{stderr}");
            assert!(stderr.contains(message), "{message}: {stderr}");
            assert!(run_files(&run) == before, "{message}: nothing written");
        }
    }
}

#[test]
fn a_short_metrics_csv_is_refused_and_never_padded() {
    let tmp = tempfile::tempdir().unwrap();
    let r = tmp.path().join("R");
    make_r(&r);
    let recorded = json(&r.join("checkpoints/ep-000004/state.json"))["metrics_bytes"]
        .as_u64()
        .unwrap();
    let run = tmp.path().join("probe");
    let fresh = || {
        let _ = std::fs::remove_dir_all(&run);
        copy_tree(&r, &run);
    };
    for len in [recorded - 40, 0] {
        fresh();
        let f = std::fs::OpenOptions::new()
            .write(true)
            .open(run.join("metrics.csv"))
            .unwrap();
        f.set_len(len).unwrap();
        let (code, stderr) = probe(&[OsStr::new("resume"), run.as_os_str()]);
        assert_eq!(code, Some(2), "{stderr}");
        assert!(stderr.contains("rows are missing"), "{stderr}");
        let bytes = std::fs::read(run.join("metrics.csv")).unwrap();
        assert_eq!(bytes.len() as u64, len, "never made longer");
        assert!(!bytes.contains(&0), "no NUL bytes");
    }
    for claimed in [
        serde_json::json!(1_000_000_000_000u64),
        serde_json::json!(u64::MAX),
    ] {
        fresh();
        let len = std::fs::metadata(run.join("metrics.csv")).unwrap().len();
        let path = run.join("checkpoints/ep-000004/state.json");
        let mut s = json(&path);
        s["metrics_bytes"] = claimed.clone();
        write_json(&path, &s);
        let (code, stderr) = probe(&[OsStr::new("resume"), run.as_os_str()]);
        assert_eq!(code, Some(2), "{claimed}: {stderr}");
        assert_eq!(
            std::fs::metadata(run.join("metrics.csv")).unwrap().len(),
            len
        );
    }
}

/// Start `rs-train ARGS`, wait `after` for it to get under way, send `signals` 200 ms apart,
/// and return (exit code, stderr), failing if it is still running 20 s after the first.
fn stopped_by(args: &[&OsStr], after: std::time::Duration, signals: &[&str]) -> (i32, String) {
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

#[cfg(unix)]
#[test]
fn stop_signals_stop_the_final_test_and_eval_promptly_and_the_first_decides() {
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("S");
    let wait = std::time::Duration::from_millis(2500);
    let (code, stderr) = stopped_by(
        &os(&[
            "--seeds",
            "0",
            "--episodes",
            "2",
            "--eval-episodes",
            "5000000",
            "--out",
        ])
        .into_iter()
        .chain([run.as_os_str()])
        .collect::<Vec<_>>(),
        wait,
        &["-INT"],
    );
    assert_eq!(code, 130, "{stderr}");
    assert!(
        stderr.contains("stopped by SIGINT during the final test"),
        "{stderr}"
    );
    assert!(
        stderr.contains("Continue with: rs-train resume"),
        "{stderr}"
    );
    assert!(!run.join("eval.json").exists(), "no partial test results");
    // eval, stopped by TERM; a second TERM and an INT do not change what the first decided
    let (code, stderr) = stopped_by(
        &[
            OsStr::new("eval"),
            run.as_os_str(),
            OsStr::new("--episodes"),
            OsStr::new("5000000"),
        ],
        std::time::Duration::from_millis(1500),
        &["-TERM", "-TERM", "-INT"],
    );
    assert_eq!(code, 143, "{stderr}");
    assert!(
        stderr.contains("stopped by SIGTERM during the test"),
        "{stderr}"
    );
    // training: TERM, TERM, INT exits as TERM
    let run2 = tmp.path().join("T");
    let (code, stderr) = stopped_by(
        &os(&[
            "--episodes",
            "1000000",
            "--checkpoint-every",
            "0",
            "--quiet",
            "--out",
        ])
        .into_iter()
        .chain([run2.as_os_str()])
        .collect::<Vec<_>>(),
        std::time::Duration::from_millis(1500),
        &["-TERM", "-TERM", "-INT"],
    );
    assert_eq!(code, 143, "{stderr}");
    assert!(stderr.contains("stopped by SIGTERM"), "{stderr}");
}

#[cfg(unix)]
#[test]
fn links_in_the_run_directory_are_never_followed() {
    let tmp = tempfile::tempdir().unwrap();
    let r = tmp.path().join("R");
    make_r(&r);
    let victim = tmp.path().join("victim.txt");
    let big: Vec<u8> = (0..588_895u32).map(|i| b'a' + (i % 26) as u8).collect();
    for (file, target) in [
        (".rs-train.lock", "../victim.txt"),
        ("metrics.csv", "../victim.txt"),
    ] {
        std::fs::write(&victim, &big).unwrap();
        let run = tmp.path().join("probe");
        let _ = std::fs::remove_dir_all(&run);
        copy_tree(&r, &run);
        let _ = std::fs::remove_file(run.join(file));
        std::os::unix::fs::symlink(target, run.join(file)).unwrap();
        let (code, stderr) = probe(&[
            OsStr::new("resume"),
            run.as_os_str(),
            OsStr::new("--episodes"),
            OsStr::new("8"),
        ]);
        assert_eq!(code, Some(2), "{file}: {stderr}");
        assert!(stderr.contains("symbolic link"), "{file}: {stderr}");
        assert_eq!(
            std::fs::read(&victim).unwrap(),
            big,
            "{file}: the target is untouched"
        );
    }
}

/// Every file of a run replaced in turn by a link (to a file outside the run), a FIFO and a
/// directory: `eval`, `info` and `resume` exit 0 or 2, never hang, never touch the outside.
#[cfg(unix)]
#[test]
fn every_run_file_replaced_by_a_link_a_fifo_or_a_directory() {
    let tmp = tempfile::tempdir().unwrap();
    let r = tmp.path().join("R");
    make_r(&r);
    let outside = tmp.path().join("outside");
    std::fs::create_dir(&outside).unwrap();
    std::fs::write(outside.join("victim"), b"precious").unwrap();
    std::fs::create_dir(outside.join("dir")).unwrap();
    let files = [
        "config.json",
        "metrics.csv",
        "summary.json",
        "eval.json",
        ".rs-train.lock",
        "checkpoints",
        "checkpoints/latest",
        "checkpoints/ep-000004",
        "checkpoints/ep-000004/state.json",
        "checkpoints/ep-000004/actor.mpk",
        "checkpoints/ep-000004/critic.mpk",
        "checkpoints/ep-000004/optimizer.mpk",
        "checkpoints/ep-000004/config.json",
    ];
    let before = tree_bytes(&outside);
    let mut probes = 0;
    for file in files {
        for kind in ["link", "fifo", "dir"] {
            for cmd in ["info", "eval", "resume"] {
                let run = tmp.path().join("probe");
                let _ = std::fs::remove_dir_all(&run);
                copy_tree(&r, &run);
                let path = run.join(file);
                if path.is_dir() {
                    std::fs::remove_dir_all(&path).unwrap();
                } else {
                    let _ = std::fs::remove_file(&path);
                }
                match kind {
                    "link" => {
                        let target = if file.ends_with("ep-000004") || file == "checkpoints" {
                            outside.join("dir")
                        } else {
                            outside.join("victim")
                        };
                        std::os::unix::fs::symlink(target, &path).unwrap();
                    }
                    "fifo" => {
                        assert!(
                            std::process::Command::new("mkfifo")
                                .arg(&path)
                                .status()
                                .unwrap()
                                .success()
                        );
                    }
                    _ => std::fs::create_dir(&path).unwrap(),
                }
                let mut args = vec![OsStr::new(cmd), run.as_os_str()];
                if cmd == "eval" {
                    args.extend(os(&["--episodes", "2"]));
                }
                let (code, stderr) = probe(&args);
                assert!(
                    matches!(code, Some(0 | 2)),
                    "{cmd} with {file} a {kind}: exit {code:?}: {stderr}"
                );
                assert!(tree_bytes(&outside) == before, "{cmd} with {file} a {kind}");
                probes += 1;
            }
        }
    }
    eprintln!(
        "replaced run files: {probes} probes ({} files x link, FIFO, directory x info, eval, \
         resume); hangs 0, panics 0, files outside the run touched 0",
        files.len()
    );
}

#[cfg(unix)]
#[test]
fn the_resume_hint_is_quoted_for_the_shell() {
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("my runs").join("run 1");
    std::fs::create_dir_all(run.parent().unwrap()).unwrap();
    let mut child = spawn(&[
        OsStr::new("--episodes"),
        OsStr::new("1000000"),
        OsStr::new("--checkpoint-every"),
        OsStr::new("0"),
        OsStr::new("--quiet"),
        OsStr::new("--out"),
        run.as_os_str(),
    ]);
    wait_for_rows(&mut child, &run, 5);
    signal(&child, "-TERM");
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8(out.stderr).unwrap();
    let hint = format!("Continue with: rs-train resume '{}'", run.display());
    assert!(stderr.contains(&hint), "{stderr}");
}

#[test]
fn many_eval_settings_give_a_bounded_file_name_and_the_table_first() {
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("ev");
    tiny_run(&run, &[]);
    let mut args = os(&["eval"]);
    args.push(run.as_os_str());
    args.extend(os(&["--episodes", "2"]));
    for set in [
        "masspole=0.30000000000000004",
        "masscart=1.0000000000000002",
        "length=0.50000000000000011",
        "force_mag=10.000000000000002",
        "tau=0.020000000000000004",
        "gravity=9.8000000000000007",
        "x_threshold=2.4000000000000004",
        "theta_threshold_radians=0.20943951023931956",
    ] {
        args.extend([OsStr::new("--set"), OsStr::new(set)]);
    }
    let a = rs_train().args(&args).assert().success();
    let stdout = String::from_utf8(a.get_output().stdout.clone()).unwrap();
    assert!(stdout.contains("CVaR10"), "{stdout}");
    let names: Vec<String> = std::fs::read_dir(&run)
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with("eval-"))
        .collect();
    assert_eq!(names.len(), 1, "{names:?}");
    assert!(names[0].len() < 200, "{}", names[0]);
    // the settings are in the file
    let rep = json(&run.join(&names[0]));
    assert_eq!(
        rep["env"]["masspole"],
        serde_json::json!(0.30000000000000004)
    );
}

#[cfg(target_os = "linux")]
#[test]
fn a_full_stdout_exits_1_with_a_message() {
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("ev");
    tiny_run(&run, &[]);
    let full = std::fs::File::create("/dev/full").unwrap();
    let out = std::process::Command::new(assert_cmd::cargo::cargo_bin("rs-train"))
        .args(["eval", "--episodes", "20", "--json"])
        .arg(&run)
        .stdout(full)
        .stderr(std::process::Stdio::piped())
        .output()
        .unwrap();
    let stderr = String::from_utf8(out.stderr).unwrap();
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("writing standard output"), "{stderr}");
}

#[test]
fn state_json_is_checked_against_config_json() {
    let tmp = tempfile::tempdir().unwrap();
    let r = tmp.path().join("R");
    make_r(&r);
    type Edit = fn(&mut serde_json::Value);
    let edits: [(Edit, &str); 5] = [
        (
            |s| s["driver"]["envs"][0]["config"]["length"] = 1e300.into(),
            "driver.envs[0]: its constants differ",
        ),
        (
            |s| s["driver"]["envs"][0]["config"]["masscart"] = 0.into(),
            "driver.envs[0]: its constants differ",
        ),
        (|s| s["config"]["env"]["masscart"] = 0.into(), "masscart"),
        (
            |s| s["driver"]["progress"][0]["episodes_done"] = serde_json::json!(u64::MAX),
            "beyond the agent's 6 episodes",
        ),
        (
            |s| {
                s["driver"]["envs"][0]["ready"] = false.into();
                s["driver"]["envs"][0]["rng"] = serde_json::Value::Null;
            },
            "never reset",
        ),
    ];
    for (edit, message) in edits {
        let run = tmp.path().join("probe");
        let _ = std::fs::remove_dir_all(&run);
        copy_tree(&r, &run);
        let path = run.join("checkpoints/ep-000004/state.json");
        let mut s = json(&path);
        edit(&mut s);
        write_json(&path, &s);
        for cmd in ["resume", "eval", "info"] {
            let (code, stderr) = probe(&[OsStr::new(cmd), run.as_os_str()]);
            assert_eq!(code, Some(2), "{cmd} {message}: {stderr}");
            assert!(stderr.contains(message), "{cmd} {message}: {stderr}");
            assert_eq!(
                stderr.lines().filter(|l| l.starts_with("error:")).count(),
                1,
                "{stderr}"
            );
        }
    }
}

#[cfg(unix)]
#[test]
fn latest_may_only_name_a_checkpoint_of_the_run() {
    let tmp = tempfile::tempdir().unwrap();
    let (r, other) = (tmp.path().join("R"), tmp.path().join("other"));
    make_r(&r);
    make_r(&other);
    let other_ckpt = other.join("checkpoints/ep-000004");
    for (how, value) in [
        ("relative", "../../other/checkpoints/ep-000004".to_string()),
        ("absolute", other_ckpt.display().to_string()),
    ] {
        let run = tmp.path().join("probe");
        let _ = std::fs::remove_dir_all(&run);
        copy_tree(&r, &run);
        std::fs::write(run.join("checkpoints/latest"), &value).unwrap();
        let (code, stderr) = probe(&[OsStr::new("info"), run.as_os_str()]);
        assert_eq!(code, Some(0), "{how}: {stderr}");
        assert!(
            stderr.contains("not the name of a checkpoint"),
            "{how}: {stderr}"
        );
        let a = rs_train().arg("info").arg(&run).assert().success();
        let stdout = String::from_utf8(a.get_output().stdout.clone()).unwrap();
        assert!(!stdout.contains("other"), "{how}: {stdout}");
    }
    // a link to /dev/zero, a FIFO: no endless read, no hang
    for special in ["zero", "fifo"] {
        let run = tmp.path().join("probe");
        let _ = std::fs::remove_dir_all(&run);
        copy_tree(&r, &run);
        let latest = run.join("checkpoints/latest");
        std::fs::remove_file(&latest).unwrap();
        if special == "zero" {
            std::os::unix::fs::symlink("/dev/zero", &latest).unwrap();
        } else {
            assert!(
                std::process::Command::new("mkfifo")
                    .arg(&latest)
                    .status()
                    .unwrap()
                    .success()
            );
        }
        let (code, stderr) = probe(&[OsStr::new("info"), run.as_os_str()]);
        assert_eq!(code, Some(0), "{special}: {stderr}");
        assert!(
            stderr.contains("using the newest complete checkpoint"),
            "{stderr}"
        );
    }
}

#[test]
fn damaged_checkpoints_are_refused_without_restart() {
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("run");
    tiny_run(&run, &[]);
    std::fs::remove_file(latest(&run).join("actor.mpk")).unwrap();
    for quiet in [false, true] {
        let mut args = vec![OsStr::new("resume"), run.as_os_str()];
        if quiet {
            args.push(OsStr::new("--quiet"));
        }
        let (code, stderr) = probe(&args);
        assert_eq!(code, Some(2), "{stderr}");
        assert!(stderr.contains("checkpoints are damaged"), "{stderr}");
        assert!(stderr.contains("actor.mpk is missing"), "{stderr}");
        assert!(stderr.contains("--restart"), "{stderr}");
    }
    rs_train()
        .args(["resume", "--restart", "--quiet"])
        .arg(&run)
        .assert()
        .success();
    assert!(run.join("eval.json").exists());
    // `checkpoints` a file: refused at the start, before any training
    let run2 = tmp.path().join("run2");
    tiny_run(&run2, &[]);
    std::fs::remove_dir_all(run2.join("checkpoints")).unwrap();
    std::fs::write(run2.join("checkpoints"), b"x").unwrap();
    let metrics = std::fs::read(run2.join("metrics.csv")).unwrap();
    let (code, stderr) = probe(&[OsStr::new("resume"), run2.as_os_str()]);
    assert_eq!(code, Some(2), "{stderr}");
    assert!(stderr.contains("is not a directory"), "{stderr}");
    assert_eq!(std::fs::read(run2.join("metrics.csv")).unwrap(), metrics);
    // a lock file that is a directory
    let run3 = tmp.path().join("run3");
    tiny_run(&run3, &[]);
    std::fs::remove_file(run3.join(".rs-train.lock")).ok();
    std::fs::create_dir(run3.join(".rs-train.lock")).unwrap();
    let (code, stderr) = probe(&[OsStr::new("resume"), run3.as_os_str()]);
    assert_eq!(code, Some(2), "{stderr}");
    assert!(stderr.contains("is a directory"), "{stderr}");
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
    let mut child = spawn(&[
        OsStr::new("--episodes"),
        OsStr::new("1000000"),
        OsStr::new("--checkpoint-every"),
        OsStr::new("0"),
        OsStr::new("--quiet"),
        OsStr::new("--out"),
        live.as_os_str(),
    ]);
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

/// Every field of a real config.json and state.json, mutated (another type, NaN as text,
/// huge, negative, zero, missing, an extra field): `resume` exits 0 or 2, never panics, never
/// touches a file outside the run, and metrics.csv never grows beyond a straight run's.
#[test]
fn fuzzed_config_and_state_fields_exit_0_or_2() {
    let tmp = tempfile::tempdir().unwrap();
    let r = tmp.path().join("R");
    make_r(&r);
    let rows = |run: &Path| {
        std::fs::read_to_string(run.join("metrics.csv")).map_or(0, |t| t.lines().count())
    };
    let full = {
        let straight = tmp.path().join("straight");
        copy_tree(&r, &straight);
        rs_train()
            .args(["resume", "--quiet"])
            .arg(&straight)
            .assert()
            .success();
        rows(&straight)
    };
    let outside = tmp.path().join("outside");
    std::fs::create_dir(&outside).unwrap();
    std::fs::write(outside.join("victim"), b"precious").unwrap();
    let before = tree_bytes(&outside);

    // every leaf path (arrays: their first element only)
    fn leaves(
        v: &serde_json::Value,
        path: &mut Vec<serde_json::Value>,
        out: &mut Vec<Vec<serde_json::Value>>,
    ) {
        match v {
            serde_json::Value::Object(m) => {
                for (k, x) in m {
                    path.push(k.clone().into());
                    leaves(x, path, out);
                    path.pop();
                }
            }
            serde_json::Value::Array(a) if !a.is_empty() => {
                path.push(0.into());
                leaves(&a[0], path, out);
                path.pop();
            }
            _ => out.push(path.clone()),
        }
    }
    fn at<'a>(
        v: &'a mut serde_json::Value,
        path: &[serde_json::Value],
    ) -> &'a mut serde_json::Value {
        path.iter().fold(v, |v, k| match k {
            serde_json::Value::String(s) => &mut v[s.as_str()],
            k => &mut v[k.as_u64().unwrap() as usize],
        })
    }
    let mutations: [fn(&mut serde_json::Value, &[serde_json::Value]); 7] = [
        |v, p| *at(v, p) = "x".into(),
        |v, p| *at(v, p) = "NaN".into(),
        |v, p| *at(v, p) = 1e308.into(),
        |v, p| *at(v, p) = (-1).into(),
        |v, p| *at(v, p) = 0.into(),
        |v, p| {
            let (last, parent) = p.split_last().unwrap();
            let parent = at(v, parent);
            match (parent, last) {
                (serde_json::Value::Object(m), serde_json::Value::String(k)) => {
                    m.remove(k);
                }
                (serde_json::Value::Array(a), _) => {
                    a.pop();
                }
                _ => {}
            }
        },
        |v, p| {
            let (_, parent) = p.split_last().unwrap();
            if let serde_json::Value::Object(m) = at(v, parent) {
                m.insert("extra_field".into(), 1.into());
            }
        },
    ];
    let (mut probes, mut refused) = (0, 0);
    for file in ["config.json", "checkpoints/ep-000004/state.json"] {
        let pristine = json(&r.join(file));
        let mut paths = Vec::new();
        leaves(&pristine, &mut Vec::new(), &mut paths);
        for (i, path) in paths.iter().enumerate() {
            // two mutations per field, in turn, so that every kind meets every part
            for m in [i % 7, (i + 3) % 7] {
                let run = tmp.path().join("probe");
                let _ = std::fs::remove_dir_all(&run);
                copy_tree(&r, &run);
                let mut v = pristine.clone();
                mutations[m](&mut v, path);
                write_json(&run.join(file), &v);
                let (code, stderr) =
                    probe(&[OsStr::new("resume"), run.as_os_str(), OsStr::new("--quiet")]);
                assert!(
                    matches!(code, Some(0 | 2)),
                    "{file} {path:?} mutation {m}: {code:?} {stderr}"
                );
                let n = rows(&run);
                assert!(
                    n <= full,
                    "{file} {path:?} mutation {m}: metrics.csv grew to {n} rows"
                );
                assert!(
                    tree_bytes(&outside) == before,
                    "{file} {path:?} mutation {m}"
                );
                probes += 1;
                refused += usize::from(code == Some(2));
            }
        }
    }
    assert!(probes > 100, "{probes} probes");
    eprintln!(
        "fuzzed fields: {probes} probes ({refused} refused with exit 2, {} ran to exit 0); \
         panics 0, files outside the run touched 0",
        probes - refused
    );
}
