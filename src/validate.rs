//! One validation vocabulary for everything a user gives the bench: a [`Problem`] names the key
//! as written in the file (`tracker.latency_jitter_s`, `operator.drift_rms_m[1]`), the value
//! and what it must be, and a rejected file lists every problem, one line each:
//!
//! ```text
//! FILE: tracker.latency_jitter_s = 1e9: must be 0 ≤ x ≤ 0.1 s
//! FILE: operator.drift_rms_m[1] = -1: must be 0 ≤ x ≤ 0.01 m
//! ```
//!
//! Every scenario key has one [`Key`] entry: its unit, default, allowed range and why the bound
//! is there. The entries sit next to the parameters they check (`scenario`, `disturbance`,
//! `sensors::tracker`, `actuators::capstan`), `scenario::all_keys` gathers them into the one table that the
//! validation uses, that `scenario::keys_markdown` renders into `docs/scenario_keys.md` (a test keeps
//! the file equal to the rendering) and that [`check_structure`] walks to find unknown keys and
//! values of the wrong type.

pub use controller::problem::{number, Problem};
use std::fmt;

/// One end of a numeric range.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Bound {
    /// The end is allowed (≤).
    Closed(f64),
    /// The end is not allowed (<).
    Open(f64),
}

impl Bound {
    fn value(self) -> f64 {
        match self {
            Bound::Closed(v) | Bound::Open(v) => v,
        }
    }
    fn sign(self) -> &'static str {
        match self {
            Bound::Closed(_) => "≤",
            Bound::Open(_) => "<",
        }
    }
}

/// What a key holds.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Kind {
    /// A finite number within `lo … hi` (TOML integers are accepted as numbers).
    Number {
        /// Lower end.
        lo: Bound,
        /// Upper end.
        hi: Bound,
    },
    /// A TOML integer within `lo ..= hi`.
    Integer {
        /// Smallest allowed.
        lo: i128,
        /// Largest allowed.
        hi: i128,
    },
    /// `true` or `false`.
    Bool,
    /// Any string (`nonempty`: not blank).
    Text {
        /// The string must hold a non-blank character.
        nonempty: bool,
    },
    /// A path to an existing file, relative to the scenario file.
    File,
    /// A path the bench writes to (relative to the working directory).
    OutputFile,
    /// One of the listed strings.
    Choice(&'static [&'static str]),
}

/// One key of a scenario file, with everything a user needs to know about its values.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Key {
    /// The dotted key (`tracker.latency_jitter_s`); for an array, the array's key.
    pub key: &'static str,
    /// Unit of the value (`s`, `m`, `Hz`; empty when dimensionless).
    pub unit: &'static str,
    /// The default as the file would write it; `—` for a required key.
    pub default: &'static str,
    /// The allowed values.
    pub kind: Kind,
    /// 1 for a scalar, n for an array of n values (each within the range).
    pub len: usize,
    /// The key must be given (only keys without a default).
    pub required: bool,
    /// Rules linking the value to other keys, checked besides the range ("" for none).
    pub rule: &'static str,
    /// Why the range is what it is: what a larger (or smaller) value would do.
    pub why: &'static str,
}

impl Key {
    /// A number key with range `lo … hi` (unit `unit`), default `default`.
    pub const fn number(
        key: &'static str,
        unit: &'static str,
        default: &'static str,
        lo: Bound,
        hi: Bound,
        why: &'static str,
    ) -> Key {
        Key {
            key,
            unit,
            default,
            kind: Kind::Number { lo, hi },
            len: 1,
            required: false,
            rule: "",
            why,
        }
    }

    /// An integer key with range `lo ..= hi`.
    pub const fn integer(
        key: &'static str,
        unit: &'static str,
        default: &'static str,
        lo: i128,
        hi: i128,
        why: &'static str,
    ) -> Key {
        Key {
            key,
            unit,
            default,
            kind: Kind::Integer { lo, hi },
            len: 1,
            required: false,
            rule: "",
            why,
        }
    }

    /// A key of another kind.
    pub const fn other(
        key: &'static str,
        default: &'static str,
        kind: Kind,
        why: &'static str,
    ) -> Key {
        Key {
            key,
            unit: "",
            default,
            kind,
            len: 1,
            required: false,
            rule: "",
            why,
        }
    }

    /// The same key as an array of `n` values.
    pub const fn array(mut self, n: usize) -> Key {
        self.len = n;
        self
    }

