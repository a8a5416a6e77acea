//! What an exptd run is made of, as plain data without Burn.
//!
//! - [`agent`]: one agent of a population ([`AgentSpec`]: seed, β, learning rates, overrides);
//! - [`variant`]: the published code's departures from the mathematics ([`Variant`] and its
//!   switches, [`AuthorsStopping`]);
//! - [`critic`]: the exponential critic's loss form ([`CriticLoss`]);
//! - [`backend`]: the backends by name ([`BackendKind`]);
//! - [`seeding`]: each agent's random streams, from its seed;
//! - [`stats`]: the statistics of a sample of test returns (mean, 90% interval, CVaR, VaR);
//! - [`cancel`]: [`CancelToken`], the flag a run checks at every step;
//! - [`atomic`]: files written under a temporary name and renamed into place.
//!
//! rs-agent re-exports every item at the path it always had (`rs_agent::variant::Variant`,
//! `rs_agent::AgentSpec`, …); rs-report reads and judges run files with them, without Burn.

pub mod agent;
pub mod atomic;
pub mod backend;
pub mod cancel;
pub mod critic;
pub mod seeding;
pub mod stats;
pub mod variant;

pub use agent::AgentSpec;
pub use backend::BackendKind;
pub use cancel::CancelToken;
pub use critic::CriticLoss;
pub use variant::{AuthorsStopping, CriticSpace, SignRule, StopRule, TerminalValue, Variant};
