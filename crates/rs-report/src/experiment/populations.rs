//! Training jobs grouped into populations, and each population's directory name.

use super::*;

/// A short name for a population (its directory): `pop-<first job>-<env>`, followed, when
/// all its agents share one training setup, by that setup: `cartpole-default`,
/// `acrobot-authors`, `cartpole-default-scale0.001`, with `-eNNNN` when the episodes differ
/// from 2000.
pub fn population_name(jobs: &[Job]) -> String {
    let first = &jobs[0];
    let s = &first.setup;
    let env = match s.env {
        EnvKind::Cartpole => "cartpole",
        EnvKind::Acrobot => "acrobot",
    };
    let one_setup = jobs.iter().all(|j| {
        let t = &j.setup;
        t.variant == s.variant
            && t.reward_scale == s.reward_scale
            && t.episodes == s.episodes
            && t.terminal_value == s.terminal_value
    });
    if !one_setup {
        return format!("pop-{:05}-{env}", first.index);
    }
    let authors = Variant::authors();
    let variant = if s.variant == Variant::default() {
        "default".to_string()
    } else if s.variant == authors {
        "authors".to_string()
    } else {
        let v = &s.variant;
        let mut parts = Vec::new();
        if v.terminal != Variant::default().terminal {
            parts.push("terminal");
        }
        if v.sign != Variant::default().sign {
            parts.push("sign");
        }
        if v.discount_weighting {
            parts.push("discount");
        }
        if v.critic_space != Variant::default().critic_space {
            parts.push("linear");
        }
        if v.stop_rule != Variant::default().stop_rule {
            parts.push("stop");
        }
        parts.join("+")
    };
    let mut name = format!("pop-{:05}-{env}-{variant}", first.index);
    if s.reward_scale != 1.0 {
        name.push_str(&format!("-scale{}", s.reward_scale));
    }
    if s.terminal_value != 0.0 {
        name.push_str(&format!("-terminal{}", s.terminal_value));
    }
    if s.episodes != 2000 {
        name.push_str(&format!("-e{}", s.episodes));
    }
    name
}

/// How many populations an environment's agents are dealt into (alternately, in job order),
/// or a multiple of it where [`max_population`] needs more, so that two workers (`experiment
/// --workers 2`, this machine's two vCPUs) each train the same share of every environment: the
/// evaluation stage's 930 Acrobot agents as three populations of 310 had left one worker
/// training the third while the other finished Cart-Pole and then idled (55–68 s). A fixed
/// number, not the worker count: the populations, and so a run directory's layout, do not
/// depend on the machine.
pub const POPULATIONS_PER_ENV: usize = 2;

/// The most agents a population of `env` holds: the size past which a population step costs
/// more per agent, measured by `cargo bench -p exptd --bench update -- psweep` (flex, this
/// project's 2-vCPU Xeon; `docs/performance.md`). Cart-Pole's h = 16 agents keep getting
/// cheaper up to the largest size measured (1.37 M agent-updates/s at P = 850 against 0.70 M at
/// 100: the per-step overhead is shared); Acrobot's h = 64 agents are cheapest at P = 200–350
/// (345 k/s at 350, 263 k/s at 850: the population's parameters and optimizer state, 74 kB an
/// agent, leave the L2 cache).
pub fn max_population(env: EnvKind) -> usize {
    match env {
        EnvKind::Cartpole => 1000,
        EnvKind::Acrobot => 350,
    }
}

/// Jobs grouped into populations: per environment and learner (one network architecture),
/// [`POPULATIONS_PER_ENV`] populations, or the next multiple of it where that many would
/// exceed [`max_population`]; variant, reward scale, episodes, β, learning rate and seed vary within
/// them (each agent carries its own). Every population step costs a fixed overhead besides
/// its per-agent work, and a population runs as long as its slowest agent, so few large
/// populations beat many small ones until a population's state leaves the cache. Jobs are
/// dealt alternately, in job order; groups keep the order of their first job. Agents are
/// independent, so the grouping changes no agent's bits.
pub fn populations(jobs: &[Job]) -> Vec<Vec<Job>> {
    architectures(jobs)
        .into_iter()
        .flat_map(|g| {
            let cap = max_population(g[0].setup.env);
            let parts = g
                .len()
                .div_ceil(cap)
                .next_multiple_of(POPULATIONS_PER_ENV)
                .clamp(1, g.len());
            (0..parts)
                .map(|i| g.iter().skip(i).step_by(parts).cloned().collect::<Vec<_>>())
                .collect::<Vec<_>>()
        })
        .collect()
}

/// Jobs grouped by environment and learner, in the order of their first job.
fn architectures(jobs: &[Job]) -> Vec<Vec<Job>> {
    let mut groups: Vec<Vec<Job>> = Vec::new();
    for j in jobs {
        let s = &j.setup;
        let same = |g: &Vec<Job>| {
            let t = &g[0].setup;
            t.env == s.env && t.algo == s.algo
        };
        match groups.iter_mut().find(|g| same(g)) {
            Some(g) => g.push(j.clone()),
            None => groups.push(vec![j.clone()]),
        }
    }
    groups
}
