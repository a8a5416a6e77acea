//! Paths: output paths that cannot be used, links and special files in a run directory, the
//! resume hint quoted for the shell, bounded file names.

use crate::common::{
    copy_tree, json, make_r, os, probe, refused, rs_train, signal, spawn_endless, tiny_run,
    tree_bytes, wait_for_rows,
};
use std::ffi::OsStr;
use std::path::Path;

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
    let mut child = spawn_endless(&run, "0");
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
