//! The progress display, one for runs and experiments: a bar on a terminal and a line every
//! so often otherwise, the recent mean return (through rs-agent's `Monitor`), the rate and an
//! ETA from the last minute; an experiment's display sums every population's counters
//! ([`SharedProgress`]).

use crate::run_dir::Output;
use indicatif::{ProgressBar, ProgressStyle};
use rs_agent::{EpisodeRecord, PopulationBackend, PopulationLearner, Trainer};
use std::collections::VecDeque;
use std::io::IsTerminal;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::time::{Duration, Instant};

/// Progress of several runs together, updated by each and read by one display.
#[derive(Debug, Default)]
pub struct SharedProgress {
    /// Training episodes completed (counted up to each agent's budget).
    pub episodes: AtomicU64,
    /// Environment steps taken in training.
    pub steps: AtomicU64,
    /// Runs now in their final test.
    pub testing: AtomicUsize,
}

/// An estimate of the time left from the rate over the last minute rather than since the
/// start: episodes get longer as agents learn (Cart-Pole's from ~20 steps to 200), so the
/// average since the start would promise far too early an end.
#[derive(Debug)]
pub struct Eta {
    samples: VecDeque<(Instant, u64)>,
    window: Duration,
}

impl Default for Eta {
    fn default() -> Self {
        Eta {
            samples: VecDeque::new(),
            window: Duration::from_secs(60),
        }
    }
}

impl Eta {
    /// Record that `done` units are complete now; the time left for `total`, once known.
    pub fn update(&mut self, done: u64, total: u64) -> Option<Duration> {
        let now = Instant::now();
        // One sample per 100 ms is plenty for a one-minute window (and keeps it small when
        // called every step).
        if self
            .samples
            .back()
            .is_none_or(|&(t, _)| now.duration_since(t) >= Duration::from_millis(100))
        {
            self.samples.push_back((now, done));
        }
        while self.samples.len() > 2 && now.duration_since(self.samples[1].0) >= self.window {
            self.samples.pop_front();
        }
        let &(t0, d0) = self.samples.front()?;
        let secs = now.duration_since(t0).as_secs_f64();
        if done <= d0 || secs < 1.0 {
            return None;
        }
        let rate = (done - d0) as f64 / secs;
        Some(Duration::from_secs_f64(
            (total.saturating_sub(done) as f64 / rate).min(1e9),
        ))
    }
}

/// `1h02m03s`, `4m05s`, `6s`.
pub fn format_duration(d: Duration) -> String {
    let s = d.as_secs();
    match (s / 3600, s % 3600 / 60, s % 60) {
        (0, 0, sec) => format!("{sec}s"),
        (0, m, sec) => format!("{m}m{sec:02}s"),
        (h, m, sec) => format!("{h}h{m:02}m{sec:02}s"),
    }
}

