//! The truth preset's `truth.json`: every learner on every MDP, each judged against the exact
//! optimum of its own objective (rs-train's `experiment::truth` writes it).

use crate::error::CliError;
use serde::{Deserialize, Serialize};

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
    /// Every learner, in the report's order.
    pub const ALL: [TruthLearner; 4] = [
        TruthLearner::Default,
        TruthLearner::Linear,
        TruthLearner::Authors,
        TruthLearner::Reinforce,
    ];

    /// The TD learner's variant (`None` for REINFORCE).
    pub fn variant(self) -> Option<rs_settings::Variant> {
        match self {
            TruthLearner::Default => Some(rs_settings::Variant::default()),
            TruthLearner::Linear => Some(rs_settings::Variant::linear()),
            TruthLearner::Authors => Some(rs_settings::Variant::authors()),
            TruthLearner::Reinforce => None,
        }
    }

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

/// One agent judged against the exact optimum of its learner's objective.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TruthAgent {
    /// Its seed.
    pub seed: u64,
    /// π(risky action | decision state).
    pub p_risky: f64,
    /// The least probability it puts on the optimal actions over the states the optimum
    /// reaches with probability ≥ 1% ([`TruthCell::reached`]).
    pub p_optimal: f64,
    /// (b) `p_optimal` ≥ the file's `found`.
    pub acts_optimally: bool,
    /// (a) `value_gap` ≤ the cell's `delta`.
    pub within_delta: bool,
    /// Found the optimum: (a) and (b).
    pub optimal: bool,
    /// The objective's shortfall at the start, in reward units: CE*(start) − CE^π(start) in
    /// the optimum's direction (≥ 0), π evaluated exactly.
    pub value_gap: f64,
    /// |critic − u^π| / max(1, |u^π|) at the start (the log-space critic of `default` only).
    pub critic_gap: Option<f64>,
}

/// One learner at one grid point: the exact optimum there and every seed judged.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TruthCell {
    /// c: the grid point's β as a multiple of the learner's β*.
    pub multiple: f64,
    /// β = c·β*.
    pub beta: f64,
    /// At least 25% (in β) from every switch of every state the optimum reaches with
    /// probability ≥ 1%: a point the claims are judged on.
    pub clear: bool,
    /// Whether the optimal action in the decision state is the risky one.
    pub optimal_risky: bool,
    /// The optimum's certainty equivalent at the start (reward units).
    pub optimal_value: f64,
    /// The best certainty equivalent at the start of a policy of the other class (the other
    /// choice in the decision state).
    pub other_value: f64,
    /// δ: the value gap an ε-optimal agent may have, 10% of |optimal_value − other_value|.
    pub delta: f64,
    /// The states the optimum reaches with probability ≥ 1% (their names).
    pub reached: Vec<String>,
    /// Its agents, in seed order (none where training diverged).
    pub agents: Vec<TruthAgent>,
    /// Why the cell has no agents: an agent's loss became non-finite, which stops its whole
    /// population (every seed of the cell counts as not finding the optimum).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub diverged: Option<String>,
}

impl TruthCell {
    /// Agents that found the optimum ((a) and (b)).
    pub fn found(&self) -> usize {
        self.agents.iter().filter(|a| a.optimal).count()
    }

    /// Agents within δ of the optimum's value ((a)).
    pub fn within_delta(&self) -> usize {
        self.agents.iter().filter(|a| a.within_delta).count()
    }

    /// Agents that put at least `found` on the optimal actions where the optimum goes ((b)).
    pub fn acts_optimally(&self) -> usize {
        self.agents.iter().filter(|a| a.acts_optimally).count()
    }

    /// Agents whose decision-state action is more likely the risky one than not.
    pub fn risky(&self) -> usize {
        self.agents.iter().filter(|a| a.p_risky > 0.5).count()
    }

