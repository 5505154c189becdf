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
    let text = read_text(path)?;
    from_str(&text, &source, convert)
}

/// Largest input file read (64 MiB): a design or block set is a few kB, so anything
/// near this is not one, and a device such as /dev/zero would otherwise never end.
pub const MAX_FILE_BYTES: u64 = 64 << 20;

/// The text of a regular file of at most [`MAX_FILE_BYTES`]; the error names the
/// file and says what it is instead (a folder, a device, a FIFO, too large, not UTF-8).
pub fn read_text(path: &Path) -> Result<String, InputError> {
    let source = path.display().to_string();
    read_bounded(path).map_err(|m| InputError::single(&source, Problem::new(m)))
}

fn read_bounded(path: &Path) -> Result<String, String> {
    use std::io::Read;
    let meta = std::fs::metadata(path).map_err(|e| format!("cannot read the file: {e}"))?;
    if !meta.is_file() {
        let what = if meta.is_dir() {
            "a folder"
        } else {
            "not a regular file (a device, a FIFO or a socket)"
        };
        return Err(format!(
            "cannot read the file: it is {what}; give a JSON file"
        ));
    }
    if meta.len() > MAX_FILE_BYTES {
        return Err(format!(
            "the file is {} MiB; input files may be at most {} MiB",
            meta.len() >> 20,
            MAX_FILE_BYTES >> 20
        ));
    }
    let mut bytes = Vec::new();
    std::fs::File::open(path)
        .and_then(|f| f.take(MAX_FILE_BYTES + 1).read_to_end(&mut bytes))
        .map_err(|e| format!("cannot read the file: {e}"))?;
    if bytes.len() as u64 > MAX_FILE_BYTES {
        // It grew while being read.
        return Err(format!(
            "the file is larger than {} MiB, the most an input file may be",
            MAX_FILE_BYTES >> 20
        ));
    }
    String::from_utf8(bytes)
        .map_err(|e| format!("cannot read the file: it is not UTF-8 text ({e})"))
}

#[cfg(test)]
mod read_tests {
    use super::*;

    /// Devices, FIFOs and folders are refused at once, before any read.
    #[test]
    fn only_regular_files_are_read() {
        let e = read_text(Path::new("/dev/zero")).unwrap_err().to_string();
        assert!(e.contains("/dev/zero"), "{e}");
        assert!(e.contains("not a regular file"), "{e}");
        let dir = std::env::temp_dir().join(format!("blox-core-read-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        assert!(
            read_text(&dir)
                .unwrap_err()
                .to_string()
                .contains("a folder")
        );
        let fifo = dir.join("fifo");
        let _ = std::fs::remove_file(&fifo);
        let made = std::process::Command::new("mkfifo").arg(&fifo).status();
        if made.is_ok_and(|s| s.success()) {
            // Opening a FIFO with no writer would block: it must not be opened.
            let e = read_text(&fifo).unwrap_err().to_string();
            assert!(e.contains("not a regular file"), "{e}");
        }
        let file = dir.join("ok.json");
        std::fs::write(&file, "[]").unwrap();
        assert_eq!(read_text(&file).unwrap(), "[]");
        std::fs::write(&file, [0xff, 0xfe]).unwrap();
        assert!(
            read_text(&file)
                .unwrap_err()
                .to_string()
                .contains("not UTF-8")
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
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
