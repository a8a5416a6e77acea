//! The experiment → report pipeline on a tiny plan (every preset, 2 tuning seeds × 2 rates,
//! 2 evaluation seeds, 20 episodes), trained once for the tests that read it ([`fixture`]):
//! shards (each stage trained by two workers) merge to the unsharded (one worker) run's report, the plots are real PNG and SVG files with one series
//! per configuration, `report.md` lists every configuration and every claim's verdicts, and
//! broken inputs are refused with exit code 2.

use crate::common::{copy_tree, rs_train};
use predicates::prelude::*;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

fn experiment_with(out: &Path, seeds: &str, extra: &[&str]) {
    let mut c = rs_train();
    c.args(["experiment", "all", "--seeds", seeds, "--eval-seeds", "2"])
        .args(["--lrs", "3e-4,1e-3"])
        .args([
            "--episodes",
            "20",
            "--eval-episodes",
            "20",
            "--perturb-episodes",
            "5",
            "--quiet",
            "--out",
        ])
        .arg(out)
        .args(extra);
    c.assert().success();
}

/// The whole experiment in one directory, both stages, one population at a time.
fn experiment(out: &Path, seeds: &str) {
    experiment_with(out, seeds, &["--workers", "1"]);
}

/// Two shards, two populations at a time: both tuning stages, then both evaluation stages
/// with every shard's tuning (the report must not tell the difference).
fn experiment_sharded(s1: &Path, s2: &Path, seeds: &str) {
    let (a, b) = (s1.to_str().unwrap(), s2.to_str().unwrap());
    for (dir, shard) in [(s1, "1/2"), (s2, "2/2")] {
        experiment_with(
            dir,
            seeds,
            &["--shard", shard, "--workers", "2", "--stage", "tune"],
        );
    }
    // The truth preset trains with the first shard's tuning stage, beside its populations
    // (its tasks in worker processes, each kept in truth-tasks/ until truth.json is written).
    assert!(s1.join("truth.json").is_file() && !s2.join("truth.json").exists());
    assert!(!s1.join("truth-tasks").exists());
    for (dir, shard) in [(s1, "1/2"), (s2, "2/2")] {
        experiment_with(
            dir,
            seeds,
            &[
                "--shard",
                shard,
                "--workers",
                "2",
                "--stage",
                "eval",
                "--tuned",
                a,
                b,
            ],
        );
    }
}

fn report(dirs: &[&Path], out: &Path) -> assert_cmd::assert::Assert {
    rs_train()
        .arg("report")
        .args(dirs)
        .args(["--quiet", "--out"])
        .arg(out)
        .assert()
}

fn read(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// The experiment every test below reads: the plan trained whole (one worker) and as two
/// shards (two workers), and the report of each. Trained once for all of them; a test that
/// changes a directory works on its own copy ([`copy_of`]).
struct Fixture {
    whole: PathBuf,
    s1: PathBuf,
    s2: PathBuf,
    /// The unsharded run's report.
    a: PathBuf,
    /// The shards' report.
    b: PathBuf,
}

fn fixture() -> &'static Fixture {
    static FIXTURE: OnceLock<Fixture> = OnceLock::new();
    FIXTURE.get_or_init(|| {
        // under the target directory's scratch space, replaced by each run of the tests
        let root = Path::new(env!("CARGO_TARGET_TMPDIR")).join("report-fixture");
        let _ = std::fs::remove_dir_all(&root);
        std::fs::create_dir_all(&root).unwrap();
        let (whole, s1, s2) = (root.join("whole"), root.join("s1"), root.join("s2"));
        experiment(&whole, "2");
        experiment_sharded(&s1, &s2, "2");
        let (a, b) = (root.join("r-whole"), root.join("r-shards"));
        report(&[&whole], &a).success();
        report(&[&s1, &s2], &b).success();
        Fixture {
            whole,
            s1,
            s2,
            a,
            b,
        }
    })
}

/// A fresh copy of the fixture's experiment directories for a test that changes them.
fn copy_of(name: &str) -> (tempfile::TempDir, PathBuf, PathBuf, PathBuf) {
    let f = fixture();
    let tmp = tempfile::tempdir().unwrap();
    let t = tmp.path().join(name);
    let (whole, s1, s2) = (t.join("whole"), t.join("s1"), t.join("s2"));
    copy_tree(&f.whole, &whole);
    copy_tree(&f.s1, &s1);
    copy_tree(&f.s2, &s2);
    (tmp, whole, s1, s2)
}

