//! The command line and the library read each other's checkpoints. rs-train's commands run in
//! this process, parsed and dispatched as its binary does (`Cli::parse_from`,
//! `commands::dispatch`), beside `rs_agent::Trainer` on NdArray: a run directory's checkpoint
//! resumes in the library to the rows the command line wrote, a library checkpoint is read by
//! `info` and `eval`, and a format-1 checkpoint resumes like a format-2 one.

use burn::backend::{Autodiff, NdArray};
use exptd::agent::prelude::*;
use exptd::train::args::Cli;
use exptd::train::checkpoint;
use std::ffi::OsString;
use std::path::Path;

type B = Autodiff<NdArray<f32>>;

/// `rs-train ARGS` in this process: its exit code and message on failure.
fn rs_train<S: Into<OsString>>(args: impl IntoIterator<Item = S>) -> Result<(), (i32, String)> {
    let argv = std::iter::once(OsString::from("rs-train")).chain(args.into_iter().map(Into::into));
    let cli = Cli::parse_from(argv).map_err(|e| (2, e.to_string()))?;
    exptd::train::commands::dispatch(cli).map_err(|e| {
        let code = e
            .downcast_ref::<exptd::train::CliError>()
            .map_or(1, exptd::train::CliError::exit_code);
        (code, format!("{e:#}"))
    })
}

/// `args` then `dir`, as the command line's words.
fn with_dir(args: &[&str], dir: &Path) -> Vec<OsString> {
    let mut all: Vec<OsString> = args.iter().map(OsString::from).collect();
    all.push(dir.into());
    all
}

/// A quiet Cart-Pole run of agents 0 and 1 into `dir`: `episodes` each, a checkpoint every
/// `every`, and `extra` flags.
fn cartpole_run(dir: &Path, episodes: &str, every: &str, extra: &[&str]) {
    let mut args = vec![
        "--env",
        "cartpole",
        "--seeds",
        "0..2",
        "--episodes",
        episodes,
    ];
    args.extend([
        "--checkpoint-every",
        every,
        "--eval-episodes",
        "2",
        "--quiet",
    ]);
    args.extend(extra);
    args.push("--out");
    rs_train(with_dir(&args, dir)).unwrap();
}

/// A run's metrics rows (its header aside), sorted.
fn sorted_metrics(dir: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(dir.join("metrics.csv")).unwrap();
    let mut rows: Vec<String> = text.lines().skip(1).map(String::from).collect();
    rows.sort();
    rows
}

/// Format 2 keeps Adam's moments in `optimizer.mpk` (a Burn record); a format-1 checkpoint
/// (moments as JSON numbers in `state.json`) still resumes, to the same rows as the format-2
/// one.
#[test]
fn checkpoints_of_both_formats_resume_alike() {
    let tmp = tempfile::tempdir().unwrap();
    let (new, old) = (tmp.path().join("new"), tmp.path().join("old"));
    for dir in [&new, &old] {
        cartpole_run(dir, "10", "10", &["--beta", "0.001"]);
    }
    let ckpt = old.join("checkpoints").join("ep-000010");
    assert!(ckpt.join("optimizer.mpk").is_file());
    // Rewrite `old`'s checkpoint as format 1: the moments back into state.json.
    let state = checkpoint::read_state(&ckpt).unwrap();
    assert_eq!(state.format, checkpoint::FORMAT_VERSION);
    assert!(
        state.learner.actor_adam.m.is_empty(),
        "format 2 keeps no moments in JSON"
    );
    let mut trainer = checkpoint::load_trainer::<B>(&ckpt, state, &Default::default()).unwrap();
    let (actor_opt, critic_opt) = trainer.learner().optimizers();
    let mut json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(ckpt.join("state.json")).unwrap()).unwrap();
    json["format"] = 1.into();
    json["actor_adam"] = serde_json::to_value(actor_opt.snapshot()).unwrap();
    json["critic_adam"] = serde_json::to_value(critic_opt.snapshot()).unwrap();
    assert!(!actor_opt.snapshot().m.is_empty());
    std::fs::write(ckpt.join("state.json"), serde_json::to_vec(&json).unwrap()).unwrap();
    std::fs::remove_file(ckpt.join("optimizer.mpk")).unwrap();
    for dir in [&new, &old] {
        rs_train(with_dir(&["resume", "--episodes", "20", "--quiet"], dir)).unwrap();
    }
    assert_eq!(sorted_metrics(&new), sorted_metrics(&old));
}

