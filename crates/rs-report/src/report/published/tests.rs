use super::*;

/// Lines of two machines' formats: this project's (every statistic, no machine recorded)
/// and another machine's with only some statistics (no training mean, or the test mean
/// alone); a line without a test mean is refused with its number.
#[test]
fn runs_with_missing_statistics_are_read_and_pooled() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("a.jsonl"), dir.path().join("b.jsonl"));
    std::fs::write(
        &a,
        "{\"game\": \"cartpole\", \"beta\": 0.0, \"lr\": 0.0007, \"seed\": 2, \
         \"train_mean\": 55.4, \"train_last10_mean\": 60.0, \"test_mean\": 46.8, \
         \"test_cvar10\": 20.0}\n",
    )
    .unwrap();
    std::fs::write(
        &b,
        "{\"game\": \"cartpole\", \"beta\": 0.0, \"lr\": 0.0007, \"seed\": 2, \
         \"train_last100\": 200.0, \"train_mean\": 82.1, \"test_mean\": 200.0, \
         \"test_cvar10\": 200.0, \"machine\": {\"cpu\": \"Intel Xeon\"}}\n\
         {\"game\": \"cartpole\", \"beta\": 0.0, \"lr\": 0.0007, \"seed\": 0, \
         \"test_mean\": 41.6}\n",
    )
    .unwrap();
    let runs = read_runs(&[a.clone(), b.clone()]).unwrap();
    assert_eq!(runs.len(), 3);
    assert_eq!(runs[0].1.machine, UNRECORDED);
    assert_eq!(runs[1].1.machine, "Intel Xeon");
    assert_eq!(runs[2].1.values, [None, None, Some(41.6), None]);
    assert!(!runs[2].1.collapsed && runs[0].1.values[1] == Some(60.0));
    // seed 2 on two machines, different training means
    let stats: Vec<RunStats> = runs.into_iter().map(|(_, r)| r).collect();
    assert_eq!(same_seed_pairs(&stats), (1, 0));
    std::fs::write(
        &a,
        "{\"game\": \"cartpole\", \"beta\": 0.0, \"lr\": 0.0007, \"seed\": 1}\n",
    )
    .unwrap();
    let err = read_runs(&[a]).unwrap_err().to_string();
    assert!(err.contains("line 1") && err.contains("test_mean"), "{err}");
}

#[test]
fn the_permutation_test_by_hand() {
    // 5 + 5 fully separated values: of C(10, 5) = 252 labellings one is as extreme on the
    // claim's side (the observed one), so p ≈ 1/252.
    let t = PermutationTest::new(
        &[10.0, 11.0, 12.0, 13.0, 14.0],
        &[0.0, 1.0, 2.0, 3.0, 4.0],
        3,
    );
    let (p, c) = t.pair();
    assert!((p.p - 1.0 / 252.0).abs() < 0.002, "{p:?}");
    assert!(c.p > 0.99, "{c:?}");
    // Welch by hand: means 12 and 2, variances 2.5 each: se = √(0.5 + 0.5) = 1, df = 8
    let (d, se, df) = welch(&[10.0, 11.0, 12.0, 13.0, 14.0], &[0.0, 1.0, 2.0, 3.0, 4.0]).unwrap();
    assert_eq!((d, se), (10.0, 1.0));
    assert!((df - 8.0).abs() < 1e-12);
}