fn the_report(f: &Fixture) -> rs_train::report::ReportFile {
    rs_train::report::ReportFile::read(&f.a.join("report.json")).unwrap()
}

#[test]
fn shards_merge_into_the_unsharded_report() {
    let f = fixture();
    let (a, b) = (&f.a, &f.b);
    // The same numbers, tables and plots (report.md differs only in its timing line).
    assert_eq!(read(&a.join("report.json")), read(&b.join("report.json")));
    // (the time section and the list of shards differ)
    let strip = |s: String| -> String {
        let mut timing = false;
        s.lines()
            .filter(|l| {
                if l.starts_with("## ") {
                    timing = l.starts_with("## Time and machine");
                }
                !timing && !l.starts_with("Presets:")
            })
            .collect::<Vec<_>>()
            .join("\n")
    };
    assert_eq!(
        strip(read(&a.join("report.md"))),
        strip(read(&b.join("report.md")))
    );
    let mut svgs = 0;
    for entry in std::fs::read_dir(a).unwrap() {
        let path = entry.unwrap().path();
        let name = path.file_name().unwrap().to_owned();
        match path.extension().and_then(|e| e.to_str()) {
            Some("svg") => {
                svgs += 1;
                assert_eq!(read(&path), read(&b.join(&name)), "{}", path.display());
            }
            Some("png") => {
                // decodes as an RGB image of at least 900 × 520 that is not blank
                let decoder =
                    png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&path).unwrap()));
                let mut r = decoder.read_info().unwrap();
                let mut buf = vec![0; r.output_buffer_size().unwrap()];
                let info = r.next_frame(&mut buf).unwrap();
                assert!(
                    info.width >= 900 && info.height >= 520,
                    "{}",
                    path.display()
                );
                let px = &buf[..info.buffer_size()];
                assert!(px.iter().any(|&v| v < 128), "{} is blank", path.display());
            }
            _ => {}
        }
    }
    assert!(svgs >= 15, "{svgs} SVG plots");
}

#[test]
fn the_plots_draw_one_series_per_configuration() {
    let a = &fixture().a;
    for (stem, configs) in [
        ("fig1-learning", 3),
        ("fig3-learning", 7),
        ("fig4-learning", 7),
    ] {
        let svg = read(&a.join(format!("{stem}.svg")));
        let lines = svg
            .lines()
            .filter(|l| l.starts_with("<polyline") && l.contains("stroke-width=\"2\""))
            .count();
        assert_eq!(lines, configs, "{stem}");
        assert_eq!(svg.matches("<polygon").count(), configs, "{stem}");
    }
}

#[test]
fn report_json_reads_back_typed_and_report_md_lists_every_configuration() {
    let f = fixture();
    let md = read(&f.a.join("report.md"));
    let text = read(&f.a.join("report.json"));
    let file = rs_train::report::ReportFile::read(&f.a.join("report.json")).unwrap();
    assert_eq!(serde_json::to_string_pretty(&file).unwrap(), text);
    // report.md lists every configuration of every preset and a verdict per claim.
    assert_eq!(file.configurations.len(), 3 + 2 + 7 + 7 + 64);
    for c in &file.configurations {
        let row = format!("| {} | {} |", c.preset.name(), c.label);
        assert!(md.contains(&row), "report.md lacks {row}");
        assert_eq!((c.setup.preset, &c.setup.label), (c.preset, &c.label));
    }
    assert!(md.contains("**Every preset's training episodes were overridden to 20"));
    // With a grid of two rates every tuned configuration's rate is at an edge, and the report
    // lists them.
    let tuned = file
        .configurations
        .iter()
        .filter(|c| !c.lr_scores.is_empty())
        .count();
    assert!(tuned > 0);
    assert!(md.contains(&format!(
        "{tuned} of {tuned} tuned configurations chose a rate at an edge of the grid"
    )));
}

