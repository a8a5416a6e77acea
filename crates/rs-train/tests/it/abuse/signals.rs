//! Stops by signal and kills at any point: a checkpoint written or the last one kept, the
//! resume bit-identical, closed and full output streams.

use crate::common::{
    actor_weights, latest, os, refused, rs_train, signal, sorted_metrics, spawn, spawn_endless,
    stopped_by, tiny_run, wait_for_rows,
};
use std::ffi::OsStr;
use std::path::Path;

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
        let mut child = spawn_endless(&run, "0");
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
