//! Progress on stderr, kept in one place: on a terminal, a bar with the elapsed time and an
//! estimate of the time left; otherwise (a batch job's log) a plain line every 30 s, so that
//! the log shows life even while one long stage runs.

use std::io::IsTerminal;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressStyle};

/// How often the plain line is printed.
const EVERY: Duration = Duration::from_secs(30);

/// The units of a fraction's bar.
const FRACTION: u64 = 1000;

/// What the plain line shows: done, total, message.
type State = Arc<Mutex<(u64, u64, String)>>;

/// A progress display of `total` units of work.
pub struct Progress {
    bar: Option<ProgressBar>,
    state: State,
    stop: Arc<AtomicBool>,
    ticker: Option<std::thread::JoinHandle<()>>,
}

impl Progress {
    /// Shows progress of `label` over `total` units; nothing at all if `quiet`.
    pub fn new(label: &str, total: u64, quiet: bool) -> Self {
        Self::start(label, total, quiet, "{pos}/{len}")
    }

    /// Shows progress of `label` as a fraction ([`Progress::set_fraction`]).
    pub fn fraction(label: &str) -> Self {
        Self::start(label, FRACTION, false, "{percent:>3} %")
    }

    /// Sets the fraction done (0 to 1) and what is running now.
    pub fn set_fraction(&self, done: f64, message: &str) {
        self.set((done.clamp(0.0, 1.0) * FRACTION as f64) as u64, message);
    }

    fn start(label: &str, total: u64, quiet: bool, count: &str) -> Self {
        let state: State = Arc::new(Mutex::new((0, total, String::new())));
        let stop = Arc::new(AtomicBool::new(false));
        if quiet {
            return Self { bar: None, state, stop, ticker: None };
        }
        if std::io::stderr().is_terminal() {
            let bar = ProgressBar::new(total);
            let style = ProgressStyle::with_template(&format!(
                "{{prefix}} [{{bar:30}}] {count} {{msg}} · {{elapsed_precise}} elapsed, about {{eta}} left"
            ))
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("#>-");
            bar.set_style(style);
            bar.set_prefix(label.to_string());
            bar.enable_steady_tick(Duration::from_millis(500));
            return Self { bar: Some(bar), state, stop, ticker: None };
        }
        let (s, halt, label) = (state.clone(), stop.clone(), label.to_string());
        let ticker = std::thread::spawn(move || {
            let start = Instant::now();
            let mut last = Instant::now();
            while !halt.load(Ordering::Relaxed) {
                std::thread::sleep(Duration::from_millis(200));
                if last.elapsed() >= EVERY {
                    last = Instant::now();
                    let (done, total, msg) = s.lock().map(|g| g.clone()).unwrap_or_default();
                    eprintln!(
                        "{label}: {done}/{total} {msg}, {:.0} s elapsed",
                        start.elapsed().as_secs_f64()
                    );
                }
            }
        });
        Self { bar: None, state, stop, ticker: Some(ticker) }
    }

    /// Sets the units done and what is running now.
    pub fn set(&self, done: u64, message: &str) {
        if let Ok(mut g) = self.state.lock() {
            g.0 = done;
            g.2 = message.to_string();
        }
        if let Some(b) = &self.bar {
            b.set_position(done);
            b.set_message(message.to_string());
        }
    }
}

impl Drop for Progress {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.ticker.take() {
            let _ = t.join();
        }
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}
