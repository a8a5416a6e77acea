//! The learning-rate rule ([`LR_RULE`]): each configuration's rate chosen on its tuning
//! seeds alone, from the tuning stage's files; the evaluation stage trains at these rates.

use crate::error::CliError;
use crate::experiment::merge::{Merged, merge};
use crate::experiment::{ChosenRate, Job, Plan, Setup, Stage};
use crate::stats;

/// The learning-rate rule, as `report.md` states it.
pub const LR_RULE: &str = "per configuration, on the tuning seeds only: the learning rate with the highest mean over tuning seeds of the mean training return over all episodes (ties: the smaller rate); the evaluation seeds are then trained at that rate and give every reported number. The criterion is the one the paper's learning-speed claims (four of its six headline claims per learner) judge, and it scores the whole run: the last 10% of episodes would score, under the `authors` stopping rules, a policy frozen since it stopped (a stopped Cart-Pole agent scores exactly 200), and would favour rates that end well over rates that learn fast";

/// Every setup of the plan's presets (episodes overridden as the plan says), in order.
pub(crate) fn plan_setups(plan: &Plan) -> Vec<Setup> {
    plan.presets
        .iter()
        .flat_map(|&p| crate::experiment::setups(p))
        .map(|mut s| {
            if let Some(e) = plan.episodes {
                s.episodes = e;
            }
            s
        })
        .collect()
}

/// The index of the agent that trains `setup` at `lr` on `seed` (`by_key`: a stage's agents by
/// key), if that stage trained it.
pub(crate) fn agent_index(
    by_key: &std::collections::HashMap<String, usize>,
    setup: &Setup,
    lr: f64,
    seed: u64,
) -> Option<usize> {
    let job = Job {
        index: 0,
        setup: setup.clone(),
        lr,
        seed,
    };
    by_key.get(&job.agent_key()).copied()
}

/// The agents of `m` that train `setup` at `lr` on `seeds`, by index.
pub(crate) fn agents_of(
    by_key: &std::collections::HashMap<String, usize>,
    setup: &Setup,
    lr: f64,
    seeds: &[u64],
) -> Vec<usize> {
    seeds
        .iter()
        .map(|&seed| {
            agent_index(by_key, setup, lr, seed).expect("every agent of the plan was trained")
        })
        .collect()
}

/// The rate rule on the tuning agents of `setup` (`by_key`: `tune`'s agents by key).
pub(crate) struct RateChoice {
    /// The criterion at each rate where no tuning seed diverged.
    pub(crate) scores: Vec<(f64, f64)>,
    /// The rates where one did.
    pub(crate) diverged: Vec<f64>,
    /// The chosen rate (NaN when every rate diverged).
    pub(crate) lr: f64,
}

pub(crate) fn choose_rate(
    tune: &Merged,
    by_key: &std::collections::HashMap<String, usize>,
    setup: &Setup,
) -> RateChoice {
    let mut scores = Vec::new();
    let mut diverged = Vec::new();
    for &lr in &tune.plan.lrs {
        let agents = agents_of(by_key, setup, lr, &tune.plan.seeds);
        if agents.iter().any(|&i| tune.agents[i].diverged.is_some()) {
            diverged.push(lr);
            continue;
        }
        // the criterion: each tuning seed's mean training return over all episodes
        let per_seed: Vec<f64> = agents
            .iter()
            .map(|&i| stats::mean(&tune.agents[i].train))
            .collect();
        scores.push((lr, stats::mean(&per_seed)));
    }
    let mut sorted = scores.clone();
    sorted.sort_by(|a, b| a.0.total_cmp(&b.0));
    let (lr, _) = sorted
        .iter()
        .copied()
        .fold((f64::NAN, f64::NEG_INFINITY), |best, (lr, s)| {
            if s > best.1 { (lr, s) } else { best }
        });
    RateChoice {
        scores,
        diverged,
        lr,
    }
}

/// Every tuned setup's rate.
pub(crate) fn chosen_rates(tune: &Merged) -> Vec<ChosenRate> {
    let by_key = tune.index_by_key();
    plan_setups(&tune.plan)
        .iter()
        .filter(|s| s.tuned_by.is_none())
        .map(|s| ChosenRate {
            preset: s.preset,
            label: s.label.clone(),
            lr: choose_rate(tune, &by_key, s).lr,
        })
        .collect()
}

/// Each tuned configuration's learning rate, chosen on the tuning stage of `dirs` (every
/// shard's directory) by [`LR_RULE`]; the directories must have been tuned under `plan`, the
/// plan of the evaluation stage about to train (a tuning directory of other flags would choose
/// rates outside this plan's grid).
pub fn choose_rates(
    dirs: &[std::path::PathBuf],
    plan: &crate::experiment::Plan,
) -> Result<Vec<ChosenRate>, CliError> {
    let tuned = merge(dirs, Stage::Tune)?;
    if tuned.plan != *plan {
        return Err(CliError::usage(format!(
            "--tuned {}: tuned under another plan than this command's ({}); give the same \
             flags as its tuning stage",
            dirs[0].display(),
            super::merge::plan_difference(plan, &tuned.plan)
        )));
    }
    let chosen = chosen_rates(&tuned);
    if let Some(c) = chosen.iter().find(|c| c.lr.is_nan()) {
        return Err(CliError::usage(format!(
            "{} {}: a tuning seed diverged at every rate of the grid (their diverged.json \
             files say where); give --lrs lower rates",
            c.preset.name(),
            c.label
        )));
    }
    Ok(chosen)
}
