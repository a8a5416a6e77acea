//! Every file a command reads is guarded, every counter checked, every byte of a run accounted
//! for: each probe that once hung, panicked, wrote outside its run or lost rows, kept as a
//! test. Readers (FIFOs, endless files), tensor records and their digests, `metrics.csv`'s
//! prefix, counters near `u64::MAX`, hard links, the report's inputs and its stop, the
//! experiment's manifests, and a fuzz over an experiment directory's files.

use crate::common::{latest, os, refused, rs_train, tiny_run};
use std::ffi::OsStr;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

/// `mkfifo path`.
fn mkfifo(path: &Path) {
    let _ = std::fs::remove_file(path);
    assert!(
        std::process::Command::new("mkfifo")
            .arg(path)
            .status()
            .unwrap()
            .success()
    );
}

/// Run `rs-train ARGS`, killed (and the test failed) if it runs past 60 s; its exit code and
/// stderr. A panic fails the test.
fn bounded(args: &[&OsStr], env: &[(&str, &str)]) -> (i32, String) {
    let mut child = std::process::Command::new(assert_cmd::cargo::cargo_bin("rs-train"))
        .args(args)
        .envs(env.iter().copied())
        .env("NO_COLOR", "1")
        .stdin(std::process::Stdio::null())
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if t0.elapsed() > Duration::from_secs(60) {
            let _ = child.kill();
            panic!("rs-train {args:?} ran past 60 s");
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let mut stderr = String::new();
    std::io::Read::read_to_string(&mut child.stderr.take().unwrap(), &mut stderr).unwrap();
    assert!(!stderr.contains("panicked"), "{args:?}: {stderr}");
    (status.code().unwrap_or(-1), stderr)
}

/// A small experiment (every file the report reads: manifests, populations' summaries,
/// metrics, tests, perturbation tests), made once for the tests of this file.
fn experiment() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        // (a static is never dropped: this test binary's earlier runs left theirs, removed
        // here once their process is gone)
        for e in std::fs::read_dir(std::env::temp_dir())
            .into_iter()
            .flatten()
            .flatten()
        {
            let name = e.file_name().to_string_lossy().into_owned();
            if let Some(pid) = name.strip_prefix("exptd-guards-")
                && !Path::new("/proc").join(pid).exists()
            {
                let _ = std::fs::remove_dir_all(e.path());
            }
        }
        let dir = std::env::temp_dir().join(format!("exptd-guards-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        rs_train()
            .args(["experiment", "fig1", "--seeds", "2", "--eval-seeds", "2"])
            .args(["--lrs", "1e-3", "--episodes", "4", "--eval-episodes", "4"])
            .args([
                "--perturb-episodes",
                "2",
                "--workers",
                "1",
                "--quiet",
                "--out",
            ])
            .arg(&dir)
            .assert()
            .success();
        dir
    })
}

/// A copy of the experiment in `to`.
fn copy_experiment(to: &Path) {
    copy_tree(experiment(), to);
}

fn copy_tree(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let dest = to.join(e.file_name());
        if e.file_type().unwrap().is_dir() {
            copy_tree(&e.path(), &dest);
        } else if e.file_name() != ".rs-train.lock" {
            std::fs::copy(e.path(), &dest).unwrap();
        }
    }
}

/// The experiment's files the report reads, relative to its directory.
fn report_inputs(exp: &Path) -> Vec<PathBuf> {
    let mut out = vec![PathBuf::from("jobs.json"), PathBuf::from("jobs-eval.json")];
    for e in std::fs::read_dir(exp).unwrap() {
        let e = e.unwrap();
        let name = e.file_name().to_string_lossy().into_owned();
        if !e.file_type().unwrap().is_dir() || !name.contains("pop-") {
            continue;
        }
        for f in [
            "summary.json",
            "eval.json",
            "metrics.csv",
            "config.json",
            "perturb.json",
        ] {
            if e.path().join(f).is_file() {
                out.push(Path::new(&name).join(f));
            }
        }
    }
    assert!(out.len() > 8, "{out:?}");
    out
}

fn report_args<'a>(exp: &'a Path, out: &'a Path) -> Vec<&'a OsStr> {
    let mut a = os(&["report", "--quiet", "--out"]);
    a.push(out.as_os_str());
    a.push(exp.as_os_str());
    a
}

