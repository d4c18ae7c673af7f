//! A whole log's times held to the longest gap the estimator predicts through
//! ([`reach::config::MAX_GAP_S`]), at read time, so that the error names the line.
//!
//! One row more than the gap after the previous accepted row, followed by a row within the gap
//! of that previous row, is a lone bad time stamp (a clock glitch, a digit lost): a bad row,
//! which `--skip-bad-rows` drops. When the row after it is beyond the gap too, the log itself
//! resumes later, and dropping rows cannot help: that is an error naming both lines, with or
//! without `--skip-bad-rows`. `reach stream` applies the same rule as rows arrive
//! (`crate::stream`). Without this, a lone outlier made every later row "not increasing",
//! and the estimator's refusal of a real jump named a time but no line.

use reach::config::MAX_GAP_S;
use reach::error::Num;

use crate::trial::BadRow;

/// Said of a row beyond the gap from the log's first row, in `replay` and `stream` alike: a
/// first interval that long is more likely a clock in milliseconds than one wrong time.
pub const FIRST_INTERVAL_HINT: &str = " (the log's first interval: are its times in seconds?)";

/// Said of a later row beyond the gap, by the commands that can drop a bad row; a command
/// without `--skip-bad-rows` (`fit-stiffness`) strips it with [`BadRow::without_skip_hint`].
pub const SKIP_HINT: &str = " (`replay --skip-bad-rows` drops one wrong time)";

/// Said of a row whose time `t` (s) is not after the last accepted row's (`last`: time, line)
/// but is after the one accepted before it (`before`), when the last one had jumped ahead by
/// more than twice as much: that row, not the ones after it, holds the wrong time. Line 152
/// moved 5 s ahead (6.5 s between 1.49 and 1.51 s) was named as line 153 "does not
/// increase", and by the restart rule as a restarted clock to split at line 153; the rule for
/// a lone row beyond the gap ([`TimeGate::admit`]) sees only jumps of more than 10 s.
pub fn lone_ahead_hint(before: Option<(f64, usize)>, last: (f64, usize), t: f64) -> Option<String> {
    let (b, b_line) = before?;
    let (p, p_line) = last;
    (t > b && p - b > 2.0 * (t - b)).then(|| {
        format!(
            "; line {p_line}'s time {} s is {} s after line {b_line}'s {} s and the rows after \
             it go on from there: line {p_line}'s time looks wrong, one row ahead of its \
             neighbours (fix or delete it)",
            Num(p),
            Num(p - b),
            Num(b)
        )
    })
}

/// The admission of rows in file order by their (already parsed, increasing) times.
#[derive(Debug, Default)]
pub struct TimeGate {
    skip_bad_rows: bool,
    /// The last accepted row: time (s) and line.
    prev: Option<(f64, usize)>,
    /// The row accepted before it: time (s) and line.
    before_prev: Option<(f64, usize)>,
    /// Rows accepted so far.
    accepted: usize,
    /// A row beyond the gap (its time, s), waiting for the next row to tell a glitch from a
    /// jump.
    held: Option<(f64, BadRow)>,
    /// Rows in a row skipped as not increasing, each later than the one before.
    back: Restart,
}

/// The restarted-clock rule that `reach stream` and `replay --skip-bad-rows` share:
/// [`crate::stream::RESTART_ROWS`] rows in a row that do not come after the last accepted one,
/// each later than the one before, are a clock that restarted (a recording appended to
/// another), not a few rows sent twice.
#[derive(Debug, Default)]
pub struct Restart {
    /// The run so far: (line, t).
    back: Vec<(usize, f64)>,
}

/// A restarted clock found by [`Restart::went_back`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Restarted {
    /// Line and time (s) of the run's first row.
    pub first: (usize, f64),
    /// Line and time (s) of its last row.
    pub last: (usize, f64),
    /// Rows in the run.
    pub rows: usize,
}

