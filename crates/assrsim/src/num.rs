//! [`Num`]: how every error message of the workspace prints a number.

/// A number as error messages print it: as written for ordinary magnitudes, in exponent form
/// outside them, rounded to 12 significant digits.
///
/// Rust prints `1e300` with all 301 digits and `58.25 - 8.166667` as `50.083332999999996`;
/// neither helps a reader find the row. Twelve digits keep every value a lab log writes
/// (times to the microsecond over days) and drop the subtraction's last-bit noise.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Num(pub f64);

impl std::fmt::Display for Num {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let x = self.0;
        if !x.is_finite() || x == 0.0 {
            return write!(f, "{x}");
        }
        // Through the 12-digit exponent form and back: the shortest text of the rounded value.
        let rounded: f64 = format!("{x:.11e}").parse().unwrap_or(x);
        if (1e-4..1e15).contains(&rounded.abs()) {
            write!(f, "{rounded}")
        } else {
            write!(f, "{rounded:e}")
        }
    }
}

#[cfg(test)]
mod tests {
    use super::Num;

    #[test]
    fn numbers_print_short_whatever_their_magnitude() {
        let cases = [
            (58.25, "58.25"),
            (58.25 - 8.166667, "50.083333"),
            (1e300, "1e300"),
            (-2.5e-7, "-2.5e-7"),
            (1e15, "1e15"),
            (999_999.123_456, "999999.123456"),
            (0.0, "0"),
            (f64::NAN, "NaN"),
            (f64::NEG_INFINITY, "-inf"),
        ];
        for (x, want) in cases {
            assert_eq!(Num(x).to_string(), want, "{x:?}");
        }
    }
}
