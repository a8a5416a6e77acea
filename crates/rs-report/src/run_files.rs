//! Every file of a run directory and of an experiment's population directories, as the typed
//! struct it is written and read as: `summary.json` ([`TrainSummary`]), `metrics.csv`
//! ([`MetricsRow`]), `eval.json` ([`EvalReport`]), a tuning population's `diverged.json`
//! ([`DivergedFile`]), an evaluation population's `perturb.json` ([`PerturbFile`]) and the
//! truth preset's `truth.json` ([`TruthFile`]). The
//! run's `config.json` is [`RunConfig`](crate::config::RunConfig), an experiment's
//! `jobs.json` and `jobs-eval.json` are [`Manifest`](crate::experiment::Manifest), and
//! `report.json` is [`ReportFile`](crate::report::ReportFile).
//!
//! `report` reads an experiment through these alone: it trains, tests and loads nothing.

use crate::error::CliError;
use crate::stats::Summary;
use rs_envs::EnvSpec;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// What `summary.json` holds (written and read as this struct).
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct TrainSummary {
    /// The run directory.
    pub run_dir: String,
    /// Environment steps, all agents together.
    pub env_steps: u64,
    /// Wall-clock seconds of this invocation's training.
    pub train_seconds: f64,
    /// Wall-clock seconds of the final evaluation.
    pub eval_seconds: f64,
    /// Evaluation of the final policies (none for a run without a final test).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub evaluation: Option<EvalReport>,
}

/// One row of `metrics.csv`: one agent's finished training episode (written and read as
/// this struct, through the `csv` crate).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct MetricsRow {
    /// Index of the agent in its population.
    pub agent: usize,
    /// Its seed.
    pub seed: u64,
    /// Its β.
    pub beta: f64,
    /// Its actor learning rate.
    pub lr_actor: f64,
    /// Its critic learning rate.
    pub lr_critic: f64,
    /// 0-based episode.
    pub episode: u64,
    /// Undiscounted return (unscaled rewards).
    #[serde(rename = "return")]
    pub episode_return: f64,
    /// Steps.
    pub length: u64,
    /// Mean certainty equivalent (1/β)·u(s) over the episode, reward units.
    pub mean_certainty_equivalent: f64,
    /// Mean critic loss.
    pub critic_loss: f64,
    /// Mean actor loss.
    pub actor_loss: f64,
}

/// One agent's test statistics.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct AgentEval {
    /// Index in the population.
    pub agent: usize,
    /// Seed.
    pub seed: u64,
    /// β.
    pub beta: f64,
    /// Actor learning rate.
    pub lr_actor: f64,
    /// Critic learning rate.
    pub lr_critic: f64,
    /// Statistics of its test returns.
    pub summary: Summary,
    /// The test returns, in episode order (for pooled estimators across agents).
    #[serde(default)]
    pub returns: Vec<f64>,
}

/// What `eval.json` holds (written and read as this struct).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct EvalReport {
    /// The checkpoint evaluated.
    pub checkpoint: String,
    /// Test episodes per agent.
    pub episodes: usize,
    /// Seed of the test episodes' resets and action streams.
    pub seed: u64,
    /// The environment, with the constants used for testing.
    pub env: EnvSpec,
    /// How the confidence interval is computed.
    pub ci_method: String,
    /// How CVaR and VaR are computed.
    pub risk_method: String,
    /// Per agent.
    pub agents: Vec<AgentEval>,
    /// All agents' returns pooled.
    pub pooled: Summary,
}

/// `diverged.json` in a tuning population's directory: its agents whose loss became
/// non-finite. Each stopped the population, which was then trained again without it (agents
/// are independent, so the others' bits are the same either way); the rate rule does not
/// choose a rate at which a tuning seed diverged.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct DivergedFile {
    /// The diverged agents, in the order they diverged.
    pub agents: Vec<DivergedAgent>,
}

