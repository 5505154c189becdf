//! Field-by-field reading of JSON values with problems that name block and field.
//!
//! serde's derive stops at the first error and names neither the block nor what is
//! allowed; these readers keep going and collect every problem.

use crate::error::{InputError, NumberError, Problem, json_syntax_problem};
use serde_json::{Map, Value};
use std::path::Path;

/// Reads a JSON file and turns it into `T` with `convert`; errors name the file (and
/// line and column for malformed JSON).
pub fn from_file<T>(
    path: &Path,
    convert: impl FnOnce(&Value) -> Result<T, Vec<Problem>>,
) -> Result<T, InputError> {
    let source = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| {
        InputError::single(&source, Problem::new(format!("cannot read the file: {e}")))
    })?;
    from_str(&text, &source, convert)
}

/// Parses JSON text from `source` (a file name or a label) and converts it.
pub fn from_str<T>(
    text: &str,
    source: &str,
    convert: impl FnOnce(&Value) -> Result<T, Vec<Problem>>,
) -> Result<T, InputError> {
    let value: Value = serde_json::from_str(text)
        .map_err(|e| InputError::single(source, json_syntax_problem(&e)))?;
    convert(&value).map_err(|p| InputError::new(source, p))
}

/// Human name of a JSON value's type, for "expected a number, got a string".
pub fn type_name(v: &Value) -> &'static str {
    match v {
        Value::Null => "null",
        Value::Bool(_) => "a boolean",
        Value::Number(_) => "a number",
        Value::String(_) => "a string",
        Value::Array(_) => "a list",
        Value::Object(_) => "an object",
    }
}

/// Reads fields of one JSON object; every problem is tagged with the same context.
pub struct Fields<'a> {
    pub obj: &'a Map<String, Value>,
    /// Template for problems: block/type context, without a field or message.
    pub context: Problem,
    /// Prefix for nested fields (`dimensions.`).
    pub prefix: String,
}

impl<'a> Fields<'a> {
    pub fn new(obj: &'a Map<String, Value>, context: Problem) -> Self {
        Fields {
            obj,
            context,
            prefix: String::new(),
        }
    }

    /// A reader for a nested object, or a problem if `key` holds something else.
    pub fn nested(&self, key: &str, problems: &mut Vec<Problem>) -> Option<Fields<'a>> {
        match self.obj.get(key) {
            None => {
                problems.push(self.problem(key, "is missing"));
                None
            }
            Some(Value::Object(o)) => Some(Fields {
                obj: o,
                context: self.context.clone(),
                prefix: format!("{}{}.", self.prefix, key),
            }),
            Some(v) => {
                problems
                    .push(self.problem(key, format!("expected an object, got {}", type_name(v))));
                None
            }
        }
    }

    pub fn problem(&self, key: &str, message: impl Into<String>) -> Problem {
        let mut p = self.context.clone();
        p.field = Some(format!("{}{}", self.prefix, key));
        p.message = message.into();
        p
    }

    pub fn has(&self, key: &str) -> bool {
        self.obj.contains_key(key)
    }

    /// A finite number, or a problem. `None` if the key is absent and `required` is false.
    pub fn number(&self, key: &str, required: bool, problems: &mut Vec<Problem>) -> Option<f64> {
        match self.obj.get(key) {
            None if required => {
                problems.push(self.problem(key, "is missing"));
                None
            }
            None => None,
            Some(v) => match number_of(v) {
                Ok(x) => Some(x),
                Err(e) => {
                    problems.push(self.problem(key, e.to_string()));
                    None
                }
            },
        }
    }

    /// A number that must lie within `lo..=hi` (with `lo_open` meaning `> lo`).
    pub fn number_in(
        &self,
        key: &str,
        required: bool,
        range: NumberRange,
        problems: &mut Vec<Problem>,
    ) -> Option<f64> {
        let x = self.number(key, required, problems)?;
        if range.contains(x) {
            Some(x)
        } else {
            problems.push(
                self.problem(key, format!("{x} is out of range"))
                    .allowed(range.describe()),
            );
            None
        }
    }

    pub fn string(&self, key: &str, required: bool, problems: &mut Vec<Problem>) -> Option<String> {
        match self.obj.get(key) {
            None if required => {
                problems.push(self.problem(key, "is missing"));
                None
            }
            None => None,
            Some(Value::String(s)) => Some(s.clone()),
            Some(v) => {
                problems
                    .push(self.problem(key, format!("expected a string, got {}", type_name(v))));
                None
            }
        }
    }
}

/// A number from JSON; strings holding numbers are refused (say so plainly).
pub fn number_of(v: &Value) -> Result<f64, NumberError> {
    match v {
        Value::Number(n) => match n.as_f64() {
            Some(x) if x.is_finite() => Ok(x),
            _ => Err(NumberError::NotFinite(n.clone())),
        },
        Value::String(s) => Err(NumberError::String(s.clone())),
        other => Err(NumberError::Other(type_name(other))),
    }
}

/// An inclusive/exclusive numeric range, for validation and for the "allowed" text.
#[derive(Clone, Copy, Debug)]
pub struct NumberRange {
    pub lo: f64,
    pub lo_open: bool,
    pub hi: f64,
    pub unit: &'static str,
}

impl NumberRange {
    pub fn contains(&self, x: f64) -> bool {
        let lo_ok = if self.lo_open {
            x > self.lo
        } else {
            x >= self.lo
        };
        lo_ok && x <= self.hi
    }
    pub fn describe(&self) -> String {
        let open = if self.lo_open { "greater than" } else { "from" };
        format!("{open} {} up to {}{}", self.lo, self.hi, self.unit)
    }
}
