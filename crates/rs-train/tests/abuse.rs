//! `rs-train` under abuse: every probe that once crashed, stranded a run or lost a file, kept
//! as a test. Crashes and exit codes (no input may panic: one line and exit 2), stops by
//! signal, kills at every point of a checkpoint save, concurrent writers, retention and
//! never deleting or overwriting what the program did not write.

mod common;

use common::{actor_weights, rs_train, short_run, signal, sorted_metrics, spawn, wait_for_rows};
use predicates::prelude::*;
use std::ffi::OsStr;
use std::path::{Path, PathBuf};

/// Run `rs-train ARGS` and expect exit 2, `message` on stderr in one `error:` line (clap adds
/// a usage hint below its own), and no panic.
fn refused(args: &[&OsStr], message: &str) {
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

fn os<'a>(args: &'a [&'a str]) -> Vec<&'a OsStr> {
    args.iter().map(OsStr::new).collect()
}

/// `train ARGS --quiet --out TMP/run`, expected refused with `message`.
fn train_refused(args: &[&str], message: &str) {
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
fn tiny_run(dir: &Path, extra: &[&str]) {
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

fn latest(run: &Path) -> PathBuf {
    let name = std::fs::read_to_string(run.join("checkpoints/latest")).unwrap();
    run.join("checkpoints").join(name.trim())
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

    // a network of another depth
    std::fs::copy(latest(&deep).join("actor.mpk"), ckpt.join("actor.mpk")).unwrap();
    all_commands_but_info(&run, "another env or architecture");
    restore();

    // a truncated network file: this project's message, not Burn's format hint
    let actor = &pristine[0].1;
    std::fs::write(ckpt.join("actor.mpk"), &actor[..actor.len() / 3]).unwrap();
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
    std::fs::write(ckpt.join("actor.mpk"), &corrupt).unwrap();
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
    // The README's reliability figures: `cargo test --release -p rs-train --test abuse -- --nocapture kills`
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
    let quiet = rs_train::train::Output {
        quiet: true,
        ..Default::default()
    };
    rs_train::train::run::<Autodiff<NdArray<f32>>>(&run, &config, None, quiet).unwrap();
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