#[test]
fn fifos_and_endless_files_are_refused_never_read() {
    let tmp = tempfile::tempdir().unwrap();
    let t = tmp.path();
    // --config: a FIFO, a link to /dev/zero, a directory
    mkfifo(&t.join("fifo"));
    std::os::unix::fs::symlink("/dev/zero", t.join("zero")).unwrap();
    for (f, why) in [
        ("fifo", "is not a regular file"),
        ("zero", "is not a regular file"),
        (".", "is a directory"),
    ] {
        let p = t.join(f);
        refused(&[OsStr::new("--config"), p.as_os_str()], why);
    }
    // the report's every input replaced by a FIFO, or by a link to /dev/zero
    let exp = t.join("exp");
    copy_experiment(&exp);
    for rel in report_inputs(&exp) {
        let file = exp.join(&rel);
        let keep = std::fs::read(&file).unwrap();
        for fifo in [true, false] {
            std::fs::remove_file(&file).unwrap();
            if fifo {
                mkfifo(&file);
            } else {
                std::os::unix::fs::symlink("/dev/zero", &file).unwrap();
            }
            let out = t.join("r");
            let (code, stderr) = bounded(&report_args(&exp, &out), &[]);
            assert_eq!(code, 2, "{} (fifo {fifo}): {stderr}", rel.display());
            assert!(
                stderr.contains(&rel.file_name().unwrap().to_string_lossy().into_owned()),
                "{}: {stderr}",
                rel.display()
            );
            assert!(!out.join("report.json").exists());
        }
        std::fs::remove_file(&file).unwrap();
        std::fs::write(&file, keep).unwrap();
    }
    // diverged.json, which a population has only where an agent diverged
    let pop = eval_populations(&exp)[0].clone();
    mkfifo(&pop.join("diverged.json"));
    let (code, stderr) = bounded(&report_args(&exp, &t.join("r")), &[]);
    assert_eq!(code, 2, "{stderr}");
    assert!(stderr.contains("diverged.json"), "{stderr}");
    std::fs::remove_file(pop.join("diverged.json")).unwrap();
    // --published FIFO
    let out = t.join("r");
    let mut args = report_args(&exp, &out);
    let fifo = t.join("fifo");
    args.extend([OsStr::new("--published"), fifo.as_os_str()]);
    let (code, stderr) = bounded(&args, &[]);
    assert_eq!(code, 2, "{stderr}");
    assert!(stderr.contains("is not a regular file"), "{stderr}");
    // --blocks FIFO, and a --blocks file without a generated block: refused before the report
    let mut args = report_args(&exp, &out);
    args.extend([OsStr::new("--blocks"), fifo.as_os_str()]);
    let (code, stderr) = bounded(&args, &[]);
    assert_eq!(code, 2, "{stderr}");
    assert!(
        stderr.contains("--blocks") && stderr.contains("is not a regular file"),
        "{stderr}"
    );
    let plain = t.join("plain.md");
    std::fs::write(&plain, "no block here\n").unwrap();
    let mut args = report_args(&exp, &out);
    args.extend([OsStr::new("--blocks"), plain.as_os_str()]);
    let (code, stderr) = bounded(&args, &[]);
    assert_eq!(code, 2, "{stderr}");
    assert!(stderr.contains("holds no generated block"), "{stderr}");
    assert!(!out.join("report.json").exists());
    // and the experiment, whole again, reports, rewriting a block it is given
    let (begin, end) = rs_train::report::markers("summary");
    let with_block = t.join("with-block.md");
    std::fs::write(&with_block, format!("head\n{begin}\nstale\n{end}\ntail\n")).unwrap();
    let mut args = report_args(&exp, &out);
    args.extend([OsStr::new("--blocks"), with_block.as_os_str()]);
    let (code, stderr) = bounded(&args, &[]);
    assert_eq!(code, 0, "{stderr}");
    let text = std::fs::read_to_string(&with_block).unwrap();
    assert!(text.starts_with("head\n") && text.ends_with("tail\n") && !text.contains("stale"));
    assert!(text.contains("| family | claims |"), "{text}");
}