/// The bar of a run's and an experiment's progress display (hidden unless `shown`).
pub fn progress_bar(total: u64, shown: bool) -> ProgressBar {
    if !shown {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::new(total);
    bar.set_style(
        ProgressStyle::with_template("{bar:30} {pos}/{len} episodes  {msg}  [{elapsed_precise}]")
            .expect("valid template"),
    );
    bar
}

/// The progress display (a bar on a terminal, a line every 10 s otherwise, and the shared
/// counters of an experiment's workers): an observer of the trainer's records.
pub struct ProgressView {
    bar: ProgressBar,
    budgets: Vec<u64>,
    total: u64,
    quiet: bool,
    tty: bool,
    shared: Option<Arc<SharedProgress>>,
    start: Instant,
    steps_at_start: u64,
    monitor: rs_agent::monitor::Monitor,
    eta: Eta,
    last_line: Instant,
    shared_episodes: u64,
    shared_steps: u64,
}

impl ProgressView {
    /// The display of `trainer`'s run, whose agents train `budgets` episodes, as `out` asks.
    pub fn new<B: PopulationBackend>(trainer: &Trainer<B>, budgets: &[u64], out: &Output) -> Self {
        let total: u64 = budgets.iter().sum();
        let tty = std::io::stderr().is_terminal();
        let bar = progress_bar(total, !out.quiet && tty);
        let done = Self::done_of(trainer, budgets);
        bar.set_position(done);
        let steps = trainer.total_steps();
        Self {
            bar,
            budgets: budgets.to_vec(),
            total,
            quiet: out.quiet,
            tty,
            shared: out.shared.clone(),
            start: Instant::now(),
            steps_at_start: steps,
            monitor: rs_agent::monitor::Monitor::new(trainer.learner_view().agents(), 100, 0),
            eta: Eta::default(),
            last_line: Instant::now(),
            shared_episodes: done,
            shared_steps: steps,
        }
    }

    /// Leave the bar as it is (the run stopped early).
    pub fn abandon(&self) {
        self.bar.abandon();
    }

    /// Clear the bar (the run finished).
    pub fn finish(&self) {
        self.bar.finish_and_clear();
    }

    /// Episodes done, each agent's counted up to its budget.
    fn done_of<B: PopulationBackend>(trainer: &Trainer<B>, budgets: &[u64]) -> u64 {
        trainer
            .progress()
            .iter()
            .zip(budgets)
            .map(|(q, &b)| q.episodes_done.min(b))
            .sum()
    }

    /// Take in the episodes that ended in a step, and show where the run is.
    pub fn record<B: PopulationBackend>(
        &mut self,
        trainer: &Trainer<B>,
        finished: &[EpisodeRecord],
    ) {
        self.monitor.record(finished);
        if finished.is_empty() {
            return;
        }
        let done = Self::done_of(trainer, &self.budgets);
        self.bar.set_position(done);
        let steps = trainer.total_steps();
        if let Some(sh) = &self.shared {
            sh.episodes
                .fetch_add(done - self.shared_episodes, Ordering::Relaxed);
            sh.steps
                .fetch_add(steps - self.shared_steps, Ordering::Relaxed);
            (self.shared_episodes, self.shared_steps) = (done, steps);
        }
        let rate =
            (steps - self.steps_at_start) as f64 / self.start.elapsed().as_secs_f64().max(1e-9);
        let avg = self.monitor.rolling_mean().unwrap_or(0.0);
        let left = self
            .eta
            .update(done, self.total)
            .map_or_else(|| "?".into(), format_duration);
        self.bar
            .set_message(format!("avg100 {avg:8.2}  {rate:9.0} steps/s  ETA {left}"));
        if !self.quiet && !self.tty && self.last_line.elapsed().as_secs_f64() >= 10.0 {
            crate::errln!(
                "episodes {done}/{}  avg100 {avg:.2}  {rate:.0} steps/s  ETA {left}",
                self.total
            );
            self.last_line = Instant::now();
        }
    }
}

/// One progress display for the whole experiment (every population's episodes, the agents,
/// the populations in their final test, an ETA from the recent rate), until the workers end;
/// `truth` says how many of the truth preset's tasks are finished, of how many (the module
/// knows no experiment types: the training layer uses it too).
pub fn experiment_progress(
    shared: &SharedProgress,
    running: &std::sync::atomic::AtomicUsize,
    total_episodes: u64,
    total_agents: usize,
    truth: Option<&dyn Fn() -> (usize, usize)>,
) {
    use std::io::IsTerminal;
    use std::sync::atomic::Ordering::Relaxed;
    let tty = std::io::stderr().is_terminal();
    let bar = progress_bar(total_episodes, tty);
    let mut eta = Eta::default();
    let started = std::time::Instant::now();
    let mut last_line = std::time::Instant::now();
    while running.load(Relaxed) > 0 {
        std::thread::sleep(std::time::Duration::from_millis(250));
        let done = shared.episodes.load(Relaxed);
        let left = eta
            .update(done, total_episodes)
            .map_or_else(|| "?".into(), format_duration);
        let testing = shared.testing.load(Relaxed);
        let steps = shared.steps.load(Relaxed);
        let rate = steps as f64 / started.elapsed().as_secs_f64().max(1e-9);
        let mut msg = format!("{total_agents} agents  {rate:9.0} steps/s  ETA {left}");
        if testing > 0 {
            msg += &format!("  ({testing} populations testing)");
        }
        if let Some(tasks) = truth {
            let (finished, all) = tasks();
            msg += &format!("  truth preset {finished}/{all} tasks");
        }
        bar.set_position(done);
        bar.set_message(msg.clone());
        if !tty && last_line.elapsed().as_secs() >= 30 {
            crate::errln!("episodes {done}/{total_episodes}  {msg}");
            last_line = std::time::Instant::now();
        }
    }
    bar.finish_and_clear();
}