    /// The same key, required.
    pub const fn required(mut self) -> Key {
        self.required = true;
        self
    }

    /// The same key with a rule linking it to others.
    pub const fn rule(mut self, rule: &'static str) -> Key {
        self.rule = rule;
        self
    }

    /// The section the key belongs to (`tracker` for `tracker.rate_hz`, `master.capstan` for
    /// `master.capstan.reduction`, "" at the top level).
    pub fn section(&self) -> &'static str {
        self.key.rsplit_once('.').map_or("", |(s, _)| s)
    }

    /// The range (or the kind) as it follows "must be", with the unit: `0 < x ≤ 600 s`,
    /// `an integer 1 ≤ x ≤ 10000`, `one of "locked", "virtual_fixture"`.
    pub fn allowed(&self) -> String {
        let unit = if self.unit.is_empty() {
            String::new()
        } else {
            format!(" {}", self.unit)
        };
        let each = if self.len > 1 {
            format!("{} numbers, each ", self.len)
        } else {
            String::new()
        };
        match self.kind {
            Kind::Number { lo, hi } => format!("{each}{}", range_text(lo, hi, self.unit)),
            Kind::Integer { lo, hi } => format!("an integer {lo} ≤ x ≤ {hi}{unit}"),
            Kind::Bool => "true or false".into(),
            Kind::Text { nonempty: true } => "a non-empty string".into(),
            Kind::Text { nonempty: false } => "a string".into(),
            Kind::File => "a path to an existing file (relative to the scenario file)".into(),
            Kind::OutputFile => "a path to write to (relative to the working directory)".into(),
            Kind::Choice(options) => {
                let quoted: Vec<String> = options.iter().map(|o| format!("\"{o}\"")).collect();
                format!("one of {}", quoted.join(", "))
            }
        }
    }

    /// `v` within the number range (false for NaN and infinities).
    pub fn contains(&self, v: f64) -> bool {
        match self.kind {
            Kind::Number { lo, hi } => in_range(v, lo, hi),
            _ => false,
        }
    }

    /// `v` within the integer range.
    pub fn contains_integer(&self, v: i128) -> bool {
        matches!(self.kind, Kind::Integer { lo, hi } if (lo..=hi).contains(&v))
    }
}

/// Every problem found, in the order of the checks.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Problems(pub Vec<Problem>);

impl Problems {
    /// No problem.
    pub fn new() -> Self {
        Problems::default()
    }

    /// Adds a problem.
    pub fn push(&mut self, p: Problem) {
        self.0.push(p);
    }

    /// True when nothing was found.
    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }

    /// The number key `k` holding `v`.
    pub fn num(&mut self, k: &Key, v: f64) {
        debug_assert!(matches!(k.kind, Kind::Number { .. }), "{}", k.key);
        if !k.contains(v) {
            self.0.push(Problem::new(k.key, number(v), k.allowed()));
        }
    }

    /// The number array key `k` holding `v`: each element out of range is a problem of its own
    /// (`operator.drift_rms_m[1]`).
    pub fn nums(&mut self, k: &Key, v: &[f64]) {
        for (i, x) in v.iter().enumerate() {
            if !k.contains(*x) {
                let mut one = *k;
                one.len = 1;
                self.0.push(Problem::new(
                    format!("{}[{i}]", k.key),
                    number(*x),
                    one.allowed(),
                ));
            }
        }
    }

    /// The integer key `k` holding `v`.
    pub fn int(&mut self, k: &Key, v: impl Into<i128>) {
        let v = v.into();
        if !k.contains_integer(v) {
            self.0.push(Problem::new(k.key, v.to_string(), k.allowed()));
        }
    }

    /// True when a problem of `key` (or of an element `key[i]`) is already reported.
    pub fn reported(&self, key: &str) -> bool {
        self.0.iter().any(|p| {
            p.key == key
                || (p.key.starts_with(key) && p.key.as_bytes().get(key.len()) == Some(&b'['))
        })
    }

    /// A rule that is not a key's own range: `ok`, or `key = value` must be `rule`. A key
    /// already out of its range is not reported again (its rule would compare a bad value).
    pub fn check(
        &mut self,
        key: &str,
        value: impl fmt::Display,
        ok: bool,
        rule: impl Into<String>,
    ) {
        if !ok && !self.reported(key) {
            self.0
                .push(Problem::new(key, value.to_string(), rule.into()));
        }
    }

    /// `v` finite and within `lo … hi` (for values that are not scenario keys, e.g. a model
    /// file's parameters).
    pub fn range(&mut self, key: &str, v: f64, lo: Bound, hi: Bound, unit: &str) {
        if !in_range(v, lo, hi) {
            self.0
                .push(Problem::new(key, number(v), range_text(lo, hi, unit)));
        }
    }

    /// `Ok` when nothing was found.
    pub fn into_result(self) -> Result<(), Problems> {
        if self.0.is_empty() {
            Ok(())
        } else {
            Err(self)
        }
    }

    /// The problems as lines `PREFIX: key = value: must be …`.
    pub fn lines(&self, prefix: &str) -> String {
        let lines: Vec<String> = self.0.iter().map(|p| format!("{prefix}: {p}")).collect();
        lines.join("\n")
    }
}

