use super::*;

const LRS: [f64; 5] = [1e-4, 3e-4, 5e-4, 7e-4, 1e-3];

#[test]
fn preset_sizes() {
    let seeds: Vec<u64> = (0..10).collect();
    assert_eq!(jobs(&[Preset::Fig1], &seeds, &LRS).len(), 3 * 5 * 10);
    assert_eq!(jobs(&[Preset::Fig2], &seeds, &LRS).len(), 5 * 10);
    assert_eq!(jobs(&[Preset::Fig3], &seeds, &LRS).len(), 7 * 5 * 10);
    assert_eq!(jobs(&[Preset::Fig4], &seeds, &LRS).len(), 7 * 5 * 10);
    // Per environment: `default` and `authors` at all 7 β, `linear` at the 6 non-zero
    // ones, 4 single departures at the paper's 2 β, a scale control per |β| (3); plus
    // 2 failure penalties (Cart-Pole).
    let ablation = setups(Preset::Ablation);
    assert_eq!(ablation.len(), 2 * (7 + 6 + 7 + 4 * 2 + 3) + 2);
    let mut labels: Vec<String> = ablation.iter().map(|s| s.label.clone()).collect();
    labels.sort();
    labels.dedup();
    assert_eq!(labels.len(), 64, "labels are unique");
    // `authors` β = 0 is the published code's neutral learner, with its stopping rule.
    let authors0 = ablation
        .iter()
        .find(|s| s.label == "cartpole-authors-b0")
        .unwrap();
    assert_eq!(authors0.variant, Variant::authors());
    assert_eq!(authors0.beta, 0.0);
    let penalty = ablation
        .iter()
        .find(|s| s.label == "cartpole-penalty1000")
        .unwrap();
    assert_eq!((penalty.beta, penalty.terminal_value), (0.0, -1000.0));
}

#[test]
fn overlapping_presets_train_each_agent_once() {
    let all = jobs(&Preset::ALL, &[0], &[7e-4]);
    let unique = training_jobs(&all);
    // Fig. 1 ⊂ Fig. 3; the ablation's 14 default-mathematics rows are Figs 3 and 4; Fig.
    // 2's 2,000-episode setup is not tuned (it takes the 5,000-episode rate).
    assert_eq!(unique.len(), 7 + 1 + 7 + (64 - 14));
    assert!(unique.iter().enumerate().all(|(i, j)| j.index == i));
    let keys: std::collections::HashSet<String> = unique.iter().map(Job::agent_key).collect();
    assert_eq!(keys.len(), unique.len());
    assert!(all.iter().all(|j| keys.contains(&j.agent_key())));
    // Fig. 2 (5000 episodes) is not Fig. 1's neutral agent.
    let fig2 = &jobs(&[Preset::Fig2], &[0], &[7e-4])[0];
    let fig1 = &jobs(&[Preset::Fig1], &[0], &[7e-4])[0];
    assert_ne!(fig2.agent_key(), fig1.agent_key());
}

#[test]
fn evaluation_jobs_take_the_chosen_rates_on_disjoint_seeds() {
    let plan = Plan {
        presets: vec![Preset::Fig1, Preset::Fig2],
        seeds: (0..3).collect(),
        eval_seeds: (3..5).collect(),
        eval_seeds_by_env: Vec::new(),
        lrs: LRS.to_vec(),
        episodes: None,
        eval_episodes: 10,
        backend: BackendKind::Flex,
        exptd_version: "0.1.0".into(),
    };
    let chosen: Vec<ChosenRate> = [
        (Preset::Fig1, "b0", 1e-4),
        (Preset::Fig1, "b0.001", 3e-4),
        (Preset::Fig1, "b-0.001", 5e-4),
        (Preset::Fig2, "b0", 1e-3),
    ]
    .iter()
    .map(|&(preset, label, lr)| ChosenRate {
        preset,
        label: label.into(),
        lr,
    })
    .collect();
    let jobs = plan.eval_jobs(&chosen).unwrap();
    // 3 + 2 setups × 2 seeds, none shared (Fig. 2's 2,000-episode agents train at Fig.
    // 2's rate, not Fig. 1's neutral rate)
    assert_eq!(jobs.len(), 5 * 2);
    assert!(jobs.iter().all(|j| j.seed >= 3));
    let at2000: Vec<&Job> = jobs
        .iter()
        .filter(|j| j.setup.label == "b0-at2000")
        .collect();
    assert!(
        at2000
            .iter()
            .all(|j| j.lr == 1e-3 && j.setup.episodes == 2000)
    );
    assert!(jobs.iter().any(|j| j.setup.label == "b0-at2000"));
    // Had Fig. 2's rate been Fig. 1's, its 2,000-episode agents would be Fig. 1's.
    let mut same = chosen.clone();
    same[3].lr = 1e-4;
    assert_eq!(plan.eval_jobs(&same).unwrap().len(), 4 * 2);
    // A missing rate is an error, not a guess.
    assert!(plan.eval_jobs(&chosen[..3]).is_err());
    // Per-environment seeds: Fig. 4's Acrobot configurations on their own seeds, Cart-Pole's
    // on the plan's.
    let mut both = plan.clone();
    both.presets.push(Preset::Fig4);
    both.eval_seeds_by_env = vec![EnvSeeds {
        env: EnvKind::Acrobot,
        seeds: (3..8).collect(),
    }];
    let fig4 = setups(Preset::Fig4);
    let mut rates = chosen.clone();
    rates.extend(fig4.iter().map(|s| ChosenRate {
        preset: Preset::Fig4,
        label: s.label.clone(),
        lr: 7e-4,
    }));
    let jobs = both.eval_jobs(&rates).unwrap();
    assert_eq!(jobs.len(), 5 * 2 + fig4.len() * 5);
    for j in &jobs {
        let seeds = both.eval_seeds_of(j.setup.env);
        assert!(seeds.contains(&j.seed), "{j:?}");
    }
    assert_eq!(both.eval_seeds_of(EnvKind::Cartpole), &[3, 4]);
}

