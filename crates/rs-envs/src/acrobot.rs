//! Acrobot, as Gymnasium 1.4's `AcrobotEnv` (Sutton 1996; dynamics of Sutton & Barto's book).
//!
//! Two links connected in a chain, the first hanging from a fixed pivot; only the joint
//! between the links is actuated. The goal is to swing the tip of the second link above a line
//! one link length above the pivot.
//!
//! ## Action space
//! `Discrete(3)`: the torque on the actuated joint is `avail_torque[action]`, by default
//! -1, 0 or +1 N·m. Any action ≥ 3 is an [`EnvError::InvalidAction`]. (Gymnasium does not
//! check the action and Python's negative indexing wraps `-1` round to +1 N·m; `usize` actions
//! cannot be negative, and this crate refuses out-of-range ones instead of failing later.)
//!
//! ## Observation
//! Six f32 values: `cos θ1, sin θ1, cos θ2, sin θ2, θ̇1, θ̇2`, where θ1 is the angle of the first
//! link from straight down (rad) and θ2 the angle of the second link relative to the first.
//! The angular velocities are bounded to ±4π ≈ ±12.566 and ±9π ≈ ±28.274 rad/s.
//!
//! ## Reward
//! -1 for every step that does not reach the goal, 0 for a step that does. There is no latch:
//! after the goal, stepping on recomputes termination and reward from each new state.
//!
//! ## Start state
//! θ1, θ2, θ̇1, θ̇2 each uniform in [-0.1, 0.1] from numpy's `PCG64`, **rounded to f32** (numpy
//! stores the reset state as float32 until the first step widens it). The reset observation
//! therefore uses numpy's own float32 sine and cosine, which this crate reproduces
//! ([`crate::f32trig`]); f64 trigonometry rounded to f32 would be one ulp off on about 0.2% of
//! seeds (seed 835 is one). Every state after the first step is f64.
//!
//! ## Episode end
//! - Termination: `-cos θ1 - cos(θ2 + θ1) > 1.0` (the tip above the line), on the f64 state.
//! - Truncation: the step count reaches `max_episode_steps` (v1: 500; the paper: 200).
//!
//! ## Dynamics
//! One fourth-order Runge–Kutta step of `dt` (0.2 s) on Gymnasium's `_dsdt`, then θ1 and θ2
//! wrapped into [-π, π] by repeated subtraction and the velocities clipped. Squares are C
//! `pow(x, 2.0)` (as numpy's `x**2`), not `x*x`: the two differ by one ulp on ~0.08% of inputs.

use crate::{
    Env, EnvError, Observation, Step, TimeLimit, check_bounds, check_param, check_state_len,
    f32trig::{cos_f32, sin_f32},
    reseed,
    rng::NumpyRng,
    steps_param,
};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// Which equations of motion `_dsdt` uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum AcrobotDynamics {
    /// Sutton & Barto's book (Gymnasium's default `book_or_nips = "book"`).
    #[default]
    Book,
    /// The NIPS 1996 paper, without the `m2·l1·lc2·θ̇1²·sin θ2` term.
    Nips,
}

/// Every constant of Acrobot. Defaults are Gymnasium's `Acrobot-v1`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct AcrobotConfig {
    /// Integration time step, s. Default 0.2.
    pub dt: f64,
    /// Length of link 1, m. Default 1.0. (Enters the dynamics and the goal height.)
    pub link_length_1: f64,
    /// Length of link 2, m. Default 1.0. (Only drawn in Gymnasium; kept for completeness.)
    pub link_length_2: f64,
    /// Mass of link 1, kg. Default 1.0.
    pub link_mass_1: f64,
    /// Mass of link 2, kg. Default 1.0.
    pub link_mass_2: f64,
    /// Position of the centre of mass of link 1 from its pivot, m. Default 0.5.
    pub link_com_pos_1: f64,
    /// Position of the centre of mass of link 2 from its pivot, m. Default 0.5.
    pub link_com_pos_2: f64,
    /// Moment of inertia of each link, kg·m². Default 1.0.
    pub link_moi: f64,
    /// Bound on |θ̇1|, rad/s. Default 4π.
    pub max_vel_1: f64,
    /// Bound on |θ̇2|, rad/s. Default 9π.
    pub max_vel_2: f64,
    /// Torque of each action, N·m. Default [-1, 0, +1].
    pub avail_torque: [f64; 3],
    /// Uniform noise added to the torque, N·m (one draw from the env's generator per step when
    /// positive). Default 0.
    pub torque_noise_max: f64,
    /// Gravitational acceleration, m/s². Default 9.8.
    pub gravity: f64,
    /// Equations of motion. Default [`AcrobotDynamics::Book`].
    pub dynamics: AcrobotDynamics,
    /// Time limit in steps (`TimeLimit`); `None` never truncates. Default 500 (`Acrobot-v1`).
    pub max_episode_steps: Option<u32>,
}

