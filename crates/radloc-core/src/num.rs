//! Numbers as people read them in messages and summaries: [`Compact`]
//! prints `1e300` rather than a 301-digit integer.

use crate::math::Real;
use std::fmt;

/// Magnitude from which [`Compact`] switches to scientific notation.
pub const SCIENTIFIC_ABOVE: Real = 1e9;
/// Magnitude under which [`Compact`] switches to scientific notation when
/// no precision is asked for (with a precision, small numbers print as
/// the rounded fixed-point value, e.g. `0.000`).
pub const SCIENTIFIC_BELOW: Real = 1e-4;

/// A number formatted compactly: as `{}` / `{:.N}` for ordinary
/// magnitudes, as `{:e}` / `{:.Ne}` from [`SCIENTIFIC_ABOVE`] on (and below
/// [`SCIENTIFIC_BELOW`] without a precision). Width and alignment apply
/// (right-aligned by default).
///
/// ```
/// use radloc_core::num::Compact;
///
/// assert_eq!(Compact(1.5).to_string(), "1.5");
/// assert_eq!(Compact(-1e300).to_string(), "-1e300");
/// assert_eq!(format!("{:.0}", Compact(19000.0)), "19000");
/// assert_eq!(format!("{:.2}", Compact(3.2e12)), "3.20e12");
/// assert_eq!(Compact(1e-9).to_string(), "1e-9");
/// assert_eq!(format!("{:>6.1}", Compact(2.0)), "   2.0");
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Compact(pub Real);

impl fmt::Display for Compact {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let v = self.0;
        let a = v.abs();
        let scientific = v.is_finite()
            && v != 0.0
            && (a >= SCIENTIFIC_ABOVE || (f.precision().is_none() && a < SCIENTIFIC_BELOW));
        let s = match (scientific, f.precision()) {
            (true, Some(p)) => format!("{v:.p$e}"),
            (true, None) => format!("{v:e}"),
            (false, Some(p)) => format!("{v:.p$}"),
            (false, None) => format!("{v}"),
        };
        let len = s.chars().count();
        match f.width() {
            Some(w) if w > len => {
                let pad = w - len;
                let (before, after) = match f.align() {
                    Some(fmt::Alignment::Left) => (0, pad),
                    Some(fmt::Alignment::Center) => (pad / 2, pad - pad / 2),
                    _ => (pad, 0),
                };
                let fill = f.fill().to_string();
                write!(f, "{}{s}{}", fill.repeat(before), fill.repeat(after))
            }
            _ => f.write_str(&s),
        }
    }
}

/// A count for messages: whole numbers below [`SCIENTIFIC_ABOVE`] with
/// their thousands grouped by spaces (`1 000 000`), larger ones as
/// [`Compact`] (`3.8e14`).
///
/// ```
/// use radloc_core::num::count;
///
/// assert_eq!(count(1e6), "1 000 000");
/// assert_eq!(count(380_480_000.0), "380 480 000");
/// assert_eq!(count(12.0), "12");
/// assert_eq!(count(2e301), "2e301");
/// ```
pub fn count(n: Real) -> String {
    if !(n.is_finite() && n.abs() < SCIENTIFIC_ABOVE) {
        return Compact(n).to_string();
    }
    let digits = format!("{}", n.abs().round() as u64);
    let mut out = String::new();
    for (i, c) in digits.chars().enumerate() {
        if i > 0 && (digits.len() - i) % 3 == 0 {
            out.push(' ');
        }
        out.push(c);
    }
    if n < 0.0 { format!("-{out}") } else { out }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_are_grouped() {
        assert_eq!(count(0.0), "0");
        assert_eq!(count(999.0), "999");
        assert_eq!(count(1000.0), "1 000");
        assert_eq!(count(-12345.0), "-12 345");
        assert_eq!(count(3.8048e14), "3.8048e14");
    }

    #[test]
    fn ordinary_numbers_print_as_usual() {
        for v in [0.0, 1.0, -2.5, 0.05, 123456.789, 999_999_999.0, 1e-4] {
            assert_eq!(Compact(v).to_string(), v.to_string(), "{v}");
            assert_eq!(format!("{:.3}", Compact(v)), format!("{v:.3}"), "{v}");
        }
        assert_eq!(Compact(f64::NAN).to_string(), "NaN");
        assert_eq!(Compact(f64::INFINITY).to_string(), "inf");
    }

    #[test]
    fn huge_and_tiny_numbers_are_short() {
        assert_eq!(Compact(1e300).to_string(), "1e300");
        assert_eq!(format!("{:.0}", Compact(1e300)), "1e300");
        assert_eq!(format!("{:.1}", Compact(-2.5e9)), "-2.5e9");
        assert_eq!(Compact(1e9).to_string(), "1e9");
        assert_eq!(Compact(3e-7).to_string(), "3e-7");
        // With a precision, a small number is rounded as usual.
        assert_eq!(format!("{:.3}", Compact(3e-7)), "0.000");
        assert!(format!("{:.0}", Compact(f64::MAX)).len() < 12);
    }

    #[test]
    fn width_and_alignment() {
        assert_eq!(format!("{:>8.0}", Compact(1e300)), "   1e300");
        assert_eq!(format!("{:<8.0}|", Compact(1e300)), "1e300   |");
        assert_eq!(format!("{:6.2}", Compact(1.0)), "  1.00");
    }
}
