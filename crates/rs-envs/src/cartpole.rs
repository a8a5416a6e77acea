//! Cart-Pole, as Gymnasium 1.4's `CartPoleEnv` (Barto, Sutton & Anderson, 1983).
//!
//! A pole is attached by an un-actuated joint to a cart that moves along a frictionless track.
//! The pole starts upright; the goal is to keep it balanced by pushing the cart left or right.
//!
//! ## Action space
//! `Discrete(2)`: 0 pushes the cart to the left, 1 to the right, with force `force_mag`
//! (10 N). Any other action is an [`EnvError::InvalidAction`].
//!
//! ## Observation
//! Four f32 values, the f64 state rounded to nearest:
//!
//! | index | observation | min | max |
//! |---|---|---|---|
//! | 0 | cart position x (m) | -4.8 | 4.8 |
//! | 1 | cart velocity ẋ (m/s) | -inf | inf |
//! | 2 | pole angle θ (rad, 0 = upright) | ≈ -0.418 (-24°) | ≈ 0.418 (24°) |
//! | 3 | pole angular velocity θ̇ (rad/s) | -inf | inf |
//!
//! The state itself stays f64; the observation is a copy and is never fed back.
//!
//! ## Reward
//! +1 for every step, **including the step that terminates the episode**. A step taken after
//! termination (without a reset) that is still terminated earns 0 and logs a one-time warning
//! through the `log` crate, as Gymnasium does. With `sutton_barto_reward`: 0 while not
//! terminated, -1 on the terminating step and on every terminated step after it.
//!
//! ## Start state
//! Each of x, ẋ, θ, θ̇ uniform in [-0.05, 0.05], drawn in that order from numpy's `PCG64`
//! (see [`crate::rng`]); [`CartPole::reset_with_bounds`] changes the bounds as Gymnasium's
//! `options={"low", "high"}` does.
//!
//! ## Episode end
//! - Termination: |x| > `x_threshold` (2.4 m) or |θ| > `theta_threshold_radians` (12°),
//!   strict comparisons on the f64 state after the step.
//! - Truncation: the step count reaches `max_episode_steps` (v1: 500, v0 and the paper: 200).
//!
//! ## Dynamics
//! The equations of Florian (2007) integrated with step `tau` (0.02 s), by explicit Euler
//! (positions use the old velocities; the default) or semi-implicit Euler. The expressions and
//! their evaluation order are Gymnasium's, so every bit matches.

use crate::{
    Env, EnvError, Observation, Step, TimeLimit, check_bounds, check_param, check_state_len,
    reseed, rng::NumpyRng, steps_param,
};
use serde::{Deserialize, Serialize};

/// How the equations of motion are integrated over one step of `tau` seconds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Integrator {
    /// Explicit Euler: positions advance with the velocities from before the step (Gymnasium's
    /// default, `kinematics_integrator = "euler"`).
    #[default]
    Euler,
    /// Semi-implicit Euler: velocities first, then positions with the new velocities.
    SemiImplicit,
}

/// Every constant of Cart-Pole. Defaults are Gymnasium's `CartPole-v1`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct CartPoleConfig {
    /// Gravitational acceleration, m/s². Default 9.8.
    pub gravity: f64,
    /// Mass of the cart, kg. Default 1.0.
    pub masscart: f64,
    /// Mass of the pole, kg. Default 0.1.
    pub masspole: f64,
    /// Half the pole's length (pivot to centre of mass), m. Default 0.5.
    pub length: f64,
    /// Pole mass × half length, kg·m. `None` (the default) computes `masspole * length`, as
    /// Gymnasium does at construction. Setting `length` alone afterwards, as the paper's authors
    /// did in their robustness tests, leaves it at 0.05: express that with `Some(0.05)`.
    pub polemass_length: Option<f64>,
    /// Magnitude of the force applied to the cart, N. Default 10.0.
    pub force_mag: f64,
    /// Time step, s. Default 0.02.
    pub tau: f64,
    /// Integration scheme. Default explicit Euler.
    pub integrator: Integrator,
    /// Pole angle beyond which the episode terminates, rad. Default 12° = 0.20943951023931953.
    pub theta_threshold_radians: f64,
    /// Cart position beyond which the episode terminates, m. Default 2.4.
    pub x_threshold: f64,
    /// Sutton & Barto's reward: 0 per step, -1 on termination. Default false.
    pub sutton_barto_reward: bool,
    /// Time limit in steps (`TimeLimit`); `None` never truncates. Default 500 (`CartPole-v1`).
    pub max_episode_steps: Option<u32>,
}

impl Default for CartPoleConfig {
    fn default() -> Self {
        CartPoleConfig {
            gravity: 9.8,
            masscart: 1.0,
            masspole: 0.1,
            length: 0.5,
            polemass_length: None,
            force_mag: 10.0,
            tau: 0.02,
            integrator: Integrator::Euler,
            theta_threshold_radians: 12.0 * 2.0 * std::f64::consts::PI / 360.0,
            x_threshold: 2.4,
            sutton_barto_reward: false,
            max_episode_steps: Some(500),
        }
    }
}