impl Default for AcrobotConfig {
    fn default() -> Self {
        AcrobotConfig {
            dt: 0.2,
            link_length_1: 1.0,
            link_length_2: 1.0,
            link_mass_1: 1.0,
            link_mass_2: 1.0,
            link_com_pos_1: 0.5,
            link_com_pos_2: 0.5,
            link_moi: 1.0,
            max_vel_1: 4.0 * PI,
            max_vel_2: 9.0 * PI,
            avail_torque: [-1.0, 0.0, 1.0],
            torque_noise_max: 0.0,
            gravity: 9.8,
            dynamics: AcrobotDynamics::Book,
            max_episode_steps: Some(500),
        }
    }
}

impl AcrobotConfig {
    /// The names [`AcrobotConfig::set_param`] accepts (Gymnasium's attribute names in lower case).
    pub const PARAMS: &'static [&'static str] = &[
        "dt",
        "link_length_1",
        "link_length_2",
        "link_mass_1",
        "link_mass_2",
        "link_com_pos_1",
        "link_com_pos_2",
        "link_moi",
        "max_vel_1",
        "max_vel_2",
        "torque_noise_max",
        "gravity",
        "max_episode_steps",
    ];

    /// Check every constant as [`Self::set_param`] would, and the torques finite (a
    /// configuration read from a file is held to the same rules as one built from the command
    /// line).
    pub fn validate(&self) -> Result<(), EnvError> {
        let mut probe = self.clone();
        for (name, value) in [
            ("dt", self.dt),
            ("link_length_1", self.link_length_1),
            ("link_length_2", self.link_length_2),
            ("link_mass_1", self.link_mass_1),
            ("link_mass_2", self.link_mass_2),
            ("link_com_pos_1", self.link_com_pos_1),
            ("link_com_pos_2", self.link_com_pos_2),
            ("link_moi", self.link_moi),
            ("max_vel_1", self.max_vel_1),
            ("max_vel_2", self.max_vel_2),
            ("torque_noise_max", self.torque_noise_max),
            ("gravity", self.gravity),
        ]
        .into_iter()
        .chain(
            self.max_episode_steps
                .map(|m| ("max_episode_steps", f64::from(m))),
        ) {
            probe.set_param(name, value)?;
        }
        if let Some(&t) = self
            .avail_torque
            .iter()
            .find(|t| !(t.is_finite() && t.abs() <= crate::MAX_PARAM))
        {
            return Err(EnvError::InvalidParameter {
                name: "avail_torque".into(),
                value: t,
                reason: "must be finite and at most 1e6 in magnitude",
            });
        }
        Ok(())
    }

    /// Set a constant by name (see [`Self::PARAMS`]; Gymnasium's upper-case spellings such as
    /// `LINK_LENGTH_1` are accepted too), refusing non-physical values: non-finite, and
    /// non-positive for everything but `torque_noise_max` (≥ 0) and `gravity` (≥ 0).
    pub fn set_param(&mut self, name: &str, value: f64) -> Result<(), EnvError> {
        let key = name.to_ascii_lowercase();
        let (slot, positive) = match key.as_str() {
            "dt" => (&mut self.dt, true),
            "link_length_1" => (&mut self.link_length_1, true),
            "link_length_2" => (&mut self.link_length_2, true),
            "link_mass_1" => (&mut self.link_mass_1, true),
            "link_mass_2" => (&mut self.link_mass_2, true),
            "link_com_pos_1" => (&mut self.link_com_pos_1, true),
            "link_com_pos_2" => (&mut self.link_com_pos_2, true),
            "link_moi" => (&mut self.link_moi, true),
            "max_vel_1" => (&mut self.max_vel_1, true),
            "max_vel_2" => (&mut self.max_vel_2, true),
            "torque_noise_max" => (&mut self.torque_noise_max, false),
            "gravity" | "g" => (&mut self.gravity, false),
            "max_episode_steps" => {
                self.max_episode_steps = Some(steps_param(name, value)?);
                return Ok(());
            }
            _ => {
                return Err(EnvError::UnknownParameter {
                    name: name.to_string(),
                    known: Self::PARAMS.join(", "),
                });
            }
        };
        check_param(name, value, positive)?;
        if value < 0.0 {
            return Err(EnvError::InvalidParameter {
                name: name.to_string(),
                value,
                reason: "must not be negative",
            });
        }
        *slot = value;
        Ok(())
    }
}

