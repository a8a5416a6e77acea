//! `rs-train eval RUN --render FILE.gif`: the agents' episodes drawn side by side.

use crate::common::{os, refused, rs_train, tiny_run};

/// The frames of a GIF: (width, height, count), and whether two frames differ.
fn frames(path: &std::path::Path) -> (u16, u16, usize, bool) {
    let mut options = gif::DecodeOptions::new();
    options.set_color_output(gif::ColorOutput::RGBA);
    let mut d = options
        .read_info(std::fs::File::open(path).unwrap())
        .unwrap();
    let (w, h) = (d.width(), d.height());
    let mut all: Vec<Vec<u8>> = Vec::new();
    while let Some(f) = d.read_next_frame().unwrap() {
        all.push(f.buffer.to_vec());
    }
    let differ = all.windows(2).any(|p| p[0] != p[1]);
    (w, h, all.len(), differ)
}

#[test]
fn a_gif_of_one_agent_per_beta_side_by_side() {
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("run");
    tiny_run(&run, &["--beta=-0.01,0.01", "--seeds", "0"]);
    let gif = tmp.path().join("play.gif");
    rs_train()
        .args(["eval"])
        .arg(&run)
        .arg("--render")
        .arg(&gif)
        .assert()
        .success()
        .stdout(predicates::str::contains(
            "agent 0 (beta -0.01), agent 1 (beta 0.01)",
        ));
    // Two Cart-Pole pictures of Gymnasium's size, one frame per step and the first.
    let (w, h, n, differ) = frames(&gif);
    assert_eq!((w, h), (1200, 400));
    assert!(n >= 9 && differ, "{n} frames");
    // One agent, two episodes: one picture wide, about twice the frames.
    let one = tmp.path().join("one.gif");
    rs_train()
        .args(["eval"])
        .arg(&run)
        .arg("--render")
        .arg(&one)
        .args(["--render-agents", "1", "--render-episodes", "2"])
        .assert()
        .success();
    let (w, _, n1, _) = frames(&one);
    assert_eq!(w, 600);
    assert!(n1 >= 18, "{n1} frames");
    // Nothing else was written into the run.
    assert!(!std::fs::read_dir(&run).unwrap().any(|e| {
        e.unwrap()
            .file_name()
            .to_string_lossy()
            .starts_with("eval-")
    }));
}

#[test]
fn bad_render_flags_are_usage_errors() {
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("run");
    tiny_run(&run, &[]);
    let gif = tmp.path().join("x.gif");
    let (r, g) = (run.to_str().unwrap(), gif.to_str().unwrap());
    refused(
        &os(&["eval", r, "--render", g, "--render-agents", "5"]),
        "--render-agents 5: the run has agents 0..1",
    );
    refused(
        &os(&["eval", r, "--render", g, "--render-episodes", "0"]),
        "--render-episodes 0: give 1 to 20",
    );
    refused(
        &os(&["eval", r, "--render-agents", "0"]),
        "required arguments were not provided",
    );
    assert!(!gif.exists());
    // An unwritable destination: a clear error, no panic.
    let missing = tmp.path().join("no-such-dir").join("x.gif");
    let out = rs_train()
        .args(["eval", r, "--render"])
        .arg(&missing)
        .assert()
        .failure();
    let stderr = String::from_utf8(out.get_output().stderr.clone()).unwrap();
    assert!(
        stderr.contains("x.gif") && !stderr.contains("panicked"),
        "{stderr}"
    );
}
