//! Fuzzing every file reader and the VLM answer parsers (issue 19): valid files are
//! mutated at random (truncation, byte flips, stray JSON fragments, values swapped for
//! other types, huge and negative numbers, duplicated keys, deep nesting) and read.
//! A reader must never panic; a file it refuses gets a message that names the file;
//! a file it accepts holds only numbers the rest of the program can use.
//!
//! `FUZZ_CASES` sets the cases per reader (default 800: 14 readers, about 11k cases
//! and well under a minute on CI's 2 cores); `FUZZ_SEED` replays another seed (the
//! seed in use is printed). The readers are called through their `from_file`, so the
//! bounded reader (size, file kind, UTF-8) is fuzzed with them.

use blox_core::{BlockSet, Design};
use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestCaseError, TestRng, TestRunner};
use serde_json::{Value, json};
use std::path::{Path, PathBuf};

fn fixture(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../fixtures")
        .join(rel)
}

fn read(path: PathBuf) -> String {
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn cases() -> u32 {
    std::env::var("FUZZ_CASES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(800)
}

fn seed() -> u64 {
    std::env::var("FUZZ_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(19)
}

/// A value put where another was: other types, numbers no reader should take, and
/// shapes that stress a parser (deep nesting, long strings).
#[derive(Clone, Debug)]
enum Odd {
    Number(f64),
    Integer(i64),
    Text(String),
    Bool,
    Null,
    EmptyList,
    EmptyObject,
    Deep(usize),
    LongText(usize),
    LongList(usize),
}

impl Odd {
    fn value(&self) -> Value {
        match self {
            Odd::Number(x) => serde_json::Number::from_f64(*x).map_or(Value::Null, Value::Number),
            Odd::Integer(i) => json!(i),
            Odd::Text(s) => json!(s),
            Odd::Bool => json!(true),
            Odd::Null => Value::Null,
            Odd::EmptyList => json!([]),
            Odd::EmptyObject => json!({}),
            Odd::Deep(n) => (0..*n).fold(json!(1), |v, _| json!([v])),
            Odd::LongText(n) => json!("é".repeat(*n)),
            Odd::LongList(n) => json!(vec![1.5; *n]),
        }
    }
}

fn odd() -> impl Strategy<Value = Odd> {
    prop_oneof![
        prop_oneof![
            Just(1e308),
            Just(-1e308),
            Just(1e300),
            Just(-1.0),
            Just(0.0),
            Just(-0.0),
            Just(1e-300),
            Just(2.5e9),
            any::<f64>().prop_filter("finite", |x| x.is_finite()),
        ]
        .prop_map(Odd::Number),
        prop_oneof![Just(i64::MAX), Just(i64::MIN), Just(-1i64), any::<i64>()]
            .prop_map(Odd::Integer),
        prop_oneof![
            Just(String::new()),
            Just("12".to_owned()),
            Just("cuboid".to_owned()),
            Just("\u{0}".to_owned()),
            "[a-z0-9 ]{0,8}",
        ]
        .prop_map(Odd::Text),
        Just(Odd::Bool),
        Just(Odd::Null),
        Just(Odd::EmptyList),
        Just(Odd::EmptyObject),
        (1usize..200).prop_map(Odd::Deep),
        (1000usize..20_000).prop_map(Odd::LongText),
        (100usize..5_000).prop_map(Odd::LongList),
    ]
}

/// One change to a valid file: on its JSON tree first, then on its bytes.
#[derive(Clone, Debug)]
enum Edit {
    /// The value at the k-th node (depth first) becomes another.
    Replace(usize, Odd),
    /// The k-th object gets a second copy of one of its keys, with another value.
    DuplicateKey(usize, usize, Odd),
    /// The k-th node is removed from its object or list.
    Remove(usize),
    /// The text ends early.
    Truncate(usize),
    /// One byte is replaced (the file may stop being UTF-8).
    Flip(usize, u8),
    /// A fragment of JSON syntax is inserted.
    Insert(usize, &'static str),
}

fn edit() -> impl Strategy<Value = Edit> {
    prop_oneof![
        3 => (any::<usize>(), odd()).prop_map(|(i, o)| Edit::Replace(i, o)),
        1 => (any::<usize>(), any::<usize>(), odd()).prop_map(|(i, k, o)| Edit::DuplicateKey(i, k, o)),
        1 => any::<usize>().prop_map(Edit::Remove),
        1 => any::<usize>().prop_map(Edit::Truncate),
        1 => (any::<usize>(), any::<u8>()).prop_map(|(i, b)| Edit::Flip(i, b)),
        1 => (any::<usize>(), prop::sample::select(vec![
            "{", "}", "[", "]", ",", ":", "\"", "\\", "-", "1e999", "NaN", "null", "\\u0000", "\u{1F600}", "//", "\n",
        ])).prop_map(|(i, s)| Edit::Insert(i, s)),
    ]
}

/// The `i`-th of `len` things (`len` > 0), from any random number.
fn pick(i: usize, len: usize) -> usize {
    i % len
}

/// Paths to every node below the root (object keys and list indices).
#[derive(Clone, Debug)]
enum Step {
    Key(String),
    At(usize),
}

fn nodes(v: &Value, here: &mut Vec<Step>, out: &mut Vec<Vec<Step>>) {
    match v {
        Value::Object(m) => {
            for (k, x) in m {
                here.push(Step::Key(k.clone()));
                out.push(here.clone());
                nodes(x, here, out);
                here.pop();
            }
        }
        Value::Array(a) => {
            for (i, x) in a.iter().enumerate() {
                here.push(Step::At(i));
                out.push(here.clone());
                nodes(x, here, out);
                here.pop();
            }
        }
        _ => {}
    }
}

fn at<'a>(v: &'a Value, path: &[Step]) -> Option<&'a Value> {
    path.iter().try_fold(v, |v, s| match s {
        Step::Key(k) => v.get(k),
        Step::At(i) => v.get(*i),
    })
}

fn at_mut<'a>(v: &'a mut Value, path: &[Step]) -> Option<&'a mut Value> {
    path.iter().try_fold(v, |v, s| match s {
        Step::Key(k) => v.get_mut(k),
        Step::At(i) => v.get_mut(*i),
    })
}