impl Restart {
    /// A row at `line`, time `t` (s), that does not come after the last accepted row: the run
    /// it completes, once [`crate::stream::RESTART_ROWS`] long.
    pub fn went_back(&mut self, line: usize, t: f64) -> Option<Restarted> {
        if self.back.last().is_some_and(|&(_, b)| t <= b) {
            self.back.clear();
        }
        self.back.push((line, t));
        (self.back.len() >= crate::stream::RESTART_ROWS).then(|| Restarted {
            first: self.back[0],
            last: (line, t),
            rows: self.back.len(),
        })
    }

    /// A row accepted: the run, if any, is over.
    pub fn clear(&mut self) {
        self.back.clear();
    }
}

impl TimeGate {
    /// A gate for a log read with or without `--skip-bad-rows`.
    pub fn new(skip_bad_rows: bool) -> TimeGate {
        TimeGate {
            skip_bad_rows,
            ..TimeGate::default()
        }
    }

    /// The time of the last accepted row, which the next row must exceed. Units: s.
    pub fn last_t(&self) -> Option<f64> {
        self.prev.map(|(t, _)| t)
    }

    /// [`lone_ahead_hint`] for a row at time `t` (s) refused as not increasing.
    pub fn lone_ahead_hint(&self, t: f64) -> Option<String> {
        lone_ahead_hint(self.before_prev, self.prev?, t)
    }

    /// Whether the row at `line` with time `t` (s) is accepted (`Ok(true)`) or held as a
    /// possible lone outlier (`Ok(false)`, only when skipping bad rows). A held row that the
    /// next accepted row shows to be an outlier goes to `skipped`. `Err` refuses the log.
    pub fn admit(
        &mut self,
        t: f64,
        line: usize,
        skipped: &mut Vec<BadRow>,
    ) -> Result<bool, BadRow> {
        self.back.clear();
        let Some((p, p_line)) = self.prev.filter(|&(p, _)| t - p > MAX_GAP_S) else {
            skipped.extend(self.held.take().map(|(_, b)| b));
            self.before_prev = self.prev;
            self.prev = Some((t, line));
            self.accepted += 1;
            return Ok(true);
        };
        // Beyond the gap from the very first row: more likely a clock in other units than
        // one wrong time.
        let (units, hint) = if self.accepted == 1 {
            (FIRST_INTERVAL_HINT, "")
        } else {
            ("", SKIP_HINT)
        };
        let bad = |line, reason| BadRow {
            line,
            column: Some("t".into()),
            reason,
        };
        if !self.skip_bad_rows {
            return Err(bad(
                line,
                format!(
                    "time {} is {} s after the previous row's (line {p_line}), more than the {} s \
                     the estimator predicts through{units}{hint}",
                    Num(t),
                    Num(t - p),
                    Num(MAX_GAP_S)
                ),
            ));
        }
        match self.held.take() {
            None => {
                let reason = format!(
                    "time {} is {} s after the previous row's (line {p_line}), more than the {} s \
                     the estimator predicts through{units}",
                    Num(t),
                    Num(t - p),
                    Num(MAX_GAP_S)
                );
                self.held = Some((t, bad(line, reason)));
                Ok(false)
            }
            Some((t1, first)) => Err(bad(
                first.line,
                format!(
                    "times {} and {} (lines {} and {line}) are both more than the {} s the \
                     estimator predicts through after line {p_line}'s {}{units}: the log resumes \
                     there, it is not one wrong time; split the log at line {}",
                    Num(t1),
                    Num(t),
                    first.line,
                    Num(MAX_GAP_S),
                    Num(p),
                    first.line
                ),
            )),
        }
    }

