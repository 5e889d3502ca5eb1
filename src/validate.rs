//! One small helper for checking the values of a file against the ranges physics allows, with
//! errors that name the file, the dotted field and what was expected.
//!
//! Every loader's `validate` (models/world.toml, models/grippers/*.toml, models/objects/*.toml, scene
//! files, campaign files) checks its numbers through a [`Check`], so a NaN, an infinity or a value
//! out of range is refused the same way everywhere:
//!
//! ```text
//! models/world.toml: field `stereo.calibration_error.bad_translation_sigma_mm`: expected a finite number >= 0, found NaN
//! ```
//!
//! ```
//! use graspsim::validate::Check;
//! use std::path::Path;
//! let c = Check::new(Path::new("world.toml")).at("table");
//! assert!(c.fraction("specular", 0.1).is_ok());
//! let e = c.colour("rgb", &[0.1, f64::NAN, 0.3]).unwrap_err().to_string();
//! assert!(e.contains("world.toml") && e.contains("`table.rgb[1]`") && e.contains("NaN"), "{e}");
//! ```

use crate::error::{Error, Result};
use std::path::Path;

/// The longest name [`Check::plain_name`] accepts, in bytes (the usual file-name limit).
pub(crate) const MAX_NAME_BYTES: usize = 255;

/// The longest duration any option or field accepts, seconds: one week (604 800 s). Longer waits
/// are no use to a planner reply or a trial, and a bound keeps every duration convertible to a
/// `std::time::Duration` and addable to an `Instant` (a value of about 1.8e19 s or more overflows
/// `Duration` and panicked before issue 28).
pub const MAX_DURATION_S: f64 = 7.0 * 24.0 * 3600.0;

/// `seconds` as a duration when finite, at least `min_s` and at most [`MAX_DURATION_S`]; else the
/// expectation as text (the caller names the option or field). `min_s` is 0 for "≥ 0" values; a
/// value that must be strictly positive passes `strictly_positive`.
///
/// ```
/// use graspsim::validate::duration_s;
/// assert_eq!(duration_s(1.5, false).unwrap().as_millis(), 1500);
/// assert!(duration_s(2e19, false).unwrap_err().contains("604800"));
/// assert!(duration_s(0.0, true).is_err() && duration_s(f64::NAN, false).is_err());
/// ```
///
/// # Errors
/// The expectation and the value found, e.g. `finite seconds in [0, 604800], found inf`.
pub fn duration_s(seconds: f64, strictly_positive: bool) -> std::result::Result<std::time::Duration, String> {
    let low_ok = if strictly_positive {
        seconds > 0.0
    } else {
        seconds >= 0.0
    };
    if seconds.is_finite() && low_ok && seconds <= MAX_DURATION_S {
        Ok(std::time::Duration::from_secs_f64(seconds))
    } else {
        let open = if strictly_positive { "(" } else { "[" };
        Err(format!(
            "finite seconds in {open}0, {MAX_DURATION_S}] (at most one week), found {seconds}"
        ))
    }
}

/// Checks values of one file; `prefix` is the dotted path of the section being checked (empty at
/// the top of the file). Every method returns the value when it is acceptable, else an
/// [`Error::Invalid`] naming the file, `prefix.field` and what was expected.
#[derive(Debug, Clone)]
pub struct Check<'a> {
    path: &'a Path,
    prefix: String,
}

impl<'a> Check<'a> {
    /// Checks at the top level of the file `path`.
    pub fn new(path: &'a Path) -> Check<'a> {
        Check {
            path,
            prefix: String::new(),
        }
    }

    /// The same file, one section deeper (`section` may itself be dotted or indexed, `objects[2]`).
    pub fn at(&self, section: &str) -> Check<'a> {
        Check {
            path: self.path,
            prefix: self.field(section),
        }
    }