#[test]
fn the_report_checks_its_inputs_first_and_a_stop_leaves_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    let t = tmp.path();
    // a missing experiment directory: nothing is made, neither it nor its report/
    let missing = t.join("missing");
    refused(
        &os(&["report", missing.to_str().unwrap()]),
        "not a directory",
    );
    assert!(!missing.exists());
    // stopped by SIGINT after its figures: exit 130, no report, no figure, no staging
    let out = t.join("out");
    std::fs::create_dir(&out).unwrap();
    std::fs::write(out.join("README.md"), "mine").unwrap();
    let (code, stderr) = bounded(
        &report_args(experiment(), &out),
        &[("EXPTD_SIGNAL_AT", "report-figures")],
    );
    assert_eq!(code, 130, "{stderr}");
    assert!(stderr.contains("stopped by SIGINT"), "{stderr}");
    let left: Vec<String> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(left, ["README.md"], "a stopped report leaves nothing");
    // run through, it writes its files beside what was there
    let (code, stderr) = bounded(&report_args(experiment(), &out), &[]);
    assert_eq!(code, 0, "{stderr}");
    assert!(out.join("report.json").is_file() && out.join("report.md").is_file());
    assert!(out.join("fig1-learning.svg").is_file());
    assert_eq!(
        std::fs::read_to_string(out.join("README.md")).unwrap(),
        "mine"
    );
}

/// `report` of the experiment copied to `TMP/exp` after `edit` changed one of its files:
/// exit 2 naming `file`.
fn report_refuses(edit: impl FnOnce(&Path), file: &str) {
    let tmp = tempfile::tempdir().unwrap();
    let exp = tmp.path().join("exp");
    copy_experiment(&exp);
    edit(&exp);
    let out = tmp.path().join("r");
    let (code, stderr) = bounded(&report_args(&exp, &out), &[]);
    assert_eq!(code, 2, "{stderr}");
    assert!(stderr.contains(file), "{stderr}");
    assert!(!out.join("report.json").exists());
}

fn edit_json(path: &Path, f: impl FnOnce(&mut serde_json::Value)) {
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    f(&mut v);
    std::fs::write(path, serde_json::to_vec(&v).unwrap()).unwrap();
}

/// The evaluation population directories of the experiment.
fn eval_populations(exp: &Path) -> Vec<PathBuf> {
    let mut p: Vec<PathBuf> = std::fs::read_dir(exp)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| {
            p.file_name()
                .unwrap()
                .to_string_lossy()
                .starts_with("eval-pop-")
        })
        .collect();
    p.sort();
    assert!(!p.is_empty());
    p
}

/// An evaluation population whose every training return is NaN: the report finishes (its
/// plots drawn around the NaN) or refuses it; it never spins in plotters' mesh.
#[test]
fn a_population_of_nan_returns_is_reported_or_refused_never_spun_on() {
    let tmp = tempfile::tempdir().unwrap();
    let exp = tmp.path().join("exp");
    copy_experiment(&exp);
    for pop in eval_populations(&exp) {
        let path = pop.join("metrics.csv");
        let text = std::fs::read_to_string(&path).unwrap();
        let mut lines = text.lines();
        let header = lines.next().unwrap();
        let col = header.split(',').position(|c| c == "return").unwrap();
        let mut out = format!("{header}\n");
        for l in lines {
            let mut cells: Vec<&str> = l.split(',').collect();
            cells[col] = "NaN";
            out.push_str(&cells.join(","));
            out.push('\n');
        }
        std::fs::write(&path, out).unwrap();
    }
    let (code, stderr) = bounded(&report_args(&exp, &tmp.path().join("r")), &[]);
    assert!(code == 0 || code == 2, "{stderr}");
}