#[test]
fn every_claim_is_counted_and_judged() {
    let f = fixture();
    let file = the_report(f);
    let md = read(&f.a.join("report.md"));
    // 22 headline claims, 216 at every β, 8 controls, 16 against the exact optimum (4 MDPs ×
    // 4 learners): every one judged (nothing "not run")
    // and each of the paper's CVaR claims again on the pooled CVaR10 (the paper's estimand)
    let paper_cvar = file
        .claims
        .iter()
        .filter(|c| c.family == file.claims[0].family && c.metric == "test CVaR10")
        .count();
    let pooled = file
        .claims
        .iter()
        .filter(|c| c.family.contains("pooled CVaR10"))
        .count();
    assert!(
        paper_cvar > 0 && pooled == paper_cvar,
        "{paper_cvar} {pooled}"
    );
    // and 6 statements of equivalence (the published neutral learner against the
    // mathematics' on both environments and all three metrics)
    let equivalences = file
        .claims
        .iter()
        .filter(|c| c.family.starts_with("equivalence:"))
        .count();
    assert_eq!(equivalences, 6);
    // and a collapse claim per environment × learner × β of Figs 3 and 4 (2 × 3 × 6)
    let collapses = file
        .claims
        .iter()
        .filter(|c| c.family.starts_with("collapse"))
        .count();
    assert_eq!(collapses, 36);
    assert_eq!(
        file.claims.len(),
        22 + 216 + 8 + 16 + 6 + pooled + collapses
    );
    // every claim has an id, and ids are unique
    let ids: std::collections::HashSet<&str> = file.claims.iter().map(|c| c.id.as_str()).collect();
    assert_eq!(ids.len(), file.claims.len());
    // Fig. 2's two pairs of claims compare the same data (its 2,000-episode agents are the
    // tuned learner's, at the same rate): one of each pair is the other's duplicate
    let duplicates: Vec<&rs_train::report::Claim> = file
        .claims
        .iter()
        .filter(|c| c.duplicate_of.is_some())
        .collect();
    for d in &duplicates {
        let first = file
            .claims
            .iter()
            .find(|c| Some(&c.id) == d.duplicate_of.as_ref())
            .unwrap();
        assert_eq!(
            (first.p, first.holm_verdict.as_str()),
            (d.p, d.holm_verdict.as_str())
        );
        assert_eq!(first.family, d.family);
    }
    for c in &file.claims {
        // the truth family's β = 0 gate leaves a claim not judged, with no p-value, where the
        // learner does not find the risk-neutral optimum on a majority (20 episodes: often)
        if c.verdict == "not judged" {
            assert!(c.family.contains("exact optimum") && c.p.is_none(), "{c:?}");
            assert_eq!(c.holm_verdict, "not judged");
            continue;
        }
        for v in [&c.verdict, &c.holm_verdict] {
            assert!(
                ["supported", "not shown", "contradicted"].contains(&v.as_str()),
                "{v}"
            );
        }
        let (p, holm) = (c.p.unwrap(), c.p_holm.unwrap());
        assert!(0.0 < p && p <= holm && holm <= 1.0, "{c:?}");
    }
    // The rule section names both seed sets and the margin.
    assert!(md.contains("Tuning seeds: 2 (0..2). Evaluation seeds: 2 (2..4)."));
    assert!(md.contains("equivalence margin"));
    assert!(md.contains("No published runs given"));
    assert!(md.contains("## Statements of equivalence"));
    // The paper's "better than" claims at both rates of the grid, from the (tested) tuning
    // agents: Figs 1 and 4 (6 × 3 learners) and Fig. 2's against the tuned 2,000-episode
    // learner (the same agents at 2,000 episodes have no grid of their own); every cell judged.
    assert_eq!(file.robustness.len(), 18 + 1);
    for row in &file.robustness {
        assert_eq!(row.rates.len(), 2, "{}", row.claim);
        for r in &row.rates {
            assert!(
                r.difference.is_some() && r.p.is_some(),
                "{} at {}",
                row.claim,
                r.lr
            );
            assert!(
                ["supported", "not shown", "contradicted"].contains(&r.verdict.as_str()),
                "{}",
                r.verdict
            );
        }
        let verdicts: std::collections::HashSet<&str> =
            row.rates.iter().map(|r| r.verdict.as_str()).collect();
        assert_eq!(row.rate_dependent, verdicts.len() > 1, "{}", row.claim);
    }
    assert!(md.contains("## The paper's claims at every rate of the grid"));
}