/// C `pow(x, 2.0)`, which is what numpy's `x**2` computes, and which rounds differently from
/// `x*x` on ~0.08% of inputs (glibc's pow is not correctly rounded).
///
/// glibc's pow (Arm's optimized-routines algorithm, glibc 2.28 on) computes exp(y·ln x) with
/// the error bound `ulperr_exp + |y·ln x|·relerr_log·2^53` ULP, where exp's error is
/// 0.509 ULP (0.511 without FMA) and log's relative error 1.3·2^-68 (1.5·2^-68 without FMA):
/// 0.54 ULP over pow's whole range. For y = 2 and x² in (1e-80, 1e80), |y·ln x| ≤ 184, so
/// the result is within 0.5195 ULP of x². Where x² lies within 0.48 ULP of the double `x*x`
/// (the exact remainder of the product, by FMA, says so), every other double is more than
/// 0.52 ULP from x², so pow's result can only be `x*x`: that is returned. Elsewhere — x²
/// near a midpoint (about one input in 25), a power of two (whose lower neighbour is
/// closer), or outside that range — libm's pow itself is called (the black box stops LLVM
/// from rewriting it as `x*x`). The closest to a midpoint that pow was seen to return the
/// other neighbour is 0.4916 ULP (`tests::pow2_near_midpoints`, which checks the band
/// beside the threshold bit for bit; `tests::pow2_is_libms_pow` checks the whole range).
#[inline]
fn pow2(x: f64) -> f64 {
    let hi = x * x;
    if hi > 1e-80 && hi < 1e80 && hi.to_bits() & MANTISSA != 0 {
        let lo = x.mul_add(x, -hi);
        let ulp = f64::from_bits(hi.to_bits() & !MANTISSA) * f64::EPSILON;
        if lo.abs() <= POW2_SHORTCUT * ulp {
            return hi;
        }
    }
    x.powf(std::hint::black_box(2.0))
}

/// The distance from x² to `x*x`, in ULP, below which [`pow2`] returns `x*x`.
const POW2_SHORTCUT: f64 = 0.48;

/// The mantissa bits of an f64.
const MANTISSA: u64 = (1 << 52) - 1;

/// `pow2` of the link lengths `dsdt` squares: l_c1², l_1², l_c2².
#[derive(Debug, Clone, Copy)]
struct LengthSquares {
    lc1: f64,
    l1: f64,
    lc2: f64,
}

impl LengthSquares {
    fn of(c: &AcrobotConfig) -> Self {
        LengthSquares {
            lc1: pow2(c.link_com_pos_1),
            l1: pow2(c.link_length_1),
            lc2: pow2(c.link_com_pos_2),
        }
    }
}

/// The [`LengthSquares`] of an environment's (fixed) configuration, computed at its first step
/// and kept: the default lengths 1 and 0.5 square to powers of two, which [`pow2`] hands to
/// libm's `pow` (three calls a step, about a seventh of an Acrobot step). A function of the
/// configuration, so it is not saved, and two environments are equal whatever it holds.
#[derive(Debug, Clone, Copy, Default)]
struct SquaresOnce(Option<LengthSquares>);

impl PartialEq for SquaresOnce {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

/// Beyond this many periods from the interval, [`wrap`] reduces in one step instead of looping.
const WRAP_LOOP_LIMIT: f64 = 1024.0;

/// Gymnasium's `wrap(x, m, M)`: repeated subtraction/addition of `M - m` (not a remainder,
/// which rounds differently).
///
/// Gymnasium's loop never ends for ±∞ or for |x| so large that `x - diff == x`; there this
/// returns NaN (for ±∞) or reduces with `rem_euclid` first (for x more than 1024 periods
/// away), values no trajectory from a bounded start reaches.
fn wrap(mut x: f64, m: f64, big_m: f64) -> f64 {
    let diff = big_m - m;
    if x.is_infinite() {
        return f64::NAN;
    }
    if x > big_m + WRAP_LOOP_LIMIT * diff || x < m - WRAP_LOOP_LIMIT * diff {
        x = m + (x - m).rem_euclid(diff);
    }
    while x > big_m {
        x -= diff;
    }
    while x < m {
        x += diff;
    }
    x
}

/// Python's `min(max(x, m), M)`; unlike `f64::clamp` it lets NaN through.
fn bound(x: f64, m: f64, big_m: f64) -> f64 {
    let y = if m > x { m } else { x };
    if big_m < y { big_m } else { y }
}

/// The Acrobot environment. See the [module documentation](self).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Acrobot {
    config: AcrobotConfig,
    state: [f64; 4],
    /// True between a reset and the first step: numpy holds the state as float32 then.
    state_is_f32: bool,
    rng: Option<NumpyRng>,
    time: TimeLimit,
    ready: bool,
    #[serde(skip)]
    squares: SquaresOnce,
}