#[test]
fn manifests_and_tests_that_are_not_the_experiments_are_refused() {
    let set = |key: &'static str, v: serde_json::Value| {
        move |exp: &Path| edit_json(&exp.join("jobs.json"), |j| j[key] = v)
    };
    report_refuses(set("jobs", serde_json::json!([])), "jobs.json");
    report_refuses(set("stage", serde_json::json!("eval")), "jobs.json");
    report_refuses(
        set("shard", serde_json::json!({"index": 3, "count": 2})),
        "shard 3/2",
    );
    report_refuses(
        |exp| {
            edit_json(&exp.join("jobs.json"), |j| {
                j["plan"]["exptd_version"] = "9.9.9".into()
            })
        },
        "9.9.9",
    );
    report_refuses(
        |exp| {
            edit_json(&exp.join("jobs-eval.json"), |j| {
                j["populations"][0]["dir"] = "../../x".into()
            })
        },
        "not a name inside the experiment",
    );
    // eval.json: an agent twice, or one out of range
    for agent in [0, 99] {
        report_refuses(
            |exp| {
                let pop = &eval_populations(exp)[0];
                edit_json(&pop.join("eval.json"), |j| {
                    let n = j["agents"].as_array().unwrap().len();
                    j["agents"][n - 1]["agent"] = agent.into();
                })
            },
            "eval.json",
        );
    }
    // summary.json's env_steps at u64::MAX, added up over the populations
    report_refuses(
        |exp| {
            for pop in eval_populations(exp) {
                edit_json(&pop.join("summary.json"), |j| {
                    j["env_steps"] = u64::MAX.into()
                })
            }
        },
        "env_steps",
    );
}

#[test]
fn tensors_and_digests_bind_the_networks_to_their_checkpoint() {
    let tmp = tempfile::tempdir().unwrap();
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    tiny_run(&a, &["--env", "cartpole"]);
    tiny_run(&b, &["--env", "cartpole", "--seeds", "5..7"]);
    let ckpt = latest(&a);
    let actor = ckpt.join("actor.mpk");
    let original = std::fs::read(&actor).unwrap();
    let eval = |what: &str| {
        refused(
            &[
                OsStr::new("eval"),
                a.as_os_str(),
                OsStr::new("--episodes"),
                OsStr::new("2"),
            ],
            what,
        )
    };
    let resume = |what: &str| {
        refused(
            &[
                OsStr::new("resume"),
                a.as_os_str(),
                OsStr::new("--episodes"),
                OsStr::new("6"),
            ],
            what,
        )
    };
    // another run's actor, of the same shapes
    std::fs::copy(latest(&b).join("actor.mpk"), &actor).unwrap();
    eval("SHA-256");
    resume("SHA-256");
    // one flipped byte of the payload
    let mut flipped = original.clone();
    let k = flipped.len() - 40;
    flipped[k] ^= 0x40;
    std::fs::write(&actor, &flipped).unwrap();
    eval("SHA-256");
    // a NaN weight, its digest updated: refused as not finite, never evaluated
    let shapes = rs_agent::checkpoint::mpk::tensors(&original).unwrap();
    let at = shapes[0].bytes.clone().unwrap().start;
    let mut nan = original.clone();
    nan[at..at + 4].copy_from_slice(&f32::NAN.to_le_bytes());
    std::fs::write(&actor, &nan).unwrap();
    let state_path = ckpt.join("state.json");
    let state_text = std::fs::read_to_string(&state_path).unwrap();
    edit_json(&state_path, |s| {
        s["digests"]["actor.mpk"] = rs_agent::checkpoint::atomic::digest(&nan).into()
    });
    eval("not finite");
    resume("not finite");
    // (a tensor shorter than its shape, or of another type: rs-agent's mpk tests)
    // restored, the checkpoint evaluates again
    std::fs::write(&state_path, &state_text).unwrap();
    std::fs::write(&actor, &original).unwrap();
    rs_train()
        .args(["eval", a.to_str().unwrap(), "--episodes", "2"])
        .assert()
        .success();
}

#[test]
fn counters_near_their_limit_are_refused_never_wrapped() {
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("run");
    tiny_run(&run, &["--env", "cartpole"]);
    let ckpt = latest(&run);
    let state = ckpt.join("state.json");
    let keep = std::fs::read(&state).unwrap();
    for field in [
        "step_in_episode",
        "total_steps",
        "updates",
        "episode_budget",
    ] {
        edit_json(&state, |s| {
            s["driver"]["progress"][0][field] = u64::MAX.into()
        });
        refused(
            &os(&["resume", run.to_str().unwrap(), "--episodes", "5"]),
            &format!("driver.progress[0].{field}"),
        );
        std::fs::write(&state, &keep).unwrap();
    }
    // Cart-Pole's steps_beyond_terminated, inside the saved environment
    edit_json(&state, |s| {
        s["driver"]["envs"][0]["steps_beyond_terminated"] = u64::MAX.into();
    });
    refused(
        &os(&["resume", run.to_str().unwrap(), "--episodes", "5"]),
        "steps_beyond_terminated",
    );
    std::fs::write(&state, &keep).unwrap();
    // (a checkpoint name with the largest suffix: rs-agent's store tests)
}

