//! `rs-train report DIR…`: merge an experiment's shards, check each configuration's learning
//! rate against its tuning stage, read the chosen agents' tests under perturbed physics (the
//! evaluation stage's `perturb.json`), and write `report.md`, `report.json` and the plots. It
//! reads files only: nothing is trained or tested here.
//!
//! Merging refuses directories made with different plans, a job given twice, missing jobs
//! and unfinished populations, each with a message that says what to run. Everything the
//! report computes depends only on the agents' results (every agent is independent of its
//! population), so the shards of an experiment give the same report as the unsharded run.
//!
//! Rules, stated again in `report.md`:
//! - the learning rate of a configuration (preset × environment × learner × β × variant ×
//!   reward scale) is the one with the highest mean over the tuning seeds of the mean training
//!   return over all episodes (ties: the smaller rate);
//! - per seed, the test statistics are those of its 1,000 test episodes (mean, CVaR10, VaR10);
//!   across seeds the report gives the mean with a 90% percentile-bootstrap interval
//!   ([`crate::stats::bootstrap_ci`]) and the interquartile mean;
//! - learning curves: 10-episode averages of the training return, mean over seeds with a
//!   normal-approximation 90% band;
//! - a claim is *supported* when the one-sided sign-flip p-value of the paired (same seed)
//!   difference is below 0.05, *contradicted* when the opposite one is, and *not shown*
//!   otherwise; Holm runs over each family's claims and contraries together.

mod analysis;
mod claims;
mod collapse;
mod figures;
mod findings;
mod judge;
mod markdown;
mod pooled;
mod resampling;
pub use markdown::machine;
mod options;
mod perturb;
pub mod plots;
pub mod published;
mod robustness;
mod truth;

pub use crate::experiment::rates::LR_RULE;
pub use analysis::{AcrossSeeds, ConfigResult};
pub use claims::Claim;
pub use findings::{block_in, glance_block, markers, rewrite_blocks, summary, summary_block};
pub use judge::UNDECIDED;
pub use options::ReportOptions;
pub use perturb::{PerturbPoint, PerturbResult};
pub use robustness::{AtRate, RateRobustness};

use crate::error::CliError;
use crate::experiment::Plan;
use crate::experiment::Stage;
use crate::experiment::merge::merge;
use crate::experiment::rates::chosen_rates;
use crate::files::prepare_out_dir;
use analysis::analyse;
use anyhow::Context;
use figures::draw;
use judge::claims;
use markdown::markdown;
use serde::{Deserialize, Serialize};

/// Everything the report computed (without timings, so shards and the unsharded run give
/// equal files): `report.json`, written and read as this struct.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ReportFile {
    /// The experiment's plan (presets, seeds, episodes, backend).
    pub plan: Plan,
    /// How each configuration's learning rate was chosen.
    pub lr_rule: String,
    /// The equivalence margin as a fraction of the return range.
    pub margin_fraction: f64,
    /// The one-sided level of the verdicts.
    pub alpha: f64,
    /// Every configuration's results.
    pub configurations: Vec<ConfigResult>,
    /// The chosen agents under perturbed physics.
    pub perturbations: Vec<PerturbResult>,
    /// Every claim with its verdicts.
    pub claims: Vec<Claim>,
    /// The learners against the exact optimum (the `truth` preset), where it ran.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub truth: Option<crate::run_files::TruthFile>,
    /// The published code's runs beside the `authors` variant, where its runs were given.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub published: Option<Vec<published::PublishedRow>>,
    /// The paper's headline claims at every rate of the grid, from the tuning seeds.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub robustness: Vec<RateRobustness>,
}

impl ReportFile {
    /// Read a report's `report.json`.
    pub fn read(path: &std::path::Path) -> Result<Self, CliError> {
        let bad = |r: String| CliError::bad_run(path.to_path_buf(), r);
        let text = crate::files::read_input_text(path, crate::files::Input::Report)?;
        serde_json::from_str(&text).map_err(|e| bad(format!("not a report.json: {e}")))
    }
}

