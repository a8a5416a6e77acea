//! End-to-end tests through the `rs-train` binary: the README's quick start, resume
//! equivalence, backend swap, and every bad input (one-line message, exit code 2).

use crate::common::{
    actor_weights, rs_train, short_run, signal, sorted_metrics, spawn, wait_for_rows,
};
use predicates::prelude::*;
use std::ffi::OsStr;
use std::path::Path;

#[test]
fn training_writes_every_file_and_eval_and_info_read_them() {
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("run");
    short_run(&run, &[]);
    for f in [
        "config.json",
        "metrics.csv",
        "summary.json",
        "eval.json",
        "checkpoints/latest",
    ] {
        assert!(run.join(f).exists(), "{f} missing");
    }
    for ep in ["ep-000010", "ep-000020", "ep-000030"] {
        for f in ["actor.mpk", "critic.mpk", "state.json", "config.json"] {
            assert!(
                run.join("checkpoints").join(ep).join(f).exists(),
                "{ep}/{f} missing"
            );
        }
    }
    assert_eq!(
        std::fs::read_to_string(run.join("checkpoints/latest")).unwrap(),
        "ep-000030"
    );
    // one row per agent per episode
    assert_eq!(sorted_metrics(&run).len(), 2 * 30);
    let config: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("config.json")).unwrap()).unwrap();
    assert_eq!(config["backend"], "ndarray");
    assert_eq!(config["agents"].as_array().unwrap().len(), 2);
    assert_eq!(config["exptd_version"], env!("CARGO_PKG_VERSION"));

    rs_train()
        .args(["eval"])
        .arg(&run)
        .args(["--episodes", "50"])
        .assert()
        .success()
        .stdout(predicate::str::contains("CVaR10").and(predicate::str::contains("all")));
    // Each evaluation has its own file, named by its settings; training's eval.json stays.
    let eval: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(run.join("eval-ep-000030-n50-s12345-ndarray.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(eval["episodes"], 50);
    assert_eq!(eval["agents"].as_array().unwrap().len(), 2);
    let trained: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("eval.json")).unwrap()).unwrap();
    assert_eq!(trained["episodes"], 20);

    rs_train()
        .args(["eval"])
        .arg(&run)
        .args(["--episodes", "10", "--perturb", "length=0.2:0.8:0.2"])
        .assert()
        .success();
    let sweep = std::fs::read_to_string(
        run.join("eval-ep-000030-n10-s12345-ndarray-perturb-length=0.2:0.8:0.2.csv"),
    )
    .unwrap();
    assert_eq!(sweep.lines().count(), 1 + 4, "{sweep}");

    rs_train()
        .arg("info")
        .arg(run.join("checkpoints/ep-000020"))
        .assert()
        .success()
        .stdout(predicate::str::contains("cartpole").and(predicate::str::contains("adam steps")));
}

#[test]
fn resume_matches_the_uninterrupted_run() {
    let tmp = tempfile::tempdir().unwrap();
    let (straight, split) = (tmp.path().join("straight"), tmp.path().join("split"));
    let common = [
        "--beta",
        "0.001,0",
        "--seeds",
        "0..2",
        "--eval-episodes",
        "10",
        "--quiet",
        "--checkpoint-every",
        "0",
    ];
    rs_train()
        .args(common)
        .args(["--episodes", "200", "--out"])
        .arg(&straight)
        .assert()
        .success();
    rs_train()
        .args(common)
        .args(["--episodes", "100", "--out"])
        .arg(&split)
        .assert()
        .success();
    rs_train()
        .arg("resume")
        .arg(&split)
        .args(["--episodes", "200", "--quiet"])
        .assert()
        .success();
    assert_eq!(sorted_metrics(&straight), sorted_metrics(&split));
    assert_eq!(sorted_metrics(&split).len(), 4 * 200);
    let a = actor_weights(&straight.join("checkpoints/ep-000200"));
    let b = actor_weights(&split.join("checkpoints/ep-000200"));
    assert_eq!(a, b, "final weights differ");
}