#[test]
fn metrics_csv_is_continued_only_where_it_is_the_runs_own() {
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("run");
    tiny_run(
        &run,
        &[
            "--env",
            "cartpole",
            "--episodes",
            "6",
            "--checkpoint-every",
            "3",
        ],
    );
    // back to the checkpoint at 3 episodes, as if the run had been killed after it
    let first = run.join("checkpoints/ep-000003");
    std::fs::write(run.join("checkpoints/latest"), "ep-000003").unwrap();
    std::fs::remove_dir_all(run.join("checkpoints/ep-000006")).unwrap();
    let state = first.join("state.json");
    let keep = std::fs::read(&state).unwrap();
    let metrics = run.join("metrics.csv");
    let rows = std::fs::read(&metrics).unwrap();
    let words = [
        "resume",
        run.to_str().unwrap(),
        "--episodes",
        "6",
        "--quiet",
    ];
    let resume = || os(&words);
    // a length the run never wrote: mid-header, mid-row, nothing
    for bytes in [10u64, 131, 0] {
        edit_json(&state, |s| s["metrics_bytes"] = bytes.into());
        let args = resume();
        refused(&args, "metrics.csv");
        assert_eq!(std::fs::read(&metrics).unwrap(), rows, "not a byte changed");
        std::fs::write(&state, &keep).unwrap();
    }
    // a prefix edited in place: one digit of the first row
    let mut edited = rows.clone();
    let header_end = edited.iter().position(|&b| b == b'\n').unwrap();
    let digit = header_end
        + edited[header_end..]
            .iter()
            .position(|b| b.is_ascii_digit())
            .unwrap();
    edited[digit] = if edited[digit] == b'9' {
        b'8'
    } else {
        edited[digit] + 1
    };
    std::fs::write(&metrics, &edited).unwrap();
    refused(&resume(), "SHA-256 differs");
    assert_eq!(std::fs::read(&metrics).unwrap(), edited);
    // the run's own file continues, and gives the rows of the run left alone
    std::fs::write(&metrics, &rows).unwrap();
    rs_train().args(resume()).assert().success();
    assert_eq!(std::fs::read(&metrics).unwrap(), rows);
}

#[test]
fn hard_links_never_carry_a_write_outside_the_run() {
    let tmp = tempfile::tempdir().unwrap();
    let t = tmp.path();
    // a lock file hard-linked to a file outside: train --out refuses before writing
    let outside = t.join("outside.txt");
    std::fs::write(&outside, "keep me").unwrap();
    let run = t.join("run");
    std::fs::create_dir(&run).unwrap();
    std::fs::hard_link(&outside, run.join(".rs-train.lock")).unwrap();
    refused(
        &os(&["--episodes", "2", "--quiet", "--out", run.to_str().unwrap()]),
        "hard link",
    );
    assert_eq!(std::fs::read_to_string(&outside).unwrap(), "keep me");
    // metrics.csv hard-linked: resume refuses, the outside file keeps its bytes
    let run = t.join("run2");
    tiny_run(&run, &["--env", "cartpole"]);
    let copy = t.join("metrics-copy.csv");
    std::fs::rename(run.join("metrics.csv"), &copy).unwrap();
    std::fs::hard_link(&copy, run.join("metrics.csv")).unwrap();
    let before = std::fs::read(&copy).unwrap();
    refused(
        &os(&[
            "resume",
            run.to_str().unwrap(),
            "--episodes",
            "5",
            "--quiet",
        ]),
        "hard link",
    );
    assert_eq!(std::fs::read(&copy).unwrap(), before);
}

#[test]
fn config_json_is_held_to_its_checkpoint_and_its_own_keys() {
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("run");
    tiny_run(&run, &["--env", "cartpole", "--episodes", "4"]);
    let config = run.join("config.json");
    let keep = std::fs::read(&config).unwrap();
    let words = ["resume", run.to_str().unwrap(), "--quiet"];
    let resume = os(&words);
    for (edit, why) in [
        (
            ("terminal_value", serde_json::json!(-100.0)),
            "terminal_value",
        ),
        (("episodes", serde_json::json!(2)), "only be extended"),
        (
            ("no_such_setting", serde_json::json!(1)),
            "unknown field `no_such_setting`",
        ),
    ] {
        edit_json(&config, |c| c[edit.0] = edit.1.clone());
        refused(&resume, why);
        std::fs::write(&config, &keep).unwrap();
    }
}