impl Acrobot {
    /// A new environment; call [`Env::reset`] before stepping.
    pub fn new(config: AcrobotConfig) -> Self {
        Acrobot {
            time: TimeLimit::new(config.max_episode_steps),
            config,
            state: [0.0; 4],
            state_is_f32: false,
            rng: None,
            ready: false,
            squares: SquaresOnce::default(),
        }
    }

    /// The configuration.
    pub fn config(&self) -> &AcrobotConfig {
        &self.config
    }

    /// Check a saved environment (a checkpoint's) against the configuration its run declares:
    /// the same constants, a finite state, and a reset already done.
    pub(crate) fn check_saved(&self, spec: &AcrobotConfig) -> Result<(), String> {
        if self.config != *spec || self.time.max != spec.max_episode_steps {
            return Err("its constants differ from the run's environment".into());
        }
        if !self.ready || self.rng.is_none() {
            return Err("it was never reset".into());
        }
        if !self.state.iter().all(|v| v.is_finite()) {
            return Err("its state is not finite".into());
        }
        Ok(())
    }

    /// The bounds of `reset`'s uniform draws without `options` (Gymnasium's: every state value
    /// in [-0.1, 0.1]).
    pub const RESET_BOUNDS: (f64, f64) = (-0.1, 0.1);

    /// Reset with each state component uniform in `[low, high]` (Gymnasium's
    /// `options={"low": low, "high": high}`), rounded to f32 as numpy does.
    pub fn reset_with_bounds(
        &mut self,
        seed: Option<u64>,
        low: f64,
        high: f64,
    ) -> Result<Observation, EnvError> {
        check_bounds(low, high)?;
        let draws: [f64; 4] = reseed(&mut self.rng, seed).uniform_array(low, high);
        self.state = draws.map(|v| f64::from(v as f32));
        self.state_is_f32 = true;
        self.time.elapsed = 0;
        self.ready = true;
        Ok(self.observation())
    }

    /// Gymnasium's `_dsdt`: the derivative of (θ1, θ2, θ̇1, θ̇2) under torque `a`. `sq` holds
    /// the squares of the lengths, `pow2` of the same values wherever they are taken.
    fn dsdt(&self, s: [f64; 4], a: f64, sq: &LengthSquares) -> [f64; 4] {
        let c = &self.config;
        let (m1, m2) = (c.link_mass_1, c.link_mass_2);
        let l1 = c.link_length_1;
        let (lc1, lc2) = (c.link_com_pos_1, c.link_com_pos_2);
        let (i1, i2) = (c.link_moi, c.link_moi);
        let g = c.gravity;
        let [theta1, theta2, dtheta1, dtheta2] = s;
        let cos2 = theta2.cos();
        let sin2 = theta2.sin();
        let d1 =
            (((m1 * sq.lc1) + (m2 * ((sq.l1 + sq.lc2) + (((2.0 * l1) * lc2) * cos2)))) + i1) + i2;
        let d2 = (m2 * (sq.lc2 + ((l1 * lc2) * cos2))) + i2;
        let phi2 = ((m2 * lc2) * g) * ((theta1 + theta2) - (PI / 2.0)).cos();
        let phi1 = ((((((-m2) * l1) * lc2) * pow2(dtheta2)) * sin2)
            - ((((((2.0 * m2) * l1) * lc2) * dtheta2) * dtheta1) * sin2)
            + ((((m1 * lc1) + (m2 * l1)) * g) * (theta1 - (PI / 2.0)).cos()))
            + phi2;
        let denom = ((m2 * sq.lc2) + i2) - (pow2(d2) / d1);
        let ddtheta2 = match c.dynamics {
            AcrobotDynamics::Book => {
                (((a + ((d2 / d1) * phi1)) - ((((m2 * l1) * lc2) * pow2(dtheta1)) * sin2)) - phi2)
                    / denom
            }
            AcrobotDynamics::Nips => ((a + ((d2 / d1) * phi1)) - phi2) / denom,
        };
        let ddtheta1 = (-((d2 * ddtheta2) + phi1)) / d1;
        [dtheta1, dtheta2, ddtheta1, ddtheta2]
    }