impl CartPoleConfig {
    /// The names [`CartPoleConfig::set_param`] accepts.
    pub const PARAMS: &'static [&'static str] = &[
        "gravity",
        "masscart",
        "masspole",
        "length",
        "polemass_length",
        "force_mag",
        "tau",
        "theta_threshold_radians",
        "x_threshold",
        "max_episode_steps",
    ];

    /// `CartPole-v1`: 500-step time limit (the default).
    pub fn v1() -> Self {
        Self::default()
    }

    /// `CartPole-v0`: 200-step time limit, as in the paper's experiments.
    pub fn v0() -> Self {
        CartPoleConfig {
            max_episode_steps: Some(200),
            ..Self::default()
        }
    }

    /// `polemass_length` as the dynamics use it.
    pub fn polemass_length(&self) -> f64 {
        self.polemass_length.unwrap_or(self.masspole * self.length)
    }

    /// `total_mass = masspole + masscart`, as Gymnasium computes it.
    pub fn total_mass(&self) -> f64 {
        self.masspole + self.masscart
    }

    /// Check every constant as [`Self::set_param`] would (a configuration read from a file is
    /// held to the same rules as one built from the command line).
    pub fn validate(&self) -> Result<(), EnvError> {
        let mut probe = self.clone();
        for (name, value) in [
            ("gravity", self.gravity),
            ("masscart", self.masscart),
            ("masspole", self.masspole),
            ("length", self.length),
            ("force_mag", self.force_mag),
            ("tau", self.tau),
            ("theta_threshold_radians", self.theta_threshold_radians),
            ("x_threshold", self.x_threshold),
        ]
        .into_iter()
        .chain(self.polemass_length.map(|v| ("polemass_length", v)))
        .chain(
            self.max_episode_steps
                .map(|m| ("max_episode_steps", f64::from(m))),
        ) {
            probe.set_param(name, value)?;
        }
        Ok(())
    }

    /// Set a constant by its Gymnasium name (see [`Self::PARAMS`]), refusing values that are not
    /// physical (non-finite; masses, lengths, force, time step and thresholds must be positive;
    /// `max_episode_steps` a positive whole number).
    pub fn set_param(&mut self, name: &str, value: f64) -> Result<(), EnvError> {
        // Every constant but gravity must be positive; gravity only finite (≥ 0 stays physical).
        let (slot, positive) = match name {
            "gravity" => (&mut self.gravity, false),
            "masscart" => (&mut self.masscart, true),
            "masspole" => (&mut self.masspole, true),
            "length" => (&mut self.length, true),
            "polemass_length" => {
                check_param(name, value, true)?;
                self.polemass_length = Some(value);
                return Ok(());
            }
            "force_mag" => (&mut self.force_mag, true),
            "tau" => (&mut self.tau, true),
            "theta_threshold_radians" => (&mut self.theta_threshold_radians, true),
            "x_threshold" => (&mut self.x_threshold, true),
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
        if name == "gravity" && value < 0.0 {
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

/// The Cart-Pole environment. See the [module documentation](self).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CartPole {
    config: CartPoleConfig,
    polemass_length: f64,
    total_mass: f64,
    state: [f64; 4],
    rng: Option<NumpyRng>,
    /// Gymnasium's `steps_beyond_terminated` (`None` until the first terminated step).
    steps_beyond_terminated: Option<u64>,
    time: TimeLimit,
    ready: bool,
}

impl CartPole {
    /// A new environment; call [`Env::reset`] before stepping.
    pub fn new(config: CartPoleConfig) -> Self {
        CartPole {
            polemass_length: config.polemass_length(),
            total_mass: config.total_mass(),
            time: TimeLimit::new(config.max_episode_steps),
            config,
            state: [0.0; 4],
            rng: None,
            steps_beyond_terminated: None,
            ready: false,
        }
    }

    /// The configuration.
    pub fn config(&self) -> &CartPoleConfig {
        &self.config
    }

    /// Check a saved environment (a checkpoint's) against the configuration its run declares:
    /// the same constants, the derived ones as [`CartPole::new`] computes them, a finite state,
    /// and a reset already done.
    pub(crate) fn check_saved(&self, spec: &CartPoleConfig) -> Result<(), String> {
        let fresh = CartPole::new(spec.clone());
        if self.config != *spec {
            return Err("its constants differ from the run's environment".into());
        }
        if self.polemass_length.to_bits() != fresh.polemass_length.to_bits()
            || self.total_mass.to_bits() != fresh.total_mass.to_bits()
            || self.time.max != fresh.time.max
        {
            return Err("its derived constants differ from the run's environment".into());
        }
        if !self.ready || self.rng.is_none() {
            return Err("it was never reset".into());
        }
        if !self.state.iter().all(|v| v.is_finite()) {
            return Err("its state is not finite".into());
        }
        if self
            .steps_beyond_terminated
            .is_some_and(|n| n > crate::COUNTER_LIMIT)
        {
            return Err(format!(
                "steps_beyond_terminated is above {} (not a count a run reaches)",
                crate::COUNTER_LIMIT
            ));
        }
        Ok(())
    }

    /// The bounds of `reset`'s uniform draws without `options` (Gymnasium's: every state value
    /// in [-0.05, 0.05]).
    pub const RESET_BOUNDS: (f64, f64) = (-0.05, 0.05);

    /// Reset with each state component uniform in `[low, high]` (Gymnasium's
    /// `options={"low": low, "high": high}`).
    pub fn reset_with_bounds(
        &mut self,
        seed: Option<u64>,
        low: f64,
        high: f64,
    ) -> Result<Observation, EnvError> {
        check_bounds(low, high)?;
        self.state = reseed(&mut self.rng, seed).uniform_array(low, high);
        self.steps_beyond_terminated = None;
        self.time.elapsed = 0;
        self.ready = true;
        Ok(self.observation())
    }

    /// The time derivatives (ẍ, θ̈) for a force, in Gymnasium's evaluation order.
    fn accelerations(&self, force: f64) -> (f64, f64) {
        let c = &self.config;
        let [_, _, theta, theta_dot] = self.state;
        let costheta = theta.cos();
        let sintheta = theta.sin();
        let temp = (force + ((self.polemass_length * (theta_dot * theta_dot)) * sintheta))
            / self.total_mass;
        let thetaacc = ((c.gravity * sintheta) - (costheta * temp))
            / (c.length * ((4.0 / 3.0) - ((c.masspole * (costheta * costheta)) / self.total_mass)));
        let xacc = temp - (((self.polemass_length * thetaacc) * costheta) / self.total_mass);
        (xacc, thetaacc)
    }
}

impl Env for CartPole {
    fn observation_size(&self) -> usize {
        4
    }

    fn reward_bounds(&self) -> Option<(f64, f64)> {
        Some(if self.config.sutton_barto_reward {
            (-1.0, 0.0)
        } else {
            (0.0, 1.0)
        })
    }

    fn kind(&self) -> Option<crate::EnvKind> {
        Some(crate::EnvKind::Cartpole)
    }

    fn num_actions(&self) -> usize {
        2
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
        if action >= 2 {
            return Err(EnvError::InvalidAction {
                action,
                num_actions: 2,
            });
        }
        let tau = self.config.tau;
        let force = if action == 1 {
            self.config.force_mag
        } else {
            -self.config.force_mag
        };
        let (xacc, thetaacc) = self.accelerations(force);
        let [mut x, mut x_dot, mut theta, mut theta_dot] = self.state;
        match self.config.integrator {
            Integrator::Euler => {
                x += tau * x_dot;
                x_dot += tau * xacc;
                theta += tau * theta_dot;
                theta_dot += tau * thetaacc;
            }
            Integrator::SemiImplicit => {
                x_dot += tau * xacc;
                x += tau * x_dot;
                theta_dot += tau * thetaacc;
                theta += tau * theta_dot;
            }
        }
        self.state = [x, x_dot, theta, theta_dot];

        let c = &self.config;
        let terminated = x < -c.x_threshold
            || x > c.x_threshold
            || theta < -c.theta_threshold_radians
            || theta > c.theta_threshold_radians;
        let sutton_barto = c.sutton_barto_reward;
        let reward = if !terminated {
            if sutton_barto { 0.0 } else { 1.0 }
        } else if self.steps_beyond_terminated.is_none() {
            // The pole just fell: this step is still paid.
            self.steps_beyond_terminated = Some(0);
            if sutton_barto { -1.0 } else { 1.0 }
        } else {
            let beyond = self.steps_beyond_terminated.get_or_insert(0);
            if *beyond == 0 {
                log::warn!(
                    "You are calling 'step()' even though this environment has already returned \
                     terminated = True. You should always call 'reset()' once you receive \
                     'terminated = True' -- any further steps are undefined behavior."
                );
            }
            *beyond = beyond.saturating_add(1);
            if sutton_barto { -1.0 } else { 0.0 }
        };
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
        Ok(())
    }

    fn save(&self) -> Option<crate::SavedEnv> {
        crate::SavedEnv::of("cartpole", self).ok()
    }

    fn restore(&mut self, saved: crate::SavedEnv) -> Result<(), EnvError> {
        crate::restore_checked(self, saved, "cartpole", |env, fresh| {
            env.check_saved(&fresh.config)
        })
    }

    fn observation(&self) -> Observation {
        let s = self.state;
        Observation::from_slice(&[s[0] as f32, s[1] as f32, s[2] as f32, s[3] as f32])
    }
}