#[test]
fn retention_never_deletes_the_checkpoint_just_written_or_latest() {
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("run");
    tiny_run(
        &run,
        &[
            "--env",
            "cartpole",
            "--episodes",
            "4",
            "--checkpoint-every",
            "2",
        ],
    );
    // a copy of an early checkpoint under a later name, then a resume that keeps one
    copy_tree(
        &run.join("checkpoints/ep-000004"),
        &run.join("checkpoints/ep-999999"),
    );
    std::fs::write(run.join("checkpoints/latest"), "ep-000004").unwrap();
    rs_train()
        .args(["resume", run.to_str().unwrap(), "--episodes", "6"])
        .args(["--keep-checkpoints", "1", "--quiet"])
        .assert()
        .success();
    let named = std::fs::read_to_string(run.join("checkpoints/latest")).unwrap();
    assert_eq!(named.trim(), "ep-000006");
    assert!(run.join("checkpoints/ep-000006/state.json").is_file());
}

#[test]
fn a_run_from_a_config_file_is_named_after_its_agents() {
    let tmp = tempfile::tempdir().unwrap();
    let t = tmp.path();
    let run = t.join("first");
    tiny_run(&run, &["--env", "cartpole", "--beta", "0.001,-0.001"]);
    let (code, stderr) = {
        let out = rs_train()
            .current_dir(t)
            .args(["--config", run.join("config.json").to_str().unwrap()])
            .args(["--episodes", "2", "--eval-episodes", "1", "--quiet"])
            .output()
            .unwrap();
        (
            out.status.code(),
            String::from_utf8_lossy(&out.stderr).into_owned(),
        )
    };
    assert_eq!(code, Some(0), "{stderr}");
    let names: Vec<String> = std::fs::read_dir(t.join("runs"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names.len(), 1);
    assert!(
        names[0].starts_with("cartpole-ac-b0.001_-0.001-"),
        "{names:?}"
    );
}

#[test]
fn help_and_version_on_a_full_stdout_exit_1() {
    for flag in ["--help", "--version"] {
        let full = std::fs::OpenOptions::new()
            .write(true)
            .open("/dev/full")
            .unwrap();
        let out = std::process::Command::new(assert_cmd::cargo::cargo_bin("rs-train"))
            .arg(flag)
            .stdout(full)
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(1), "{flag}");
        assert!(String::from_utf8_lossy(&out.stderr).contains("writing standard output"));
        rs_train().arg(flag).assert().success();
    }
}

#[test]
fn a_truth_tasks_link_and_a_tuning_of_another_plan_are_refused_before_training() {
    let tmp = tempfile::tempdir().unwrap();
    let t = tmp.path();
    let exp = t.join("exp");
    std::fs::create_dir(&exp).unwrap();
    std::fs::create_dir(t.join("elsewhere")).unwrap();
    std::os::unix::fs::symlink(t.join("elsewhere"), exp.join("truth-tasks")).unwrap();
    refused(
        &os(&[
            "experiment",
            "truth",
            "--episodes",
            "2",
            "--out",
            exp.to_str().unwrap(),
        ]),
        "truth-tasks",
    );
    assert_eq!(std::fs::read_dir(t.join("elsewhere")).unwrap().count(), 0);
    // the fig1 experiment was tuned at 1e-3: an evaluation stage of another grid refuses it
    let out = t.join("eval");
    refused(
        &os(&[
            "experiment",
            "fig1",
            "--seeds",
            "2",
            "--eval-seeds",
            "2",
            "--lrs",
            "3e-4",
            "--episodes",
            "4",
            "--eval-episodes",
            "4",
            "--perturb-episodes",
            "2",
            "--stage",
            "eval",
            "--tuned",
            experiment().to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ]),
        "tuned under another plan",
    );
    assert!(!out.join("jobs-eval.json").exists());
}

/// A tiny xorshift, for the fuzz below (no dependency, the same cases every run).
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
}

