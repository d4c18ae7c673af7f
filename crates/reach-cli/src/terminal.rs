//! Text bound for a terminal (stderr, the progress bar): a control character in a user-given
//! string is shown as an escape, never sent. A `run.name = "\u001b[31m"`, a log's file name or
//! column, a TOML line quoted in a parse error, reached stderr as it was and recoloured or
//! rewrote the terminal (ESC sequences, a carriage return, a backspace). The files keep the
//! text as given: `summary.json` escapes it as JSON does, the figures replace it
//! (`output::plot`).

use std::borrow::Cow;
use std::fmt;

/// Whether a terminal may act on `c`: the C0 and C1 controls and DEL (Unicode `Cc`), and the
/// bidirectional embeddings, overrides and isolates, which reorder the text after them on the
/// line as shown.
fn acts_on_terminal(c: char) -> bool {
    c.is_control() || matches!(c, '\u{202A}'..='\u{202E}' | '\u{2066}'..='\u{2069}')
}

/// Whether `text` holds a character a terminal acts on, the line feed included.
pub fn has_controls(text: &str) -> bool {
    text.chars().any(acts_on_terminal)
}

/// `text` with every character a terminal acts on written as `\u{1b}` (Rust's escape), the
/// line feed too unless `keep_newline`: a message of several lines (a TOML error and its
/// quoted line) keeps its breaks, a name quoted in one line does not get any.
pub fn escape_controls(text: &str, keep_newline: bool) -> Cow<'_, str> {
    let escaped = |c: char| acts_on_terminal(c) && !(keep_newline && c == '\n');
    if !text.chars().any(escaped) {
        return Cow::Borrowed(text);
    }
    let mut out = String::with_capacity(text.len() + 8);
    for c in text.chars() {
        if escaped(c) {
            out.push_str(&format!("\\u{{{:x}}}", u32::from(c)));
        } else {
            out.push(c);
        }
    }
    Cow::Owned(out)
}

/// A user-given string (a name, a path) quoted in a message: its control characters, the
/// line feed included, escaped.
pub struct Shown<'a>(pub &'a str);

impl fmt::Display for Shown<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&escape_controls(self.0, false))
    }
}

/// One line on stderr, its control characters but the line feeds escaped, a failed write
/// dropped: std's `eprintln!` panics when stderr is a pipe whose reader has gone
/// (`reach ... 2>&1 | head`), and the exit status was then 101 for every outcome.
pub fn eprint_line(args: fmt::Arguments<'_>) {
    use std::io::Write as _;
    let text = args.to_string();
    let _ = writeln!(std::io::stderr(), "{}", escape_controls(&text, true));
}

/// A diagnostics stream (`reach stream`'s, which quotes a bad row's cells) with each line's
/// controls but the line feed escaped as [`eprint_line`] does. Lines are held until their line
/// feed, so a control split between two writes is still seen; the rest goes at `flush` or drop.
pub struct EscapedLines<W: std::io::Write> {
    inner: W,
    line: Vec<u8>,
}

impl<W: std::io::Write> EscapedLines<W> {
    /// Lines written to `inner`.
    pub fn new(inner: W) -> Self {
        EscapedLines {
            inner,
            line: Vec::new(),
        }
    }

    fn write_held(&mut self) -> std::io::Result<()> {
        let text = String::from_utf8_lossy(&self.line).into_owned();
        self.line.clear();
        self.inner
            .write_all(escape_controls(&text, true).as_bytes())
    }
}

impl<W: std::io::Write> std::io::Write for EscapedLines<W> {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        for chunk in buf.split_inclusive(|&b| b == b'\n') {
            self.line.extend_from_slice(chunk);
            if chunk.ends_with(b"\n") {
                self.write_held()?;
            }
        }
        Ok(buf.len())
    }

    fn flush(&mut self) -> std::io::Result<()> {
        if !self.line.is_empty() {
            self.write_held()?;
        }
        self.inner.flush()
    }
}

impl<W: std::io::Write> Drop for EscapedLines<W> {
    fn drop(&mut self) {
        let _ = std::io::Write::flush(self);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn controls_are_escaped_and_other_text_is_kept() {
        assert_eq!(
            escape_controls("a\u{1b}[31mb\rc\u{7f}\u{9b}\u{202e}é", false),
            "a\\u{1b}[31mb\\u{d}c\\u{7f}\\u{9b}\\u{202e}é"
        );
        assert_eq!(escape_controls("l1\nl2\t", true), "l1\nl2\\u{9}");
        assert_eq!(escape_controls("l1\nl2", false), "l1\\u{a}l2");
        assert!(matches!(
            escape_controls("plain ±", false),
            Cow::Borrowed(_)
        ));
        assert_eq!(Shown("x\u{7}").to_string(), "x\\u{7}");
    }

    #[test]
    fn a_diagnostics_stream_escapes_a_control_split_between_writes() {
        use std::io::Write as _;
        let mut out = Vec::new();
        {
            let mut w = EscapedLines::new(&mut out);
            w.write_all(b"row 3: `\x1b[3").unwrap();
            w.write_all(b"1m\xc2").unwrap();
            w.write_all(b"\x9b` bad\nnext").unwrap();
        }
        assert_eq!(
            String::from_utf8(out).unwrap(),
            "row 3: `\\u{1b}[31m\\u{9b}` bad\nnext"
        );
    }
}
