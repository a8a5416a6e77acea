//! `rs-train eval RUN --render FILE.gif`: a few episodes of a run's agents drawn side by side
//! (rs-envs' pictures, Gymnasium's layout) into an animated GIF.
//!
//! Each drawn agent plays in its own environment, reset with the test seed (so every agent
//! starts from the same state), its actions drawn from its stochastic policy with its own
//! generator (seeded by the test seed and the agent's index), as the paper's tests play. An
//! agent whose episode ended shows its last frame until the slowest one ends; then the next
//! episode starts for all. The GIF plays at the environment's Gymnasium frame rate (Cart-Pole
//! 50, Acrobot 15 frames per second) and loops.

use crate::config::RunConfig;
use crate::error::CliError;
use anyhow::Context;
use rs_agent::nn::Prediction;
use rs_agent::{Actor, PopulationOps};
use rs_envs::{EnvKind, NumpyRng};
use std::path::Path;

/// The most agents one GIF draws side by side.
pub const MAX_AGENTS: usize = 8;
/// The most episodes per agent one GIF draws.
pub const MAX_EPISODES: usize = 20;

/// Which agents to draw: those asked for (checked), or the first agent of each β.
pub fn agents(config: &RunConfig, asked: Option<&[usize]>) -> Result<Vec<usize>, CliError> {
    let n = config.agents.len();
    let picked: Vec<usize> = match asked {
        Some(list) => {
            if let Some(&k) = list.iter().find(|&&k| k >= n) {
                return Err(CliError::usage(format!(
                    "--render-agents {k}: the run has agents 0..{}",
                    n - 1
                )));
            }
            list.to_vec()
        }
        None => {
            let mut seen: Vec<u64> = Vec::new();
            (0..n)
                .filter(|&k| {
                    let b = config.agents[k].beta.to_bits();
                    let new = !seen.contains(&b);
                    seen.push(b);
                    new
                })
                .take(MAX_AGENTS)
                .collect()
        }
    };
    if picked.is_empty() || picked.len() > MAX_AGENTS {
        return Err(CliError::usage(format!(
            "--render-agents: give 1 to {MAX_AGENTS} agents, got {}",
            picked.len()
        )));
    }
    Ok(picked)
}

/// Draw `episodes` episodes of `agents` (indices into `actor`'s population) into the GIF
/// `out` (written to a temporary file, then renamed). Returns the number of frames.
pub fn write_gif<B: PopulationOps>(
    out: &Path,
    config: &RunConfig,
    actor: &Actor<B>,
    agents: &[usize],
    episodes: usize,
    seed: u64,
) -> anyhow::Result<usize> {
    if !(1..=MAX_EPISODES).contains(&episodes) {
        return Err(CliError::usage(format!(
            "--render-episodes {episodes}: give 1 to {MAX_EPISODES}"
        ))
        .into());
    }
    let actor = actor.select(agents);
    let spec = &config.env;
    let (w, h) = rs_envs::render::default_size(spec.kind());
    // A 2,400-pixel-wide strip at most: each picture shrinks with more agents.
    let scale = (2400.0 / (w as f64 * agents.len() as f64)).min(1.0);
    let (fw, fh) = (
        ((w as f64 * scale) as u32).max(1),
        ((h as f64 * scale) as u32).max(1),
    );
    // Gymnasium's `render_fps`
    let fps = match spec.kind() {
        EnvKind::Cartpole => 50,
        EnvKind::Acrobot => 15,
    };
    let d = spec.observation_size();
    let mut envs: Vec<_> = agents.iter().map(|_| spec.make()).collect();
    let mut rngs: Vec<NumpyRng> = agents
        .iter()
        .map(|&k| NumpyRng::from_seed(seed.wrapping_add(k as u64)))
        .collect();
    let mut gif_bytes = Vec::new();
    let strip_w = fw * agents.len() as u32;
    let mut frames = 0usize;
    {
        let width = u16::try_from(strip_w).map_err(|_| anyhow::anyhow!("picture too wide"))?;
        let height = u16::try_from(fh).map_err(|_| anyhow::anyhow!("picture too high"))?;
        let mut enc = gif::Encoder::new(&mut gif_bytes, width, height, &[])?;
        enc.set_repeat(gif::Repeat::Infinite)?;
        let stop = || crate::signals::token().is_cancelled();
        for _ in 0..episodes {
            let mut obs: Vec<f32> = envs
                .iter_mut()
                .flat_map(|e| e.reset(Some(seed)).to_vec())
                .collect();
            let mut done = vec![false; agents.len()];
            loop {
                if stop() {
                    return Err(CliError::stopped("--render").into());
                }
                let mut strip = vec![0u8; (strip_w * fh * 3) as usize];
                for (i, env) in envs.iter().enumerate() {
                    let f = rs_envs::render::draw(spec, &env.state(), Some((fw, fh)))?;
                    for y in 0..fh as usize {
                        let src = &f.rgb[y * fw as usize * 3..(y + 1) * fw as usize * 3];
                        let at = (y * strip_w as usize + i * fw as usize) * 3;
                        strip[at..at + src.len()].copy_from_slice(src);
                        if i > 0 {
                            // A grey line between two agents' pictures.
                            strip[at..at + 3].copy_from_slice(&[160, 160, 160]);
                        }
                    }
                }
                let mut frame = gif::Frame::from_rgb_speed(width, height, &strip, 30);
                frame.delay = (100 / fps) as u16;
                enc.write_frame(&frame)?;
                frames += 1;
                if done.iter().all(|&x| x) {
                    break;
                }
                let actions = actor.predict(&obs, Prediction::Sampled(&mut rngs));
                for (i, env) in envs.iter_mut().enumerate() {
                    if done[i] {
                        continue;
                    }
                    let s = env.step(actions[i])?;
                    obs[i * d..(i + 1) * d].copy_from_slice(&s.observation);
                    done[i] = s.terminated || s.truncated;
                }
            }
        }
    }
    crate::files::write_atomic(out, &gif_bytes)
        .with_context(|| format!("writing {}", out.display()))?;
    Ok(frames)
}