#[test]
fn resume_after_a_mid_run_checkpoint_replays_the_rows_after_it() {
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("run");
    short_run(&run, &[]);
    let before = sorted_metrics(&run);
    // Pretend the run died after its 20-episode checkpoint.
    std::fs::write(run.join("checkpoints/latest"), "ep-000020").unwrap();
    rs_train()
        .arg("resume")
        .arg(&run)
        .arg("--quiet")
        .assert()
        .success();
    assert_eq!(sorted_metrics(&run), before);
}

#[test]
fn a_checkpoint_evaluates_the_same_on_either_backend() {
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("run");
    short_run(&run, &[]);
    let ckpt = run.join("checkpoints/ep-000030");
    // Every test return, agent by agent, of `eval --backend <name> --json`.
    let returns = |dir: &Path, backend: &str| -> Vec<Vec<u64>> {
        let out = rs_train()
            .arg("eval")
            .arg(dir)
            .args([
                "--backend",
                backend,
                "--episodes",
                "200",
                "--seed",
                "7",
                "--json",
            ])
            .assert()
            .success();
        let rep: rs_train::run_files::EvalReport =
            serde_json::from_slice(&out.get_output().stdout).unwrap();
        assert!(rep.agents.iter().all(|a| a.returns.len() == 200));
        (rep.agents.iter())
            .map(|a| a.returns.iter().map(|r| r.to_bits()).collect())
            .collect()
    };
    // Same weights; the two backends' f32 kernels agreed on every sampled action here.
    assert_eq!(returns(&ckpt, "ndarray"), returns(&ckpt, "flex"));

    // And a run trained on flex evaluates on ndarray.
    let flex_run = tmp.path().join("flex");
    short_run(&flex_run, &["--backend", "flex"]);
    rs_train()
        .arg("eval")
        .arg(&flex_run)
        .args(["--backend", "ndarray", "--episodes", "20"])
        .assert()
        .success();
}

fn usage_error(args: &[&str], message: &str) {
    let mut all = args.to_vec();
    all.extend(["--episodes", "2", "--eval-episodes", "2"]);
    crate::common::train_refused(&all, message);
}

#[test]
fn bad_training_flags_exit_2_with_a_message() {
    usage_error(&["--env", "mountaincar"], "invalid value 'mountaincar'");
    usage_error(&["--algo", "ppo"], "invalid value 'ppo'");
    usage_error(&["--gamma", "0"], "--gamma must be in (0, 1]");
    usage_error(&["--gamma", "1.5"], "--gamma must be in (0, 1]");
    usage_error(&["--lr", "0"], "must be positive and finite");
    usage_error(&["--lr=-1e-3"], "must be positive and finite");
    usage_error(&["--lr", "NaN"], "must be positive and finite");
    usage_error(&["--lr-critic", "inf"], "must be positive and finite");
    usage_error(&["--beta", "NaN"], "--beta must be finite");
    usage_error(&["--hidden", "0"], "--hidden sizes must be positive");
    usage_error(&["--seeds", "5..2"], "--seeds");
    usage_error(&["--set", "lenght=0.8"], "unknown parameter 'lenght'");
    usage_error(&["--set", "length=-0.5"], "must be positive");
    usage_error(&["--set", "masspole=abc"], "is not a number");
    usage_error(&["--max-steps", "0"], "--max-steps must be at least 1");
}

#[test]
fn zero_episodes_is_a_usage_error() {
    let tmp = tempfile::tempdir().unwrap();
    rs_train()
        .args(["--episodes", "0", "--quiet", "--out"])
        .arg(tmp.path().join("r"))
        .assert()
        .code(2)
        .stderr(predicate::str::contains("--episodes must be at least 1"));
}

