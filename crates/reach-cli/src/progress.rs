//! Progress bars on stderr for the commands that run longer than a second: a bar of known
//! length (steps, samples, runs, evaluations, simulations), drawn only when stderr is a
//! terminal and absent otherwise, so pipes, files and tests see no change in what is written.
//!
//! The commands' libraries report progress through plain callbacks (`Fn(u64)` with the
//! position, or `Fn(u64, u64)` with position and length); this module is the only place that
//! knows about the terminal. A callback made per sample must stay cheap on the estimator's hot
//! path: [`Progress::set`] hands a position to the bar only every [`Progress::stride`]
//! positions (about [`UPDATES`] times over the whole length), so between two of those a
//! sample costs one atomic load and a compare, and the drawing (which formats strings) happens
//! a bounded number of times per run whatever its length.

use std::io::IsTerminal;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

/// How many times at most [`Progress::set`] moves the bar over its length (plus the last
/// position). Units: 1.
pub const UPDATES: u64 = 200;

/// A progress bar on stderr, or nothing when stderr is not a terminal (or the command is
/// quiet). Every method is a no-op on a hidden bar.
pub struct Progress {
    bar: Option<ProgressBar>,
    /// Length of the bar. Units: the bar's unit (steps, samples, runs, ...).
    len: AtomicU64,
    /// Next position that [`Progress::set`] hands to the bar.
    next: AtomicU64,
}

impl Progress {
    /// A bar of `len` `unit`s (`"steps"`, `"runs"`, ...) labelled `message`, shown when `show`
    /// is set and stderr is a terminal.
    pub fn new(message: &str, unit: &str, len: u64, show: bool) -> Self {
        Self::with_terminal(message, unit, len, show && std::io::stderr().is_terminal())
    }

    /// As [`Progress::new`], with whether stderr is a terminal (and the bar wanted) given.
    pub fn with_terminal(message: &str, unit: &str, len: u64, terminal: bool) -> Self {
        let bar = terminal.then(|| {
            let b = ProgressBar::with_draw_target(Some(len), ProgressDrawTarget::stderr());
            b.set_style(
                ProgressStyle::with_template(&format!(
                    "{{msg}} [{{bar:40}}] {{pos}}/{{len}} {unit} ({{elapsed}}, eta {{eta}})"
                ))
                .expect("valid template"),
            );
            // A file name in the label ("replaying <file>") is drawn on the terminal too.
            b.set_message(crate::terminal::escape_controls(message, false).into_owned());
            // Redrawn between updates too, so the elapsed time moves during a slow evaluation.
            b.enable_steady_tick(Duration::from_millis(250));
            b
        });
        Progress {
            bar,
            len: AtomicU64::new(len),
            next: AtomicU64::new(0),
        }
    }

    /// Whether the bar is drawn (stderr is a terminal and the bar was wanted).
    pub fn is_visible(&self) -> bool {
        self.bar.is_some()
    }

    /// The bar's length. Units: the bar's unit.
    pub fn len(&self) -> u64 {
        self.len.load(Ordering::Relaxed)
    }

    /// Whether the bar's length is zero.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Positions between two updates of the bar ([`stride`]). Units: the bar's unit.
    pub fn stride(&self) -> u64 {
        stride(self.len())
    }

    /// Move the bar to `pos`, handed on only every [`Progress::stride`] positions and at the
    /// end (no allocation between two of those). Units: the bar's unit.
    pub fn set(&self, pos: u64) {
        let Some(bar) = &self.bar else { return };
        let len = self.len();
        if pos < self.next.load(Ordering::Relaxed) && pos < len {
            return;
        }
        self.next.store(pos + stride(len), Ordering::Relaxed);
        bar.set_position(pos);
    }

    /// Move the bar to `pos` of `len` (for work whose length is known only once it runs, as a
    /// study's plan). Units: the bar's unit.
    pub fn set_of(&self, pos: u64, len: u64) {
        if self.bar.is_none() {
            return;
        }
        if self.len.swap(len, Ordering::Relaxed) != len
            && let Some(bar) = &self.bar
        {
            bar.set_length(len);
        }
        self.set(pos);
    }

    /// One more unit done (for work done on several threads).
    pub fn inc(&self) {
        if let Some(bar) = &self.bar {
            bar.inc(1);
        }
    }

    /// Remove the bar from the terminal (the command's own report follows).
    pub fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
        }
    }
}

impl Drop for Progress {
    /// A command that fails half-way clears its bar before its error line.
    fn drop(&mut self) {
        self.finish();
    }
}

/// Positions between two updates of a bar of length `len`: `len / UPDATES` rounded up, at
/// least 1, so that a run moves the bar at most [`UPDATES`] times plus once at the end.
pub fn stride(len: u64) -> u64 {
    len.div_ceil(UPDATES).max(1)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_bar_is_hidden_when_stderr_is_not_a_terminal() {
        let p = Progress::with_terminal("replaying", "samples", 1000, false);
        assert!(!p.is_visible());
        // Every call is a no-op (no panic, nothing drawn) on a hidden bar.
        p.set(10);
        p.set_of(5, 2000);
        p.inc();
        p.finish();
        assert_eq!(p.len(), 1000, "a hidden bar does not track its length");
        let p = Progress::with_terminal("replaying", "samples", 1000, true);
        assert!(p.is_visible());
    }

    #[test]
    fn quiet_commands_get_no_bar_on_any_stderr() {
        assert!(!Progress::new("simulating", "steps", 10, false).is_visible());
    }

    #[test]
    fn the_stride_bounds_the_updates_of_a_long_run() {
        assert_eq!(stride(0), 1);
        assert_eq!(stride(UPDATES - 1), 1);
        assert_eq!(stride(10 * UPDATES), 10);
        // A 10-minute replay at 100 Hz: 60 000 samples, an update every 300 of them.
        assert_eq!(stride(60_000), 300);
        for len in [1u64, 7, 199, 200, 201, 12_345, 1_000_000] {
            let updates = len.div_ceil(stride(len));
            assert!(updates <= UPDATES, "len {len}: {updates} updates");
        }
    }
}
