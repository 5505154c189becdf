//! A structural check of URScript text: one `def name():` program whose blocks
//! (`def`, `if`, `while`, `for`, `thread`) are closed by `end`, balanced brackets
//! and quotes on every line, and only calls to known URScript functions or to
//! functions the script defines. The loopback controller runs it on everything it
//! receives, as a real controller would refuse a malformed program.

use crate::error::ScriptError;
use std::collections::BTreeMap;

/// The URScript built-ins a bloxnet program may call.
pub const KNOWN_FUNCTIONS: &[&str] = &[
    "movej",
    "movel",
    "movep",
    "movec",
    "speedl",
    "speedj",
    "stopl",
    "stopj",
    "servoj",
    "set_tcp",
    "set_payload",
    "set_standard_digital_out",
    "set_tool_digital_out",
    "get_standard_digital_in",
    "get_standard_digital_out",
    "textmsg",
    "popup",
    "sleep",
    "sync",
    "force",
    "get_tcp_force",
    "zero_ftsensor",
    "get_actual_tcp_pose",
    "get_actual_joint_positions",
    "get_target_tcp_pose",
    "point_dist",
    "pose_dist",
    "pose_trans",
    "pose_inv",
    "pose_add",
    "write_output_integer_register",
    "read_input_integer_register",
    "write_output_float_register",
    "read_input_float_register",
    "norm",
    "str_cat",
    "to_str",
    "get_inverse_kin",
    "is_within_safety_limits",
    "sqrt",
    "sin",
    "cos",
    "acos",
    "atan2",
    "floor",
];

const KEYWORDS: &[&str] = &[
    "if", "elif", "while", "for", "not", "and", "or", "return", "def", "thread", "p",
];

/// What a well-formed script contains.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct ScriptSummary {
    pub program: String,
    pub lines: usize,
    /// Calls by function name.
    pub calls: BTreeMap<String, usize>,
    pub defined: Vec<String>,
}

impl ScriptSummary {
    pub fn count(&self, f: &str) -> usize {
        self.calls.get(f).copied().unwrap_or(0)
    }
}

/// A line without its comment (a `#` outside a string).
pub fn strip_comment(line: &str) -> &str {
    let mut in_str = false;
    for (i, c) in line.char_indices() {
        match c {
            '"' => in_str = !in_str,
            '#' if !in_str => return &line[..i],
            _ => {}
        }
    }
    line
}

