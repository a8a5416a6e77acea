//! Parity with Gymnasium 1.4: every golden trajectory in `tests/data/` (recorded from the real
//! Gymnasium, schema `gym-golden/1`, see `docs/dynamics.md`) is
//! reproduced exactly — every f64 state bit, every f32 observation bit, every reward and both
//! episode-end flags — and every seeded reset in `reset_seeds.json` (first and second reset).

use rs_envs::{Acrobot, AcrobotConfig, AcrobotDynamics, CartPole, CartPoleConfig, Env, Integrator};
use serde_json::Value;
use std::path::PathBuf;

/// The recorded data, found at run time: `cargo test` runs tests with `CARGO_MANIFEST_DIR` set
/// to the crate's directory, where the compile-time `env!` would keep the path of the
/// checkout the binary was first built in (cargo reuses a cached test binary when the same
/// sources are built from another directory).
fn data_dir() -> PathBuf {
    let dir = std::env::var_os("CARGO_MANIFEST_DIR")
        .map_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")), PathBuf::from);
    dir.join("tests/data")
}

fn load(name: &str) -> Value {
    let path = data_dir().join(name);
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap()
}

fn hex(v: &Value) -> u64 {
    let s = v.as_str().expect("bits are strings");
    u64::from_str_radix(s.trim_start_matches("0x"), 16).unwrap()
}

fn bits64(v: &Value) -> Vec<u64> {
    v.as_array().unwrap().iter().map(hex).collect()
}

fn bits32(v: &Value) -> Vec<u32> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|b| hex(b) as u32)
        .collect()
}

fn state_bits(env: &dyn Env) -> Vec<u64> {
    env.state().iter().map(|x| x.to_bits()).collect()
}

fn obs_bits(obs: &[f32]) -> Vec<u32> {
    obs.iter().map(|x| x.to_bits()).collect()
}

fn make_env(golden: &Value) -> Box<dyn Env> {
    let p = &golden["params"];
    let f = |k: &str| p[k].as_f64().unwrap_or_else(|| panic!("param {k}"));
    let max = golden["max_episode_steps"].as_u64().map(|m| m as u32);
    match golden["env"].as_str().unwrap() {
        "cartpole" => {
            let cfg = CartPoleConfig {
                gravity: f("gravity"),
                masscart: f("masscart"),
                masspole: f("masspole"),
                length: f("length"),
                polemass_length: Some(f("polemass_length")),
                force_mag: f("force_mag"),
                tau: f("tau"),
                integrator: match p["kinematics_integrator"].as_str().unwrap() {
                    "euler" => Integrator::Euler,
                    _ => Integrator::SemiImplicit,
                },
                theta_threshold_radians: f("theta_threshold_radians"),
                x_threshold: f("x_threshold"),
                sutton_barto_reward: p["sutton_barto_reward"].as_bool().unwrap(),
                max_episode_steps: max,
            };
            assert_eq!(cfg.total_mass(), f("total_mass"));
            Box::new(CartPole::new(cfg))
        }
        "acrobot" => {
            let torque: Vec<f64> = p["AVAIL_TORQUE"]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_f64().unwrap())
                .collect();
            let cfg = AcrobotConfig {
                dt: f("dt"),
                link_length_1: f("LINK_LENGTH_1"),
                link_length_2: f("LINK_LENGTH_2"),
                link_mass_1: f("LINK_MASS_1"),
                link_mass_2: f("LINK_MASS_2"),
                link_com_pos_1: f("LINK_COM_POS_1"),
                link_com_pos_2: f("LINK_COM_POS_2"),
                link_moi: f("LINK_MOI"),
                max_vel_1: f("MAX_VEL_1"),
                max_vel_2: f("MAX_VEL_2"),
                avail_torque: [torque[0], torque[1], torque[2]],
                torque_noise_max: f("torque_noise_max"),
                gravity: f("g"),
                dynamics: match p["book_or_nips"].as_str().unwrap() {
                    "book" => AcrobotDynamics::Book,
                    _ => AcrobotDynamics::Nips,
                },
                max_episode_steps: max,
            };
            Box::new(Acrobot::new(cfg))
        }
        other => panic!("unknown env {other}"),
    }
}

