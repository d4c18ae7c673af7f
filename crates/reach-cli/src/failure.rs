//! How a command fails: the exit status (2 bad input, 1 runtime) with the error, and the one
//! line of text it is reported as.

use anyhow::Context;

/// A failure with its exit status: 2 for bad input, 1 for a runtime failure.
pub(crate) struct Failure {
    pub(crate) status: u8,
    pub(crate) error: anyhow::Error,
}

pub(crate) fn bad_input(error: impl Into<anyhow::Error>) -> Failure {
    Failure {
        status: 2,
        error: error.into(),
    }
}

pub(crate) fn runtime(error: impl Into<anyhow::Error>) -> Failure {
    Failure {
        status: 1,
        error: error.into(),
    }
}

/// Writes `text` to stdout, a failed write being a runtime failure naming `what` (exit 1, as
/// `manpage` and `completions` have it): `print!` panicked on a pipe whose reader had gone
/// (`reach scenario default | head -1` once `head` is done, a closed pipe), exit 101 with a
/// backtrace on stderr.
pub(crate) fn to_stdout(what: &str, text: &str) -> Result<(), Failure> {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    out.write_all(text.as_bytes())
        .and_then(|()| out.flush())
        .with_context(|| format!("writing {what} to stdout"))
        .map_err(runtime)
}

/// The error and its causes on one line, each text once: a cause whose text is already shown
/// (a library error that prints its source in its own message, as `path: os error` does) is
/// left out, and a cause that repeats the path its context names loses that prefix.
pub(crate) fn error_line(error: &anyhow::Error) -> String {
    let mut line = String::new();
    for cause in error.chain() {
        let text = cause.to_string();
        if line.contains(&text) {
            continue;
        }
        let text = match text.split_once(": ") {
            Some((head, rest)) if !line.is_empty() && line.contains(head) => rest.to_string(),
            _ => text,
        };
        if line.contains(&text) {
            continue;
        }
        if !line.is_empty() {
            line.push_str(": ");
        }
        line.push_str(&text);
    }
    line
}
