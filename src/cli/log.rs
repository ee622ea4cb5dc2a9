//! What the command line says besides its results: warnings, notes,
//! progress and the closing summaries, all on stderr. `--quiet` silences
//! every one of them and leaves the errors (Arnold's `-v 0` and Karma's
//! quiet verbosity do the same: a farm log then holds only what failed).
//! A command's own result (`info`'s report, `diff`'s table) is not a log
//! line and prints either way.

use std::io::IsTerminal;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant};

static QUIET: AtomicBool = AtomicBool::new(false);

/// `--quiet`: from now on print errors only.
pub fn set_quiet(q: bool) {
    QUIET.store(q, Ordering::Relaxed);
}

pub fn quiet() -> bool {
    QUIET.load(Ordering::Relaxed)
}

/// `murk: warning: …` on one line.
pub fn warning(msg: &str) {
    if !quiet() {
        eprintln!("murk: warning: {}", crate::error::one_line(msg));
    }
}

/// `murk: note: …` on one line.
pub fn note(msg: &str) {
    if !quiet() {
        eprintln!("murk: note: {}", crate::error::one_line(msg));
    }
}

/// A summary line (`murk: wrote …`, `--stats`), printed as given.
pub fn info(line: &str) {
    if !quiet() {
        eprintln!("{line}");
    }
}

/// A summary line that goes to stdout (`convert`'s and `farm`'s lists of
/// files written), silenced by `--quiet` like every log line.
pub fn result_line(line: &str) -> crate::error::Result<()> {
    if quiet() {
        return Ok(());
    }
    super::print_stdout(&format!("{line}\n"))
}

/// Off a terminal, a progress line at most every this much of the work …
pub const LINE_EVERY_PERCENT: f64 = 10.0;
/// … or, when the work moves slowly, every this long.
pub const LINE_EVERY: Duration = Duration::from_secs(10);

/// When a log (not a terminal) gets its next `progress: 37.5%` line: at
/// each 10 % step, or 10 s after the last line when progress moved, and
/// once at 100 %. A pure state machine over the time given, so it is tested
/// without a clock.
#[derive(Debug)]
pub struct ProgressLines {
    /// The percent and time of the last line printed.
    last: Option<(f64, Instant)>,
    start: Instant,
}

impl ProgressLines {
    pub fn new(start: Instant) -> Self {
        ProgressLines { last: None, start }
    }

    /// The line to print for `pct` percent done at `now`, if any.
    pub fn line(&mut self, pct: f64, now: Instant) -> Option<String> {
        let (last_pct, last_t) = self.last.unwrap_or((0.0, self.start));
        let step = |p: f64| (p / LINE_EVERY_PERCENT).floor();
        let print = if pct >= 100.0 {
            last_pct < 100.0
        } else {
            step(pct) > step(last_pct)
                || (pct > last_pct && now.duration_since(last_t) >= LINE_EVERY)
        };
        if !print {
            return None;
        }
        self.last = Some((pct, now));
        Some(format!("progress: {pct:.1}%"))
    }
}

/// Progress on stderr: a bar with ETA on a terminal, else the lines of
/// `ProgressLines` (farm log parsers read `progress: 37.5%`); nothing with
/// `--quiet`. Updates whose total is not the one it was made with (the
/// pixels) are the shadow cache's build before them: shown as their own
/// phase, labelled (`progress: shadow cache 40.0%`).
pub struct Progress {
    bar: Option<indicatif::ProgressBar>,
    lines: Option<Mutex<ProgressLines>>,
    total: u64,
    /// The phase last shown is the build (not the pixels).
    building: AtomicBool,
}

/// The label of the phase before the pixels.
const BUILD_LABEL: &str = "shadow cache";

impl Progress {
    pub fn new(total: u64) -> Self {
        let building = AtomicBool::new(false);
        if quiet() {
            return Progress {
                bar: None,
                lines: None,
                total,
                building,
            };
        }
        if std::io::stderr().is_terminal() {
            let b = indicatif::ProgressBar::new(total);
            b.set_style(
                indicatif::ProgressStyle::with_template(
                    "{msg}{bar:40} {percent:>3}% {elapsed_precise} ETA {eta}",
                )
                .expect("static template"),
            );
            return Progress {
                bar: Some(b),
                lines: None,
                total,
                building,
            };
        }
        Progress {
            bar: None,
            lines: Some(Mutex::new(ProgressLines::new(Instant::now()))),
            total,
            building,
        }
    }

    pub fn update(&self, done: u64, total: u64) {
        let build = total != self.total;
        // A change of phase starts the bar and the lines afresh.
        let changed = self.building.swap(build, Ordering::Relaxed) != build;
        if let Some(b) = &self.bar {
            if changed {
                b.reset();
                b.set_message(if build {
                    format!("{BUILD_LABEL} ")
                } else {
                    String::new()
                });
            }
            b.set_length(total);
            b.set_position(done);
        }
        if let Some(l) = &self.lines {
            let pct = done as f64 * 100.0 / total.max(1) as f64;
            let mut l = l.lock().unwrap_or_else(|e| e.into_inner());
            if changed {
                *l = ProgressLines::new(Instant::now());
            }
            if let Some(line) = l.line(pct, Instant::now()) {
                match build {
                    true => eprintln!("{}", line.replacen(": ", &format!(": {BUILD_LABEL} "), 1)),
                    false => eprintln!("{line}"),
                }
            }
        }
    }

    pub fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A fast render: one line per 10 % step, 100 % once, whatever the
    /// number of updates.
    #[test]
    fn a_line_per_ten_percent() {
        let t0 = Instant::now();
        let mut p = ProgressLines::new(t0);
        let lines: Vec<String> = (0..=1000)
            .filter_map(|i| p.line(i as f64 / 10.0, t0 + Duration::from_millis(i)))
            .collect();
        let want: Vec<String> = (1..=10)
            .map(|k| format!("progress: {}.0%", k * 10))
            .collect();
        assert_eq!(lines, want);
        assert_eq!(p.line(100.0, t0 + Duration::from_secs(60)), None);
    }

    /// A slow render: a line every 10 s while progress moves, none while it
    /// stands still.
    #[test]
    fn a_line_per_ten_seconds() {
        let t0 = Instant::now();
        let mut p = ProgressLines::new(t0);
        let s = |x: u64| t0 + Duration::from_secs(x);
        assert_eq!(p.line(0.5, s(5)), None);
        assert_eq!(p.line(1.0, s(10)).as_deref(), Some("progress: 1.0%"));
        assert_eq!(p.line(1.5, s(19)), None);
        assert_eq!(p.line(2.0, s(20)).as_deref(), Some("progress: 2.0%"));
        assert_eq!(p.line(2.0, s(40)), None, "no progress, no line");
        assert_eq!(p.line(10.0, s(41)).as_deref(), Some("progress: 10.0%"));
        assert_eq!(p.line(10.5, s(42)), None);
    }
}
