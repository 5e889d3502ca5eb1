//! `--set KEY=VALUE` overrides of the TOML files under `models/` and of the campaign file.
//!
//! A key is a dotted path into one file:
//! * `gripper.<field>`: the TOML file of the gripper `world.toml` names
//!   (`models/grippers/NAME.toml`; its URDF's shapes are not overridden);
//! * `world.<section>.<field>`: `models/world.toml`;
//! * `objects.<Name>.<section>.<field>` (or `objects.<Name>.<field>`): the object file whose
//!   `name` is `<Name>`; `objects.*.<...>` is every object file;
//! * `campaign.<...>`: the campaign file.
//!
//! Operators: `KEY=VALUE` sets (VALUE is a TOML value; text that is not one is a string),
//! `KEY*=FACTOR` scales a number (or every number of an array), `KEY+=DELTA` adds to it.
//!
//! Overrides are applied to the parsed TOML document before it is deserialised, and the file's
//! own validation runs on the result, so an overridden value is checked exactly like a written
//! one. A key that is neither in the document nor accepted by the file's struct (every struct
//! uses `deny_unknown_fields`), a value of the wrong type, a non-finite number or a bad operator
//! is an [`Error::Invalid`] naming the key, the file and what was expected. Operators apply in
//! the order given, so `a*=2` then `a+=1` gives `2a + 1`.
//!
//! # Examples
//!
//! The shipped gripper file with two overrides, as `--set` gives them on the command line:
//!
//! ```
//! use graspsim::grasp::{GripperFile, GripperSpec};
//! use graspsim::overrides::{Overrides, Target};
//! use std::path::Path;
//!
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("models/grippers/ottobock_calliper.toml");
//! let set = Overrides::parse(&["gripper.max_opening_m=0.08", "gripper.finger_friction*=0.5"])?;
//! let file: GripperFile = set.load(&path, |t| *t == Target::Gripper, GripperFile::validate)?;
//! let hand = GripperSpec::compile(&path, &file)?; // with its URDF
//! assert_eq!(hand.max_opening_m, 0.08); // metres
//! assert_eq!(hand.finger_friction, GripperSpec::default_hand().finger_friction * 0.5);
//!
//! // The file's own validation runs on the result: a negative opening is refused, naming the key.
//! let bad = Overrides::parse(&["gripper.max_opening_m+=-1"])?;
//! let err = bad.load(&path, |t| *t == Target::Gripper, GripperFile::validate).unwrap_err();
//! assert!(err.to_string().contains("max_opening_m"), "{err}");
//! // So is a key the file does not have.
//! let typo = Overrides::parse(&["gripper.max_openin_m=0.08"])?;
//! assert!(typo.load(&path, |t| *t == Target::Gripper, GripperFile::validate).is_err());
//! # Ok(())
//! # }
//! ```

use crate::error::{Error, Result, parse_toml, read_text};
use serde::Serialize;
use serde::de::DeserializeOwned;
use std::path::Path;

/// The pseudo-file named in errors about the `--set` text itself.
pub(crate) const SET_FLAG: &str = "--set";

/// What an override does to the value at its key.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Op {
    /// `KEY=VALUE`: replace (or add) the value.
    Set,
    /// `KEY*=FACTOR`: multiply a number, or every number of an array.
    Scale,
    /// `KEY+=DELTA`: add to a number, or to every number of an array.
    Add,
}

impl Op {
    /// The operator as written.
    pub fn as_str(&self) -> &'static str {
        match self {
            Op::Set => "=",
            Op::Scale => "*=",
            Op::Add => "+=",
        }
    }
}

/// Which object files an `objects.` key selects.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ObjectSelector {
    /// `objects.*.`: every object.
    All,
    /// `objects.<Name>.`: the object whose file has this `name`.
    Named(String),
}

impl ObjectSelector {
    /// True when the selector picks the object called `name`.
    pub fn matches(&self, name: &str) -> bool {
        match self {
            ObjectSelector::All => true,
            ObjectSelector::Named(n) => n == name,
        }
    }
}

/// Which file an override changes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Target {
    /// The gripper's `models/grippers/NAME.toml`.
    Gripper,
    /// `models/world.toml`.
    World,
    /// `models/objects/*.toml`, by the files' `name`.
    Objects(ObjectSelector),
    /// The campaign file.
    Campaign,
}

