//! The exponential critic's loss form (the loss itself is rs-agent's `td::exponential`).

use serde::{Deserialize, Serialize};

/// Which form of the exponential critic's loss to differentiate.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum CriticLoss {
    /// The paper's J_r = (e^τ − e^u)², with the difference formed in log space. Default.
    #[default]
    Paper,
    /// J_r divided by the detached scale e^{2u}: the same fixed point, every exponent O(δ);
    /// for large |β|·|R|.
    Relative,
}