impl fmt::Display for Problems {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, p) in self.0.iter().enumerate() {
            if i > 0 {
                f.write_str("\n")?;
            }
            write!(f, "{p}")?;
        }
        Ok(())
    }
}

impl std::error::Error for Problems {}

impl From<Vec<Problem>> for Problems {
    fn from(v: Vec<Problem>) -> Self {
        Problems(v)
    }
}

/// `v` finite and within `lo … hi`.
pub fn in_range(v: f64, lo: Bound, hi: Bound) -> bool {
    let above = match lo {
        Bound::Closed(l) => v >= l,
        Bound::Open(l) => v > l,
    };
    let below = match hi {
        Bound::Closed(h) => v <= h,
        Bound::Open(h) => v < h,
    };
    v.is_finite() && above && below
}

/// `lo … hi` as it follows "must be": `0 < x ≤ 600 s`.
pub fn range_text(lo: Bound, hi: Bound, unit: &str) -> String {
    let unit = if unit.is_empty() {
        String::new()
    } else {
        format!(" {unit}")
    };
    format!(
        "{} {} x {} {}{unit}",
        number(lo.value()),
        lo.sign(),
        hi.sign(),
        number(hi.value())
    )
}

/// Shorthands for the ends of ranges.
pub const fn closed(v: f64) -> Bound {
    Bound::Closed(v)
}
/// An open end.
pub const fn open(v: f64) -> Bound {
    Bound::Open(v)
}

/// The sections a scenario may hold (`robot`, `master.capstan`, …).
pub fn sections(keys: &[&Key]) -> Vec<&'static str> {
    let mut out: Vec<&'static str> = Vec::new();
    for k in keys {
        // The section and its parents (`faults` of `faults.occlusion`).
        let mut s = k.section();
        while !s.is_empty() {
            if !out.contains(&s) {
                out.push(s);
            }
            s = s.rsplit_once('.').map_or("", |(p, _)| p);
        }
    }
    out
}

/// What [`check_structure`] found and kept.
#[derive(Clone, Debug, Default)]
pub struct Structure {
    /// The document without the entries in error, with placeholders for required keys in
    /// error (so that the rest can still be deserialized and checked).
    pub table: toml::Table,
    /// Unknown keys and sections, values of the wrong type, integers out of range, missing
    /// required keys.
    pub problems: Problems,
    /// The keys in error: further problems about them (or inside them) are not reported, since
    /// they would be about a placeholder.
    pub bad: Vec<String>,
}

impl Structure {
    /// True when `key` is, contains or lies inside a key in error.
    pub fn touches_bad(&self, key: &str) -> bool {
        let inside = |a: &str, b: &str| {
            a == b || (a.starts_with(b) && matches!(a.as_bytes().get(b.len()), Some(b'.' | b'[')))
        };
        self.bad.iter().any(|b| inside(key, b) || inside(b, key))
    }
}

/// A TOML value shown as the user would write it (strings quoted, numbers by [`number`]).
pub fn show(v: &toml::Value) -> String {
    match v {
        toml::Value::String(s) => format!("{s:?}"),
        toml::Value::Integer(i) => i.to_string(),
        toml::Value::Float(f) => number(*f),
        toml::Value::Boolean(b) => b.to_string(),
        toml::Value::Datetime(d) => d.to_string(),
        toml::Value::Array(a) => {
            let items: Vec<String> = a.iter().map(show).collect();
            format!("[{}]", items.join(", "))
        }
        toml::Value::Table(_) => "a table".into(),
    }
}

