use super::*;
use rs_agent::AgentSpec;
use rs_envs::EnvKind;

/// A copy of `c` with its JSON field `field` changed to another valid value.
fn changed(c: &RunConfig, field: &str) -> RunConfig {
    let mut v = serde_json::to_value(c).unwrap();
    let old = v[field].clone();
    let new = match field {
        "algo" => serde_json::json!(if c.algo == Algo::Ac {
            "reinforce"
        } else {
            "ac"
        }),
        "env" => serde_json::to_value(rs_envs::EnvSpec::paper(EnvKind::Acrobot)).unwrap(),
        "agents" => serde_json::to_value(vec![AgentSpec::new(7, 0.5, 1e-3)]).unwrap(),
        "hidden" => serde_json::json!([3]),
        "critic_loss" => serde_json::json!("relative"),
        "variant" => serde_json::to_value(rs_agent::Variant::authors()).unwrap(),
        "backend" => serde_json::json!("flex"),
        "exptd_version" => serde_json::json!("0.1.99"),
        "keep_every" => serde_json::json!(5),
        _ => match &old {
            serde_json::Value::Bool(b) => serde_json::json!(!b),
            serde_json::Value::Number(n) if n.is_u64() => {
                serde_json::json!(n.as_u64().unwrap() + 3)
            }
            serde_json::Value::Number(n) => {
                serde_json::json!(n.as_f64().unwrap() * 0.5 - 0.25)
            }
            other => panic!("field {field} ({other}): say how to change it in this test"),
        },
    };
    assert_ne!(old, new, "{field}");
    v[field] = new;
    serde_json::from_value(v).unwrap_or_else(|e| panic!("{field}: {e}"))
}

/// A checkpoint's state whose config is `config` (what `check_belongs` reads of it).
fn state_of(config: RunConfig) -> CheckpointState {
    let adam = || rs_agent::AdamSnapshot {
        time: Vec::new(),
        shapes: Vec::new(),
        m: Vec::new(),
        v: Vec::new(),
    };
    CheckpointState {
        format: FORMAT_VERSION,
        settings: None,
        learner: rs_agent::checkpoint::LearnerState {
            driver: DriverState {
                obs: Vec::new(),
                progress: Vec::new(),
                envs: Vec::new(),
            },
            actor_adam: adam(),
            critic_adam: adam(),
            learner_state: None,
            shapes: Default::default(),
            digests: Default::default(),
            history: Vec::new(),
        },
        payload: RunPayload {
            config,
            min_episodes: 0,
            metrics_bytes: 0,
            metrics_sha256: None,
        },
    }
}

/// Every field of `config.json` is either one a resume may change ([`RESUMABLE_FIELDS`]) or
/// one whose change `check_belongs` refuses, for the actor-critic or for REINFORCE: a field
/// added to `RunConfig` fails here until it is put on one side.
#[test]
fn every_config_field_is_compared_or_declared_resumable() {
    let ac = RunConfig::paper(EnvKind::Cartpole, vec![AgentSpec::new(0, 0.0, 7e-4)]);
    let mut reinforce = ac.clone();
    reinforce.algo = Algo::Reinforce;
    let dir = Path::new("ckpt");
    let serde_json::Value::Object(fields) = serde_json::to_value(&ac).unwrap() else {
        unreachable!()
    };
    for f in fields.keys() {
        let refused = [&ac, &reinforce]
            .iter()
            .any(|base| check_belongs(dir, &state_of((*base).clone()), &changed(base, f)).is_err());
        let resumable = RESUMABLE_FIELDS.contains(&f.as_str());
        assert!(
            refused != resumable,
            "config.json's `{f}`: refused when changed = {refused}, declared resumable = \
             {resumable}; a field is exactly one of the two"
        );
    }
    // terminal_value, the field once forgotten, is named
    let mut edited = ac.clone();
    edited.terminal_value = -100.0;
    let err = check_belongs(dir, &state_of(ac), &edited)
        .unwrap_err()
        .to_string();
    assert!(err.contains("terminal_value"), "{err}");
}