/// One parsed `--set` override.
#[derive(Debug, Clone, PartialEq)]
pub struct Override {
    /// The override as written (`gripper.finger_friction*=0.7`).
    pub text: String,
    /// The key as written (`gripper.finger_friction`).
    pub key: String,
    /// The file it changes.
    pub target: Target,
    /// The path inside that file (`["finger_friction"]`).
    pub path: Vec<String>,
    /// The operator.
    pub op: Op,
    /// The operand: the new value, the factor or the delta.
    pub value: toml::Value,
}

/// A campaign path with the key of a planner variant's settings kept whole:
/// `planners.NAME.settings.points.require_supported_edges` sets the key
/// `"points.require_supported_edges"` of the table `planners.NAME.settings`, the key as a campaign
/// file writes it.
fn settings_key(path: &[&str]) -> Vec<String> {
    match path {
        ["planners", name, "settings", rest @ ..] if rest.len() > 1 => {
            vec![
                "planners".into(),
                name.to_string(),
                "settings".into(),
                rest.join("."),
            ]
        }
        _ => path.iter().map(|s| s.to_string()).collect(),
    }
}

/// Characters allowed in one segment of a key.
fn is_key_char(c: char) -> bool {
    c.is_ascii_alphanumeric() || c == '_' || c == '-'
}

/// Parses the VALUE of a `KEY=VALUE` text as a TOML value; text that is not one (or that holds
/// more than one value) is taken as a string, so `campaign.name=x` works. Used by `--set` and by
/// `graspsim plan --planner-setting`.
pub fn parse_value(text: &str) -> toml::Value {
    let wrapped = format!("v = {text}");
    match toml::from_str::<toml::Table>(&wrapped) {
        Ok(mut table) if table.len() == 1 => table
            .remove("v")
            .unwrap_or_else(|| toml::Value::String(text.into())),
        _ => toml::Value::String(text.to_string()),
    }
}

/// True when every float in `value` (recursively) is finite.
fn all_finite(value: &toml::Value) -> bool {
    match value {
        toml::Value::Float(f) => f.is_finite(),
        toml::Value::Array(a) => a.iter().all(all_finite),
        toml::Value::Table(t) => t.values().all(all_finite),
        _ => true,
    }
}

/// The name of a TOML value's type, for messages.
fn type_name(value: &toml::Value) -> &'static str {
    match value {
        toml::Value::String(_) => "a string",
        toml::Value::Integer(_) => "an integer",
        toml::Value::Float(_) => "a number",
        toml::Value::Boolean(_) => "a boolean",
        toml::Value::Datetime(_) => "a date",
        toml::Value::Array(_) => "an array",
        toml::Value::Table(_) => "a table",
    }
}

