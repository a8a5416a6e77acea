//! The backends by name. The backends themselves (and the dispatch from a name to a type) are
//! rs-agent's; this crate holds the name, so that files naming a backend are read without Burn.

use serde::{Deserialize, Serialize};

/// Which Burn backend, by name (`config.json`, `--backend`): those the features compile in
/// (rs-agent's backend features turn on the same-named features here, and rs-agent's
/// `RunOn::run` picks the type a name stands for).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum BackendKind {
    /// burn-ndarray (CPU).
    #[cfg(feature = "ndarray")]
    Ndarray,
    /// burn-flex (CPU).
    #[cfg(feature = "flex")]
    Flex,
    /// burn-wgpu (GPU; build with `--features wgpu`).
    #[cfg(feature = "wgpu")]
    Wgpu,
}

impl BackendKind {
    /// The design's CPU backend: ndarray where it is compiled in (then flex, then wgpu).
    #[cfg(any(feature = "ndarray", feature = "flex", feature = "wgpu"))]
    pub const fn cpu_default() -> Self {
        #[cfg(feature = "ndarray")]
        return BackendKind::Ndarray;
        #[cfg(all(not(feature = "ndarray"), feature = "flex"))]
        return BackendKind::Flex;
        #[cfg(all(not(feature = "ndarray"), not(feature = "flex")))]
        return BackendKind::Wgpu;
    }

    /// The faster CPU backend for these small networks: flex where it is compiled in.
    #[cfg(any(feature = "ndarray", feature = "flex", feature = "wgpu"))]
    pub const fn fastest_cpu() -> Self {
        #[cfg(feature = "flex")]
        return BackendKind::Flex;
        #[cfg(not(feature = "flex"))]
        return BackendKind::cpu_default();
    }
}
