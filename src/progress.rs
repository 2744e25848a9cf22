//! What the long commands (`run`, `sweep`, `bench`) show while they work, and how they
//! stop early.
//!
//! Progress is an indicatif bar on stderr when stderr is a terminal, and nothing at
//! all when it is not (a pipe, a file, CI): no extra line reaches a log.
//!
//! Ctrl-C (SIGINT) or SIGTERM, once [`interrupt::install`]ed, asks the work to stop at
//! the next step boundary; the commands then write what they have (a run's
//! summary.json with `stopped_early` saying "interrupted at t = ...", a sweep's row)
//! and exit with [`interrupt::EXIT_CODE`]. A second signal aborts at once.

use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::IsTerminal;
use std::time::Duration;

pub mod interrupt {
    use std::sync::atomic::{AtomicBool, Ordering};

    static REQUESTED: AtomicBool = AtomicBool::new(false);

    /// The exit status of a command stopped by a signal: 128 + SIGINT, as shells report.
    pub const EXIT_CODE: u8 = 130;

    /// The error a command returns when it stopped on a signal (main maps it to
    /// [`EXIT_CODE`]).
    #[derive(Debug, thiserror::Error)]
    #[error("interrupted: {0}")]
    pub struct Interrupted(pub String);

    /// Catches Ctrl-C and SIGTERM for the rest of the process: the first asks to stop
    /// at the next step boundary, a second exits at once with [`EXIT_CODE`].
    pub fn install() -> Result<(), ctrlc::Error> {
        ctrlc::set_handler(|| {
            if REQUESTED.swap(true, Ordering::SeqCst) {
                eprintln!("\ninterrupted again: aborting now");
                std::process::exit(EXIT_CODE as i32);
            }
            eprintln!("\ninterrupted: stopping at the next step boundary (Ctrl-C again aborts now)");
        })
    }

    /// Whether a stop was asked for.
    pub fn requested() -> bool {
        REQUESTED.load(Ordering::Relaxed)
    }

    /// Asks for a stop, as a signal does (tests drive the in-process paths with it).
    pub fn request() {
        REQUESTED.store(true, Ordering::SeqCst);
    }

    /// Forgets a request (tests).
    pub fn clear() {
        REQUESTED.store(false, Ordering::SeqCst);
    }
}

/// Whether progress is drawn: stderr is a terminal.
pub fn on_terminal() -> bool {
    std::io::stderr().is_terminal()
}

/// Units of a time bar's length: the end time split into this many.
const TIME_UNITS: u64 = 10_000;

/// A run's bar: simulated time against the end (or steps against `--steps`), the rate
/// and the time left. Hidden unless `shown`.
#[derive(Debug, Clone)]
pub struct RunBar {
    bar: ProgressBar,
    end: Option<f64>,
    max_steps: Option<u64>,
}

impl RunBar {
    /// `parent`: the sweep's bars, under which this one is drawn.
    pub fn new(shown: bool, end: f64, max_steps: Option<u64>, label: &str, parent: Option<&MultiProgress>) -> Self {
        let end = end.is_finite().then_some(end);
        let len = match (end, max_steps) {
            (Some(_), _) => TIME_UNITS,
            (None, Some(n)) => n,
            (None, None) => 0,
        };
        let bar = if shown { ProgressBar::new(len) } else { ProgressBar::hidden() };
        let bar = match parent {
            Some(m) if shown => m.add(bar),
            _ => bar,
        };
        bar.set_style(
            ProgressStyle::with_template("{prefix} [{bar:28}] {msg} ({eta} left)").expect("a valid template").progress_chars("=> "),
        );
        bar.set_prefix(label.to_string());
        if shown {
            bar.enable_steady_tick(Duration::from_millis(250));
        }
        Self { bar, end, max_steps }
    }

    /// The run is at `time_secs` after `steps` steps, stepping `rate` particle-steps/s.
    pub fn update(&self, time_secs: f64, steps: u64, steps_per_sec: f64, rate: f64) {
        let pos = match (self.end, self.max_steps) {
            (Some(end), Some(n)) => ((time_secs / end).max(steps as f64 / n as f64).min(1.0) * TIME_UNITS as f64) as u64,
            (Some(end), None) => ((time_secs / end).min(1.0) * TIME_UNITS as f64) as u64,
            (None, _) => steps,
        };
        self.bar.set_position(pos);
        let of = self.end.map_or(String::new(), |e| format!(" of {e}"));
        self.bar.set_message(format!(
            "t = {time_secs:.4}{of} s, {steps} steps, {steps_per_sec:.0} steps/s, {:.2} M particle-steps/s",
            rate / 1e6
        ));
    }

    pub fn finish(&self) {
        self.bar.finish_and_clear();
    }
}

/// A bar over a count of pieces of work (a sweep's runs, a bench's points).
pub fn count_bar(shown: bool, total: u64, what: &str) -> (MultiProgress, ProgressBar) {
    let multi = MultiProgress::with_draw_target(if shown { ProgressDrawTarget::stderr() } else { ProgressDrawTarget::hidden() });
    let bar = multi.add(if shown { ProgressBar::new(total) } else { ProgressBar::hidden() });
    bar.set_style(
        ProgressStyle::with_template(&format!("{what} {{pos}}/{{len}} [{{bar:28}}] {{msg}} ({{eta}} left)"))
            .expect("a valid template")
            .progress_chars("=> "),
    );
    (multi, bar)
}
