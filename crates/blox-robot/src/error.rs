//! Errors of the URScript check and of a bracket step that cannot be made.
//!
//! Script errors name the line (from 1) and what is wrong there; bracket errors
//! name the face or axis and the limit it misses.

use blox_core::Axis;

/// Why a URScript program is refused; `line` counts from 1.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ScriptError {
    #[error("line {line}: {text:?} after the program's final `end`")]
    AfterEnd { line: usize, text: String },
    #[error("line {line}: unterminated string")]
    UnterminatedString { line: usize },
    #[error("line {line}: a closing bracket without an opening one")]
    StrayClosingBracket { line: usize },
    #[error("line {line}: unbalanced brackets")]
    UnbalancedBrackets { line: usize },
    /// The first line of code is not the program's `def`.
    #[error("line {line}: expected `def name():` to start the program, got {text:?}")]
    NoProgramStart { line: usize, text: String },
    /// A `def`, `while`, `if`, `for`, `thread`, `elif` or `else` without its colon.
    #[error("line {line}: `{word}` must end with a colon")]
    NoColon { line: usize, word: String },
    /// A `def` or `thread` without a name and parentheses.
    #[error("line {line}: malformed {word}")]
    Malformed { line: usize, word: String },
    /// An `elif` or `else` that follows no `if`.
    #[error("line {line}: `{word}` outside an `if`")]
    OutsideIf { line: usize, word: String },
    #[error("line {line}: `end` must stand alone")]
    EndNotAlone { line: usize },
    /// A block opened on `line` by `word` that no `end` closes.
    #[error("the `{word}` of line {line} is never closed with `end`")]
    NeverClosed { line: usize, word: String },
    #[error("the script has no program")]
    NoProgram,
    /// A call of a function neither built in nor defined in the script.
    #[error("line {line}: unknown function {name:?}")]
    UnknownFunction { line: usize, name: String },
}

/// Why one turn in the re-orientation bracket cannot be made with a block.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum BracketError {
    #[error("a cylinder cannot turn about its own axis in the bracket")]
    CylinderAboutAxis,
    /// The face with this normal is narrower than the suction cup needs.
    #[error("its {}-face is too small for the cup", .0.as_str())]
    FaceTooSmall(Axis),
    /// The block is too long along `axis` for its centre to rest over a bracket face.
    #[error("it is {length_mm:.0} mm long along {}, too long for the {face_mm:.0} mm bracket faces", .axis.as_str())]
    TooLong {
        length_mm: f64,
        axis: Axis,
        face_mm: f64,
    },
}
