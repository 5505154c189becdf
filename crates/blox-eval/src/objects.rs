//! The object list of a benchmark (`data/objects.json`: 200 objects with categories
//! and aliases), the folder name (slug) of each object, and `--shard K/N`.
//!
//! A list file is a JSON list of `{"name", "category"?, "aliases"?}` objects or of
//! plain names. Names must be unique after normalisation (case, punctuation, a
//! leading article), and so must their slugs, because both identify an object: the
//! judge's answers are matched by normalised name, the run folders by slug.

use crate::{EvalError, ObjectListError};
use blox_core::objects::{OBJECTS_JSON, normalise, parse_colors};
use serde::{Deserialize, Serialize};
use serde_json::Value;
use std::collections::HashMap;
use std::path::Path;

/// One object of the list: the same type the offline designer looks up, so both
/// read names, aliases and folder names the same way.
pub use blox_core::objects::{Object, folder_slug as slug};

/// The benchmark: objects in list order (the order of every table and of `--shard`).
#[derive(Clone, Debug, PartialEq)]
pub struct ObjectList {
    objects: Vec<Object>,
    slugs: HashMap<String, usize>,
}

/// Longest object name (characters): a name becomes a folder and goes into prompts.
const MAX_NAME_CHARS: usize = 100;

fn check_name_length(entry: usize, name: &str) -> Result<(), String> {
    let n = name.chars().count();
    if n > MAX_NAME_CHARS {
        return Err(format!(
            "entry {entry}: the name has {n} characters; names may have at most {MAX_NAME_CHARS}"
        ));
    }
    Ok(())
}

impl ObjectList {
    /// The shipped 200-object list (`data/objects.json`).
    pub fn builtin() -> ObjectList {
        ObjectList::parse(OBJECTS_JSON, "built-in data/objects.json")
            .expect("the shipped object list is valid")
    }

    pub fn from_file(path: &Path) -> Result<ObjectList, EvalError> {
        let text = blox_core::json::read_text(path)?;
        ObjectList::parse(&text, &path.display().to_string())
    }

    /// Reads a list; every problem names the entry.
    pub fn parse(text: &str, source: &str) -> Result<ObjectList, EvalError> {
        let bad = |m: String| EvalError::Input(format!("{source}: {m}"));
        let v: Value = serde_json::from_str(text).map_err(|e| EvalError::ListNotJson {
            list: source.to_owned(),
            source: e,
        })?;
        let items = v
            .as_array()
            .ok_or_else(|| bad("expected a JSON list of objects or names".into()))?;
        let mut objects = Vec::with_capacity(items.len());
        for (i, item) in items.iter().enumerate() {
            let o = match item {
                Value::String(s) => Object {
                    name: s.trim().to_owned(),
                    category: "other".into(),
                    aliases: Vec::new(),
                    colors: Vec::new(),
                },
                Value::Object(_) => {
                    let name = item["name"]
                        .as_str()
                        .ok_or_else(|| bad(format!("entry {i} has no \"name\" string")))?;
                    check_name_length(i, name).map_err(bad)?;
                    let aliases = match &item["aliases"] {
                        Value::Null => Vec::new(),
                        Value::Array(a) => a
                            .iter()
                            .map(|x| {
                                x.as_str().map(|s| s.trim().to_owned()).ok_or_else(|| {
                                    bad(format!("entry {i} ({name:?}): aliases must be strings"))
                                })
                            })
                            .collect::<Result<_, _>>()?,
                        _ => {
                            return Err(bad(format!(
                                "entry {i} ({name:?}): \"aliases\" must be a list of strings"
                            )));
                        }
                    };
                    Object {
                        name: name.trim().to_owned(),
                        category: item["category"].as_str().unwrap_or("other").to_owned(),
                        aliases,
                        colors: parse_colors(&item["colors"]).map_err(|e| {
                            EvalError::ObjectColors {
                                list: source.to_owned(),
                                entry: i,
                                name: name.to_owned(),
                                source: e,
                            }
                        })?,
                    }
                }
                _ => return Err(bad(format!("entry {i} is neither an object nor a name"))),
            };
            check_name_length(i, &o.name).map_err(bad)?;
            if o.name.is_empty() || slug(&o.name).is_empty() {
                return Err(bad(format!(
                    "entry {i} has an empty name (or one without letters or digits)"
                )));
            }
            objects.push(o);
        }
        ObjectList::new(objects).map_err(|e| EvalError::ObjectList {
            list: source.to_owned(),
            source: e,
        })
    }

    /// A list from objects; names and slugs must be unique.
    pub fn new(objects: Vec<Object>) -> Result<ObjectList, ObjectListError> {
        if objects.is_empty() {
            return Err(ObjectListError::Empty);
        }
        let mut names: HashMap<String, usize> = HashMap::new();
        let mut slugs = HashMap::new();
        for (i, o) in objects.iter().enumerate() {
            if let Some(j) = names.insert(normalise(&o.name), i) {
                return Err(ObjectListError::SameName {
                    first: j,
                    second: i,
                    first_name: objects[j].name.clone(),
                    second_name: o.name.clone(),
                });
            }
            if let Some(j) = slugs.insert(o.slug(), i) {
                return Err(ObjectListError::SameFolder {
                    first: j,
                    second: i,
                    first_name: objects[j].name.clone(),
                    second_name: o.name.clone(),
                    folder: o.slug(),
                });
            }
        }
        // An alias that is another object's name would make the judge's answers
        // and the distractors ambiguous.
        for (i, o) in objects.iter().enumerate() {
            for a in &o.aliases {
                if let Some(&j) = names.get(&normalise(a))
                    && j != i
                {
                    return Err(ObjectListError::AliasIsName {
                        entry: i,
                        name: o.name.clone(),
                        alias: a.clone(),
                        other: j,
                    });
                }
            }
        }
        Ok(ObjectList { objects, slugs })
    }

