//! `--eval-seeds` and `--shard`: how many evaluation seeds each environment gets, and which
//! training jobs a shard keeps.

use super::*;

/// `--eval-seeds`: how many evaluation seeds each environment's configurations are trained
/// on, as `N` (every environment) and `ENV=N` overrides, comma-separated (`30,cartpole=120`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct EvalSeeds {
    /// Every environment's count, where not overridden.
    pub all: u64,
    /// Per-environment counts.
    pub per_env: Vec<(EnvKind, u64)>,
}

impl EvalSeeds {
    /// The protocol's: 30 for every environment, 120 for Cart-Pole
    /// ([`crate::config::paper::EVAL_SEEDS_CARTPOLE`] says why).
    pub fn paper() -> Self {
        EvalSeeds {
            all: crate::config::paper::EVAL_SEEDS,
            per_env: vec![(EnvKind::Cartpole, crate::config::paper::EVAL_SEEDS_CARTPOLE)],
        }
    }

    /// The count for `env`.
    pub fn of(&self, env: EnvKind) -> u64 {
        self.per_env
            .iter()
            .find(|(e, _)| *e == env)
            .map_or(self.all, |&(_, n)| n)
    }
}

impl std::str::FromStr for EvalSeeds {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        let bad = |why: &str| format!("--eval-seeds '{s}': {why} (e.g. 30 or 30,cartpole=120)");
        let count = |n: &str| -> Result<u64, String> {
            match n.trim().parse::<u64>() {
                Ok(0) => Err(bad("a count must be at least 1")),
                Ok(n) => Ok(n),
                Err(_) => Err(bad(&format!("'{}' is not a count", n.trim()))),
            }
        };
        let mut all = None;
        let mut per_env: Vec<(EnvKind, u64)> = Vec::new();
        for item in s.split(',') {
            match item.split_once('=') {
                None if all.is_some() => return Err(bad("two counts for every environment")),
                None => all = Some(count(item)?),
                Some((env, n)) => {
                    let env = match env.trim() {
                        "cartpole" => EnvKind::Cartpole,
                        "acrobot" => EnvKind::Acrobot,
                        other => {
                            return Err(bad(&format!(
                                "unknown environment '{other}' (cartpole or acrobot)"
                            )));
                        }
                    };
                    if per_env.iter().any(|(e, _)| *e == env) {
                        return Err(bad(&format!("{} given twice", env.name())));
                    }
                    per_env.push((env, count(n)?));
                }
            }
        }
        Ok(EvalSeeds {
            all: all.unwrap_or(crate::config::paper::EVAL_SEEDS),
            per_env,
        })
    }
}

impl std::fmt::Display for EvalSeeds {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}", self.all)?;
        for (env, n) in &self.per_env {
            write!(f, ",{}={n}", env.name())?;
        }
        Ok(())
    }
}

/// One environment's evaluation seeds where they differ from the plan's.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EnvSeeds {
    /// The environment.
    pub env: EnvKind,
    /// Its evaluation seeds.
    pub seeds: Vec<u64>,
}

/// `--shard I/N`: shard I (1-based) of N.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// 1-based index.
    pub index: usize,
    /// Number of shards.
    pub count: usize,
}

impl std::str::FromStr for Shard {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        let bad = || format!("--shard: expected I/N with 1 <= I <= N, got '{s}'");
        let (i, n) = s.split_once('/').ok_or_else(bad)?;
        let index: usize = i.trim().parse().map_err(|_| bad())?;
        let count: usize = n.trim().parse().map_err(|_| bad())?;
        if index == 0 || index > count {
            return Err(bad());
        }
        Ok(Shard { index, count })
    }
}

impl Shard {
    /// The jobs of this shard: every job whose index ≡ I−1 (mod N).
    pub fn select(&self, jobs: &[Job]) -> Vec<Job> {
        jobs.iter()
            .filter(|j| j.index % self.count == self.index - 1)
            .cloned()
            .collect()
    }
}