impl Override {
    /// Parses `KEY=VALUE`, `KEY*=FACTOR` or `KEY+=DELTA`.
    ///
    /// # Errors
    /// [`Error::Invalid`] naming `SET_FLAG` and the key: no `=`, an operator other than `=`,
    /// `*=` and `+=`, an empty or malformed key, a key outside `gripper.`, `world.`,
    /// `objects.<Name>.` and `campaign.`, a missing or non-finite value, a factor or delta that
    /// is not a number.
    pub fn parse(text: &str) -> Result<Override> {
        let bad = |key: &str, msg: String| Error::invalid(SET_FLAG, key, format!("{msg} (in `{text}`)"));
        let Some(eq) = text.find('=') else {
            return Err(bad(
                text,
                "KEY=VALUE, KEY*=FACTOR or KEY+=DELTA (no `=` found)".into(),
            ));
        };
        let (lhs, rhs) = (&text[..eq], text[eq + 1..].trim());
        let (key, op) = if let Some(k) = lhs.strip_suffix('*') {
            (k, Op::Scale)
        } else if let Some(k) = lhs.strip_suffix('+') {
            (k, Op::Add)
        } else {
            (lhs, Op::Set)
        };
        let key = key.trim();
        // A key ends in a letter, digit or `_`; anything else before `=` is an operator.
        if let Some(c) = key
            .chars()
            .last()
            .filter(|c| !(c.is_ascii_alphanumeric() || *c == '_'))
        {
            return Err(bad(
                key.trim_end_matches(|c: char| !(c.is_ascii_alphanumeric() || c == '_')),
                format!("an operator `=`, `*=` or `+=`, found `{c}=`"),
            ));
        }
        let segments: Vec<&str> = key.split('.').collect();
        for (i, s) in segments.iter().enumerate() {
            let wildcard = *s == "*" && i == 1 && segments[0] == "objects";
            if s.is_empty() || !(wildcard || s.chars().all(is_key_char)) {
                return Err(bad(
                    key,
                    format!(
                        "a dotted key of letters, digits, `_` and `-` (`*` only as the object name), \
                         found segment {:?}",
                        s
                    ),
                ));
            }
        }
        let (target, path) = match segments.as_slice() {
            ["gripper", rest @ ..] if !rest.is_empty() => (Target::Gripper, rest.to_vec()),
            ["world", rest @ ..] if !rest.is_empty() => (Target::World, rest.to_vec()),
            ["campaign", rest @ ..] if !rest.is_empty() => (Target::Campaign, rest.to_vec()),
            // `planners.NAME...` is short for `campaign.planners.NAME...`.
            ["planners", _, ..] => (Target::Campaign, segments.clone()),
            ["objects", name, rest @ ..] if !rest.is_empty() => {
                let selector = if *name == "*" {
                    ObjectSelector::All
                } else {
                    ObjectSelector::Named(name.to_string())
                };
                (Target::Objects(selector), rest.to_vec())
            }
            _ => {
                return Err(bad(
                    key,
                    "a key `gripper.<field>`, `world.<section>.<field>`, \
                     `objects.<Name or *>.<field>`, `campaign.<field>` or `planners.<NAME>.<field>`"
                        .into(),
                ));
            }
        };
        if rhs.is_empty() {
            return Err(bad(key, format!("a value after `{}`", op.as_str())));
        }
        let value = parse_value(rhs);
        if !all_finite(&value) {
            return Err(bad(key, format!("a finite number, found {rhs}")));
        }
        if op != Op::Set && !matches!(value, toml::Value::Integer(_) | toml::Value::Float(_)) {
            return Err(bad(key, format!("a number after `{}`, found {rhs}", op.as_str())));
        }
        let path = if target == Target::Campaign {
            settings_key(&path)
        } else {
            path.into_iter().map(str::to_string).collect()
        };
        Ok(Override {
            text: text.to_string(),
            key: key.to_string(),
            target,
            path,
            op,
            value,
        })
    }

    /// Applies the override to `doc`, a parsed TOML file. `defaults` is the file as its struct
    /// reads it (every field, defaults filled in), consulted when the key is not in `doc`, so
    /// `KEY*=` works on a field left at its default.
    ///
    /// # Errors
    /// [`Error::Invalid`] naming `file` and the key: a section on the way is not a table, a value
    /// of another type than the file's, a number to scale or shift that is absent, an integer
    /// field that would become fractional, a non-finite result.
    pub(crate) fn apply(
        &self,
        doc: &mut toml::Table,
        defaults: Option<&toml::Table>,
        file: &Path,
    ) -> Result<()> {
        let err = |msg: String| Error::invalid(file, &self.key, format!("{msg} (--set {})", self.text));
        let (last, sections) = self.path.split_last().ok_or_else(|| err("a field".into()))?;
        let mut table = &mut *doc;
        let mut default = defaults;
        let mut walked = Vec::new();
        for s in sections {
            walked.push(s.as_str());
            default = default
                .and_then(|d| d.get(s.as_str()))
                .and_then(toml::Value::as_table);
            let entry = table
                .entry(s.clone())
                .or_insert_with(|| toml::Value::Table(toml::Table::new()));
            table = match entry {
                toml::Value::Table(t) => t,
                other => {
                    return Err(err(format!(
                        "`{}` to be a section, but the file has {} there",
                        walked.join("."),
                        type_name(other)
                    )));
                }
            };
        }
        let current = table
            .get(last.as_str())
            .or_else(|| default.and_then(|d| d.get(last.as_str())))
            .cloned();
        let new = match (self.op, current) {
            (Op::Set, None) => self.value.clone(),
            (Op::Set, Some(old)) => set_like(&old, &self.value).map_err(err)?,
            (_, None) => {
                return Err(err(format!(
                    "a number to {} at `{}`, but the file has none there (KEY=VALUE sets one)",
                    if self.op == Op::Scale { "scale" } else { "shift" },
                    self.path.join(".")
                )));
            }
            (op, Some(old)) => arithmetic(&old, op, &self.value).map_err(err)?,
        };
        if !all_finite(&new) {
            return Err(err("a finite result".into()));
        }
        table.insert(last.clone(), new);
        Ok(())
    }
}