/// Every leaf of a JSON value, as a path of keys and indices.
fn leaves(v: &serde_json::Value, path: Vec<String>, out: &mut Vec<Vec<String>>) {
    match v {
        serde_json::Value::Object(m) => {
            for (k, x) in m {
                let mut p = path.clone();
                p.push(k.clone());
                leaves(x, p, out);
            }
        }
        serde_json::Value::Array(a) => {
            for (i, x) in a.iter().enumerate().take(4) {
                let mut p = path.clone();
                p.push(i.to_string());
                leaves(x, p, out);
            }
        }
        _ => out.push(path),
    }
}

fn at<'a>(v: &'a mut serde_json::Value, path: &[String]) -> &'a mut serde_json::Value {
    path.iter().fold(v, |v, k| match v {
        serde_json::Value::Array(a) => &mut a[k.parse::<usize>().unwrap()],
        other => &mut other[k.as_str()],
    })
}

/// The experiment directory's JSON files, each leaf set to a hostile value in turn (huge,
/// negative, NaN-like, empty, another type), and its CSV rows cut or garbled: `report` exits 0
/// or 2, never panics, never hangs. The count of probes is printed for the record.
#[test]
fn fuzzed_experiment_files_give_exit_0_or_2() {
    let tmp = tempfile::tempdir().unwrap();
    let exp = tmp.path().join("exp");
    copy_experiment(&exp);
    let out = tmp.path().join("r");
    let hostile = [
        serde_json::json!(u64::MAX),
        serde_json::json!(-1),
        serde_json::json!(1e308),
        serde_json::json!(-0.0),
        serde_json::json!(""),
        serde_json::json!([]),
        serde_json::json!({}),
        serde_json::json!(null),
        serde_json::json!("../../x"),
    ];
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    let (mut probes, mut refused_n) = (0, 0);
    let files: Vec<PathBuf> = report_inputs(&exp)
        .into_iter()
        .chain(
            eval_populations(&exp)
                .into_iter()
                .map(|p| Path::new(p.file_name().unwrap()).join("eval.json")),
        )
        .collect();
    for rel in &files {
        let path = exp.join(rel);
        let keep = std::fs::read(&path).unwrap();
        let cases: Vec<Vec<u8>> = if rel.extension().is_some_and(|e| e == "json") {
            let v: serde_json::Value = serde_json::from_slice(&keep).unwrap();
            let mut paths = Vec::new();
            leaves(&v, Vec::new(), &mut paths);
            (0..6)
                .map(|_| {
                    let mut w = v.clone();
                    let p = &paths[rng.below(paths.len())];
                    *at(&mut w, p) = hostile[rng.below(hostile.len())].clone();
                    serde_json::to_vec(&w).unwrap()
                })
                .collect()
        } else {
            (0..4)
                .map(|i| {
                    let mut b = keep.clone();
                    let k = rng.below(b.len());
                    match i {
                        0 => b.truncate(k),
                        1 => b[k] = b',',
                        2 => b[k] = b'\n',
                        _ => b.splice(k..k, b"nan,".iter().copied()).for_each(drop),
                    }
                    b
                })
                .collect()
        };
        for case in cases {
            std::fs::write(&path, &case).unwrap();
            let (code, stderr) = bounded(&report_args(&exp, &out), &[]);
            assert!(
                code == 0 || code == 2,
                "{} → exit {code}: {stderr}",
                rel.display()
            );
            probes += 1;
            refused_n += usize::from(code == 2);
        }
        std::fs::write(&path, &keep).unwrap();
    }
    eprintln!("fuzzed experiment files: {probes} probes, {refused_n} refused with exit 2");
    assert!(probes > 40 && refused_n > 0);
}

/// A run continued on another backend than its checkpoint's goes on, and says that it is not
/// bit for bit the run left on its own.
#[test]
fn resume_on_another_backend_warns_that_bits_differ() {
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("run");
    tiny_run(&run, &["--env", "cartpole", "--backend", "ndarray"]);
    let out = rs_train()
        .args([
            "resume",
            run.to_str().unwrap(),
            "--episodes",
            "4",
            "--backend",
            "flex",
        ])
        .args(["--quiet"])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{stderr}");
    assert!(
        stderr.contains(
            "was trained on ndarray; continuing on flex continues the run, but not bit for bit"
        ),
        "{stderr}"
    );
    let config = std::fs::read_to_string(run.join("config.json")).unwrap();
    assert!(config.contains("\"backend\": \"flex\""), "{config}");
}