    /// What a cell the preset wrote is: one agent per seed of `seeds`, in order (none where
    /// training diverged, which it then says), probabilities in [0, 1], finite values, the
    /// flags as `p_optimal` ≥ `found`, `value_gap` ≤ `delta` and both say. `Err` names the
    /// field.
    pub fn check(&self, learner: TruthLearner, seeds: &[u64], found: f64) -> Result<(), String> {
        let learner = learner.name();
        if self.diverged.is_none() && self.agents.len() != seeds.len() {
            return Err(format!(
                "{learner}: {} agents for {} seeds (and no divergence recorded)",
                self.agents.len(),
                seeds.len()
            ));
        }
        let finite = [self.beta, self.optimal_value, self.other_value, self.delta];
        if finite.iter().any(|v| !v.is_finite()) || self.delta < 0.0 {
            return Err(format!(
                "{learner}: β, the values or δ of the point are not finite (or δ < 0)"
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
            if !a.value_gap.is_finite() || a.critic_gap.is_some_and(|g| !g.is_finite()) {
                return Err(format!("{} is not finite", at("value_gap or critic_gap")));
            }
            let flags = [
                ("acts_optimally", a.acts_optimally, a.p_optimal >= found),
                ("within_delta", a.within_delta, a.value_gap <= self.delta),
                ("optimal", a.optimal, a.acts_optimally && a.within_delta),
            ];
            if let Some((f, _, _)) = flags.iter().find(|(_, got, want)| got != want) {
                return Err(format!(
                    "{} disagrees with its probabilities, its gap and the thresholds",
                    at(f)
                ));
            }
        }
        Ok(())
    }
}

/// One state's switching points of an objective: the β at which its optimal action changes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TruthSwitches {
    /// The state's name.
    pub state: String,
    /// Its switching points, ascending.
    pub betas: Vec<f64>,
}

/// One learner on one MDP: the objective it is judged against and its grid.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TruthTrack {
    /// The learner.
    pub learner: TruthLearner,
    /// The objective its optimum is of, in words.
    pub objective: String,
    /// The switching point β* its grid is built on (the decision state's).
    pub beta_star: f64,
    /// Every state's switching points of its objective, over the grid's range (states with
    /// none left out).
    pub switches: Vec<TruthSwitches>,
    /// One cell per grid point, in the order of rs-train's `experiment::truth::MULTIPLES`.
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
    /// Each learner, in [`TruthLearner::ALL`]'s order.
    pub tracks: Vec<TruthTrack>,
}

impl TruthCase {
    /// `learner`'s track.
    pub fn track(&self, learner: TruthLearner) -> Option<&TruthTrack> {
        self.tracks.iter().find(|t| t.learner == learner)
    }

    /// The grid's multiples c (the first track's; every track has the same).
    pub fn multiples(&self) -> Vec<f64> {
        self.tracks
            .first()
            .map_or_else(Vec::new, |t| t.cells.iter().map(|c| c.multiple).collect())
    }
}

