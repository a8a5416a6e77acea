//! Helpers shared by the command-line tests.
#![allow(dead_code)] // each test binary uses its own subset

use assert_cmd::Command;
use burn::backend::NdArray;
use std::path::Path;

/// The `rs-train` binary, with colour off.
pub fn rs_train() -> Command {
    let mut c = Command::cargo_bin("rs-train").unwrap();
    c.env("NO_COLOR", "1");
    c
}

/// A short training run: 2 seeds, 30 episodes.
pub fn short_run(dir: &Path, extra: &[&str]) {
    rs_train()
        .args([
            "--env",
            "cartpole",
            "--beta",
            "0.001",
            "--seeds",
            "0..2",
            "--episodes",
            "30",
        ])
        .args([
            "--eval-episodes",
            "20",
            "--checkpoint-every",
            "10",
            "--quiet",
            "--out",
        ])
        .arg(dir)
        .args(extra)
        .assert()
        .success();
}

/// The rows of `metrics.csv` without its header, sorted.
pub fn sorted_metrics(dir: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(dir.join("metrics.csv")).unwrap();
    let mut rows: Vec<String> = text.lines().skip(1).map(String::from).collect();
    rows.sort();
    rows
}

/// Every agent's actor parameters in a checkpoint.
pub fn actor_weights(ckpt: &Path) -> Vec<Vec<f32>> {
    let state = rs_train::checkpoint::read_state(ckpt).unwrap();
    let actor = rs_train::checkpoint::load_actor::<NdArray<f32>>(ckpt, &state, &Default::default())
        .unwrap();
    (0..state.payload.config.agents.len())
        .map(|k| actor.net.agent_parameters(k))
        .collect()
}

/// Start `rs-train ARGS` in the background with stderr captured.
pub fn spawn(args: &[&std::ffi::OsStr]) -> std::process::Child {
    std::process::Command::new(assert_cmd::cargo::cargo_bin("rs-train"))
        .args(args)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap()
}

/// Wait until `dir/metrics.csv` has at least `rows` rows (the run is training).
pub fn wait_for_rows(child: &mut std::process::Child, dir: &Path, rows: usize) {
    let t0 = std::time::Instant::now();
    while std::fs::read_to_string(dir.join("metrics.csv")).map_or(0, |s| s.lines().count()) <= rows
    {
        if t0.elapsed().as_secs() > 60 || child.try_wait().unwrap().is_some() {
            let _ = child.kill();
            panic!("training did not get under way in {}", dir.display());
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
}

/// Send a signal (`-TERM`, `-9`, …) to a child.
pub fn signal(child: &std::process::Child, sig: &str) {
    let status = std::process::Command::new("kill")
        .args([sig, &child.id().to_string()])
        .status()
        .unwrap();
    assert!(status.success());
}
