//! Run files and checkpoints damaged, shortened or edited: refused without a panic, never
//! padded, deleted or overwritten; retention.

use crate::common::{
    all_commands_but_info, copy_tree, json, latest, make_r, probe, refused, rs_train, run_files,
    short_run, tiny_run, tree_bytes, write_json, write_with_digest,
};
use predicates::prelude::*;
use std::ffi::OsStr;
use std::path::Path;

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

/// Found by `experiment all`: in a population of mixed budgets the agents that finished early
/// held every later checkpoint's name at their episode count (`ep-002000`, `.1`, `.2`, …);
/// retention then freed `ep-002000`, the next save took the freed name, sorted oldest, and was
/// pruned at once, so `latest` named a deleted checkpoint. Names now follow the slowest agent
/// still training, a suffix is always one above the largest, and the newest checkpoint is
/// never pruned.
#[test]
fn mixed_budgets_keep_their_newest_checkpoint() {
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
    rs_train::run_dir::train_on(&run, &config, None, quiet).unwrap();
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

#[test]
fn state_json_is_checked_against_config_json() {
    let tmp = tempfile::tempdir().unwrap();
    let r = tmp.path().join("R");
    make_r(&r);
    type Edit = fn(&mut serde_json::Value);
    // the learner's state is checked by rs-agent's one validator (LearnerState::validate), the
    // payload's min_episodes by rs-train: each refusal names its field
    let edits: [(Edit, &str); 10] = [
        (
            |s| s["driver"]["obs"] = serde_json::json!([0.0]),
            "driver.obs has 1 entries, the run's",
        ),
        (
            |s| s["shapes"][0][0][0] = 7.into(),
            "are not those of the config's networks",
        ),
        (
            |s| s["actor_adam"]["time"] = serde_json::json!([]),
            "actor_adam does not match the networks",
        ),
        (
            |s| s["learner_state"] = serde_json::json!([[], []]),
            "the state is not that of the config's algorithm (Ac)",
        ),
        (
            |s| s["min_episodes"] = 3.into(),
            "min_episodes is 3, but the agents' least episodes_done is 4",
        ),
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