    /// The file checked.
    pub fn path(&self) -> &'a Path {
        self.path
    }

    /// The dotted name of `field` in this section.
    pub fn field(&self, field: &str) -> String {
        if self.prefix.is_empty() {
            field.to_string()
        } else if field.is_empty() {
            self.prefix.clone()
        } else {
            format!("{}.{field}", self.prefix)
        }
    }

    /// An [`Error::Invalid`] for `field` of this section: `expected` says what was expected (and
    /// what was found).
    pub(crate) fn fail(&self, field: &str, expected: impl Into<String>) -> Error {
        Error::invalid(self.path, self.field(field), expected)
    }

    /// `v` when finite.
    ///
    /// # Errors
    /// NaN or an infinity.
    pub fn finite(&self, field: &str, v: f64) -> Result<f64> {
        if v.is_finite() {
            Ok(v)
        } else {
            Err(self.fail(field, format!("expected a finite number, found {v}")))
        }
    }

    /// `v` when finite and > 0 (a size, a mass, a time constant).
    ///
    /// # Errors
    /// Non-finite or <= 0.
    pub fn positive(&self, field: &str, v: f64) -> Result<f64> {
        if v.is_finite() && v > 0.0 {
            Ok(v)
        } else {
            Err(self.fail(
                field,
                format!("expected a positive finite number (> 0), found {v}"),
            ))
        }
    }

    /// `v` when finite and >= 0 (a length that may vanish, a standard deviation).
    ///
    /// # Errors
    /// Non-finite or < 0.
    pub(crate) fn non_negative(&self, field: &str, v: f64) -> Result<f64> {
        if v.is_finite() && v >= 0.0 {
            Ok(v)
        } else {
            Err(self.fail(field, format!("expected a finite number >= 0, found {v}")))
        }
    }

    /// `v` when finite and in `[lo, hi]`.
    ///
    /// # Errors
    /// Non-finite or outside the range.
    pub(crate) fn in_range(&self, field: &str, v: f64, lo: f64, hi: f64) -> Result<f64> {
        if v.is_finite() && (lo..=hi).contains(&v) {
            Ok(v)
        } else {
            Err(self.fail(
                field,
                format!("expected a finite number in [{lo}, {hi}], found {v}"),
            ))
        }
    }

    /// `v` when finite and in the open interval `(lo, hi)` (a field of view in (0, 180) degrees).
    ///
    /// # Errors
    /// Non-finite or outside the interval.
    pub fn inside(&self, field: &str, v: f64, lo: f64, hi: f64) -> Result<f64> {
        if v.is_finite() && v > lo && v < hi {
            Ok(v)
        } else {
            Err(self.fail(
                field,
                format!("expected a finite number in ({lo}, {hi}), found {v}"),
            ))
        }
    }

    /// `v` when it is a fraction in `[0, 1]` (a probability, a reflectance, a contrast).
    ///
    /// # Errors
    /// Non-finite or outside [0, 1].
    pub fn fraction(&self, field: &str, v: f64) -> Result<f64> {
        self.in_range(field, v, 0.0, 1.0)
    }

    /// Every element of `values` finite; an element is named `field[i]`.
    ///
    /// # Errors
    /// The first non-finite element.
    pub(crate) fn finite_all(&self, field: &str, values: &[f64]) -> Result<()> {
        for (i, v) in values.iter().enumerate() {
            self.finite(&format!("{field}[{i}]"), *v)?;
        }
        Ok(())
    }

    /// Every element of `values` finite and > 0; an element is named `field[i]`.
    ///
    /// # Errors
    /// The first element that is not.
    #[cfg(any(test, feature = "sim"))]
    pub(crate) fn positive_all(&self, field: &str, values: &[f64]) -> Result<()> {
        for (i, v) in values.iter().enumerate() {
            self.positive(&format!("{field}[{i}]"), *v)?;
        }
        Ok(())
    }

    /// An RGB colour: three fractions in [0, 1], each named `field[i]`.
    ///
    /// # Errors
    /// The first channel that is non-finite or outside [0, 1].
    pub fn colour(&self, field: &str, rgb: &[f64; 3]) -> Result<()> {
        for (i, v) in rgb.iter().enumerate() {
            self.fraction(&format!("{field}[{i}]"), *v)?;
        }
        Ok(())
    }

    /// A whole number in `lo..=hi` (a count, a repetition number).
    ///
    /// # Errors
    /// Outside the range.
    pub fn count(&self, field: &str, n: u64, lo: u64, hi: u64) -> Result<u64> {
        if (lo..=hi).contains(&n) {
            Ok(n)
        } else {
            Err(self.fail(
                field,
                format!("expected a whole number in {lo}..={hi}, found {n}"),
            ))
        }
    }

    /// A name that is a plain file name, safe as one path component and inside XML and CSV: not
    /// empty, at most [`MAX_NAME_BYTES`] bytes, not `.` or `..`, no leading or trailing white
    /// space, and none of `/`, `\`, `"`, `<`, `>`, `&`, NUL or another control character. So a
    /// name can never lead outside the folder it names a file in.
    ///
    /// # Errors
    /// A name that breaks one of those rules (the message says which).
    pub(crate) fn plain_name(&self, field: &str, name: &str) -> Result<()> {
        let why = if name.trim().is_empty() {
            Some("it is empty".to_string())
        } else if name.len() > MAX_NAME_BYTES {
            Some(format!("it has {} bytes", name.len()))
        } else if name == "." || name == ".." {
            Some("it names a folder".to_string())
        } else if name.trim() != name {
            Some("it starts or ends with white space".to_string())
        } else {
            name.chars()
                .find(|c| c.is_control() || matches!(c, '/' | '\\' | '"' | '<' | '>' | '&'))
                .map(|c| format!("it contains {c:?}"))
        };
        match why {
            None => Ok(()),
            Some(why) => Err(self.fail(
                field,
                format!(
                    "expected a plain file name (not empty, not `.` or `..`, at most {MAX_NAME_BYTES} bytes, \
                     without `/`, `\\`, `\"`, `<`, `>`, `&` or control characters), found {name:?}: {why}"
                ),
            )),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check() -> Check<'static> {
        Check::new(Path::new("models/world.toml"))
    }

    #[test]
    fn fields_are_dotted_from_the_section() {
        let c = check();
        assert_eq!(c.field("seed"), "seed");
        let s = c.at("stereo").at("calibration_error");
        assert_eq!(
            s.field("bad_probability"),
            "stereo.calibration_error.bad_probability"
        );
        assert_eq!(s.field(""), "stereo.calibration_error");
        let e = s
            .non_negative("bad_translation_sigma_mm", f64::NAN)
            .unwrap_err()
            .to_string();
        assert_eq!(
            e,
            "models/world.toml: field `stereo.calibration_error.bad_translation_sigma_mm`: \
             expected a finite number >= 0, found NaN"
        );
    }

    #[test]
    fn every_number_check_refuses_nan_and_infinities() {
        let c = check();
        for v in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            assert!(c.finite("x", v).is_err());
            assert!(c.positive("x", v).is_err());
            assert!(c.non_negative("x", v).is_err());
            assert!(c.in_range("x", v, f64::MIN, f64::MAX).is_err());
            assert!(c.inside("x", v, f64::MIN, f64::MAX).is_err());
            assert!(c.fraction("x", v).is_err());
            assert!(c.finite_all("x", &[0.0, v]).is_err());
            assert!(c.positive_all("x", &[1.0, v]).is_err());
            assert!(c.colour("x", &[0.0, 0.0, v]).is_err());
        }
    }

    #[test]
    fn ranges_include_their_ends_where_said() {
        let c = check();
        assert_eq!(c.positive("x", 1e-300).unwrap(), 1e-300);
        assert!(c.positive("x", 0.0).is_err());
        assert!(c.non_negative("x", 0.0).is_ok());
        assert!(c.non_negative("x", -1e-300).is_err());
        assert!(c.fraction("x", 0.0).is_ok() && c.fraction("x", 1.0).is_ok());
        assert!(c.fraction("x", 1.0 + 1e-12).is_err());
        assert!(c.inside("x", 180.0, 0.0, 180.0).is_err());
        assert!(c.inside("x", 179.9, 0.0, 180.0).is_ok());
        assert!(c.count("n", 0, 1, 10).is_err() && c.count("n", 10, 1, 10).is_ok());
        let e = c
            .finite_all("position_m", &[0.0, 1.0, f64::INFINITY])
            .unwrap_err()
            .to_string();
        assert!(e.contains("`position_m[2]`") && e.contains("found inf"), "{e}");
    }

    #[test]
    fn plain_names_cannot_leave_their_folder() {
        let c = check();
        for ok in ["paper", "random-2", "s01", "a.b", "Dextro ±10 %"] {
            c.plain_name("name", ok).unwrap();
        }
        for bad in [
            "", " ", ".", "..", "../../x", "/tmp/x", "a/b", "a\\b", "a\0b", "a\nb", " x", "x ", "a\"b", "<x>",
        ] {
            let e = c.plain_name("name", bad).unwrap_err().to_string();
            assert!(
                e.contains("`name`") && e.contains("plain file name"),
                "{bad:?}: {e}"
            );
        }
        assert!(c.plain_name("name", &"x".repeat(MAX_NAME_BYTES + 1)).is_err());
    }
}
