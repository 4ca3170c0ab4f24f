//! Parsers for numeric command-line options: each rejects NaN, infinities and values outside the option's
//! range at parse time, so clap's error names the option, the value and the range it must be in.

use std::ops::RangeInclusive;

/// A clap value parser for a finite `f64` in `range` (`open_low`: the lower end itself excluded).
pub fn in_range(range: RangeInclusive<f64>, open_low: bool) -> impl Fn(&str) -> Result<f64, String> + Clone {
    move |s: &str| {
        let v: f64 = s.trim().parse().map_err(|_| format!("'{s}' is not a number"))?;
        let (lo, hi) = (*range.start(), *range.end());
        let low_ok = if open_low { v > lo } else { v >= lo };
        if !v.is_finite() || !low_ok || v > hi {
            let low = if open_low { format!("above {lo}") } else { format!("from {lo}") };
            return Err(format!("{s} is out of range: it must be a finite number {low} up to {hi}"));
        }
        Ok(v)
    }
}

/// A clap value parser for a finite `f32` in `range` (lower end included).
pub fn in_range_f32(range: RangeInclusive<f64>) -> impl Fn(&str) -> Result<f32, String> + Clone {
    let f = in_range(range, false);
    move |s: &str| f(s).map(|v| v as f32)
}

/// A clap value parser for a count (`usize`) in `range`.
pub fn count(range: RangeInclusive<usize>) -> impl Fn(&str) -> Result<usize, String> + Clone {
    move |s: &str| {
        let v: usize = s.trim().parse().map_err(|_| format!("'{s}' is not a whole number"))?;
        if !range.contains(&v) {
            return Err(format!("{s} is out of range: it must be from {} up to {}", range.start(), range.end()));
        }
        Ok(v)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rejects_what_is_not_a_finite_number_in_range() {
        let p = in_range(0.0..=1.0, true);
        assert_eq!(p("0.5"), Ok(0.5));
        assert_eq!(p("1"), Ok(1.0));
        for bad in ["0", "-1", "1.5", "nan", "NaN", "inf", "-inf", "x", ""] {
            assert!(p(bad).is_err(), "{bad}");
        }
        let closed = in_range(0.0..=1.0, false);
        assert_eq!(closed("0"), Ok(0.0));
        assert!(in_range_f32(0.0..=0.2)("0.3").is_err());
        let c = count(1..=10);
        assert_eq!(c("10"), Ok(10));
        for bad in ["0", "11", "-1", "1.5", "x", "99999999999999999999999"] {
            assert!(c(bad).is_err(), "{bad}");
        }
    }
}