/// The value `new` in the type of `old`: an integer becomes a float where the file has a float,
/// anything becomes a string where the file has a string; otherwise the types must match.
fn set_like(old: &toml::Value, new: &toml::Value) -> std::result::Result<toml::Value, String> {
    use toml::Value as V;
    match (old, new) {
        (V::Float(_), V::Integer(i)) => Ok(V::Float(*i as f64)),
        (V::String(_), V::String(_)) => Ok(new.clone()),
        (V::String(_), other) => Ok(V::String(other.to_string())),
        (V::Array(_), V::Array(_)) | (V::Table(_), V::Table(_)) => Ok(new.clone()),
        (a, b) if std::mem::discriminant(a) == std::mem::discriminant(b) => Ok(new.clone()),
        (a, b) => Err(format!(
            "{} like the file's {a}, found {} {b}",
            type_name(a),
            type_name(b)
        )),
    }
}

/// `old * operand` or `old + operand`, element-wise over arrays; integers stay integers when the
/// result is whole.
fn arithmetic(old: &toml::Value, op: Op, operand: &toml::Value) -> std::result::Result<toml::Value, String> {
    use toml::Value as V;
    let x = match operand {
        V::Integer(i) => *i as f64,
        V::Float(f) => *f,
        other => return Err(format!("a number operand, found {other}")),
    };
    match old {
        V::Float(f) => Ok(V::Float(if op == Op::Scale { f * x } else { f + x })),
        V::Integer(i) => {
            let r = if op == Op::Scale {
                *i as f64 * x
            } else {
                *i as f64 + x
            };
            if r.fract() == 0.0 && r.abs() < 9.0e15 {
                Ok(V::Integer(r as i64))
            } else {
                Err(format!(
                    "an integer result, but {i} {} {x} = {r} (the field is an integer)",
                    if op == Op::Scale { "×" } else { "+" }
                ))
            }
        }
        V::Array(items) => items
            .iter()
            .map(|v| arithmetic(v, op, operand))
            .collect::<std::result::Result<Vec<_>, _>>()
            .map(V::Array),
        other => Err(format!(
            "a number or an array of numbers to {}, found {} {other}",
            if op == Op::Scale { "scale" } else { "shift" },
            type_name(other)
        )),
    }
}

/// An ordered list of overrides (the order they are applied in).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Overrides {
    /// The overrides, in order.
    pub list: Vec<Override>,
}

impl Overrides {
    /// Parses every `--set` text, in order.
    ///
    /// # Errors
    /// The first that does not parse (see [`Override::parse`]).
    pub fn parse<S: AsRef<str>>(texts: &[S]) -> Result<Overrides> {
        let list = texts
            .iter()
            .map(|t| Override::parse(t.as_ref()))
            .collect::<Result<Vec<_>>>()?;
        Ok(Overrides { list })
    }

    /// These overrides followed by `more`.
    pub fn then(&self, more: &Overrides) -> Overrides {
        Overrides {
            list: self.list.iter().chain(&more.list).cloned().collect(),
        }
    }

    /// True when there are none.
    pub fn is_empty(&self) -> bool {
        self.list.is_empty()
    }

    /// The overrides as written, in order (for `run.json` and the report).
    pub fn texts(&self) -> Vec<String> {
        self.list.iter().map(|o| o.text.clone()).collect()
    }

    /// Reads `path` into `T` with the overrides whose target `pick` accepts applied, then runs
    /// `validate` on the result (see `load_toml_with`).
    ///
    /// # Errors
    /// As `load_toml_with`.
    pub fn load<T: DeserializeOwned + Serialize>(
        &self,
        path: &Path,
        pick: impl Fn(&Target) -> bool,
        validate: impl Fn(&T, &Path) -> Result<()>,
    ) -> Result<T> {
        let mine: Vec<&Override> = self.list.iter().filter(|o| pick(&o.target)).collect();
        load_toml_with(path, &mine, validate)
    }