/// Walks a parsed scenario against `keys`: reports unknown sections and keys (with the keys
/// that do exist), values of the wrong type or length, integers out of their range and
/// choices out of their list, and missing required keys; removes those entries (required ones
/// get a placeholder) so that the rest deserializes and its ranges can be checked too.
/// `placeholder` gives the stand-in value of a required key in error.
pub fn check_structure(
    mut table: toml::Table,
    keys: &[&Key],
    placeholder: &dyn Fn(&Key, &toml::Table) -> toml::Value,
) -> Structure {
    let sections = sections(keys);
    let mut s = Structure::default();
    walk(&mut table, "", keys, &sections, &mut s);
    // Required keys: of the top level and of the sections present (`[master] urdf`) or
    // required themselves (a section is required when it has required keys and no default,
    // which is the case of every section holding a required key except `[master]`).
    let snapshot = table.clone();
    for k in keys.iter().filter(|k| k.required) {
        let section = k.section();
        let present = lookup(&snapshot, section).is_some();
        let section_optional = section == "master";
        if !present && section_optional {
            continue;
        }
        if lookup(&snapshot, k.key).is_none() {
            if !s.bad.iter().any(|b| b == k.key) {
                s.problems.push(Problem::new(
                    k.key,
                    "(missing)",
                    format!("given: {}", k.allowed()),
                ));
                s.bad.push(k.key.to_string());
            }
            insert(&mut table, k.key, placeholder(k, &snapshot));
        }
    }
    s.table = table;
    s
}

fn walk(t: &mut toml::Table, prefix: &str, keys: &[&Key], sections: &[&str], s: &mut Structure) {
    let names: Vec<String> = t.keys().cloned().collect();
    for name in names {
        let full = if prefix.is_empty() {
            name.clone()
        } else {
            format!("{prefix}.{name}")
        };
        let value = t[&name].clone();
        let value = &value;
        if let Some(k) = keys.iter().find(|k| k.key == full) {
            if let Some(allowed) = type_problem(k, value) {
                s.problems.push(Problem::new(&full, show(value), allowed));
                s.bad.push(full);
                t.remove(&name);
            }
        } else if sections.contains(&full.as_str()) {
            match t.get_mut(&name) {
                Some(toml::Value::Table(inner)) => walk(inner, &full, keys, sections, s),
                _ => {
                    s.problems.push(Problem::new(
                        &full,
                        show(value),
                        format!("a table: the section [{full}]"),
                    ));
                    s.bad.push(full);
                    t.remove(&name);
                }
            }
        } else {
            let known: Vec<String> = keys
                .iter()
                .filter(|k| k.section() == prefix)
                .map(|k| k.key.rsplit('.').next().unwrap_or(k.key).to_string())
                .chain(
                    sections
                        .iter()
                        .filter(|sec| sec.rsplit_once('.').map_or("", |(p, _)| p) == prefix)
                        .map(|sec| format!("[{sec}]")),
                )
                .collect();
            let place = if prefix.is_empty() {
                "at the top level".to_string()
            } else {
                format!("in [{prefix}]")
            };
            s.problems.push(Problem::new(
                &full,
                show(value),
                format!("a known key (unknown {place}; known: {})", known.join(", ")),
            ));
            s.bad.push(full);
            t.remove(&name);
        }
    }
}

/// Why `v` cannot be a value of `k` (its kind, length, integer range or choice), if it cannot.
fn type_problem(k: &Key, v: &toml::Value) -> Option<String> {
    let scalar_ok = |v: &toml::Value| -> bool {
        match k.kind {
            Kind::Number { .. } => matches!(v, toml::Value::Float(_) | toml::Value::Integer(_)),
            Kind::Integer { .. } => {
                matches!(v, toml::Value::Integer(i) if k.contains_integer(*i as i128))
            }
            Kind::Bool => v.is_bool(),
            Kind::Text { nonempty } => {
                matches!(v, toml::Value::String(s) if !nonempty || !s.trim().is_empty())
            }
            Kind::File | Kind::OutputFile => {
                matches!(v, toml::Value::String(s) if !s.trim().is_empty())
            }
            Kind::Choice(options) => {
                matches!(v, toml::Value::String(s) if options.contains(&s.as_str()))
            }
        }
    };
    let ok = if k.len > 1 {
        matches!(v, toml::Value::Array(a) if a.len() == k.len && a.iter().all(scalar_ok))
    } else {
        scalar_ok(v)
    };
    // Numbers out of range are left to the typed checks (they name each element); only the
    // type is checked here.
    (!ok).then(|| match k.kind {
        Kind::Number { .. } if k.len > 1 => format!("an array of {}", k.allowed()),
        Kind::Number { .. } => format!("a number: {}", k.allowed()),
        _ => k.allowed(),
    })
}