fn replay(name: &str) {
    let g = load(name);
    assert_eq!(g["schema"], "gym-golden/1");
    assert!(
        g["reset_options"].is_null(),
        "{name}: reset options are not used by the goldens"
    );
    let mut env = make_env(&g);
    let obs = env.reset(Some(g["seed"].as_u64().unwrap()));
    assert_eq!(
        state_bits(env.as_ref()),
        bits64(&g["reset_state_bits"]),
        "{name}: reset state"
    );
    if g["from_state"].is_null() {
        assert_eq!(
            obs_bits(&obs),
            bits32(&g["initial"]["obs_bits"]),
            "{name}: reset obs"
        );
    } else {
        let forced: Vec<f64> = bits64(&g["initial"]["state_bits"])
            .into_iter()
            .map(f64::from_bits)
            .collect();
        env.set_state(&forced).unwrap();
        assert_eq!(
            obs_bits(&env.observation()),
            bits32(&g["initial"]["obs_bits"]),
            "{name}: forced-state obs"
        );
    }
    let steps = g["steps"].as_array().unwrap();
    assert_eq!(steps.len() as u64, g["n_steps"].as_u64().unwrap());
    let mut first_terminated = None;
    for s in steps {
        let t = s["t"].as_u64().unwrap();
        let step = env.step(s["a"].as_u64().unwrap() as usize).unwrap();
        assert_eq!(
            state_bits(env.as_ref()),
            bits64(&s["s_bits"]),
            "{name}: state at t={t}"
        );
        assert_eq!(
            obs_bits(&step.observation),
            bits32(&s["o_bits"]),
            "{name}: obs at t={t}"
        );
        assert_eq!(
            step.reward.to_bits(),
            s["r"].as_f64().unwrap().to_bits(),
            "{name}: reward at t={t}"
        );
        assert_eq!(
            step.terminated,
            s["term"].as_bool().unwrap(),
            "{name}: terminated at t={t}"
        );
        assert_eq!(
            step.truncated,
            s["trunc_tl"].as_bool().unwrap(),
            "{name}: truncated at t={t}"
        );
        if step.terminated && first_terminated.is_none() {
            first_terminated = Some(t);
        }
    }
    assert_eq!(
        first_terminated,
        g["terminated_at"].as_u64(),
        "{name}: terminated_at"
    );
}

macro_rules! golden {
    ($($test:ident => $file:literal),* $(,)?) => {
        $(#[test] fn $test() { replay($file); })*

        /// Every golden file in tests/data has a test above.
        #[test]
        fn every_golden_file_is_replayed() {
            let mut listed = vec![$($file),*];
            listed.sort();
            let mut found: Vec<String> = std::fs::read_dir(data_dir())
                .unwrap()
                .map(|e| e.unwrap().file_name().into_string().unwrap())
                .filter(|n| n.ends_with(".json") && n != "reset_seeds.json")
                .collect();
            found.sort();
            assert_eq!(found, listed);
        }
    };
}

golden! {
    acrobot_fromstate_clip1 => "acrobot_fromstate_clip1.json",
    acrobot_fromstate_clip2 => "acrobot_fromstate_clip2.json",
    acrobot_seed0_random => "acrobot_seed0_random.json",
    acrobot_seed1_random => "acrobot_seed1_random.json",
    acrobot_seed3_controller => "acrobot_seed3_controller.json",
    acrobot_seed4_controller => "acrobot_seed4_controller.json",
    acrobot_seed5_long_link => "acrobot_seed5_long_link.json",
    acrobot_seed835_f32trig_reset => "acrobot_seed835_f32trig_reset.json",
    cartpole_fromstate_fast => "cartpole_fromstate_fast.json",
    cartpole_fromstate_past_terminal => "cartpole_fromstate_past_terminal.json",
    cartpole_seed0_random => "cartpole_seed0_random.json",
    cartpole_seed1_random => "cartpole_seed1_random.json",
    cartpole_seed2_random => "cartpole_seed2_random.json",
    cartpole_seed3_controller => "cartpole_seed3_controller.json",
    cartpole_seed4_controller => "cartpole_seed4_controller.json",
    cartpole_seed5_long_pole => "cartpole_seed5_long_pole.json",
    cartpole_seed6_semi_implicit => "cartpole_seed6_semi_implicit.json",
    cartpole_seed7_sutton_barto => "cartpole_seed7_sutton_barto.json",
}

#[test]
fn seeded_resets_match_gymnasium() {
    let g = load("reset_seeds.json");
    assert_eq!(g["schema"], "gym-reset/1");
    let cases = g["cases"].as_array().unwrap();
    assert_eq!(cases.len(), 404);
    for c in cases {
        let seed = c["seed"].as_u64().unwrap();
        let mut env: Box<dyn Env> = match c["env"].as_str().unwrap() {
            "cartpole" => Box::new(CartPole::new(CartPoleConfig::default())),
            _ => Box::new(Acrobot::new(AcrobotConfig::default())),
        };
        let what = format!("{} seed {seed}", c["env"]);
        let obs = env.reset(Some(seed));
        assert_eq!(
            state_bits(env.as_ref()),
            bits64(&c["state_bits"]),
            "{what}: state"
        );
        assert_eq!(obs_bits(&obs), bits32(&c["obs_bits"]), "{what}: obs");
        let obs = env.reset(None);
        assert_eq!(
            state_bits(env.as_ref()),
            bits64(&c["second_reset_state_bits"]),
            "{what}: 2nd state"
        );
        assert_eq!(
            obs_bits(&obs),
            bits32(&c["second_reset_obs_bits"]),
            "{what}: 2nd obs"
        );
    }
}