/// One diverged tuning agent.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DivergedAgent {
    /// Its training job's index.
    pub job: usize,
    /// Where it diverged, and the likely cause.
    pub message: String,
}

impl DivergedFile {
    /// The file's name in a population directory.
    pub const NAME: &'static str = "diverged.json";

    /// The population directory's diverged agents (none when it has no such file).
    pub fn read(dir: &Path) -> Result<Self, CliError> {
        let path = dir.join(Self::NAME);
        match crate::files::read_input_if_any(&path, crate::files::Input::Summary)? {
            None => Ok(Self::default()),
            Some(bytes) => serde_json::from_slice(&bytes)
                .map_err(|e| CliError::bad_run(&path, format!("not a diverged.json: {e}"))),
        }
    }

    /// Whether job `index` diverged.
    pub fn holds(&self, index: usize) -> bool {
        self.agents.iter().any(|a| a.job == index)
    }
}

/// `perturb.json` in an evaluation population's directory: its agents of Figs 1 and 4 tested
/// under every perturbed physical constant (written by the evaluation stage, read by
/// `report`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PerturbFile {
    /// Test episodes per agent and perturbation.
    pub episodes: usize,
    /// One entry per agent, perturbation and value, in the order they were tested.
    pub tests: Vec<PerturbTest>,
}

/// One agent tested under one perturbed constant.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PerturbTest {
    /// The agent's index in its population.
    pub agent: usize,
    /// What is changed: `length` (consistent: `polemass_length` follows), `length-only` (the
    /// authors' way: `polemass_length` stays 0.05) or `link_length_1`.
    pub kind: String,
    /// The constant's value.
    pub value: f64,
    /// Mean test return.
    pub mean: f64,
    /// CVaR10 of the test returns.
    pub cvar10: f64,
}

impl PerturbFile {
    /// The file's name in a population directory.
    pub const NAME: &'static str = "perturb.json";

    /// The population directory's perturbation tests (`None` when it has none, or a file that
    /// is not one: the evaluation stage then tests it again).
    pub fn read(dir: &Path) -> Option<Self> {
        let bytes =
            crate::files::read_input(&dir.join(Self::NAME), crate::files::Input::Summary).ok()?;
        serde_json::from_slice(&bytes).ok()
    }

    /// Written into `dir` atomically.
    pub fn write(&self, dir: &Path) -> anyhow::Result<()> {
        crate::files::write_atomic(&dir.join(Self::NAME), &serde_json::to_vec_pretty(self)?)
    }
}

/// The learners the preset compares.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TruthLearner {
    /// The exponential TD actor-critic of the mathematics (the neutral one at β = 0).
    Default,
    /// Its critic in linear space, V̄ itself (one of the published code's departures).
    Linear,
    /// Every departure of the published code but its stopping rules (those are for Cart-Pole's
    /// and Acrobot's returns).
    Authors,
    /// Risk-sensitive REINFORCE (eq. 14, no baseline).
    Reinforce,
}

impl TruthLearner {
    /// The TD learner's variant (`None` for REINFORCE).
    pub fn variant(self) -> Option<rs_settings::Variant> {
        match self {
            TruthLearner::Default => Some(rs_settings::Variant::default()),
            TruthLearner::Linear => Some(rs_settings::Variant::linear()),
            TruthLearner::Authors => Some(rs_settings::Variant::authors()),
            TruthLearner::Reinforce => None,
        }
    }
}

impl TruthLearner {
    /// Every learner, in the report's order.
    pub const ALL: [TruthLearner; 4] = [
        TruthLearner::Default,
        TruthLearner::Linear,
        TruthLearner::Authors,
        TruthLearner::Reinforce,
    ];

    /// The learner's name.
    pub fn name(self) -> &'static str {
        match self {
            TruthLearner::Default => "default",
            TruthLearner::Linear => "linear",
            TruthLearner::Authors => "authors",
            TruthLearner::Reinforce => "reinforce",
        }
    }
}