#[test]
fn the_summary_of_findings_has_a_sentence_per_verdict() {
    let f = fixture();
    let file = the_report(f);
    let md = read(&f.a.join("report.md"));
    let summary = md
        .split("## Summary of findings")
        .nth(1)
        .and_then(|rest| rest.split("\n## ").next())
        .expect("a summary of findings");
    for c in file
        .claims
        .iter()
        .filter(|c| c.family == file.claims[0].family || c.family.starts_with("equivalence:"))
    {
        let line = summary
            .lines()
            .find(|l| l.contains(&format!("**{}** — {}", c.claim, c.verdict)))
            .unwrap_or_else(|| panic!("no sentence for {} ({})", c.claim, c.verdict));
        if c.verdict == "not shown" && c.mde.is_some() {
            assert!(line.contains("neither shown nor ruled out"), "{line}");
        }
    }
    assert!(
        summary
            .lines()
            .filter(|l| l.starts_with("- "))
            .all(|l| !l.contains("no effect")),
        "{summary}"
    );
}

#[test]
fn the_truth_preset_trains_once_to_the_same_bytes_and_is_reported() {
    let f = fixture();
    let file = the_report(f);
    let md = read(&f.a.join("report.md"));
    // The truth preset ran once, with the unsharded run and with shard 1 (not shard 2), and
    // its section and plots are in the report.
    assert!(f.whole.join("truth.json").is_file() && f.s1.join("truth.json").is_file());
    assert!(!f.s2.join("truth.json").exists());
    // One worker (whole) and two (shard 1) train its 16 populations to the same bytes.
    assert_eq!(
        read(&f.whole.join("truth.json")),
        read(&f.s1.join("truth.json"))
    );
    let truth = file.truth.as_ref().expect("the truth preset's results");
    assert_eq!(truth.cases.len(), 4);
    for case in &truth.cases {
        assert_eq!(case.tracks.len(), 4, "{}", case.mdp);
        for t in &case.tracks {
            assert_eq!(t.cells.len(), 11, "{} {}", case.mdp, t.learner.name());
        }
        assert!(f.a.join(format!("truth-{}.svg", case.mdp)).is_file());
        assert!(f.a.join(format!("truth-{}-gap.svg", case.mdp)).is_file());
    }
    assert!(md.contains("## The learners against the exact optimum"));
}

#[test]
fn the_evaluation_stage_trains_a_missing_truth_preset_to_the_same_bytes() {
    let f = fixture();
    let (_tmp, whole, s1, s2) = copy_of("truth");
    // Where the tuning stage left no truth.json (an earlier rs-train's), the evaluation stage
    // trains the preset on its own: the same bytes.
    std::fs::remove_file(s1.join("truth.json")).unwrap();
    let tuned = [s1.to_str().unwrap(), s2.to_str().unwrap()];
    experiment_with(
        &s1,
        "2",
        &[
            "--shard",
            "1/2",
            "--workers",
            "2",
            "--stage",
            "eval",
            "--tuned",
            tuned[0],
            tuned[1],
        ],
    );
    assert_eq!(read(&s1.join("truth.json")), read(&f.s1.join("truth.json")));
    assert!(!s1.join("truth-tasks").exists() && !whole.join("truth-tasks").exists());
}

