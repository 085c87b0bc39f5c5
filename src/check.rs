//! Range checks of hyper-parameters and configuration values, one set for the whole crate.
//!
//! Every check names the value by its full path (`train.stop.rel_tol`,
//! `error_train.stop.rel_tol`, `material.restitution`), built with [`join`], and words its
//! failure the same way everywhere: `{value} is not …`.

use std::fmt;

use crate::error::{Error, Result};

/// `prefix.name`, or `name` alone when `prefix` is empty.
pub(crate) fn join(prefix: &str, name: &str) -> String {
    if prefix.is_empty() {
        name.to_string()
    } else {
        format!("{prefix}.{name}")
    }
}

/// A real interval with open or closed ends (`(0, 1]`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Interval {
    lo: f64,
    hi: f64,
    lo_open: bool,
    hi_open: bool,
}

impl Interval {
    /// `(lo, hi)`.
    pub(crate) const fn open(lo: f64, hi: f64) -> Self {
        Interval {
            lo,
            hi,
            lo_open: true,
            hi_open: true,
        }
    }

    /// `[lo, hi]`.
    pub(crate) const fn closed(lo: f64, hi: f64) -> Self {
        Interval {
            lo,
            hi,
            lo_open: false,
            hi_open: false,
        }
    }

    /// `(lo, hi]`.
    pub(crate) const fn open_closed(lo: f64, hi: f64) -> Self {
        Interval {
            lo,
            hi,
            lo_open: true,
            hi_open: false,
        }
    }

    /// `[lo, hi)`.
    pub(crate) const fn closed_open(lo: f64, hi: f64) -> Self {
        Interval {
            lo,
            hi,
            lo_open: false,
            hi_open: true,
        }
    }

    /// Whether `v` lies inside (NaN never does).
    pub(crate) fn contains(&self, v: f64) -> bool {
        let above = if self.lo_open {
            v > self.lo
        } else {
            v >= self.lo
        };
        let below = if self.hi_open {
            v < self.hi
        } else {
            v <= self.hi
        };
        above && below
    }
}

impl fmt::Display for Interval {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let (l, r) = (
            if self.lo_open { '(' } else { '[' },
            if self.hi_open { ')' } else { ']' },
        );
        write!(f, "{l}{}, {}{r}", self.lo, self.hi)
    }
}

/// `(0, 1)`, the range of rates, probabilities and decay factors.
pub(crate) const UNIT_OPEN: Interval = Interval::open(0.0, 1.0);

/// Checks that `v` lies in `range`.
pub(crate) fn in_range(path: &str, v: f64, range: Interval) -> Result<()> {
    if range.contains(v) {
        Ok(())
    } else {
        Err(Error::invalid(path, format!("{v} is not in {range}")))
    }
}

/// Checks that `v` is a finite, strictly positive number.
pub(crate) fn positive(path: &str, v: f64) -> Result<()> {
    if v > 0.0 && v.is_finite() {
        Ok(())
    } else {
        Err(Error::invalid(
            path,
            format!("{v} is not a positive number"),
        ))
    }
}

/// [`positive`] of every `(path, value)`.
pub(crate) fn all_positive(values: &[(&str, f64)]) -> Result<()> {
    values.iter().try_for_each(|&(path, v)| positive(path, v))
}

/// Checks that `v` is a finite number `≥ 0`.
pub(crate) fn non_negative(path: &str, v: f64) -> Result<()> {
    if v >= 0.0 && v.is_finite() {
        Ok(())
    } else {
        Err(Error::invalid(
            path,
            format!("{v} is not a non-negative number"),
        ))
    }
}

/// Checks that a count is at least `min`.
pub(crate) fn at_least(path: &str, n: usize, min: usize) -> Result<()> {
    if n >= min {
        Ok(())
    } else {
        Err(Error::invalid(path, format!("{n} is less than {min}")))
    }
}

/// Checks that a count is at most `max`.
pub(crate) fn at_most(path: &str, n: usize, max: usize) -> Result<()> {
    if n <= max {
        Ok(())
    } else {
        Err(Error::invalid(path, format!("{n} is more than {max}")))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn intervals_and_messages() {
        assert!(UNIT_OPEN.contains(0.5) && !UNIT_OPEN.contains(0.0) && !UNIT_OPEN.contains(1.0));
        assert!(Interval::open_closed(0.0, 1.0).contains(1.0));
        assert!(Interval::closed_open(0.0, 1.0).contains(0.0));
        assert!(!Interval::closed(0.0, 1.0).contains(f64::NAN));
        assert_eq!(Interval::open_closed(0.0, 1.0).to_string(), "(0, 1]");
        let e = in_range(&join("train.stop", "rel_tol"), 2.0, UNIT_OPEN).unwrap_err();
        assert_eq!(
            e.to_string(),
            "invalid parameter `train.stop.rel_tol`: 2 is not in (0, 1)"
        );
        assert_eq!(join("", "beta"), "beta");
        assert!(positive("x", 0.0).is_err() && positive("x", f64::INFINITY).is_err());
        assert!(non_negative("x", 0.0).is_ok() && non_negative("x", f64::NAN).is_err());
        assert!(at_least("n", 0, 1).is_err() && at_most("n", 21, 20).is_err());
        assert!(all_positive(&[("a", 1.0), ("b", -1.0)]).is_err());
    }
}