/// One agent judged against the exact optimum.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TruthAgent {
    /// Its seed.
    pub seed: u64,
    /// π(risky action | decision state).
    pub p_risky: f64,
    /// The least probability it puts on the optimal actions over the states the optimal
    /// policy reaches.
    pub p_optimal: f64,
    /// Whether it found the β-optimal policy (`p_optimal` ≥ `FOUND` of rs-train's `experiment::truth`).
    pub optimal: bool,
    /// CE*(start) − CE^π(start), reward units.
    pub value_gap: f64,
    /// |critic − u^π| / max(1, |u^π|) at the start (the log-space critic of `default` only).
    pub critic_gap: Option<f64>,
}

/// One learner at one grid point: every seed judged.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TruthCell {
    /// The learner.
    pub learner: TruthLearner,
    /// Its agents, in seed order (none where training diverged).
    pub agents: Vec<TruthAgent>,
    /// Why the cell has no agents: an agent's loss became non-finite, which stops its whole
    /// population (every seed of the cell counts as not finding the optimum).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub diverged: Option<String>,
}

impl TruthCell {
    /// Agents that found the β-optimal policy.
    pub fn found(&self) -> usize {
        self.agents.iter().filter(|a| a.optimal).count()
    }

    /// Agents whose decision-state action is more likely the risky one than not.
    pub fn risky(&self) -> usize {
        self.agents.iter().filter(|a| a.p_risky > 0.5).count()
    }

    /// What a cell the preset wrote is: one agent per seed of `seeds`, in order (none where
    /// training diverged, which it then says), probabilities in [0, 1], `optimal` as
    /// `p_optimal` ≥ `found` says, finite gaps. `Err` names the field.
    pub fn check(&self, seeds: &[u64], found: f64) -> Result<(), String> {
        let learner = self.learner.name();
        if self.diverged.is_none() && self.agents.len() != seeds.len() {
            return Err(format!(
                "{learner}: {} agents for {} seeds (and no divergence recorded)",
                self.agents.len(),
                seeds.len()
            ));
        }
        for (k, a) in self.agents.iter().enumerate() {
            let at = |f: &str| format!("{learner}: agents[{k}].{f}");
            if seeds.get(k) != Some(&a.seed) {
                return Err(format!("{} is not the seed {k} of the preset", at("seed")));
            }
            for (f, p) in [("p_risky", a.p_risky), ("p_optimal", a.p_optimal)] {
                if !(0.0..=1.0).contains(&p) {
                    return Err(format!(
                        "{} is {}, not a probability",
                        at(f),
                        rs_envs::short_number(p)
                    ));
                }
            }
            if a.optimal != (a.p_optimal >= found) {
                return Err(format!(
                    "{} disagrees with its p_optimal and the threshold {found}",
                    at("optimal")
                ));
            }
            if !a.value_gap.is_finite() || a.critic_gap.is_some_and(|g| !g.is_finite()) {
                return Err(format!("{} is not finite", at("value_gap or critic_gap")));
            }
        }
        Ok(())
    }
}

/// One β of an MDP's grid.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TruthPoint {
    /// β.
    pub beta: f64,
    /// β / β*.
    pub multiple: f64,
    /// Clear of the switch (|c − 1| ≥ ½): a point the claims are judged on.
    pub clear: bool,
    /// Whether the β-optimal action in the decision state is the risky one.
    pub optimal_risky: bool,
    /// CE*(start) at this β.
    pub optimal_value: f64,
    /// Every learner's agents.
    pub cells: Vec<TruthCell>,
}

/// One MDP of the preset, learned.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TruthCase {
    /// The MDP's name.
    pub mdp: String,
    /// The decision state's actions: (safe, risky).
    pub actions: (String, String),
    /// γ.
    pub gamma: f64,
    /// Training episodes per agent.
    pub episodes: u64,
    /// Learning rate.
    pub lr: f64,
    /// The switching point β*.
    pub beta_star: f64,
    /// The grid, in the order of `MULTIPLES` of rs-train's `experiment::truth`.
    pub points: Vec<TruthPoint>,
}