#[test]
fn the_published_runs_are_set_beside_the_authors_variant() {
    // The published code's runs beside the `authors` variant's tuning agents (which are
    // tested too): two configurations of this plan, one that is not in it.
    let tmp = tempfile::tempdir().unwrap();
    let t = tmp.path();
    let runs = t.join("runs.jsonl");
    let line = |game: &str, beta: f64, lr: f64, seed: u64, v: f64| {
        format!(
            "{{\"game\": \"{game}\", \"beta\": {beta}, \"lr\": {lr}, \"seed\": {seed}, \
             \"train_mean\": {v}, \"train_last10_mean\": {v}, \"test_mean\": {v}, \
             \"test_cvar10\": {v}, \"loop_means\": [{v}]}}\n"
        )
    };
    let text = [
        line("cartpole", 0.001, 0.001, 0, 15.0),
        line("cartpole", 0.001, 0.001, 1, 25.0),
        line("acrobot", -0.01, 0.0003, 0, -150.0),
        line("cartpole", 0.001, 0.0007, 0, 30.0),
    ]
    .concat();
    std::fs::write(&runs, text).unwrap();
    rs_train()
        .arg("report")
        .arg(&fixture().whole)
        .args(["--quiet", "--published"])
        .arg(&runs)
        .arg("--out")
        .arg(t.join("r-published"))
        .assert()
        .success();
    let with = rs_train::report::ReportFile::read(&t.join("r-published/report.json")).unwrap();
    let rows = with.published.expect("the comparison");
    assert_eq!(rows.len(), 2, "{rows:?}");
    let (acrobot, cartpole) = (&rows[0], &rows[1]);
    assert_eq!((acrobot.env.as_str(), acrobot.beta), ("acrobot", -0.01));
    assert_eq!(acrobot.published.runs.len(), 1);
    // distributional: every tuning seed of the configuration, not only the published seeds
    assert_eq!(acrobot.variant.runs.len(), 2, "both tuning seeds");
    assert_eq!(cartpole.published.intervals[0].unwrap().0, 20.0);
    assert_eq!(cartpole.published.collapsed, 1, "test mean below 20");
    assert_eq!(cartpole.variant.runs.len(), 2);
    for r in &rows {
        assert!(
            r.p_values.iter().flatten().all(|&p| 0.0 < p && p <= 1.0),
            "{r:?}"
        );
        for run in &r.variant.runs {
            // every tested agent's CVaR10 is at most its test mean
            assert!(run.values[3] <= run.values[2], "{run:?}");
        }
    }
    // the published code's own claims: registered, learner `published`; "not run" where its
    // runs at the published rate do not give two a side
    let own: Vec<&rs_train::report::Claim> = with
        .claims
        .iter()
        .filter(|c| c.learner == "published")
        .collect();
    assert_eq!(own.len(), 6);
    assert!(own.iter().all(|c| c.verdict == "not run"), "{own:?}");
    let md = read(&t.join("r-published/report.md"));
    assert!(md.contains("## The published code, as a distribution"));
    assert!(
        md.contains("| cartpole β=0.001 lr=0.001 | published | 2 |"),
        "{md}"
    );
}

#[test]
fn broken_inputs_are_refused_and_rerunning_the_shards_completes_them() {
    let f = fixture();
    let (tmp, whole, s1, s2) = copy_of("broken");
    let t = tmp.path();
    // A shard alone is incomplete.
    report(&[&s1], &t.join("r-bad"))
        .code(2)
        .stderr(predicate::str::contains("incomplete experiment"));
    // The same shard twice.
    report(&[&s1, &s1], &t.join("r-bad"))
        .code(2)
        .stderr(predicate::str::contains("the same shard given twice"));
    // A directory of another plan.
    let other = t.join("other");
    experiment_with(&other, "3", &["--shard", "2/2", "--stage", "tune"]);
    report(&[&s1, &other], &t.join("r-bad")).code(2).stderr(
        predicate::str::contains("different plan").and(predicate::str::contains("2 seeds vs 3")),
    );
    // A shard whose population directory is gone (a job missing), and one left unfinished.
    let pop = std::fs::read_dir(&s2)
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| p.is_dir())
        .unwrap();
    std::fs::rename(&pop, t.join("moved")).unwrap();
    report(&[&s1, &s2], &t.join("r-bad"))
        .code(2)
        .stderr(predicate::str::contains("missing: the jobs"));
    std::fs::rename(t.join("moved"), &pop).unwrap();
    std::fs::remove_file(pop.join("summary.json")).unwrap();
    report(&[&s1, &s2], &t.join("r-bad"))
        .code(2)
        .stderr(predicate::str::contains("unfinished (no summary.json)"));
    // Re-running the shard's commands finishes it, and the report is whole again.
    experiment_sharded(&s1, &s2, "2");
    report(&[&s1, &s2], &t.join("r-again")).success();
    assert_eq!(
        read(&f.a.join("report.json")),
        read(&t.join("r-again").join("report.json"))
    );
    // Without the truth preset's file the report says which stage writes it.
    std::fs::rename(whole.join("truth.json"), t.join("truth.json")).unwrap();
    report(&[&whole], &t.join("r-bad"))
        .code(2)
        .stderr(predicate::str::contains("no truth.json"));
    std::fs::rename(t.join("truth.json"), whole.join("truth.json")).unwrap();
    // Not an experiment directory at all.
    report(&[t], &t.join("r-bad"))
        .code(2)
        .stderr(predicate::str::contains("not an experiment directory"));
}