/// A command-line checkpoint is a library checkpoint: `rs_agent::Trainer::resume` continues it
/// and writes exactly the rows the command line wrote after that checkpoint.
#[test]
fn the_library_resumes_a_command_line_checkpoint() {
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("run");
    cartpole_run(&run, "12", "6", &["--beta", "-0.001,0.001"]);
    let ckpt = run.join("checkpoints").join("ep-000006");
    let state = checkpoint::read_state(&ckpt).unwrap();
    let device = Default::default();
    use exptd::train::config::RunLearners;
    let config = &state.payload.config;
    let learner = config.learner::<B>(&device);
    let envs = boxed_envs(config.agents.iter().map(|_| config.env.make()));
    let mut trainer = Trainer::resume(&ckpt, learner, envs, &device)
        .unwrap()
        .with_episode_budgets(&config.budgets());
    let mut got = Vec::new();
    trainer.run_episodes(|e| got.push(*e)).unwrap();
    let bytes = std::fs::read(run.join("metrics.csv")).unwrap();
    let after: Vec<exptd::train::run_files::MetricsRow> = csv::ReaderBuilder::new()
        .has_headers(false)
        .from_reader(&bytes[state.payload.metrics_bytes as usize..])
        .deserialize()
        .collect::<Result<_, _>>()
        .unwrap();
    assert!(!after.is_empty());
    let key = |agent: usize, episode: u64, ret: f64, len: u64| (agent, episode, ret.to_bits(), len);
    let got: Vec<_> = got
        .iter()
        .map(|e| key(e.agent, e.episode, e.episode_return, e.length))
        .collect();
    let want: Vec<_> = after
        .iter()
        .map(|r| key(r.agent, r.episode, r.episode_return, r.length))
        .collect();
    assert_eq!(got, want);
}

/// A library checkpoint (`rs_agent::Trainer::save`, no run around it) is read by `info` and
/// `eval`, whose test returns are `rs_agent::evaluate_envs`'s; `resume` refuses it; and the
/// library's `Trainer::load` continues a command-line checkpoint from the file alone.
#[test]
fn the_command_line_and_the_library_read_each_others_checkpoints() {
    let tmp = tempfile::tempdir().unwrap();
    let env = EnvSpec::paper_acrobot();
    let agents: Vec<AgentSpec> = (0..2).map(|s| AgentSpec::new(s, -0.01, 7e-4)).collect();
    let learner = ActorCriticConfig::new()
        .with_actor(MlpConfig::new().with_hidden(vec![8]))
        .with_critic(MlpConfig::new().with_hidden(vec![8]))
        .init_for::<B>(&agents, &*env.make(), &Default::default());
    let mut t = Trainer::new(learner, boxed_envs((0..2).map(|_| env.make())), 2).unwrap();
    t.run(|_, _| {}).unwrap();
    let ckpt = tmp.path().join("lib-ckpt");
    t.save(&ckpt).unwrap();

    // `info` reads it as its checked state
    rs_train(with_dir(&["info"], &ckpt)).unwrap();
    let checked = exptd::train::commands::shared::checked_state(&ckpt).unwrap();
    assert_eq!(checked.state.payload.config.env, env);
    assert_eq!(checked.state.payload.config.hidden, [8]);
    // `eval` writes its report beside the checkpoint
    rs_train(with_dir(&["eval", "--episodes", "3"], &ckpt)).unwrap();
    let file = ckpt.join("eval-lib-ckpt-n3-s12345-ndarray.json");
    let report: serde_json::Value = serde_json::from_slice(&std::fs::read(&file).unwrap()).unwrap();
    let want = evaluate_envs(
        &t.policy(),
        boxed_envs((0..2).map(|_| env.make())),
        &[0, 1],
        3,
        12_345,
    )
    .unwrap();
    for (k, returns) in want.iter().enumerate() {
        let got: Vec<f64> = report["agents"][k]["returns"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        assert_eq!(&got, returns, "agent {k}");
    }
    let (code, message) = rs_train(with_dir(&["resume"], &ckpt)).unwrap_err();
    assert_eq!(code, 2);
    assert!(message.contains("library checkpoint"), "{message}");
    assert!(
        !ckpt.join(".rs-train.lock").exists(),
        "resume wrote nothing there"
    );

    // the other way: a command-line checkpoint loaded by the library alone
    let run = tmp.path().join("run");
    cartpole_run(&run, "30", "10", &["--beta", "0.001"]);
    let ckpt = run.join("checkpoints/ep-000020");
    let state = checkpoint::read_state(&ckpt).unwrap();
    let c = &state.payload.config;
    let mut loaded = Trainer::<B>::load(
        &ckpt,
        boxed_envs(c.agents.iter().map(|_| c.env.make())),
        &Default::default(),
    )
    .unwrap();
    assert_eq!(loaded.learner().agents(), &c.agents[..]);
    assert_eq!(loaded.episodes_range(), (20, 20));
}