/// Marks a duplicated key inside a map (serde_json keeps one value per key); the
/// marker is turned back into the key in the text.
const DUP: &str = "__fuzz_duplicate__";

/// Applies the edits: tree edits on the parsed file, then byte edits on its text
/// (only those for a file that is not JSON, such as a model's prose).
fn mutate(valid: &str, edits: &[Edit], pretty: bool) -> Vec<u8> {
    let Ok(mut v) = serde_json::from_str::<Value>(valid) else {
        return edit_bytes(valid.as_bytes().to_vec(), edits);
    };
    for e in edits {
        let mut all = Vec::new();
        nodes(&v, &mut Vec::new(), &mut all);
        match e {
            Edit::Replace(i, o) if !all.is_empty() => {
                if let Some(x) = at_mut(&mut v, &all[pick(*i, all.len())]) {
                    *x = o.value();
                }
            }
            Edit::DuplicateKey(i, k, o) => {
                let root = Vec::new();
                let objects: Vec<&Vec<Step>> = std::iter::once(&root)
                    .chain(&all)
                    .filter(|p| {
                        at(&v, p).is_some_and(|x| x.as_object().is_some_and(|m| !m.is_empty()))
                    })
                    .collect();
                if objects.is_empty() {
                    continue;
                }
                let path = objects[pick(*i, objects.len())].clone();
                if let Some(Value::Object(m)) = at_mut(&mut v, &path) {
                    let keys: Vec<String> = m.keys().cloned().collect();
                    let key = &keys[pick(*k, keys.len())];
                    m.insert(format!("{DUP}{key}"), o.value());
                }
            }
            Edit::Remove(i) if !all.is_empty() => {
                let path = &all[pick(*i, all.len())];
                let (last, parent) = path.split_last().unwrap();
                match (at_mut(&mut v, parent), last) {
                    (Some(Value::Object(m)), Step::Key(k)) => {
                        m.shift_remove(k);
                    }
                    (Some(Value::Array(a)), Step::At(n)) if *n < a.len() => {
                        a.remove(*n);
                    }
                    _ => {}
                }
            }
            _ => {}
        }
    }
    let text = if pretty {
        serde_json::to_string_pretty(&v).unwrap()
    } else {
        serde_json::to_string(&v).unwrap()
    };
    edit_bytes(text.replace(&format!("\"{DUP}"), "\"").into_bytes(), edits)
}

fn edit_bytes(mut bytes: Vec<u8>, edits: &[Edit]) -> Vec<u8> {
    for e in edits {
        match e {
            Edit::Truncate(i) if !bytes.is_empty() => bytes.truncate(pick(*i, bytes.len())),
            Edit::Flip(i, b) if !bytes.is_empty() => {
                let n = pick(*i, bytes.len());
                bytes[n] = *b;
            }
            Edit::Insert(i, s) => {
                let n = pick(*i, bytes.len() + 1);
                bytes.splice(n..n, s.bytes());
            }
            _ => {}
        }
    }
    bytes
}