/// `truth.json`: the whole preset.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TruthFile {
    /// The least probability on the optimal actions that counts as acting optimally.
    pub found: f64,
    /// δ as a fraction of the CE difference between the optimum and the other class.
    pub delta_fraction: f64,
    /// The reach probability above which a state counts as one the optimum goes to.
    pub reached: f64,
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
        let file: Self = serde_json::from_str(&text).map_err(|e| {
            // the layout before each learner had a track of its own: cells under `points`
            let earlier = serde_json::from_str::<serde_json::Value>(&text)
                .is_ok_and(|v| v["cases"][0].get("points").is_some());
            let reason = if earlier {
                "a truth.json of an earlier rs-train (its cases have `points`, not a track per \
                 learner): delete it and run `rs-train experiment truth` (or `experiment all`, \
                 which trains only what is missing) again"
                    .to_string()
            } else {
                format!("not a truth.json: {e}")
            };
            CliError::bad_run(path, reason)
        })?;
        file.check().map_err(|e| CliError::bad_run(path, e))?;
        Ok(file)
    }

    /// Every cell checked ([`TruthCell::check`]), the thresholds probabilities, seeds given,
    /// every MDP with a track per learner and every track the same grid.
    pub fn check(&self) -> Result<(), String> {
        let probability = |p: f64| p > 0.0 && p <= 1.0;
        if ![self.found, self.delta_fraction, self.reached]
            .into_iter()
            .all(probability)
        {
            return Err("found, delta_fraction or reached is not a probability above 0".into());
        }
        if self.seeds.is_empty() || self.cases.is_empty() {
            return Err("holds no seeds or no MDPs".into());
        }
        for case in &self.cases {
            let multiples = case.multiples();
            if multiples.is_empty() {
                return Err(format!("{}: no grid points", case.mdp));
            }
            for track in &case.tracks {
                let at = |i: usize| format!("{}: {} cells[{i}]", case.mdp, track.learner.name());
                if track
                    .cells
                    .iter()
                    .map(|c| c.multiple)
                    .ne(multiples.iter().copied())
                {
                    return Err(format!(
                        "{}: {}'s grid is not the others'",
                        case.mdp,
                        track.learner.name()
                    ));
                }
                for (i, cell) in track.cells.iter().enumerate() {
                    cell.check(track.learner, &self.seeds, self.found)
                        .map_err(|e| format!("{}: {e}", at(i)))?;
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
        let acts = 1.0 - p_risky >= 0.9;
        TruthAgent {
            seed,
            p_risky,
            p_optimal: 1.0 - p_risky,
            acts_optimally: acts,
            within_delta: true,
            optimal: acts,
            value_gap: 0.0,
            critic_gap: None,
        }
    }

    fn cell(agents: Vec<TruthAgent>, diverged: Option<String>) -> TruthCell {
        TruthCell {
            multiple: 2.0,
            beta: -0.8,
            clear: true,
            optimal_risky: false,
            optimal_value: 1.0,
            other_value: 0.5,
            delta: 0.05,
            reached: vec!["start".into()],
            agents,
            diverged,
        }
    }

    /// A truth.json of the layout before tracks (cells under `points`) is refused with what to
    /// do about it; another file that does not parse says what serde found.
    #[test]
    fn an_earlier_truth_json_says_to_train_it_again() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join(TruthFile::NAME);
        let old = r#"{"found": 0.9, "seeds": [1000], "cases": [{"mdp": "gamble", "points": []}]}"#;
        std::fs::write(&path, old).unwrap();
        let err = TruthFile::read(&path).unwrap_err().to_string();
        assert!(
            err.contains("an earlier rs-train") && err.contains("experiment truth"),
            "{err}"
        );
        std::fs::write(&path, r#"{"found": 0.9}"#).unwrap();
        let err = TruthFile::read(&path).unwrap_err().to_string();
        assert!(err.contains("not a truth.json: missing field"), "{err}");
    }

    /// A truth cell that is not what the preset writes is refused by name, before a
    /// statistic of an empty sample or an impossible probability reaches the report.
    #[test]
    fn a_truth_cell_is_the_presets_or_refused() {
        let seeds = [100, 101];
        let check = |c: TruthCell| c.check(TruthLearner::Default, &seeds, 0.9);
        check(cell(vec![agent(100, 0.0), agent(101, 0.05)], None)).unwrap();
        // no agents, and no divergence said: the empty sample that once panicked
        let err = check(cell(Vec::new(), None)).unwrap_err();
        assert!(err.contains("0 agents for 2 seeds"), "{err}");
        check(cell(Vec::new(), Some("diverged".into()))).unwrap();
        // p_risky = 1e308, a seed out of order, the flags against their numbers
        let err = check(cell(vec![agent(100, 1e308), agent(101, 0.0)], None)).unwrap_err();
        assert!(err.contains("p_risky is 1e308, not a probability"), "{err}");
        let err = check(cell(vec![agent(101, 0.0), agent(100, 0.0)], None)).unwrap_err();
        assert!(err.contains("agents[0].seed"), "{err}");
        let mut lie = agent(101, 0.5);
        lie.acts_optimally = true;
        let err = check(cell(vec![agent(100, 0.0), lie], None)).unwrap_err();
        assert!(err.contains("agents[1].acts_optimally"), "{err}");
        // a gap above δ that says it is within it
        let mut far = agent(101, 0.0);
        far.value_gap = 0.06;
        let err = check(cell(vec![agent(100, 0.0), far.clone()], None)).unwrap_err();
        assert!(err.contains("agents[1].within_delta"), "{err}");
        // within δ but not acting optimally is not found
        far.value_gap = 0.01;
        far.p_optimal = 0.8;
        far.acts_optimally = false;
        let err = check(cell(vec![agent(100, 0.0), far], None)).unwrap_err();
        assert!(err.contains("agents[1].optimal"), "{err}");
        let mut bad = cell(vec![agent(100, 0.0), agent(101, 0.0)], None);
        bad.delta = f64::NAN;
        assert!(check(bad).unwrap_err().contains("not finite"));
    }
}
