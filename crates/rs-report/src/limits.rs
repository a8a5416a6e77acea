//! Sizes checked before anything is allocated, so that a mistyped count is a one-line usage
//! error (exit 2) instead of an overflow, an allocation failure or a machine brought to its
//! knees. Each limit is far above anything the paper's experiments need (they train 2,000 to
//! 5,000 episodes per agent, at most 30 seeds, networks of 16 or 64 hidden units).

use crate::error::CliError;

/// Agents in one population (one run).
pub const MAX_AGENTS: usize = 100_000;
/// Training episodes per agent.
pub const MAX_EPISODES: u64 = 1_000_000_000;
/// Test episodes per agent.
pub const MAX_EVAL_EPISODES: usize = 10_000_000;
/// Test returns held at once: agents × test episodes (8 bytes each).
pub const MAX_EVAL_RETURNS: u128 = 100_000_000;
/// Parameters of a population's actors and critics together (each is stored about six
/// times: value, gradient, two Adam moments, and the backend's temporaries; 4 bytes each).
pub const MAX_PARAMETERS: u128 = 50_000_000;
/// Values of one `--perturb` sweep.
pub const MAX_SWEEP_POINTS: usize = 1_000;

/// Parameters of one MLP `input → hidden… → output` (weights and biases), exactly, saturating
/// at `u128::MAX`.
pub fn mlp_parameters(input: usize, hidden: &[usize], output: usize) -> u128 {
    let mut widths = vec![input as u128];
    widths.extend(hidden.iter().map(|&h| h as u128));
    widths.push(output as u128);
    widths.windows(2).fold(0u128, |sum, w| {
        sum.saturating_add(w[0].saturating_mul(w[1]).saturating_add(w[1]))
    })
}

/// Refuse a population whose networks would not fit.
pub fn check_population(
    agents: usize,
    input: usize,
    hidden: &[usize],
    output: usize,
) -> Result<(), CliError> {
    if agents > MAX_AGENTS {
        return Err(CliError::usage(format!(
            "{agents} agents in one population; at most {MAX_AGENTS}"
        )));
    }
    let per_agent = mlp_parameters(input, hidden, output).saturating_mul(2);
    let total = per_agent.saturating_mul(agents as u128);
    if total > MAX_PARAMETERS {
        return Err(CliError::usage(format!(
            "{agents} agents × {per_agent} parameters (actor and critic, --hidden {}) = {total} \
             parameters; at most {MAX_PARAMETERS} in one population",
            hidden
                .iter()
                .map(|h| h.to_string())
                .collect::<Vec<_>>()
                .join(",")
        )));
    }
    Ok(())
}

/// Refuse a training budget above [`MAX_EPISODES`]; `flag` names it in the message.
pub fn check_episodes(flag: &str, episodes: u64) -> Result<(), CliError> {
    if episodes > MAX_EPISODES {
        return Err(CliError::usage(format!(
            "{flag} {episodes}: at most {MAX_EPISODES} episodes per agent"
        )));
    }
    Ok(())
}

/// Refuse a test of more episodes than can be held; `flag` names it in the message.
pub fn check_eval(flag: &str, agents: usize, episodes: usize) -> Result<(), CliError> {
    if episodes > MAX_EVAL_EPISODES {
        return Err(CliError::usage(format!(
            "{flag} {episodes}: at most {MAX_EVAL_EPISODES} test episodes per agent"
        )));
    }
    let total = agents as u128 * episodes as u128;
    if total > MAX_EVAL_RETURNS {
        return Err(CliError::usage(format!(
            "{flag} {episodes} for {agents} agents is {total} test returns; at most \
             {MAX_EVAL_RETURNS} at once"
        )));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parameter_counts_are_exact_and_never_overflow() {
        // Cart-Pole actor 4 → 16 → 2: 4·16 + 16 + 16·2 + 2 = 114
        assert_eq!(mlp_parameters(4, &[16], 2), 114);
        assert_eq!(mlp_parameters(6, &[64], 3), 6 * 64 + 64 + 64 * 3 + 3);
        let huge = mlp_parameters(4, &[usize::MAX, usize::MAX], 2);
        assert!(huge > MAX_PARAMETERS);
        assert!(check_population(2, 4, &[100_000, 100_000], 2).is_err());
        assert!(check_population(350, 6, &[64], 3).is_ok());
        assert!(check_population(MAX_AGENTS + 1, 4, &[1], 2).is_err());
        assert!(check_eval("--eval-episodes", 2, usize::MAX).is_err());
        assert!(check_eval("--eval-episodes", 1_000, 1_000).is_ok());
        assert!(check_eval("--eval-episodes", 100_000, 1_001).is_err());
    }
}
