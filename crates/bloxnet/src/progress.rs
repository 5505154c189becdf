//! Progress on stderr, the same way for every long command (design, batch, eval,
//! redesign, robustness): on a terminal an indicatif bar with the count, the rate and
//! the ETA, finished items printed above it; on a pipe no bar, only one plain line per
//! finished item (a log a person can read later); nothing at all under `--json`.

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::IsTerminal;
use std::time::Duration;

/// Where progress goes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Mode {
    Bar,
    Lines,
    Quiet,
}

/// The progress of one long command.
pub struct Progress {
    bar: ProgressBar,
    mode: Mode,
}

impl Progress {
    /// `total` items of `unit` ("objects", "designs"); `None` when the count is not
    /// known (a spinner with the elapsed time and the status). `quiet`: `--json`.
    pub fn new(total: Option<u64>, unit: &str, quiet: bool) -> Progress {
        let mode = if quiet {
            Mode::Quiet
        } else if std::io::stderr().is_terminal() {
            Mode::Bar
        } else {
            Mode::Lines
        };
        let bar = match (mode, total) {
            (Mode::Bar, Some(n)) => {
                let b = ProgressBar::with_draw_target(Some(n), ProgressDrawTarget::stderr());
                b.set_style(
                    ProgressStyle::with_template(&format!(
                        "[{{bar:24}}] {{pos}}/{{len}} {unit}, {{per_sec}}, ETA {{eta}} {{wide_msg}}"
                    ))
                    .expect("a valid template")
                    .progress_chars("#>."),
                );
                b
            }
            (Mode::Bar, None) => {
                let b = ProgressBar::with_draw_target(None, ProgressDrawTarget::stderr());
                b.set_style(
                    ProgressStyle::with_template("{spinner} {elapsed} {wide_msg}")
                        .expect("a valid template"),
                );
                b.enable_steady_tick(Duration::from_millis(200));
                b
            }
            _ => ProgressBar::hidden(),
        };
        Progress { bar, mode }
    }

    /// A finished item (counted) and its line.
    pub fn item(&self, line: &str) {
        self.line(line);
        self.bar.inc(1);
    }

    /// A line: above the bar on a terminal, plain on a pipe, nothing when quiet.
    pub fn line(&self, line: &str) {
        match self.mode {
            Mode::Bar => self.bar.println(line),
            Mode::Lines => eprintln!("{line}"),
            Mode::Quiet => {}
        }
    }

    /// What is going on now: beside the bar on a terminal; on a pipe a line, when
    /// `log` (a change worth a line in a log), else nothing.
    pub fn status(&self, message: &str, log: bool) {
        match self.mode {
            Mode::Bar => self.bar.set_message(message.to_owned()),
            Mode::Lines if log => eprintln!("{message}"),
            _ => {}
        }
    }

    /// Removes the bar (the lines stay).
    pub fn finish(&self) {
        self.bar.finish_and_clear();
    }
}

impl Drop for Progress {
    fn drop(&mut self) {
        self.bar.finish_and_clear();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Under `--json` nothing is drawn, whatever stderr is, and counting still works.
    #[test]
    fn quiet_progress_draws_nothing_and_counts() {
        let p = Progress::new(Some(3), "objects", true);
        assert_eq!(p.mode, Mode::Quiet);
        assert!(p.bar.is_hidden());
        p.item("a");
        p.item("b");
        assert_eq!(p.bar.position(), 2);
    }
}
