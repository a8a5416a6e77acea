//! `rs-train info`: what a checkpoint holds, for people.

use super::shared::checked_state;
use crate::args::InfoArgs;
use crate::checkpoint;
use crate::config::Algo;
use clap::ValueEnum;
use rs_agent::{CriticSpace, SignRule, TerminalValue};

/// Run `info`.
pub fn run(args: &InfoArgs) -> anyhow::Result<()> {
    let checkpoint::Checked {
        run_dir,
        ckpt,
        state,
        ..
    } = checked_state(&args.path)?;
    crate::outln!("run         {}", run_dir.display());
    crate::outln!("checkpoint  {} (format {})", ckpt.display(), state.format);
    settings(&state);
    agents(&state);
    Ok(())
}

/// The run's settings, one line each.
fn settings(state: &checkpoint::CheckpointState) {
    let c = &state.payload.config;
    let v = &c.variant;
    crate::outln!("exptd       {}", c.exptd_version);
    crate::outln!(
        "env         {} (time limit {})",
        c.env.name(),
        c.env
            .max_episode_steps()
            .map_or_else(|| "none".to_string(), |m| format!("{m} steps"))
    );
    crate::outln!(
        "algo        {}   backend {}",
        match c.algo {
            Algo::Ac => "TD actor-critic",
            Algo::Reinforce => "REINFORCE",
        },
        c.backend
            .to_possible_value()
            .map_or("?".into(), |p| p.get_name().to_string())
    );
    crate::outln!(
        "variant     terminal value {}, actor sign {}, gamma^t weights {}, critic {}",
        match v.terminal {
            TerminalValue::One => "1 (mathematics)",
            TerminalValue::Zero => "0 (authors)",
        },
        match v.sign {
            SignRule::Beta => "beta (mathematics)",
            SignRule::AbsBeta => "|beta| (authors)",
        },
        if v.discount_weighting {
            "on (authors)"
        } else {
            "off"
        },
        match v.critic_space {
            CriticSpace::Log => "log-space",
            CriticSpace::Linear => "linear (authors)",
        }
    );
    let hidden: Vec<String> = c.hidden.iter().map(|h| h.to_string()).collect();
    let per_agent = |shapes: &[[usize; 3]]| -> usize { shapes.iter().map(|d| d[1] * d[2]).sum() };
    crate::outln!(
        "network     hidden {}; {} actor and {} critic parameters per agent",
        hidden.join(","),
        per_agent(&state.learner.shapes.0),
        per_agent(&state.learner.shapes.1)
    );
    crate::outln!(
        "training    {} episodes per agent, gamma {}, reward scale {}",
        c.episodes,
        c.gamma,
        c.reward_scale
    );
    crate::outln!(
        "checkpoints every {} episodes, keeping {}",
        c.checkpoint_every,
        match (c.keep_checkpoints, c.keep_every) {
            (0, _) => "all".to_string(),
            (n, None) => format!("the newest {n}"),
            (n, Some(k)) => format!("the newest {n} and every multiple of {k} episodes"),
        }
    );
}

/// One line per agent: its settings, progress and own departures from the run's.
fn agents(state: &checkpoint::CheckpointState) {
    let c = &state.payload.config;
    crate::outln!(
        "{:>5} {:>6} {:>8} {:>9} {:>9} {:>9} {:>10} {:>10}  {}",
        "agent",
        "seed",
        "beta",
        "lr_actor",
        "lr_critic",
        "episodes",
        "env steps",
        "adam steps",
        "own settings"
    );
    for (k, a) in c.agents.iter().enumerate() {
        let p = &state.learner.driver.progress[k];
        let mut own = Vec::new();
        if let Some(e) = a.episodes {
            own.push(format!("{e} episodes"));
        }
        if let Some(s) = a.reward_scale {
            own.push(format!("reward scale {s}"));
        }
        if let Some(av) = a.variant
            && av != c.variant
        {
            own.push(format!(
                "variant: terminal {:?}, sign {:?}, gamma^t {}, critic {:?}",
                av.terminal, av.sign, av.discount_weighting, av.critic_space
            ));
        }
        crate::outln!(
            "{k:>5} {:>6} {:>8} {:>9.1e} {:>9.1e} {:>9} {:>10} {:>10}  {}",
            a.seed,
            a.beta,
            a.lr_actor,
            a.lr_critic,
            p.episodes_done,
            p.total_steps,
            state.learner.actor_adam.time[k],
            if own.is_empty() {
                "-".to_string()
            } else {
                own.join("; ")
            }
        );
    }
}