/// `truth.json`: the whole preset.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TruthFile {
    /// The least probability on the optimal actions that counts as found.
    pub found: f64,
    /// The seeds of every cell.
    pub seeds: Vec<u64>,
    /// Every MDP.
    pub cases: Vec<TruthCase>,
}

impl TruthFile {
    /// The file's name in an experiment directory.
    pub const NAME: &'static str = "truth.json";

    /// Read an experiment's `truth.json`.
    pub fn read(path: &std::path::Path) -> Result<Self, CliError> {
        let text = crate::files::read_input_text(path, crate::files::Input::Truth)?;
        let file: Self = serde_json::from_str(&text)
            .map_err(|e| CliError::bad_run(path, format!("not a truth.json: {e}")))?;
        file.check().map_err(|e| CliError::bad_run(path, e))?;
        Ok(file)
    }

    /// Every cell checked ([`TruthCell::check`]), the threshold a probability, seeds given,
    /// every MDP with a grid.
    pub fn check(&self) -> Result<(), String> {
        if !(self.found > 0.0 && self.found <= 1.0) {
            return Err(format!(
                "found is {}, not a probability above 0",
                self.found
            ));
        }
        if self.seeds.is_empty() || self.cases.is_empty() {
            return Err("holds no seeds or no MDPs".into());
        }
        for case in &self.cases {
            if case.points.is_empty() {
                return Err(format!("{}: no grid points", case.mdp));
            }
            for (i, point) in case.points.iter().enumerate() {
                if !point.beta.is_finite() || !point.optimal_value.is_finite() {
                    return Err(format!("{}: points[{i}] is not finite", case.mdp));
                }
                for cell in &point.cells {
                    cell.check(&self.seeds, self.found)
                        .map_err(|e| format!("{}: points[{i}]: {e}", case.mdp))?;
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn agent(seed: u64, p_risky: f64) -> TruthAgent {
        TruthAgent {
            seed,
            p_risky,
            p_optimal: 1.0 - p_risky,
            optimal: 1.0 - p_risky >= 0.9,
            value_gap: 0.0,
            critic_gap: None,
        }
    }

    /// A truth cell that is not what the preset writes is refused by name, before a
    /// statistic of an empty sample or an impossible probability reaches the report.
    #[test]
    fn a_truth_cell_is_the_presets_or_refused() {
        let seeds = [100, 101];
        let cell = |agents: Vec<TruthAgent>, diverged: Option<String>| TruthCell {
            learner: TruthLearner::Default,
            agents,
            diverged,
        };
        cell(vec![agent(100, 0.0), agent(101, 0.05)], None)
            .check(&seeds, 0.9)
            .unwrap();
        // no agents, and no divergence said: the empty sample that once panicked
        let err = cell(Vec::new(), None).check(&seeds, 0.9).unwrap_err();
        assert!(err.contains("0 agents for 2 seeds"), "{err}");
        cell(Vec::new(), Some("diverged".into()))
            .check(&seeds, 0.9)
            .unwrap();
        // p_risky = 1e308, a seed out of order, `optimal` against its probability
        let err = cell(vec![agent(100, 1e308), agent(101, 0.0)], None)
            .check(&seeds, 0.9)
            .unwrap_err();
        assert!(err.contains("p_risky is 1e308, not a probability"), "{err}");
        let err = cell(vec![agent(101, 0.0), agent(100, 0.0)], None)
            .check(&seeds, 0.9)
            .unwrap_err();
        assert!(err.contains("agents[0].seed"), "{err}");
        let mut lie = agent(101, 0.5);
        lie.optimal = true;
        let err = cell(vec![agent(100, 0.0), lie], None)
            .check(&seeds, 0.9)
            .unwrap_err();
        assert!(err.contains("agents[1].optimal"), "{err}");
    }
}