/// The `report` command.
pub fn run(opts: &ReportOptions) -> anyhow::Result<()> {
    check_inputs(opts)?;
    // Ctrl-C, SIGTERM and SIGHUP stop the report between steps, leaving nothing of it.
    crate::signals::install();
    let start = std::time::Instant::now();
    let tuned = merge(&opts.dirs, Stage::Tune)?;
    let merged = merge(&opts.dirs, Stage::Eval)?;
    if chosen_rates(&tuned) != merged.chosen {
        return Err(CliError::usage(
            "the evaluation stage was trained at other rates than its tuning stage gives",
        )
        .into());
    }
    let configs = analyse(&tuned, &merged);
    let perturbs = perturb::perturb_results(&merged, &configs)?;
    let truth = read_truth(&opts.dirs, &merged.plan)?;
    let compared = if opts.published.is_empty() {
        None
    } else {
        Some(published::compare(&opts.published, &tuned)?)
    };
    let claims = every_claim(opts, &configs, &merged, truth.as_ref())?;
    stop_point()?;
    // Everything is written into a staging directory inside --out, then moved into place.
    prepare_out_dir(&opts.out, "--out")?;
    let staging = Staging::new(&opts.out)?;
    let dir = staging.dir.clone();
    let mut figures = draw(&dir, &configs, &perturbs, &claims)?;
    stop_point()?;
    if let Some(t) = &truth {
        figures.extend(truth::truth_figures(&dir, t)?);
    }
    crate::fault::signal_point("report-figures");
    stop_point()?;
    let file = ReportFile {
        plan: merged.plan.clone(),
        lr_rule: LR_RULE.into(),
        margin_fraction: claims::MARGIN_FRACTION,
        alpha: claims::ALPHA,
        configurations: configs,
        perturbations: perturbs,
        claims,
        truth,
        published: compared,
        robustness: robustness::robustness(&tuned),
    };
    crate::files::write_atomic(&dir.join("report.json"), &serde_json::to_vec_pretty(&file)?)?;
    let md = markdown(
        &tuned,
        &merged,
        &file.configurations,
        &file.perturbations,
        &file.claims,
        &figures,
        &(collapse::section(&file.configurations, &file.claims)
            + &file
                .truth
                .as_ref()
                .map(|t| truth::truth_section(t, &file.claims))
                .unwrap_or_default()
            + &robustness::section(&file.robustness, tuned.plan.seeds.len())
            + &published::section(
                file.published.as_deref().unwrap_or_default(),
                &opts.published,
                &file.claims,
            )),
        start.elapsed().as_secs_f64(),
    );
    crate::files::write_atomic(&dir.join("report.md"), md.as_bytes())?;
    crate::files::write_atomic(&dir.join("summary.md"), summary(&file).as_bytes())?;
    stop_point()?;
    staging.commit()?;
    for f in &opts.blocks {
        rewrite_blocks_of(f, &file)?;
    }
    if !opts.quiet {
        crate::outln!(
            "report of {} agents ({} configurations) in {}",
            merged.agents.len(),
            file.configurations.len(),
            opts.out.display()
        );
    }
    Ok(())
}

/// Every input directory, every `--blocks` file and `--out`, checked before anything is read
/// or made.
fn check_inputs(opts: &ReportOptions) -> anyhow::Result<()> {
    if opts.dirs.is_empty() {
        return Err(
            CliError::Usage("report: give at least one experiment directory".into()).into(),
        );
    }
    for d in &opts.dirs {
        if !d.is_dir() {
            return Err(CliError::usage(format!(
                "report {}: not a directory (give rs-train experiment's --out)",
                d.display()
            ))
            .into());
        }
    }
    for f in &opts.blocks {
        let text = read_blocks_file(f)?;
        if !text.contains("<!-- BEGIN GENERATED ") {
            return Err(CliError::usage(format!(
                "--blocks {}: holds no generated block (a line `{}`)",
                f.display(),
                markers("summary").0
            ))
            .into());
        }
    }
    if opts.out.exists() && !opts.out.is_dir() {
        return Err(CliError::usage(format!(
            "--out {} is a file, not a directory",
            opts.out.display()
        ))
        .into());
    }
    Ok(())
}

/// Every family's claims, judged: the paired ones, their pooled-CVaR twins, the collapses, the
/// published code's own (with `--published`) and the truth preset's (where it ran).
fn every_claim(
    opts: &ReportOptions,
    configs: &[ConfigResult],
    merged: &crate::experiment::merge::Merged,
    truth: Option<&crate::run_files::TruthFile>,
) -> anyhow::Result<Vec<Claim>> {
    let mut claims = claims(configs, opts.resampler_seed);
    claims.extend(pooled::pooled_claims(
        configs,
        &|i| merged.agents[i].test_returns.clone(),
        opts.resampler_seed,
    ));
    claims.extend(collapse::collapse_claims(configs));
    if !opts.published.is_empty() {
        claims.extend(published::published_claims(
            &opts.published,
            opts.resampler_seed,
        )?);
    }
    if let Some(t) = truth {
        claims.extend(truth::truth_claims(t));
    }
    Ok(claims)
}