    pub fn objects(&self) -> &[Object] {
        &self.objects
    }
    pub fn len(&self) -> usize {
        self.objects.len()
    }
    pub fn is_empty(&self) -> bool {
        self.objects.is_empty()
    }
    /// Index of the object with this slug.
    pub fn index_of_slug(&self, slug: &str) -> Option<usize> {
        self.slugs.get(slug).copied()
    }
    /// Index of the object a user means: its slug, name or an alias.
    pub fn find(&self, key: &str) -> Option<usize> {
        self.index_of_slug(key)
            .or_else(|| self.index_of_slug(&slug(key)))
            .or_else(|| self.objects.iter().position(|o| o.is_named(key)))
    }
    /// The canonical JSON form (what a batch folder keeps as `objects.json`).
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(&self.objects).expect("objects serialise")
    }
    /// Categories in order of first appearance, with their counts.
    pub fn categories(&self) -> Vec<(String, usize)> {
        let mut out: Vec<(String, usize)> = Vec::new();
        for o in &self.objects {
            match out.iter_mut().find(|(c, _)| *c == o.category) {
                Some((_, n)) => *n += 1,
                None => out.push((o.category.clone(), 1)),
            }
        }
        out
    }
}

/// `--shard K/N`: object `i` (0-based, list order) belongs to shard `i mod N`.
///
/// Strided rather than contiguous because the list is grouped by category: every
/// shard then gets a mix (letters are cheap, architecture is not), so array jobs
/// take about the same time, and any prefix of shards is a fair sample.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// 0-based, below `count` (Kubernetes' JOB_COMPLETION_INDEX; Slurm arrays `--array=0-(N-1)`).
    pub index: usize,
    pub count: usize,
}

impl Shard {
    /// Parses `K/N` with `0 <= K < N`.
    pub fn parse(s: &str) -> Result<Shard, EvalError> {
        let err = || EvalError::BadShard(s.to_owned());
        let (k, n) = s.trim().split_once('/').ok_or_else(err)?;
        let index: usize = k.trim().parse().map_err(|_| err())?;
        let count: usize = n.trim().parse().map_err(|_| err())?;
        if count == 0 || index >= count {
            return Err(err());
        }
        Ok(Shard { index, count })
    }
    pub fn contains(&self, i: usize) -> bool {
        i % self.count == self.index
    }
    /// `batch-shard-K-of-N.json`, so concurrent shards never share a summary file.
    pub fn summary_name(shard: Option<Shard>) -> String {
        match shard {
            None => "batch.json".into(),
            Some(s) => format!("batch-shard-{}-of-{}.json", s.index, s.count),
        }
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shipped_list_is_the_benchmark() {
        let l = ObjectList::builtin();
        assert_eq!(l.len(), 200);
        let cats: Vec<String> = l.categories().into_iter().map(|(c, _)| c).collect();
        for c in [
            "furniture",
            "letters",
            "architecture",
            "animals",
            "vehicles",
            "household",
        ] {
            assert!(cats.iter().any(|x| x == c), "{c} in {cats:?}");
        }
        assert_eq!(
            l.categories()
                .iter()
                .find(|(c, _)| c == "letters")
                .unwrap()
                .1,
            26
        );
        assert_eq!(slug("Leaning Tower of Pisa"), "leaning-tower-of-pisa");
        assert_eq!(slug("letter A"), "letter-a");
        assert_eq!(l.find("Couch"), l.find("sofa"));
        assert_eq!(l.find("big-ben"), l.find("Big Ben"));
    }

    #[test]
    fn lists_are_checked() {
        assert!(ObjectList::parse(r#"["cat", "dog"]"#, "t").is_ok());
        let e = ObjectList::parse(r#"["cat", "Cat"]"#, "t").unwrap_err();
        assert!(e.to_string().contains("same object"), "{e}");
        let e = ObjectList::parse(r#"["a b", "a-b"]"#, "t").unwrap_err();
        assert!(e.to_string().contains("same object") || e.to_string().contains("folder"));
        assert!(ObjectList::parse("[]", "t").is_err());
        assert!(ObjectList::parse(r#"[{"category": "x"}]"#, "t").is_err());
        assert!(ObjectList::parse(r#"[{"name": "x", "aliases": "y"}]"#, "t").is_err());
        assert!(ObjectList::parse(r#"["!!!"]"#, "t").is_err());
    }

    #[test]
    fn shards_split_by_stride() {
        let s = Shard::parse("1/3").unwrap();
        let mine: Vec<usize> = (0..10).filter(|&i| s.contains(i)).collect();
        assert_eq!(mine, vec![1, 4, 7]);
        for bad in ["3/3", "1", "a/2", "0/0", "-1/2"] {
            assert!(Shard::parse(bad).is_err(), "{bad}");
        }
        // Every object in exactly one shard.
        for i in 0..50 {
            assert_eq!(
                (0..4)
                    .filter(|&k| Shard { index: k, count: 4 }.contains(i))
                    .count(),
                1
            );
        }
    }
}