/// The committed `results/report.json` is a `ReportFile`: read typed and written again, it is
/// the same bytes.
#[test]
fn the_committed_report_reads_back_typed() {
    let dir = std::env::var_os("CARGO_MANIFEST_DIR").expect("run by cargo test");
    let path = std::path::Path::new(&dir).join("../../results/report.json");
    let file = rs_train::report::ReportFile::read(&path).unwrap();
    assert!(!file.configurations.is_empty() && !file.claims.is_empty());
    assert_eq!(serde_json::to_string_pretty(&file).unwrap(), read(&path));
}

/// Every tuning population's `metrics.csv` rows of `dir`, without the agent's index in its
/// population, sorted: the agents' training, whatever populations they trained in.
fn tuning_rows(dir: &Path) -> Vec<String> {
    let jobs: serde_json::Value = serde_json::from_str(&read(&dir.join("jobs.json"))).unwrap();
    let mut rows: Vec<String> = jobs["populations"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|p| {
            dir.join(p["dir"].as_str().unwrap())
                .join("metrics.csv")
                .exists()
        })
        .flat_map(|p| {
            let csv = read(&dir.join(p["dir"].as_str().unwrap()).join("metrics.csv"));
            csv.lines()
                .skip(1)
                .map(|l| l.split_once(',').unwrap().1.to_string())
                .collect::<Vec<_>>()
        })
        .collect();
    rows.sort();
    rows
}

#[test]
fn a_diverging_tuning_agent_is_dropped_and_its_rate_never_chosen() {
    let tmp = tempfile::tempdir().unwrap();
    let (out, clean) = (tmp.path().join("x"), tmp.path().join("clean"));
    let fig1 = |dir: &Path, lrs: &str| {
        let mut c = rs_train();
        c.args(["experiment", "fig1", "--seeds", "2", "--eval-seeds", "2"])
            .args(["--lrs", lrs, "--episodes", "20", "--eval-episodes", "5"])
            .args(["--perturb-episodes", "5"])
            .args(["--workers", "1", "--quiet", "--out"])
            .arg(dir);
        c.assert()
    };
    // at 1e30 every agent's loss overflows within its first episodes
    fig1(&out, "3e-4,1e30").success();
    let jobs: serde_json::Value = serde_json::from_str(&read(&out.join("jobs.json"))).unwrap();
    let mut diverged = Vec::new();
    for p in jobs["populations"].as_array().unwrap() {
        let path = out.join(p["dir"].as_str().unwrap()).join("diverged.json");
        if path.exists() {
            let file: serde_json::Value = serde_json::from_str(&read(&path)).unwrap();
            diverged.extend(file["agents"].as_array().unwrap().clone());
        }
    }
    // fig1's three configurations × two seeds at 1e30, and nothing at 3e-4
    assert_eq!(diverged.len(), 6, "{diverged:?}");
    let all_jobs = jobs["jobs"].as_array().unwrap();
    for d in &diverged {
        assert!(
            d["message"].as_str().unwrap().contains("non-finite loss"),
            "{d}"
        );
        let job = &all_jobs[d["job"].as_u64().unwrap() as usize];
        assert_eq!(job["lr"].as_f64(), Some(1e30), "{job}");
    }
    let eval: serde_json::Value = serde_json::from_str(&read(&out.join("jobs-eval.json"))).unwrap();
    let chosen = eval["chosen"].as_array().unwrap();
    assert_eq!(chosen.len(), 3);
    assert!(
        chosen.iter().all(|c| c["lr"].as_f64() == Some(3e-4)),
        "{chosen:?}"
    );
    // The agents that did not diverge have the bits of an experiment without the rate.
    fig1(&clean, "3e-4").success();
    let rows = tuning_rows(&out);
    assert!(!rows.is_empty());
    assert_eq!(rows, tuning_rows(&clean));
    // The report marks the rate and lists the configurations.
    let r = tmp.path().join("report");
    report(&[&out], &r).success();
    let md = read(&r.join("report.md"));
    assert!(md.contains("| fig1 | b0 | **"), "{md}");
    assert!(md.contains(" | diverged |"), "{md}");
    assert!(
        md.contains("a tuning seed's loss of 3 configurations became non-finite"),
        "{md}"
    );
    // A grid on which every rate diverges is refused, with what to do.
    let all = tmp.path().join("all");
    let a = fig1(&all, "1e30").failure().code(2);
    let stderr = String::from_utf8(a.get_output().stderr.clone()).unwrap();
    assert!(
        stderr.contains("diverged at every rate of the grid"),
        "{stderr}"
    );
    assert!(stderr.contains("give --lrs lower rates"), "{stderr}");
}