/// What a reader made of a file: accepted (with a check of what it holds) or
/// refused with a message.
type Outcome = Result<Result<(), String>, String>;

/// One reader: valid files to start from and how it reads a path.
struct Reader {
    name: &'static str,
    corpus: Vec<String>,
    read: Box<dyn Fn(&Path) -> Outcome>,
    /// Whether refusals must name the file (parsers of model answers have none).
    names_the_file: bool,
}

/// A reader whose accepted value needs no further check.
fn read_only<T, E: std::fmt::Display>(r: Result<T, E>) -> Outcome {
    r.map(|_| Ok(())).map_err(|e| e.to_string())
}

fn accepted(problems: Vec<String>) -> Outcome {
    Ok(if problems.is_empty() {
        Ok(())
    } else {
        Err(problems.join("; "))
    })
}

/// A design that was accepted: its numbers are usable and it reads back the same.
fn check_design(d: &Design) -> Outcome {
    let mut p = blox_core::design::number_problems(&d.blocks);
    for b in &d.blocks {
        if b.position.x.abs() > blox_core::design::MAX_POSITION_MM
            || b.position.y.abs() > blox_core::design::MAX_POSITION_MM
            || b.yaw.abs() > blox_core::design::MAX_YAW_DEG
        {
            p.push(format!(
                "block {:?} is out of range but was accepted",
                b.name
            ));
        }
    }
    match Design::from_value(&d.to_value()) {
        Ok(again) if again == *d => {}
        Ok(_) => p.push("the design does not read back the same".into()),
        Err(e) => p.push(format!("the design's own JSON is refused: {e:?}")),
    }
    accepted(p)
}

