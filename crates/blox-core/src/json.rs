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
    let bytes = read_bytes(path)?;
    String::from_utf8(bytes).map_err(|e| {
        InputError::single(
            path.display().to_string(),
            Problem::new(format!("cannot read the file: it is not UTF-8 text ({e})")),
        )
    })
}

/// The bytes of a regular file of at most [`MAX_FILE_BYTES`] (pictures, models);
/// refused like [`read_text`], before anything is opened.
pub fn read_bytes(path: &Path) -> Result<Vec<u8>, InputError> {
    read_bytes_at_most(path, MAX_FILE_BYTES)
}

/// [`read_bytes`] with another bound, for the few inputs that are larger by nature
/// (a neural model's weights).
pub fn read_bytes_at_most(path: &Path, max_bytes: u64) -> Result<Vec<u8>, InputError> {
    read_bounded(path, max_bytes)
        .map_err(|m| InputError::single(path.display().to_string(), Problem::new(m)))
}

fn read_bounded(path: &Path, max_bytes: u64) -> Result<Vec<u8>, String> {
    use std::io::Read;
    let meta = std::fs::metadata(path).map_err(|e| format!("cannot read the file: {e}"))?;
    if !meta.is_file() {
        let what = if meta.is_dir() {
            "a folder"
        } else {
            "not a regular file (a device, a FIFO or a socket)"
        };
        return Err(format!("cannot read the file: it is {what}; give a file"));
    }
    if meta.len() > max_bytes {
        return Err(format!(
            "the file is {} MiB; input files may be at most {} MiB",
            meta.len() >> 20,
            max_bytes >> 20
        ));
    }
    let mut bytes = Vec::new();
    std::fs::File::open(path)
        .and_then(|f| f.take(max_bytes + 1).read_to_end(&mut bytes))
        .map_err(|e| format!("cannot read the file: {e}"))?;
    if bytes.len() as u64 > max_bytes {
        // It grew while being read.
        return Err(format!(
            "the file is larger than {} MiB, the most an input file may be",
            max_bytes >> 20
        ));
    }
    Ok(bytes)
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
        self.context
            .clone()
            .field(format!("{}{}", self.prefix, key))
            .message(message)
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
                self.problem(key, format!("{} is out of range", show_number(x)))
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
        format!(
            "{open} {} up to {}{}",
            show_number(self.lo),
            show_number(self.hi),
            self.unit
        )
    }
}

/// A number for a message: at most 4 decimals, and large or tiny magnitudes in
/// scientific notation, so that 1e308 is not echoed as 309 digits.
pub fn show_number(x: f64) -> String {
    let a = x.abs();
    if !x.is_finite() {
        return format!("{x}");
    }
    if a != 0.0 && !(1e-4..1e7).contains(&a) {
        return format!("{x:.3e}");
    }
    let s = format!("{x:.4}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" {
        "0".to_owned()
    } else {
        s.to_owned()
    }
}

#[cfg(test)]
mod show_number_tests {
    use super::show_number;

    #[test]
    fn numbers_in_messages_are_short() {
        assert_eq!(show_number(1e308), "1.000e308");
        assert_eq!(show_number(-2.5e-9), "-2.500e-9");
        assert_eq!(show_number(1000.0), "1000");
        assert_eq!(show_number(-1000.0), "-1000");
        assert_eq!(show_number(12.345678), "12.3457");
        assert_eq!(show_number(0.0), "0");
        assert_eq!(show_number(-0.00001), "-1.000e-5");
        assert_eq!(show_number(1_000_000.0), "1000000");
    }
}