/// The value at dotted `key` ("" is the whole table).
pub fn lookup<'a>(t: &'a toml::Table, key: &str) -> Option<&'a toml::Value> {
    let mut parts = key.split('.');
    let first = parts.next()?;
    if first.is_empty() {
        return None;
    }
    let mut v = t.get(first)?;
    for p in parts {
        v = v.as_table()?.get(p)?;
    }
    Some(v)
}

/// Sets dotted `key` to `value`, creating the tables on the way.
pub fn insert(t: &mut toml::Table, key: &str, value: toml::Value) {
    let (head, last) = match key.rsplit_once('.') {
        Some((h, l)) => (Some(h), l),
        None => (None, key),
    };
    let mut cur = t;
    if let Some(h) = head {
        for p in h.split('.') {
            let entry = cur
                .entry(p.to_string())
                .or_insert_with(|| toml::Value::Table(toml::Table::new()));
            if !entry.is_table() {
                *entry = toml::Value::Table(toml::Table::new());
            }
            cur = entry.as_table_mut().expect("just made a table");
        }
    }
    cur.insert(last.to_string(), value);
}

#[cfg(test)]
mod tests {
    use super::*;

    const K: Key = Key::number(
        "tracker.latency_jitter_s",
        "s",
        "0.0018",
        closed(0.0),
        closed(0.1),
        "",
    );

    #[test]
    fn a_range_reads_as_a_rule() {
        assert_eq!(K.allowed(), "0 ≤ x ≤ 0.1 s");
        let mut p = Problems::new();
        p.num(&K, 1e9);
        p.num(&K, 0.05);
        p.num(&K, f64::NAN);
        assert_eq!(
            p.to_string(),
            "tracker.latency_jitter_s = 1e9: must be 0 ≤ x ≤ 0.1 s\n\
             tracker.latency_jitter_s = nan: must be 0 ≤ x ≤ 0.1 s"
        );
        let mut p = Problems::new();
        p.nums(&K.array(3), &[0.0, -1.0, 0.2]);
        let keys: Vec<&str> = p.0.iter().map(|p| p.key.as_str()).collect();
        assert_eq!(
            keys,
            ["tracker.latency_jitter_s[1]", "tracker.latency_jitter_s[2]"]
        );
    }

    #[test]
    fn every_key_is_unique_and_documented() {
        let keys = crate::scenario::all_keys();
        for (i, k) in keys.iter().enumerate() {
            assert!(
                keys[..i].iter().all(|o| o.key != k.key),
                "{} twice in the table",
                k.key
            );
            assert!(!k.why.is_empty(), "{}: no reason for its range", k.key);
            assert!(!k.default.is_empty(), "{}: no default", k.key);
            if let Kind::Number { lo, hi } = k.kind {
                assert!(lo.value() < hi.value(), "{}: empty range", k.key);
                assert!(
                    lo.value().is_finite() && hi.value().is_finite(),
                    "{}: every number range has finite ends",
                    k.key
                );
            }
        }
    }

    #[test]
    fn structure_reports_unknown_keys_and_wrong_types_together() {
        let keys = crate::scenario::all_keys();
        let text = "name = 5\nrepeats = -1\nbogus = 1\n[tracker]\nrate = 20\nrate_hz = \"fast\"\n";
        let t: toml::Table = toml::from_str(text).unwrap();
        let s = check_structure(t, &keys, &|_, _| toml::Value::String("x".into()));
        let keys: Vec<&str> = s.problems.0.iter().map(|p| p.key.as_str()).collect();
        for k in [
            "name",
            "repeats",
            "bogus",
            "tracker.rate",
            "tracker.rate_hz",
            "controller.kind",
        ] {
            assert!(keys.contains(&k), "{k} not reported: {}", s.problems);
        }
        assert!(s.touches_bad("tracker.rate_hz"));
        assert!(!s.touches_bad("tracker.latency_s"));
        assert!(lookup(&s.table, "tracker.rate_hz").is_none());
        assert!(lookup(&s.table, "controller.kind").is_some(), "placeholder");
    }
}