fn readers() -> Vec<Reader> {
    let set = BlockSet::printed();
    let designs: Vec<String> = [
        "handmade/giraffe.json",
        "handmade/bridge.json",
        "handmade/yawed_stack.json",
        "vlm/giraffe.json",
        "redesign/tight_table.json",
        "designs/shelf_10.json",
    ]
    .iter()
    .map(|f| read(fixture(f)))
    .collect();
    let set_for_scene = set.clone();
    let set_for_answers = set.clone();
    vec![
        Reader {
            name: "block set",
            corpus: vec![serde_json::to_string_pretty(&set.to_value()).unwrap()],
            read: Box::new(|p| {
                BlockSet::from_file(p)
                    .map(|s| match BlockSet::from_value(&s.to_value()) {
                        Ok(again) if again == s => Ok(()),
                        _ => Err("the block set does not read back the same".into()),
                    })
                    .map_err(|e| e.to_string())
            }),
            names_the_file: true,
        },
        Reader {
            name: "design",
            corpus: designs.clone(),
            read: Box::new(|p| match Design::from_file(p) {
                Ok(d) => check_design(&d),
                Err(e) => Err(e.to_string()),
            }),
            names_the_file: true,
        },
        Reader {
            name: "camera",
            corpus: vec![read(fixture("fuzz/camera.json"))],
            read: Box::new(|p| {
                blox_perception::CameraModel::from_file(p)
                    .map(|(c, _)| {
                        let finite = c.fx.is_finite() && c.fy.is_finite() && c.position_mm.is_finite();
                        if finite { Ok(()) } else { Err("a non-finite camera was accepted".into()) }
                    })
                    .map_err(|e| e.to_string())
            }),
            names_the_file: true,
        },
        Reader {
            name: "tray",
            corpus: vec![read(fixture("fuzz/tray.json"))],
            read: Box::new(|p| {
                let t = blox_perception::Tray::from_file(p).map_err(|e| e.to_string())?;
                let problems = t.validate().err().unwrap_or_default();
                accepted(problems.iter().map(|p| p.to_string()).collect())
            }),
            names_the_file: true,
        },
        Reader {
            name: "workcell",
            corpus: vec![read(fixture("workcell/default.json"))],
            read: Box::new(|p| {
                let w = blox_robot::Workcell::from_file(p).map_err(|e| e.to_string())?;
                accepted(w.validate().iter().map(|p| p.to_string()).collect())
            }),
            names_the_file: true,
        },
        Reader {
            name: "scene",
            corpus: vec![read(fixture("workcell/scene_example.json"))],
            read: Box::new(move |p| {
                read_only(blox_robot::Scene::from_file(p, &set_for_scene))
            }),
            names_the_file: true,
        },
        Reader {
            name: "plan",
            corpus: vec![read(fixture("fuzz/plan.json"))],
            read: Box::new(|p| {
                read_only(blox_robot::Plan::from_file(p))
            }),
            names_the_file: true,
        },
        Reader {
            name: "object list",
            corpus: vec![read(fixture("../data/objects.json"))],
            read: Box::new(|p| {
                read_only(blox_eval::ObjectList::from_file(p))
            }),
            names_the_file: true,
        },
        Reader {
            name: "silhouette set",
            corpus: vec![
                read(fixture("../data/silhouettes/sets/maki.json")),
                read(fixture("../data/silhouettes/sets/icon-park-solid.json")),
            ],
            // As `bloxnet silhouettes import` reads one: the set, then one drawing.
            read: Box::new(|p| {
                let text = blox_core::json::read_text(p).map_err(|e| e.to_string())?;
                let set = blox_offline::IconSet::from_json_str(&text, &p.display().to_string())
                    .map_err(|e| e.to_string())?;
                if let Some(first) = set.icons.keys().next().cloned()
                    && let Some(icon) = set.get(&first)
                {
                    let _ = blox_offline::silhouette_of(&icon, &first, 32);
                }
                Ok(Ok(()))
            }),
            names_the_file: true,
        },
        Reader {
            name: "model answer: design",
            // The design is mutated as JSON, then put in a model's answer.
            corpus: designs.clone(),
            read: Box::new(move |p| {
                let json = String::from_utf8_lossy(&std::fs::read(p).unwrap()).into_owned();
                let text = format!("Here is the design, bottom first:\n```json\n{json}\n```\nIt stands.");
                match blox_design::parse::parse_design(&text, &set_for_answers) {
                    Ok((d, a)) if a.len() == d.blocks.len() => check_design(&d),
                    Ok(_) => Ok(Err("types were not given to every block".into())),
                    Err(p) if p.is_empty() => Ok(Err("refused with no problem".into())),
                    Err(p) => Err(p.iter().map(|p| p.to_string()).collect::<Vec<_>>().join("; ")),
                }
            }),
            names_the_file: false,
        },
        Reader {
            name: "model answer: rating",
            corpus: vec![
                r#"The blocks read as a giraffe. {"rating": 4, "reason": "long neck"}"#.into(),
                "Rating: 3 (the neck is short)".into(),
            ],
            read: Box::new(|p| {
                let text = String::from_utf8_lossy(&std::fs::read(p).unwrap()).into_owned();
                Ok(match blox_design::parse::parse_rating(&text) {
                    Some(r) if !(1..=5).contains(&r) => Err(format!("rating {r} was accepted")),
                    _ => Ok(()),
                })
            }),
            names_the_file: false,
        },
        Reader {
            name: "model answer: guesses",
            corpus: vec![
                r#"{"description": "a tall animal", "guesses": ["giraffe", "llama", "tower"]}"#.into(),
            ],
            read: Box::new(|p| {
                let text = String::from_utf8_lossy(&std::fs::read(p).unwrap()).into_owned();
                let (_, g) = blox_design::parse::parse_guesses(&text);
                Ok(if g.len() > 100_000 { Err("absurd guesses".into()) } else { Ok(()) })
            }),
            names_the_file: false,
        },
        Reader {
            name: "model answer: choice",
            corpus: vec![
                r#"Both stand; the first has a neck. {"better": "A", "reason": "neck"}"#.into(),
                r#"{"choice": "image 2"}"#.into(),
            ],
            read: Box::new(|p| {
                let text = String::from_utf8_lossy(&std::fs::read(p).unwrap()).into_owned();
                let _ = blox_design::parse::parse_choice(&text);
                Ok(Ok(()))
            }),
            names_the_file: false,
        },
        Reader {
            name: "chat completion body",
            corpus: vec![
                json!({"id": "c1", "model": "m", "choices": [{"index": 0, "message": {"role": "assistant", "content": "hello"}, "finish_reason": "stop"}], "usage": {"prompt_tokens": 10, "completion_tokens": 2}}).to_string(),
                json!({"choices": [{"message": {"content": [{"type": "text", "text": "a"}, {"type": "text", "text": "b"}]}}]}).to_string(),
            ],
            read: Box::new(|p| {
                let bytes = std::fs::read(p).unwrap();
                let Ok(body) = serde_json::from_slice::<Value>(&bytes) else {
                    return Err("not JSON".into());
                };
                read_only(blox_vlm::ChatResponse::from_wire(&body))
            }),
            names_the_file: false,
        },
    ]
}

