//! The one vocabulary of rejected input, shared by this crate and the bench: a [`Problem`] names
//! the key (or field), shows the value and says what the value must be. It lives here, in the
//! nalgebra-only crate, because the bench depends on this crate and not the reverse; the bench's
//! scenario validation (`surgbench::validate`) re-exports it, so that a bad controller parameter
//! and a bad scenario key read the same to the user:
//!
//! ```text
//! tracker.latency_jitter_s = 1e9: must be 0 ≤ x ≤ 0.1 s
//! ```

use std::fmt;

/// One rejected value: `key = value: must be allowed`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Problem {
    /// Where the value sits, dotted as in the file (`tracker.latency_jitter_s`), with an index
    /// for an element of an array (`operator.drift_rms_m[1]`).
    pub key: String,
    /// The value as the user wrote it or as it was parsed (numbers by [`number`]).
    pub value: String,
    /// The range or rule it breaks, phrased to follow "must be" (`0 ≤ x ≤ 1 s`).
    pub allowed: String,
}

impl Problem {
    /// A problem of `key` holding `value`, which must be `allowed`.
    pub fn new(
        key: impl Into<String>,
        value: impl Into<String>,
        allowed: impl Into<String>,
    ) -> Self {
        Problem {
            key: key.into(),
            value: value.into(),
            allowed: allowed.into(),
        }
    }
}

impl fmt::Display for Problem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} = {}: must be {}", self.key, self.value, self.allowed)
    }
}

/// A number as a user would write it in TOML: `nan`, `inf`, `-inf`, plain decimals for
/// moderate magnitudes (`0.0018`, `-1`, `20`) and exponent notation for very large or small
/// ones (`1e9`, `1e300`, `2.5e-7`), so that a message never prints 300 digits.
pub fn number(v: f64) -> String {
    if v.is_nan() {
        return "nan".into();
    }
    if v.is_infinite() {
        return if v > 0.0 { "inf" } else { "-inf" }.into();
    }
    let a = v.abs();
    if a != 0.0 && !(1e-4..1e6).contains(&a) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_read_as_written() {
        assert_eq!(number(f64::NAN), "nan");
        assert_eq!(number(f64::NEG_INFINITY), "-inf");
        assert_eq!(number(1e9), "1e9");
        assert_eq!(number(1e300), "1e300");
        assert_eq!(number(0.0018), "0.0018");
        assert_eq!(number(-1.0), "-1");
        assert_eq!(number(2.5e-7), "2.5e-7");
        assert_eq!(number(0.0), "0");
    }

    #[test]
    fn a_problem_reads_key_value_rule() {
        let p = Problem::new("scale", number(0.0), "0 < x ≤ 10");
        assert_eq!(p.to_string(), "scale = 0: must be 0 < x ≤ 10");
    }
}