#[test]
fn an_existing_out_directory_is_never_overwritten() {
    let tmp = tempfile::tempdir().unwrap();
    let other = tmp.path().join("notes");
    std::fs::create_dir_all(&other).unwrap();
    std::fs::write(other.join("thesis.tex"), "precious").unwrap();
    rs_train()
        .args(["--episodes", "2", "--quiet", "--out"])
        .arg(&other)
        .assert()
        .code(2)
        .stderr(predicate::str::contains(
            "exists and is not a run directory",
        ));
    assert_eq!(
        std::fs::read_to_string(other.join("thesis.tex")).unwrap(),
        "precious"
    );
    let run = tmp.path().join("run");
    short_run(&run, &[]);
    rs_train()
        .args(["--episodes", "2", "--quiet", "--out"])
        .arg(&run)
        .assert()
        .code(2)
        .stderr(predicate::str::contains("already a run directory"));
}

#[test]
fn bad_checkpoints_exit_2_with_a_message() {
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("run");
    short_run(&run, &[]);
    let expect = |args: Vec<&std::ffi::OsStr>, message: &str| {
        let a = rs_train()
            .args(args)
            .assert()
            .code(2)
            .stderr(predicate::str::contains(message));
        let stderr = String::from_utf8(a.get_output().stderr.clone()).unwrap();
        assert!(!stderr.contains("panicked"), "{stderr}");
    };
    let missing = tmp.path().join("nowhere");
    expect(
        vec!["eval".as_ref(), missing.as_os_str()],
        "no such run directory",
    );
    expect(
        vec!["resume".as_ref(), missing.as_os_str()],
        "no such run directory",
    );
    expect(
        vec!["info".as_ref(), tmp.path().as_os_str()],
        "not a run directory",
    );

    // truncated state.json
    let ckpt = run.join("checkpoints/ep-000010");
    let state = std::fs::read(ckpt.join("state.json")).unwrap();
    std::fs::write(ckpt.join("state.json"), &state[..state.len() / 2]).unwrap();
    expect(
        vec!["eval".as_ref(), ckpt.as_os_str()],
        "truncated or corrupt",
    );

    // corrupt actor.mpk: its digest differs; with the digest forged, it is no record
    let ckpt = run.join("checkpoints/ep-000020");
    std::fs::write(ckpt.join("actor.mpk"), b"not a messagepack record").unwrap();
    expect(
        vec!["eval".as_ref(), ckpt.as_os_str()],
        "its SHA-256 is not",
    );
    crate::common::write_with_digest(&ckpt, "actor.mpk", b"not a messagepack record");
    expect(vec!["eval".as_ref(), ckpt.as_os_str()], "cannot read");

    // a checkpoint of another environment's network in this run's checkpoint
    let acro = tmp.path().join("acro");
    rs_train()
        .args([
            "--env",
            "acrobot",
            "--seeds",
            "0..2",
            "--episodes",
            "1",
            "--eval-episodes",
            "1",
        ])
        .args(["--checkpoint-every", "0", "--quiet", "--out"])
        .arg(&acro)
        .assert()
        .success();
    let ckpt = run.join("checkpoints/ep-000030");
    crate::common::write_with_digest(
        &ckpt,
        "actor.mpk",
        &std::fs::read(acro.join("checkpoints/ep-000001/actor.mpk")).unwrap(),
    );
    expect(
        vec!["eval".as_ref(), ckpt.as_os_str()],
        "another env or architecture",
    );
    expect(
        vec!["resume".as_ref(), run.as_os_str()],
        "another env or architecture",
    );
}

#[test]
fn eval_rejects_bad_physics() {
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("run");
    short_run(&run, &[]);
    let expect = |extra: &[&str], message: &str| {
        rs_train()
            .arg("eval")
            .arg(&run)
            .args(extra)
            .assert()
            .code(2)
            .stderr(predicate::str::contains(message));
    };
    expect(&["--set", "link_length_1=1.3"], "unknown parameter");
    expect(&["--set", "masscart=0"], "must be positive");
    expect(&["--perturb", "length=0.8:0.2:0.1"], "START <= STOP");
    expect(&["--perturb", "length=0.0:0.4:0.2"], "must be positive");
    expect(&["--episodes", "0"], "--episodes must be at least 1");
}