/// Runs one reader over `cases()` mutated files; returns (cases, refused).
fn fuzz(reader: &Reader, dir: &Path, seed: u64) -> (u32, u32) {
    let config = Config {
        cases: cases(),
        failure_persistence: None,
        max_shrink_iters: 200,
        ..Config::default()
    };
    let mut key = [0u8; 32];
    key[..8].copy_from_slice(&seed.to_le_bytes());
    key[8..16].copy_from_slice(&(reader.name.len() as u64).to_le_bytes());
    for (i, b) in reader.name.bytes().enumerate() {
        key[16 + i % 16] ^= b;
    }
    let mut runner =
        TestRunner::new_with_rng(config, TestRng::from_seed(RngAlgorithm::ChaCha, &key));
    let path = dir.join(format!("{}.json", reader.name.replace([' ', ':'], "_")));
    let refused = std::cell::Cell::new(0u32);
    let total = std::cell::Cell::new(0u32);
    let strategy = (
        0..reader.corpus.len(),
        prop::collection::vec(edit(), 1..4),
        any::<bool>(),
    );
    let result = runner.run(&strategy, |(which, edits, pretty)| {
        let bytes = mutate(&reader.corpus[which], &edits, pretty);
        std::fs::write(&path, &bytes).unwrap();
        total.set(total.get() + 1);
        match (reader.read)(&path) {
            Ok(Ok(())) => Ok(()),
            Ok(Err(why)) => Err(TestCaseError::fail(format!("accepted but wrong: {why}"))),
            Err(message) => {
                refused.set(refused.get() + 1);
                if reader.names_the_file && !message.contains(&path.display().to_string()) {
                    return Err(TestCaseError::fail(format!(
                        "the message does not name the file: {message}"
                    )));
                }
                if message.trim().is_empty() {
                    return Err(TestCaseError::fail("an empty message"));
                }
                if message.len() > 20_000 {
                    return Err(TestCaseError::fail(format!(
                        "a message of {} bytes: {}...",
                        message.len(),
                        message.chars().take(300).collect::<String>()
                    )));
                }
                Ok(())
            }
        }
    });
    if let Err(e) = result {
        panic!("{} (seed {seed}): {e}", reader.name);
    }
    (total.get(), refused.get())
}

/// The valid files themselves are accepted (or the fuzzing would only test refusals).
#[test]
fn every_corpus_file_is_accepted() {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("fuzz-corpus");
    std::fs::create_dir_all(&dir).unwrap();
    for r in readers() {
        for (i, text) in r.corpus.iter().enumerate() {
            let p = dir.join(format!("{}-{i}.json", r.name.replace([' ', ':'], "_")));
            std::fs::write(&p, text).unwrap();
            assert_eq!((r.read)(&p), Ok(Ok(())), "{} corpus file {i}", r.name);
        }
    }
}

#[test]
fn mutated_files_never_panic_and_refusals_name_the_file() {
    let seed = seed();
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("fuzz-{seed}"));
    std::fs::create_dir_all(&dir).unwrap();
    // Panics are what is looked for: keep their messages in the failure, not on stderr.
    let hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(|_| {}));
    let mut all = 0;
    let mut lines = Vec::new();
    let mut failure = None;
    for r in readers() {
        match std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| fuzz(&r, &dir, seed))) {
            Ok((n, refused)) => {
                all += n;
                lines.push(format!("{:>24}: {n} cases, {refused} refused", r.name));
            }
            Err(e) => {
                let m = e
                    .downcast_ref::<String>()
                    .cloned()
                    .or_else(|| e.downcast_ref::<&str>().map(|s| s.to_string()))
                    .unwrap_or_default();
                failure = Some(m);
                break;
            }
        }
    }
    std::panic::set_hook(hook);
    if let Some(m) = failure {
        panic!("{m}");
    }
    println!("fuzz seed {seed}:\n{}", lines.join("\n"));
    assert!(all >= 14 * cases(), "{all} cases");
    if std::env::var("FUZZ_CASES").is_err() {
        // The README's figure.
        assert_eq!(all, 11_200, "README: \"11 200 mutated files\"");
    }
}

/// The mutator makes what it says: a duplicated key is in the text twice.
#[test]
fn the_mutator_duplicates_keys_and_keeps_valid_files_valid() {
    let text = r#"{"a": 1, "b": {"c": 2}}"#;
    let out = mutate(text, &[Edit::DuplicateKey(0, 0, Odd::Null)], false);
    let out = String::from_utf8(out).unwrap();
    assert_eq!(
        out.matches("\"a\"").count() + out.matches("\"c\"").count(),
        3,
        "{out}"
    );
    let same = mutate(text, &[], true);
    let v: Value = serde_json::from_slice(&same).unwrap();
    assert_eq!(v, serde_json::from_str::<Value>(text).unwrap());
}