    /// One RK4 step of `dt` from `y0` (Gymnasium's `rk4` over `[0, dt]`); `sq` holds the
    /// lengths' squares (Gymnasium takes them in each of the four evaluations: the same bits
    /// each time).
    fn rk4(&self, y0: [f64; 4], torque: f64, sq: &LengthSquares) -> [f64; 4] {
        let h = self.config.dt - 0.0;
        let h2 = h / 2.0;
        let add = |y: [f64; 4], c: f64, k: [f64; 4]| -> [f64; 4] {
            std::array::from_fn(|i| y[i] + (c * k[i]))
        };
        let k1 = self.dsdt(y0, torque, sq);
        let k2 = self.dsdt(add(y0, h2, k1), torque, sq);
        let k3 = self.dsdt(add(y0, h2, k2), torque, sq);
        let k4 = self.dsdt(add(y0, h, k3), torque, sq);
        let h6 = h / 6.0;
        std::array::from_fn(|i| y0[i] + h6 * (((k1[i] + 2.0 * k2[i]) + 2.0 * k3[i]) + k4[i]))
    }

    fn is_terminal(&self) -> bool {
        let s = self.state;
        -s[0].cos() - (s[1] + s[0]).cos() > 1.0
    }
}

impl Env for Acrobot {
    fn observation_size(&self) -> usize {
        6
    }

    fn reward_bounds(&self) -> Option<(f64, f64)> {
        Some((-1.0, 0.0))
    }

    fn kind(&self) -> Option<crate::EnvKind> {
        Some(crate::EnvKind::Acrobot)
    }

    fn num_actions(&self) -> usize {
        3
    }

    fn reset(&mut self, seed: Option<u64>) -> Observation {
        let (low, high) = Self::RESET_BOUNDS;
        self.reset_with_bounds(seed, low, high)
            .expect("the default bounds are valid")
    }

    fn step(&mut self, action: usize) -> Result<Step, EnvError> {
        if !self.ready {
            return Err(EnvError::ResetNeeded);
        }
        let Some(&base) = self.config.avail_torque.get(action) else {
            return Err(EnvError::InvalidAction {
                action,
                num_actions: 3,
            });
        };
        let noise = self.config.torque_noise_max;
        let torque = match self.rng.as_mut() {
            Some(rng) if noise > 0.0 => base + rng.uniform(-noise, noise),
            _ => base,
        };
        let sq = *self
            .squares
            .0
            .get_or_insert_with(|| LengthSquares::of(&self.config));
        let ns = self.rk4(self.state, torque, &sq);
        let c = &self.config;
        self.state = [
            wrap(ns[0], -PI, PI),
            wrap(ns[1], -PI, PI),
            bound(ns[2], -c.max_vel_1, c.max_vel_1),
            bound(ns[3], -c.max_vel_2, c.max_vel_2),
        ];
        self.state_is_f32 = false;
        let terminated = self.is_terminal();
        let reward = if terminated { 0.0 } else { -1.0 };
        let truncated = self.time.tick();
        Ok(Step {
            observation: self.observation(),
            reward,
            terminated,
            truncated,
        })
    }

    fn state(&self) -> Vec<f64> {
        self.state.to_vec()
    }

    fn set_state(&mut self, state: &[f64]) -> Result<(), EnvError> {
        check_state_len(state, 4)?;
        self.state.copy_from_slice(state);
        self.state_is_f32 = false;
        Ok(())
    }

    fn save(&self) -> Option<crate::SavedEnv> {
        crate::SavedEnv::of("acrobot", self).ok()
    }

    fn restore(&mut self, saved: crate::SavedEnv) -> Result<(), EnvError> {
        crate::restore_checked(self, saved, "acrobot", |env, fresh| {
            env.check_saved(&fresh.config)
        })
    }

    fn observation(&self) -> Observation {
        let s = self.state;
        if self.state_is_f32 {
            // numpy's float32 trigonometry on the float32 reset state.
            let (t1, t2) = (s[0] as f32, s[1] as f32);
            return Observation::from_slice(&[
                cos_f32(t1),
                sin_f32(t1),
                cos_f32(t2),
                sin_f32(t2),
                s[2] as f32,
                s[3] as f32,
            ]);
        }
        Observation::from_slice(&[
            s[0].cos() as f32,
            s[0].sin() as f32,
            s[1].cos() as f32,
            s[1].sin() as f32,
            s[2] as f32,
            s[3] as f32,
        ])
    }
}

#[cfg(test)]
mod tests;