/// Ctrl-C (SIGINT) during training writes a checkpoint, prints the resume command and exits
/// non-zero; the run then resumes.
#[cfg(unix)]
#[test]
fn ctrl_c_checkpoints_and_prints_the_resume_command() {
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("run");
    let bin = assert_cmd::cargo::cargo_bin("rs-train");
    let mut child = std::process::Command::new(bin)
        .args([
            "--episodes",
            "1000000",
            "--checkpoint-every",
            "0",
            "--quiet",
            "--out",
        ])
        .arg(&run)
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // Wait until training is under way (metrics.csv has rows), then interrupt.
    let t0 = std::time::Instant::now();
    while std::fs::read_to_string(run.join("metrics.csv")).map_or(0, |s| s.lines().count()) < 5 {
        if t0.elapsed().as_secs() > 60 {
            child.kill().unwrap();
            panic!("training did not start");
        }
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    let status = std::process::Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(status.success());
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8(out.stderr).unwrap();
    assert_eq!(out.status.code(), Some(130), "{stderr}");
    assert!(stderr.contains("rs-train resume"), "{stderr}");
    let latest = std::fs::read_to_string(run.join("checkpoints/latest")).unwrap();
    assert!(
        run.join("checkpoints")
            .join(latest)
            .join("state.json")
            .exists()
    );
    rs_train().arg("info").arg(&run).assert().success();
}

/// SIGTERM to an experiment with two workers, whose populations train in worker processes of
/// their own: each population writes a checkpoint, the experiment prints one resume command and
/// exits 143, no worker is left running, and the re-run finishes with the metrics of a run that
/// was not stopped.
#[cfg(unix)]
#[test]
fn sigterm_stops_an_experiments_worker_processes_and_it_resumes() {
    let tmp = tempfile::tempdir().unwrap();
    let args = |out: &Path| {
        let mut a: Vec<String> = [
            "experiment",
            "fig1",
            "--seeds",
            "2",
            "--eval-seeds",
            "2",
            "--lrs",
            "7e-4",
            "--episodes",
            "2000",
            "--eval-episodes",
            "3",
            "--stage",
            "tune",
            "--workers",
            "2",
            "--quiet",
            "--out",
        ]
        .map(String::from)
        .to_vec();
        a.push(out.display().to_string());
        a
    };
    let (run, whole) = (tmp.path().join("run"), tmp.path().join("whole"));
    let run_args = args(&run);
    let mut child = spawn(&run_args.iter().map(OsStr::new).collect::<Vec<_>>());
    let pops = |dir: &Path| -> Vec<std::path::PathBuf> {
        let mut v: Vec<_> = std::fs::read_dir(dir)
            .map(|d| {
                d.map(|e| e.unwrap().path())
                    .filter(|p| p.is_dir())
                    .collect()
            })
            .unwrap_or_default();
        v.sort();
        v
    };
    // Both populations under way, then the experiment (not its workers) is stopped.
    let t0 = std::time::Instant::now();
    while pops(&run).len() < 2 {
        assert!(t0.elapsed().as_secs() < 60, "the populations did not start");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    for pop in pops(&run) {
        wait_for_rows(&mut child, &pop, 5);
    }
    signal(&child, "-TERM");
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8(out.stderr).unwrap();
    assert_eq!(out.status.code(), Some(143), "{stderr}");
    assert_eq!(stderr.matches("Continue with").count(), 1, "{stderr}");
    assert!(!stderr.contains("--worker-population"), "{stderr}");
    for pop in pops(&run) {
        assert!(
            pop.join("checkpoints/latest").is_file(),
            "{}",
            pop.display()
        );
        assert!(
            !pop.join("summary.json").exists(),
            "{} finished",
            pop.display()
        );
    }
    let ps = std::process::Command::new("pgrep")
        .args(["-f", run.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(ps.stdout.is_empty(), "workers left running");
    // The same command again finishes; its metrics are those of an uninterrupted run.
    rs_train().args(args(&run)).assert().success();
    rs_train().args(args(&whole)).assert().success();
    let (a, b) = (pops(&run), pops(&whole));
    assert_eq!(a.len(), 2);
    for (a, b) in a.iter().zip(&b) {
        assert_eq!(
            std::fs::read(a.join("metrics.csv")).unwrap(),
            std::fs::read(b.join("metrics.csv")).unwrap(),
            "{}",
            a.display()
        );
    }
}

/// A tiny preset end to end: shards 1/2 and 2/2 together train exactly the agents of the
/// unsharded run, with the same results; a re-run skips finished populations.
#[test]
fn experiment_shards_partition_the_preset() {
    let tmp = tempfile::tempdir().unwrap();
    let command = |out: &Path, extra: &[&str]| {
        let mut c = rs_train();
        c.args(["experiment", "fig1", "--seeds", "2", "--eval-seeds", "2"])
            .args([
                "--lrs",
                "3e-4,7e-4",
                "--episodes",
                "5",
                "--eval-episodes",
                "3",
                "--perturb-episodes",
                "3",
            ])
            .args(["--quiet", "--out"])
            .arg(out)
            .args(extra);
        c
    };
    let run = |out: &Path, extra: &[&str]| {
        command(out, extra).assert().success();
    };
    // The evaluation agents of a directory: seed, β, rate, test mean (both stages test their
    // agents; the tuning stage's tests are compared with the published code's).
    let agents_of = |out: &Path| -> Vec<String> {
        let mut rows = Vec::new();
        for entry in std::fs::read_dir(out).unwrap() {
            let dir = entry.unwrap().path();
            if !dir.is_dir() || dir.file_name().is_some_and(|n| n == "report") {
                continue;
            }
            let name = dir.file_name().unwrap().to_string_lossy().to_string();
            assert!(
                dir.join("eval.json").exists(),
                "{name}: every population tests"
            );
            if !name.starts_with("eval-") {
                continue;
            }
            let eval: serde_json::Value =
                serde_json::from_str(&std::fs::read_to_string(dir.join("eval.json")).unwrap())
                    .unwrap();
            for a in eval["agents"].as_array().unwrap() {
                assert!(
                    a["seed"].as_u64().unwrap() >= 2,
                    "evaluation seeds follow the tuning seeds"
                );
                rows.push(format!(
                    "{} {} {} {}",
                    a["seed"], a["beta"], a["lr_actor"], a["summary"]["mean"]
                ));
            }
        }
        rows.sort();
        rows
    };
    let (whole, parts) = (tmp.path().join("whole"), tmp.path().join("parts"));
    run(&whole, &[]);
    let parts2 = tmp.path().join("parts2");
    // A sharded experiment runs its stages one after the other.
    rs_train()
        .args(["experiment", "fig1", "--shard", "1/2", "--out"])
        .arg(&parts)
        .assert()
        .code(2)
        .stderr(predicate::str::contains("--stage tune"));
    run(&parts, &["--shard", "1/2", "--stage", "tune"]);
    run(&parts2, &["--shard", "2/2", "--stage", "tune"]);
    let tuned = [parts.to_str().unwrap(), parts2.to_str().unwrap()];
    // The evaluation stage needs every shard's tuning: one shard alone is refused.
    command(
        &parts,
        &["--shard", "1/2", "--stage", "eval", "--tuned", tuned[0]],
    )
    .assert()
    .code(2)
    .stderr(predicate::str::contains("incomplete experiment"));
    run(
        &parts,
        &[
            "--shard", "1/2", "--stage", "eval", "--tuned", tuned[0], tuned[1],
        ],
    );
    run(
        &parts2,
        &[
            "--shard", "2/2", "--stage", "eval", "--tuned", tuned[0], tuned[1],
        ],
    );
    let mut sharded = agents_of(&parts);
    sharded.extend(agents_of(&parts2));
    sharded.sort();
    let unsharded = agents_of(&whole);
    assert_eq!(unsharded.len(), 3 * 2);
    // Agents are independent, so a shard's agents match the unsharded run's exactly.
    assert_eq!(sharded, unsharded);
    // Re-running a finished experiment trains nothing again.
    let before = std::fs::read_to_string(whole.join("jobs-eval.json")).unwrap();
    run(&whole, &[]);
    assert_eq!(
        std::fs::read_to_string(whole.join("jobs-eval.json")).unwrap(),
        before
    );
    rs_train()
        .args(["experiment", "fig9", "--out"])
        .arg(tmp.path().join("x"))
        .assert()
        .code(2)
        .stderr(predicate::str::contains("unknown preset"));
    rs_train()
        .args(["experiment", "fig1", "--shard", "3/2", "--out"])
        .arg(tmp.path().join("x"))
        .assert()
        .code(2);
}

#[test]
fn train_from_a_config_file_repeats_the_run_and_flags_override_it() {
    let tmp = tempfile::tempdir().unwrap();
    let first = tmp.path().join("first");
    short_run(&first, &["--hidden", "8", "--gamma", "0.95"]);
    let config = first.join("config.json");
    let read = |dir: &Path| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(dir.join("config.json")).unwrap()).unwrap()
    };
    // The same file again: the same configuration and the same episodes, bit for bit.
    let again = tmp.path().join("again");
    rs_train()
        .args(["train", "--quiet", "--config"])
        .arg(&config)
        .arg("--out")
        .arg(&again)
        .assert()
        .success();
    assert_eq!(read(&first), read(&again));
    assert_eq!(sorted_metrics(&first), sorted_metrics(&again));
    // Flags given override the file; everything else is the file's (not the defaults).
    let edited = tmp.path().join("edited");
    rs_train()
        .args(["--quiet", "--episodes", "12", "--beta", "-0.01", "--config"])
        .arg(&config)
        .arg("--out")
        .arg(&edited)
        .assert()
        .success();
    let (a, b) = (read(&first), read(&edited));
    assert_eq!(b["episodes"], 12);
    assert_eq!(b["hidden"], a["hidden"]);
    assert_eq!(b["gamma"], a["gamma"]);
    assert_eq!(b["eval_episodes"], a["eval_episodes"]);
    // --beta rebuilt the population from the flags: one agent, seed 0, β = −0.01.
    assert_eq!(b["agents"].as_array().unwrap().len(), 1);
    assert_eq!(b["agents"][0]["beta"], -0.01);
    // A missing or foreign file is a usage error.
    rs_train()
        .args(["--config", "/nonexistent/config.json"])
        .assert()
        .code(2)
        .stderr(predicate::str::contains(
            "--config /nonexistent/config.json",
        ));
    let bad = tmp.path().join("bad.json");
    std::fs::write(&bad, "{\"episodes\": 3}").unwrap();
    rs_train()
        .arg("--config")
        .arg(&bad)
        .assert()
        .code(2)
        .stderr(predicate::str::contains("not a run's config.json"));
}

/// A truncated `optimizer.mpk` (Adam's moments, format 2) is refused by `resume`, naming the
/// file, and does not matter to `eval`, which reads only the actor. (That a format-1
/// checkpoint, moments in `state.json`, resumes like a format-2 one is the umbrella crate's
/// `interop` test, beside the library's `Trainer`.)
#[test]
fn a_truncated_optimizer_record_is_refused_by_resume_not_by_eval() {
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("run");
    short_run(&run, &[]);
    let ckpt = run.join("checkpoints").join("ep-000030");
    let bytes = std::fs::read(ckpt.join("optimizer.mpk")).unwrap();
    std::fs::write(ckpt.join("optimizer.mpk"), &bytes[..bytes.len() / 2]).unwrap();
    rs_train()
        .args(["resume"])
        .arg(&run)
        .args(["--episodes", "40", "--quiet"])
        .assert()
        .code(2)
        .stderr(predicate::str::contains("optimizer.mpk"));
    rs_train()
        .arg("eval")
        .arg(&run)
        .args(["--episodes", "3"])
        .assert()
        .success();
}