/// Checks `text`; the error names the line.
pub fn validate_script(text: &str) -> Result<ScriptSummary, ScriptError> {
    let mut sum = ScriptSummary::default();
    let mut stack: Vec<(String, usize)> = Vec::new();
    let mut closed = false;
    let mut calls: Vec<(String, usize)> = Vec::new();
    for (i, raw) in text.lines().enumerate() {
        let n = i + 1;
        let line = strip_comment(raw).trim();
        if line.is_empty() {
            continue;
        }
        sum.lines += 1;
        if closed {
            return Err(ScriptError::AfterEnd {
                line: n,
                text: line.to_owned(),
            });
        }
        if !line.matches('"').count().is_multiple_of(2) {
            return Err(ScriptError::UnterminatedString { line: n });
        }
        // Brackets, outside strings.
        let mut depth = [0i32; 2];
        let mut in_str = false;
        for c in line.chars() {
            match c {
                '"' => in_str = !in_str,
                '(' if !in_str => depth[0] += 1,
                ')' if !in_str => depth[0] -= 1,
                '[' if !in_str => depth[1] += 1,
                ']' if !in_str => depth[1] -= 1,
                _ => {}
            }
            if depth[0] < 0 || depth[1] < 0 {
                return Err(ScriptError::StrayClosingBracket { line: n });
            }
        }
        if depth != [0, 0] {
            return Err(ScriptError::UnbalancedBrackets { line: n });
        }
        let word = line
            .split(|c: char| !c.is_alphanumeric() && c != '_')
            .next()
            .unwrap_or("");
        if stack.is_empty() && word != "def" {
            return Err(ScriptError::NoProgramStart {
                line: n,
                text: line.to_owned(),
            });
        }
        match word {
            "def" | "while" | "if" | "for" | "thread" => {
                if !line.ends_with(':') {
                    return Err(ScriptError::NoColon {
                        line: n,
                        word: word.to_owned(),
                    });
                }
                if word == "def" || word == "thread" {
                    let name: String = line[word.len()..]
                        .trim_start()
                        .chars()
                        .take_while(|c| c.is_alphanumeric() || *c == '_')
                        .collect();
                    if name.is_empty() || !line.contains("():") && !line.contains('(') {
                        return Err(ScriptError::Malformed {
                            line: n,
                            word: word.to_owned(),
                        });
                    }
                    if stack.is_empty() {
                        sum.program = name.clone();
                    }
                    sum.defined.push(name);
                }
                stack.push((word.to_owned(), n));
            }
            "elif" | "else" => {
                if !line.ends_with(':') {
                    return Err(ScriptError::NoColon {
                        line: n,
                        word: word.to_owned(),
                    });
                }
                if stack.last().map(|s| s.0.as_str()) != Some("if") {
                    return Err(ScriptError::OutsideIf {
                        line: n,
                        word: word.to_owned(),
                    });
                }
            }
            "end" => {
                if line != "end" {
                    return Err(ScriptError::EndNotAlone { line: n });
                }
                stack.pop();
                if stack.is_empty() {
                    closed = true;
                }
            }
            _ => {}
        }
        // Calls: identifiers followed by `(`, outside strings; not the name a
        // `def` or `thread` line defines.
        let bytes: Vec<char> = line.chars().collect();
        let def_name_at = (word == "def" || word == "thread").then(|| {
            let rest = &bytes[word.len()..];
            word.len() + rest.iter().take_while(|c| c.is_whitespace()).count()
        });
        let mut in_str = false;
        let mut k = 0;
        while k < bytes.len() {
            let c = bytes[k];
            if c == '"' {
                in_str = !in_str;
                k += 1;
                continue;
            }
            if !in_str
                && (c.is_alphabetic() || c == '_')
                && (k == 0 || !(bytes[k - 1].is_alphanumeric() || bytes[k - 1] == '_'))
            {
                let start = k;
                while k < bytes.len() && (bytes[k].is_alphanumeric() || bytes[k] == '_') {
                    k += 1;
                }
                let ident: String = bytes[start..k].iter().collect();
                if k < bytes.len()
                    && bytes[k] == '('
                    && !KEYWORDS.contains(&ident.as_str())
                    && Some(start) != def_name_at
                {
                    calls.push((ident, n));
                }
                continue;
            }
            k += 1;
        }
    }
    if let Some((w, n)) = stack.last() {
        return Err(ScriptError::NeverClosed {
            line: *n,
            word: w.clone(),
        });
    }
    if !closed {
        return Err(ScriptError::NoProgram);
    }
    for (f, n) in calls {
        if !KNOWN_FUNCTIONS.contains(&f.as_str()) && !sum.defined.contains(&f) {
            return Err(ScriptError::UnknownFunction { line: n, name: f });
        }
        *sum.calls.entry(f).or_insert(0) += 1;
    }
    Ok(sum)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn accepts_a_small_program_and_counts_calls() {
        let s = "def prog():\n  # hi\n  def f(x):\n    return x\n  end\n  if f(1) > 0:\n    textmsg(\"a # b\")\n  elif True:\n    sleep(1)\n  else:\n    halt\n  end\n  movej([0, 0, 0, 0, 0, 0], a=1.0, v=1.0)\nend\n";
        let r = validate_script(s).unwrap();
        assert_eq!(r.program, "prog");
        assert_eq!(r.count("movej"), 1);
        assert_eq!(r.count("f"), 1);
        assert_eq!(r.count("textmsg"), 1);
    }

    #[test]
    fn names_what_is_wrong() {
        let e = validate_script("def p():\n  movej([0,0,0,0,0,0]\nend\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("line 2") && e.contains("brackets"), "{e}");
        let e = validate_script("def p():\n  while True:\n    sleep(1)\nend\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("never closed"), "{e}");
        let e = validate_script("def p():\n  explode(1)\nend\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("unknown function \"explode\""), "{e}");
        let e = validate_script("movej([0,0,0,0,0,0])\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("expected `def"), "{e}");
        let e = validate_script("def p():\n  sleep(1)\nend\nsleep(2)\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("after the program"), "{e}");
    }
}