/// The generated blocks of `f` rewritten from `file` (atomically; a file without blocks is left
/// alone).
fn rewrite_blocks_of(f: &std::path::Path, file: &ReportFile) -> anyhow::Result<()> {
    let text = read_blocks_file(f)?;
    match rewrite_blocks(&text, file) {
        Ok(Some(new)) => crate::files::write_atomic(f, new.as_bytes())?,
        Ok(None) => {}
        Err(why) => {
            return Err(CliError::usage(format!("--blocks {}: {why}", f.display())).into());
        }
    }
    Ok(())
}

/// A `--blocks` file's text, through the guarded reader (a regular file, size-capped, UTF-8).
fn read_blocks_file(f: &std::path::Path) -> Result<String, CliError> {
    let bytes = crate::files::read_user_file(f, crate::files::Input::Blocks, "--blocks")?;
    String::from_utf8(bytes)
        .map_err(|_| CliError::usage(format!("--blocks {}: is not UTF-8 text", f.display())))
}

/// A stop signal received: the report ends there (exit 128 + n), its staging removed.
fn stop_point() -> Result<(), CliError> {
    match crate::signals::received() {
        Some(_) => Err(CliError::stopped("the report")),
        None => Ok(()),
    }
}

/// The report's files before they are in place: `OUT/.report-PID.tmp`, removed when dropped
/// unless [`Staging::commit`] moved its files into `OUT` (each by a rename, report.md last,
/// so a reader sees the figures the markdown names).
struct Staging {
    out: std::path::PathBuf,
    dir: std::path::PathBuf,
    done: bool,
}

impl Staging {
    fn new(out: &std::path::Path) -> anyhow::Result<Self> {
        let dir = out.join(format!(".report-{}.tmp", std::process::id()));
        if std::fs::symlink_metadata(&dir).is_ok() {
            std::fs::remove_dir_all(&dir).with_context(|| format!("removing {}", dir.display()))?;
        }
        std::fs::create_dir(&dir).with_context(|| format!("creating {}", dir.display()))?;
        Ok(Staging {
            out: out.to_path_buf(),
            dir,
            done: false,
        })
    }

    fn commit(mut self) -> anyhow::Result<()> {
        let mut names: Vec<std::ffi::OsString> = std::fs::read_dir(&self.dir)
            .with_context(|| format!("reading {}", self.dir.display()))?
            .map(|e| e.map(|e| e.file_name()))
            .collect::<Result<_, _>>()
            .with_context(|| format!("reading {}", self.dir.display()))?;
        // report.json and report.md last: whoever sees them sees their figures
        names.sort_by_key(|n| (n == "report.json" || n == "report.md", n == "report.md"));
        for n in names {
            let to = self.out.join(&n);
            std::fs::rename(self.dir.join(&n), &to)
                .with_context(|| format!("writing {}", to.display()))?;
        }
        crate::files::sync_dir(&self.out)?;
        std::fs::remove_dir(&self.dir)
            .with_context(|| format!("removing {}", self.dir.display()))?;
        self.done = true;
        Ok(())
    }
}

impl Drop for Staging {
    fn drop(&mut self) {
        if !self.done {
            let _ = std::fs::remove_dir_all(&self.dir);
        }
    }
}

/// The experiment's `truth.json` where its plan has the truth preset: from whichever of
/// `dirs` (the shards) holds it; every copy must agree.
fn read_truth(
    dirs: &[std::path::PathBuf],
    plan: &Plan,
) -> Result<Option<crate::run_files::TruthFile>, CliError> {
    use crate::run_files::TruthFile;
    if !plan.presets.contains(&crate::experiment::Preset::Truth) {
        return Ok(None);
    }
    let mut found: Option<TruthFile> = None;
    for dir in dirs {
        let path = dir.join(TruthFile::NAME);
        if !path.exists() {
            continue;
        }
        let file = TruthFile::read(&path)?;
        if found.as_ref().is_some_and(|f| *f != file) {
            return Err(CliError::bad_run(
                &path,
                "differs from another shard's truth.json: not the same experiment",
            ));
        }
        found = Some(file);
    }
    found.map(Some).ok_or_else(|| {
        CliError::usage(format!(
            "no truth.json in {}: the truth preset runs with the tuning stage (unsharded, or \
             shard 1), or where that did not write it with the evaluation stage; run that \
             `rs-train experiment … --stage eval` again",
            dirs.iter()
                .map(|d| d.display().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ))
    })
}