#[test]
fn eval_seeds_parse_per_environment() {
    let p = |s: &str| s.parse::<EvalSeeds>();
    let e = p("30,cartpole=120").unwrap();
    assert_eq!((e.of(EnvKind::Cartpole), e.of(EnvKind::Acrobot)), (120, 30));
    assert_eq!(e.to_string(), "30,cartpole=120");
    assert_eq!(p(&e.to_string()).unwrap(), e);
    let e = p("acrobot=5").unwrap();
    assert_eq!((e.of(EnvKind::Cartpole), e.of(EnvKind::Acrobot)), (30, 5));
    assert_eq!(p("7").unwrap().per_env, vec![]);
    for bad in [
        "0",
        "cartpole=0",
        "x",
        "30,40",
        "pong=3",
        "cartpole=3,cartpole=4",
        "",
    ] {
        let err = p(bad).unwrap_err();
        assert!(err.starts_with(&format!("--eval-seeds '{bad}'")), "{err}");
    }
}

#[test]
fn shards_partition_the_job_list() {
    let all = jobs(&Preset::ALL, &[0, 1], &[3e-4, 7e-4]);
    let mut seen = Vec::new();
    for i in 1..=3 {
        let shard: Shard = format!("{i}/3").parse().unwrap();
        seen.extend(shard.select(&all).into_iter().map(|j| j.index));
    }
    seen.sort();
    assert_eq!(seen, (0..all.len()).collect::<Vec<_>>());
    assert!("0/3".parse::<Shard>().is_err());
    assert!("4/3".parse::<Shard>().is_err());
    assert!("a/3".parse::<Shard>().is_err());
}

#[test]
fn populations_group_by_architecture() {
    let all = jobs(
        &[Preset::Fig1, Preset::Fig2, Preset::Fig4],
        &[0, 1],
        &[7e-4],
    );
    let groups = populations(&all);
    // Cart-Pole (Fig. 1's 2000 episodes and Fig. 2's 5000 together), Acrobot (Fig. 4),
    // each dealt into two populations alternately
    assert_eq!(groups.len(), 4);
    assert_eq!(groups[0].len() + groups[1].len(), 3 * 2 + 2);
    assert_eq!(groups[1][0].index, 1);
    assert_eq!(groups[2].len() + groups[3].len(), 7 * 2);
    assert_eq!(population_name(&groups[0]), "pop-00000-cartpole");
    // One setup keeps its setup in the name.
    let acrobot = format!("pop-{:05}-acrobot-default", groups[2][0].index);
    assert_eq!(population_name(&groups[2]), acrobot);
    assert_eq!(
        population_name(&groups[0][..2]),
        "pop-00000-cartpole-default"
    );
    let ablation = populations(&jobs(&[Preset::Ablation], &[0], &[7e-4]));
    // every variant and the controls of an environment in two populations
    assert_eq!(ablation.len(), 4);
    assert_eq!(ablation.iter().map(Vec::len).sum::<usize>(), 64);
    assert!(
        ablation
            .iter()
            .all(|g| g.iter().all(|j| j.setup.env == g[0].setup.env))
    );
}

#[test]
fn populations_are_split_at_the_cache_size() {
    // the tuning stage of Fig. 4: 7 configurations × 5 rates × 10 seeds = 350 Acrobot jobs,
    // and with 30 seeds 1,050: more than three populations of 350, so four (an even
    // number, for two workers)
    let seeds: Vec<u64> = (0..10).collect();
    let groups = populations(&jobs(&[Preset::Fig4], &seeds, &LRS));
    assert_eq!(groups.iter().map(Vec::len).collect::<Vec<_>>(), [175, 175]);
    let seeds: Vec<u64> = (0..30).collect();
    let groups = populations(&jobs(&[Preset::Fig4], &seeds, &LRS));
    assert_eq!(
        groups.iter().map(Vec::len).collect::<Vec<_>>(),
        [263, 263, 262, 262]
    );
    // dealt alternately: every fourth job
    assert!(groups[1].iter().all(|j| j.index % 4 == 1));
    // one agent: one population
    let one = &jobs(&[Preset::Fig4], &seeds, &LRS)[..1];
    assert_eq!(populations(one).len(), 1);
    // Cart-Pole keeps two populations up to 2 × 1000 agents
    let groups = populations(&jobs(&[Preset::Fig3], &seeds, &LRS));
    assert_eq!(groups.len(), 2);
}