    /// An error when an `objects.<Name>.` override names no object of `names`.
    ///
    /// # Errors
    /// [`Error::Invalid`] naming `dir` and the key, with the known names.
    #[cfg(feature = "sim")]
    pub(crate) fn check_object_names<'a>(
        &self,
        dir: &Path,
        names: impl Iterator<Item = &'a String> + Clone,
    ) -> Result<()> {
        for o in &self.list {
            if let Target::Objects(ObjectSelector::Named(n)) = &o.target
                && !names.clone().any(|k| k == n)
            {
                let known: Vec<&str> = names.clone().map(String::as_str).collect();
                return Err(Error::invalid(
                    dir,
                    &o.key,
                    format!(
                        "an object name (the `name` of a file), one of {} or `*`; found `{n}` (--set {})",
                        known.join(", "),
                        o.text
                    ),
                ));
            }
        }
        Ok(())
    }
}

/// Reads the TOML file `path` into `T`, applies `overrides` in order, then runs `validate`.
///
/// Without overrides this is [`parse_toml`] and `validate`. With them, the file is first read as
/// written (errors in the file itself keep their line number), then each override is applied to
/// the document and the document deserialised again, so an override that makes the file invalid
/// is named in the error; `validate`'s error notes every override applied.
///
/// # Errors
/// [`Error::Io`] when the file cannot be read; [`Error::Invalid`] naming the file and the field
/// (the override's key where an override is to blame).
pub(crate) fn load_toml_with<T: DeserializeOwned + Serialize>(
    path: &Path,
    overrides: &[&Override],
    validate: impl Fn(&T, &Path) -> Result<()>,
) -> Result<T> {
    let text = read_text(path)?;
    let mut value: T = parse_toml(path, &text)?;
    if !overrides.is_empty() {
        let mut doc: toml::Table = parse_toml(path, &text)?;
        for o in overrides {
            let defaults = toml::Table::try_from(&value).ok();
            o.apply(&mut doc, defaults.as_ref(), path)?;
            value = toml::Value::Table(doc.clone())
                .try_into()
                .map_err(|e: toml::de::Error| {
                    Error::invalid(path, &o.key, format!("{} (--set {})", e.message(), o.text))
                })?;
        }
    }
    validate(&value, path).map_err(|e| note_overrides(e, overrides))?;
    Ok(value)
}

/// `e` with the applied overrides appended to its expectation (for a validation failure that an
/// override may have caused).
fn note_overrides(e: Error, overrides: &[&Override]) -> Error {
    match e {
        Error::Invalid {
            path,
            field,
            expected,
        } if !overrides.is_empty() => {
            let texts: Vec<&str> = overrides.iter().map(|o| o.text.as_str()).collect();
            Error::Invalid {
                path,
                field,
                expected: format!("{expected} (after --set {})", texts.join(", --set ")),
            }
        }
        other => other,
    }
}