    /// A row at `line` dropped (with `--skip-bad-rows`) as not increasing, whose own time is
    /// `t` (s). [`crate::stream::RESTART_ROWS`] of them in a row, each later than the one
    /// before, are a clock that restarted (a recording appended to another), refused as
    /// `reach stream` refuses it: dropping rows cannot help, and the rows after it were dropped
    /// to the end of the log, or estimated as the first recording's continuation once their
    /// times passed it.
    pub fn went_back(&mut self, t: f64, line: usize) -> Result<(), BadRow> {
        let Some((p, _)) = self.prev.filter(|&(p, _)| t <= p) else {
            return Ok(());
        };
        let Some(Restarted {
            first: (first, t0),
            rows,
            ..
        }) = self.back.went_back(line, t)
        else {
            return Ok(());
        };
        if let (Some(hint), Some((_, p_line))) = (self.lone_ahead_hint(t0), self.prev) {
            return Err(BadRow {
                line: p_line,
                column: Some("t".into()),
                reason: format!(
                    "lines {first} to {line} ({} s to {} s) are not after it, {rows} rows in a \
                     row, not a restarted clock{hint}; --skip-bad-rows cannot drop it, read \
                     before the rows that show it",
                    Num(t0),
                    Num(t)
                ),
            });
        }
        Err(BadRow {
            line: first,
            column: Some("t".into()),
            reason: format!(
                "the time goes back from {} s to {} s and runs on from there ({} s at line {line}; \
                 {} rows in a row not increasing): the log's clock restarted (a second \
                 recording appended?); split the log at line {first}",
                Num(p),
                Num(t0),
                Num(t),
                rows
            ),
        })
    }

    /// At the end of the log: a row still held had no successor, so it is a lone outlier.
    pub fn finish(self, skipped: &mut Vec<BadRow>) {
        skipped.extend(self.held.map(|(_, b)| b));
        skipped.sort_by_key(|b| b.line);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(times: &[f64], skip: bool) -> Result<(Vec<usize>, Vec<usize>), BadRow> {
        let mut gate = TimeGate::new(skip);
        let mut skipped = Vec::new();
        let mut kept = Vec::new();
        for (i, &t) in times.iter().enumerate() {
            if gate.admit(t, i + 2, &mut skipped)? {
                kept.push(i + 2);
            }
        }
        gate.finish(&mut skipped);
        Ok((kept, skipped.into_iter().map(|b| b.line).collect()))
    }

    #[test]
    fn a_lone_outlier_is_a_bad_row_and_a_jump_an_error() {
        // Within the gap: everything kept, skipping or not.
        assert_eq!(
            run(&[0.0, 0.1, 9.0], false).unwrap(),
            (vec![2, 3, 4], vec![])
        );
        // A lone outlier at line 4: an error there, or dropped with the rows after it kept.
        let e = run(&[0.0, 0.1, 50.0, 0.2, 0.3], false).unwrap_err();
        assert_eq!(e.line, 4);
        assert!(
            e.reason.contains("line 3") && e.reason.contains("49.9 s"),
            "{}",
            e.reason
        );
        assert_eq!(
            run(&[0.0, 0.1, 50.0, 0.2, 0.3], true).unwrap(),
            (vec![2, 3, 5, 6], vec![4])
        );
        // Beyond the gap from the first row on: a clock in other units is named.
        let e = run(&[0.0, 83.3, 166.7], false).unwrap_err();
        assert!(e.reason.contains("in seconds?"), "{}", e.reason);
        let e = run(&[0.0, 0.1, 50.0], false).unwrap_err();
        assert!(!e.reason.contains("in seconds?"), "{}", e.reason);
        // The last row an outlier: dropped.
        assert_eq!(run(&[0.0, 0.1, 50.0], true).unwrap(), (vec![2, 3], vec![4]));
        // Two rows in a row beyond the gap: the log resumes later, an error even when skipping,
        // naming the first of them, the second and the last row within the gap.
        let e = run(&[0.0, 0.1, 50.0, 50.1, 50.2], true).unwrap_err();
        assert_eq!(e.line, 4);
        for want in ["lines 4 and 5", "after line 3", "split the log at line 4"] {
            assert!(e.reason.contains(want), "{want}: {}", e.reason);
        }
    }
}