/// The perturbation tests are the evaluation stage's: a population without its `perturb.json`
/// is refused by `report` with what to run, and a re-run of the experiment tests it again (and
/// only it), giving the same report; another `--perturb-episodes` tests every population again.
#[test]
fn the_evaluation_stage_tests_under_perturbations_and_a_rerun_completes_them() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("x");
    let fig1 = |perturb: &str| {
        let mut c = rs_train();
        c.args(["experiment", "fig1", "--seeds", "1", "--eval-seeds", "2"])
            .args(["--lrs", "1e-3", "--episodes", "5", "--eval-episodes", "3"])
            .args([
                "--perturb-episodes",
                perturb,
                "--workers",
                "1",
                "--quiet",
                "--out",
            ])
            .arg(&out);
        c.assert().success();
    };
    fig1("3");
    let eval: serde_json::Value = serde_json::from_str(&read(&out.join("jobs-eval.json"))).unwrap();
    let pops: Vec<std::path::PathBuf> = eval["populations"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| out.join(p["dir"].as_str().unwrap()))
        .collect();
    let files: Vec<std::path::PathBuf> = pops.iter().map(|p| p.join("perturb.json")).collect();
    assert!(
        files.iter().all(|f| f.is_file()),
        "every Fig. 1 population is tested"
    );
    let first: serde_json::Value = serde_json::from_str(&read(&files[0])).unwrap();
    assert_eq!(first["episodes"], 3);
    // Cart-Pole: 2 kinds × 7 lengths for each agent of the population
    let agents = serde_json::from_str::<serde_json::Value>(&read(&pops[0].join("config.json")))
        .unwrap()["agents"]
        .as_array()
        .unwrap()
        .len();
    assert_eq!(first["tests"].as_array().unwrap().len(), agents * 14);
    let whole = tmp.path().join("r1");
    report(&[&out], &whole).success();
    let md = read(&whole.join("report.md"));
    assert!(md.contains("under each perturbation: 3."), "{md}");

    // A population that lost its tests: refused, naming the file and what to run.
    let kept = read(&files[0]);
    std::fs::remove_file(&files[0]).unwrap();
    report(&[&out], &tmp.path().join("r2"))
        .code(2)
        .stderr(predicate::str::contains("perturb.json"))
        .stderr(predicate::str::contains("--stage eval"));
    // The re-run trains nothing and tests that population again, to the same bits.
    let trained = read(&pops[0].join("metrics.csv"));
    assert!(files.len() >= 2, "{files:?}");
    let modified = |f: &Path| std::fs::metadata(f).unwrap().modified().unwrap();
    let others: Vec<_> = files[1..].iter().map(|f| modified(f)).collect();
    fig1("3");
    assert_eq!(read(&files[0]), kept);
    let after: Vec<_> = files[1..].iter().map(|f| modified(f)).collect();
    assert_eq!(
        after, others,
        "the populations that kept their tests are not tested again"
    );
    assert_eq!(read(&pops[0].join("metrics.csv")), trained);
    let again = tmp.path().join("r3");
    report(&[&out], &again).success();
    assert_eq!(
        read(&again.join("report.json")),
        read(&whole.join("report.json"))
    );

    // Another number of test episodes tests every population again.
    fig1("4");
    for f in &files {
        let v: serde_json::Value = serde_json::from_str(&read(f)).unwrap();
        assert_eq!(v["episodes"], 4, "{}", f.display());
    }
    let four = tmp.path().join("r4");
    report(&[&out], &four).success();
    assert!(read(&four.join("report.md")).contains("under each perturbation: 4."));
}