/// The `name` field of an object file, for matching `objects.<Name>.` keys (None when the file
/// does not parse or has no string `name`: its own loading then reports that).
#[cfg(feature = "sim")]
pub(crate) fn object_file_name(path: &Path) -> Option<String> {
    let text = read_text(path).ok()?;
    let doc: toml::Table = toml::from_str(&text).ok()?;
    doc.get("name")?.as_str().map(str::to_string)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn doc(text: &str) -> toml::Table {
        toml::from_str(text).unwrap()
    }

    fn applied(text: &str, set: &str) -> Result<toml::Table> {
        let mut d = doc(text);
        Override::parse(set)?.apply(&mut d, None, Path::new("f.toml"))?;
        Ok(d)
    }

    #[test]
    fn keys_and_operators_parse() {
        let o = Override::parse("gripper.finger_friction*=0.7").unwrap();
        assert_eq!(o.target, Target::Gripper);
        assert_eq!(o.path, vec!["finger_friction"]);
        assert_eq!(o.op, Op::Scale);
        assert_eq!(o.value, toml::Value::Float(0.7));
        let o = Override::parse("objects.*.mass_kg+=-0.01").unwrap();
        assert_eq!(o.target, Target::Objects(ObjectSelector::All));
        assert_eq!(o.op, Op::Add);
        let o = Override::parse("objects.Dextro.optics.red_reflectance=0.5").unwrap();
        assert_eq!(o.target, Target::Objects(ObjectSelector::Named("Dextro".into())));
        assert_eq!(o.path, vec!["optics", "red_reflectance"]);
        let o = Override::parse("campaign.name=other").unwrap();
        assert_eq!(o.value, toml::Value::String("other".into()));
        assert_eq!(o.op, Op::Set);
        // A planner variant's settings key stays one key, with or without `campaign.`.
        for text in [
            "planners.v.settings.points.require_supported_edges=false",
            "campaign.planners.v.settings.points.require_supported_edges=false",
        ] {
            let o = Override::parse(text).unwrap();
            assert_eq!(o.target, Target::Campaign);
            assert_eq!(
                o.path,
                vec!["planners", "v", "settings", "points.require_supported_edges"]
            );
        }
        assert_eq!(
            Override::parse("planners.v.builtin=paper").unwrap().path,
            vec!["planners", "v", "builtin"]
        );
    }

    #[test]
    fn bad_texts_name_the_key() {
        for (text, key) in [
            ("gripper.finger_friction", "gripper.finger_friction"),
            ("gripper.finger_friction-=1", "gripper.finger_friction"),
            ("gripper.finger_friction/=2", "gripper.finger_friction"),
            ("hand.finger_friction=1", "hand.finger_friction"),
            ("gripper=1", "gripper"),
            ("gripper..x=1", "gripper..x"),
            ("gripper.finger_friction=", "gripper.finger_friction"),
            ("gripper.finger_friction=nan", "gripper.finger_friction"),
            ("gripper.finger_friction*=inf", "gripper.finger_friction"),
            ("gripper.finger_friction*=abc", "gripper.finger_friction"),
            ("world.*.x=1", "world.*.x"),
        ] {
            let e = Override::parse(text).unwrap_err().to_string();
            assert!(
                e.contains(&format!("`{key}`")) && e.contains(SET_FLAG),
                "{text}: {e}"
            );
        }
    }

    #[test]
    fn operators_change_numbers_and_arrays() {
        let d = applied("a = 2.0\n[s]\nv = [1.0, 2.0]\nn = 4", "campaign.a*=1.5").unwrap();
        assert_eq!(d["a"].as_float(), Some(3.0));
        let d = applied("[s]\nv = [1.0, 2.0]", "campaign.s.v+=0.5").unwrap();
        assert_eq!(d["s"]["v"], toml::Value::Array(vec![1.5.into(), 2.5.into()]));
        let d = applied("[s]\nn = 4", "campaign.s.n*=0.5").unwrap();
        assert_eq!(d["s"]["n"].as_integer(), Some(2));
        let d = applied("a = 2.0", "campaign.a=3").unwrap();
        assert_eq!(d["a"].as_float(), Some(3.0));
        let d = applied("a = 2.0", "campaign.b.c=3").unwrap();
        assert_eq!(d["b"]["c"].as_integer(), Some(3));
    }

    #[test]
    fn wrong_types_and_absent_numbers_are_errors() {
        for (text, set) in [
            ("a = 2.0", "campaign.a=\"x\""),
            ("a = 2.0", "campaign.a=true"),
            ("a = 2", "campaign.a=2.5"),
            ("[s]\nn = 4", "campaign.s.n*=0.3"),
            ("a = \"x\"", "campaign.a*=2"),
            ("a = 2.0", "campaign.b*=2"),
            ("a = 2.0", "campaign.a.b=1"),
            ("a = 1e300", "campaign.a*=1e300"),
        ] {
            let e = applied(text, set).unwrap_err().to_string();
            assert!(e.contains("f.toml") && e.contains("`campaign."), "{set}: {e}");
        }
    }

    #[test]
    fn defaults_are_the_base_of_an_absent_field() {
        let mut d = doc("a = 1.0");
        let defaults = doc("a = 1.0\n[judge]\nrange_scale = 1.0");
        Override::parse("campaign.judge.range_scale*=2")
            .unwrap()
            .apply(&mut d, Some(&defaults), Path::new("f.toml"))
            .unwrap();
        assert_eq!(d["judge"]["range_scale"].as_float(), Some(2.0));
    }
}
