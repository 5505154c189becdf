//! Finding a silhouette for a word: the benchmark objects and their curated icons,
//! any imported Iconify sets, and the block font.
//!
//! Lookup order for a query (after normalisation: case, `-`/`_` as spaces, a leading
//! article, the plural of the last word):
//! 1. text forms: `letter U`, `digit 7`, `word HELLO`, one character -> block font;
//! 2. `set:icon` -> that icon;
//! 3. a benchmark object of `data/objects.json` by name or alias -> its picks in
//!    `data/silhouettes/picks.json` (an object without a pick falls through);
//! 4. an icon name in the curated sets, then in imported sets;
//! 5. an all-capitals or all-digit query (`UCB`, `42`) -> block font;
//! 6. otherwise an error listing the closest names.

use crate::OfflineError;
use crate::icon::{Icon, IconSet};
/// The benchmark's objects and names are plain data in `blox-core`; re-exported
/// under the names this crate has always used.
pub use blox_core::objects::{
    OBJECTS_JSON, Object as ObjectEntry, folder_slug, normalise, parse_colors, parse_objects,
};
use std::collections::HashMap;
use std::path::Path;

/// Which curated icons show which object, best first.
pub const PICKS_JSON: &str = include_str!("../../../data/silhouettes/picks.json");

/// The curated subsets shipped with bloxnet, in the order icon names are searched.
pub const CURATED_SETS: &[(&str, &str)] = &[
    (
        "mdi",
        include_str!("../../../data/silhouettes/sets/mdi.json"),
    ),
    (
        "fa6-solid",
        include_str!("../../../data/silhouettes/sets/fa6-solid.json"),
    ),
    (
        "game-icons",
        include_str!("../../../data/silhouettes/sets/game-icons.json"),
    ),
    (
        "material-symbols",
        include_str!("../../../data/silhouettes/sets/material-symbols.json"),
    ),
    (
        "maki",
        include_str!("../../../data/silhouettes/sets/maki.json"),
    ),
    (
        "fluent-emoji-flat",
        include_str!("../../../data/silhouettes/sets/fluent-emoji-flat.json"),
    ),
    (
        "mingcute",
        include_str!("../../../data/silhouettes/sets/mingcute.json"),
    ),
    (
        "icon-park-solid",
        include_str!("../../../data/silhouettes/sets/icon-park-solid.json"),
    ),
    (
        "twemoji",
        include_str!("../../../data/silhouettes/sets/twemoji.json"),
    ),
    (
        "noto",
        include_str!("../../../data/silhouettes/sets/noto.json"),
    ),
];

/// What a query resolved to.
#[derive(Clone, Debug)]
pub enum Target {
    /// Icons, best first (the others are alternatives for further candidates).
    Icons(Vec<Icon>),
    /// Text for the block font (upper case).
    Text(String),
    /// A picture's silhouette (`design --image`; see [`crate::picture`]).
    Picture(std::sync::Arc<crate::raster::Silhouette>),
}

/// A resolved query.
#[derive(Clone, Debug)]
pub struct Resolved {
    pub query: String,
    pub target: Target,
    /// The benchmark object, when the query names one.
    pub object: Option<ObjectEntry>,
    /// How it was found, for people ("benchmark object \"sofa\"", "block font").
    pub how: String,
}

impl Resolved {
    /// The benchmark category, or "letters" for text, else "other".
    pub fn category(&self) -> &str {
        match (&self.object, &self.target) {
            (Some(o), _) => &o.category,
            (None, Target::Text(_)) => "letters",
            _ => "other",
        }
    }
}

/// No silhouette for a query.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{message}")]
pub struct LookupError {
    pub query: String,
    pub suggestions: Vec<String>,
    pub message: String,
}

/// Every silhouette source bloxnet knows.
#[derive(Clone, Debug)]
pub struct Library {
    /// Curated sets first, then imported ones.
    pub sets: Vec<IconSet>,
    pub curated: usize,
    pub objects: Vec<ObjectEntry>,
    picks: HashMap<String, Vec<String>>,
}

/// The singular of the last word by the common English rules (shelves -> shelf,
/// butterflies -> butterfly, benches -> bench, dogs -> dog); `None` if unchanged.
pub fn singular(s: &str) -> Option<String> {
    let (head, last) = match s.rsplit_once(' ') {
        Some((h, l)) => (format!("{h} "), l),
        None => (String::new(), s),
    };
    let one = if last.len() <= 3 {
        return None;
    } else if let Some(stem) = last.strip_suffix("ies") {
        format!("{stem}y")
    } else if let Some(stem) = last.strip_suffix("ves") {
        format!("{stem}f")
    } else if ["ches", "shes", "sses", "xes", "zes"]
        .iter()
        .any(|e| last.ends_with(e))
    {
        last[..last.len() - 2].to_owned()
    } else if last.ends_with('s') && !last.ends_with("ss") && !last.ends_with("us") {
        last[..last.len() - 1].to_owned()
    } else {
        return None;
    };
    Some(format!("{head}{one}"))
}

fn icon_slug(normalised: &str) -> String {
    normalised.replace(' ', "-")
}

/// Edit distance (insertions, deletions, substitutions) over characters.
pub fn levenshtein(a: &str, b: &str) -> usize {
    let a: Vec<char> = a.chars().collect();
    let b: Vec<char> = b.chars().collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    let mut cur = vec![0; b.len() + 1];
    for i in 1..=a.len() {
        cur[0] = i;
        for j in 1..=b.len() {
            let sub = prev[j - 1] + (a[i - 1] != b[j - 1]) as usize;
            cur[j] = sub.min(prev[j] + 1).min(cur[j - 1] + 1);
        }
        std::mem::swap(&mut prev, &mut cur);
    }
    prev[b.len()]
}

/// Text the block font should build, if the query asks for it explicitly.
fn explicit_text(n: &str) -> Option<String> {
    let words: Vec<&str> = n.split(' ').collect();
    let one_char = |w: &str| w.chars().count() == 1 && w.chars().all(|c| c.is_ascii_alphanumeric());
    match words.as_slice() {
        [w] if one_char(w) => Some(w.to_uppercase()),
        [pre @ .., "letter", w]
            if one_char(w)
                && pre.iter().all(|p| {
                    matches!(
                        *p,
                        "capital" | "uppercase" | "upper" | "case" | "lowercase" | "small"
                    )
                }) =>
        {
            Some(w.to_uppercase())
        }
        ["digit" | "number" | "numeral", w] if w.chars().all(|c| c.is_ascii_digit()) => {
            Some((*w).to_owned())
        }
        ["word" | "text" | "letters" | "characters", rest @ ..] if !rest.is_empty() => {
            Some(rest.join(" ").to_uppercase())
        }
        _ => None,
    }
}

impl Library {
    /// The curated sets and the benchmark objects shipped with bloxnet.
    pub fn builtin() -> Library {
        let sets = CURATED_SETS
            .iter()
            .map(|(p, json)| {
                IconSet::from_json_str(json, &format!("built-in {p}.json"))
                    .expect("the shipped silhouettes are valid")
            })
            .collect::<Vec<_>>();
        let objects = parse_objects(OBJECTS_JSON).expect("the shipped objects.json is valid");
        let picks: HashMap<String, Vec<String>> =
            serde_json::from_str(PICKS_JSON).expect("the shipped picks.json is valid");
        Library {
            curated: sets.len(),
            sets,
            objects,
            picks,
        }
    }

    /// The built-in library plus every `*.json` Iconify set in `dir` (imported with
    /// `bloxnet silhouettes import`). A missing folder adds nothing; an unreadable
    /// file is an error naming it.
    pub fn with_imported(dir: &Path) -> Result<Library, OfflineError> {
        let mut lib = Library::builtin();
        if !dir.is_dir() {
            return Ok(lib);
        }
        let mut files: Vec<_> = std::fs::read_dir(dir)
            .map_err(|source| OfflineError::Io {
                action: "read",
                path: dir.to_owned(),
                source,
            })?
            .filter_map(Result::ok)
            .map(|e| e.path())
            .filter(|p| p.extension().is_some_and(|x| x == "json"))
            .collect();
        files.sort();
        for f in files {
            let text = blox_core::json::read_text(&f)?;
            lib.add(IconSet::from_json_str(&text, &f.display().to_string())?);
        }
        Ok(lib)
    }

    /// Adds a set after the others (an imported set never shadows a curated icon).
    pub fn add(&mut self, set: IconSet) {
        self.sets.push(set);
    }

    pub fn imported(&self) -> &[IconSet] {
        &self.sets[self.curated..]
    }

    /// The benchmark object named (or aliased) `query`, normalised.
    pub fn object(&self, query: &str) -> Option<&ObjectEntry> {
        let n = normalise(query);
        let forms: Vec<String> = std::iter::once(n.clone()).chain(singular(&n)).collect();
        self.objects.iter().find(|o| {
            std::iter::once(&o.name)
                .chain(&o.aliases)
                .map(|x| normalise(x))
                .any(|x| forms.contains(&x) || singular(&x).is_some_and(|s| forms.contains(&s)))
        })
    }

    /// The icons picked for an object, best first (skipping any not shipped).
    pub fn picks(&self, object: &str) -> Vec<Icon> {
        self.picks
            .get(object)
            .into_iter()
            .flatten()
            .filter_map(|r| self.icon_ref(r))
            .collect()
    }

    /// An icon by `set:name`.
    pub fn icon_ref(&self, r: &str) -> Option<Icon> {
        let (p, n) = r.split_once(':')?;
        self.sets
            .iter()
            .filter(|s| s.prefix == p)
            .find_map(|s| s.get(n))
    }

    /// Icons named `slug` in any set, curated first.
    fn icons_named(&self, slugs: &[String]) -> Vec<Icon> {
        let mut out = Vec::new();
        for s in &self.sets {
            for n in slugs {
                if let Some(i) = s.get(n)
                    && !out
                        .iter()
                        .any(|o: &Icon| o.set == i.set && o.name == i.name)
                {
                    out.push(i);
                }
            }
        }
        out
    }

    /// Resolves a query to icons or block-font text (see the module doc).
    pub fn resolve(&self, query: &str) -> Result<Resolved, LookupError> {
        let raw = query.trim();
        let n = normalise(raw);
        let done = |target, object: Option<&ObjectEntry>, how: String| Resolved {
            query: raw.to_owned(),
            target,
            object: object.cloned(),
            how,
        };
        if n.is_empty() {
            return Err(LookupError {
                query: raw.to_owned(),
                suggestions: Vec::new(),
                message:
                    "the target is empty: name a thing (\"giraffe\") or a letter (\"letter U\")"
                        .into(),
            });
        }
        let object = self.object(raw);
        if let Some(t) = explicit_text(&n)
            && t.chars().all(crate::font::has_char)
            && t.chars().count() <= crate::font::MAX_TEXT_CHARS
        {
            return Ok(done(Target::Text(t), object, "block font".into()));
        }
        if let Some((p, name)) = raw.split_once(':')
            && let Some(i) = self.icon_ref(&format!("{}:{}", p.trim(), name.trim()))
        {
            let how = format!("icon {}", i.attribution.source);
            return Ok(done(Target::Icons(vec![i]), object, how));
        }
        if let Some(o) = object {
            let picks = self.picks(&o.name);
            if !picks.is_empty() {
                let how = format!("benchmark object {:?}", o.name);
                return Ok(done(Target::Icons(picks), Some(o), how));
            }
        }
        let mut slugs = vec![icon_slug(&n)];
        slugs.extend(singular(&n).map(|s| icon_slug(&s)));
        if let Some(o) = object {
            slugs.push(icon_slug(&normalise(&o.name)));
        }
        let icons = self.icons_named(&slugs);
        if !icons.is_empty() {
            let how = format!("icon name {}", icons[0].attribution.source);
            return Ok(done(Target::Icons(icons), object, how));
        }
        let compact: String = raw.chars().filter(|c| !c.is_whitespace()).collect();
        let caps = !compact.is_empty()
            && compact
                .chars()
                .all(|c| c.is_ascii_uppercase() || c.is_ascii_digit())
            && raw.chars().all(crate::font::has_char)
            && raw.chars().count() <= crate::font::MAX_TEXT_CHARS;
        if caps {
            return Ok(done(
                Target::Text(raw.to_owned()),
                object,
                "block font".into(),
            ));
        }
        // The object itself (or an alias of it) is no way out of a miss.
        let same = |x: &str| normalise(x) == n || object.is_some_and(|o| o.is_named(x));
        let suggestions: Vec<String> = self
            .close_matches(raw, 8)
            .into_iter()
            .filter(|x| !same(x))
            .take(6)
            .collect();
        let mut message = format!("no silhouette for {raw:?}");
        if let Some(o) = object {
            message.push_str(&format!(
                " (the benchmark object {:?} has no shipped icon yet; import a set with `bloxnet silhouettes import`)",
                o.name
            ));
        }
        if suggestions.is_empty() {
            message.push_str("; see `bloxnet silhouettes list`");
        } else {
            message.push_str(&format!("; close matches: {}", suggestions.join(", ")));
        }
        if raw.chars().all(crate::font::has_char)
            && raw.chars().count() <= crate::font::MAX_TEXT_CHARS
        {
            message.push_str(&format!(
                "; to build it in block letters ask for \"word {raw}\""
            ));
        }
        Err(LookupError {
            query: raw.to_owned(),
            suggestions,
            message,
        })
    }

    /// Every name a query can use: objects, aliases, then icon names (`set:icon`
    /// only where the bare name is taken).
    pub fn names(&self) -> Vec<(String, String)> {
        let mut out = Vec::new();
        for o in &self.objects {
            out.push((o.name.clone(), format!("object, {}", o.category)));
            for a in &o.aliases {
                out.push((a.clone(), format!("alias of {:?}", o.name)));
            }
        }
        for s in &self.sets {
            for n in s.names() {
                out.push((n.replace('-', " "), format!("icon {}:{n}", s.prefix)));
            }
        }
        out
    }

    /// Up to `k` names closest to `query`: those containing it or contained in it
    /// first, then by edit distance (relative to the length, at most about half).
    pub fn close_matches(&self, query: &str, k: usize) -> Vec<String> {
        let q = normalise(query);
        if q.is_empty() {
            return Vec::new();
        }
        let mut scored: Vec<(f64, String)> = Vec::new();
        for (name, _) in self.names() {
            let n = normalise(&name);
            if n.is_empty() {
                continue;
            }
            let d = levenshtein(&q, &n) as f64 / q.chars().count().max(n.chars().count()) as f64;
            let word_hit = n.split(' ').any(|w| w == q)
                || q.split(' ')
                    .any(|w| w.len() > 2 && n.split(' ').any(|x| x == w));
            let score = if word_hit { d * 0.3 } else { d };
            if score <= 0.5 {
                scored.push((score, name));
            }
        }
        scored.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.len().cmp(&b.1.len())));
        let mut out: Vec<String> = Vec::new();
        for (_, n) in scored {
            if !out.iter().any(|o| normalise(o) == normalise(&n)) {
                out.push(n);
            }
            if out.len() == k {
                break;
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normalisation() {
        assert_eq!(normalise("  The Letter-U "), "letter u");
        assert_eq!(normalise("Rubik's cube"), "rubiks cube");
        assert_eq!(singular("shelves").as_deref(), Some("shelf"));
        assert_eq!(singular("butterflies").as_deref(), Some("butterfly"));
        assert_eq!(singular("benches").as_deref(), Some("bench"));
        assert_eq!(singular("chess pawns").as_deref(), Some("chess pawn"));
        assert_eq!(singular("bus"), None);
        assert_eq!(singular("glass"), None);
    }

    #[test]
    fn the_object_list_has_200_unique_names() {
        let lib = Library::builtin();
        assert_eq!(lib.objects.len(), 200);
        let mut names: Vec<String> = lib.objects.iter().map(|o| normalise(&o.name)).collect();
        names.sort();
        names.dedup();
        assert_eq!(names.len(), 200);
        for must in [
            "giraffe",
            "table",
            "shelf",
            "lighthouse",
            "letter U",
            "filament roll",
            "ceiling fan",
            "sandbox",
            "shark",
            "sofa",
            "Taj Mahal",
        ] {
            assert!(lib.objects.iter().any(|o| o.name == must), "{must}");
        }
        let cats: std::collections::BTreeSet<&str> =
            lib.objects.iter().map(|o| o.category.as_str()).collect();
        for c in [
            "furniture",
            "letters",
            "architecture",
            "animals",
            "vehicles",
            "household",
        ] {
            assert!(cats.contains(c), "{c}");
        }
    }

    #[test]
    fn every_pick_is_shipped() {
        let lib = Library::builtin();
        for (obj, refs) in &lib.picks {
            assert!(
                lib.objects.iter().any(|o| &o.name == obj),
                "{obj} is not an object"
            );
            for r in refs {
                assert!(lib.icon_ref(r).is_some(), "{obj}: {r} is not shipped");
            }
        }
    }

    #[test]
    fn lookup_by_name_alias_plural_and_text() {
        let lib = Library::builtin();
        let r = lib.resolve("Giraffe").unwrap();
        assert!(matches!(&r.target, Target::Icons(i) if i[0].set == "fluent-emoji-flat"));
        assert_eq!(r.category(), "animals");
        let r = lib.resolve("couches").unwrap();
        assert_eq!(r.object.unwrap().name, "sofa");
        assert!(matches!(lib.resolve("letter U").unwrap().target, Target::Text(ref t) if t == "U"));
        assert!(
            matches!(lib.resolve("the letter-u").unwrap().target, Target::Text(ref t) if t == "U")
        );
        assert!(matches!(lib.resolve("digit 7").unwrap().target, Target::Text(ref t) if t == "7"));
        assert!(matches!(lib.resolve("word hi").unwrap().target, Target::Text(ref t) if t == "HI"));
        assert!(matches!(lib.resolve("UCB").unwrap().target, Target::Text(ref t) if t == "UCB"));
        // "TV" is an alias before it is text.
        assert_eq!(
            lib.resolve("TV").unwrap().object.unwrap().name,
            "television"
        );
        let r = lib.resolve("mdi:sofa").unwrap();
        assert!(matches!(&r.target, Target::Icons(i) if i[0].name == "sofa"));
    }

    #[test]
    fn unknown_names_list_close_matches() {
        let lib = Library::builtin();
        let e = lib.resolve("girafe").unwrap_err();
        assert_eq!(e.suggestions[0], "giraffe", "{e}");
        assert!(e.message.contains("close matches: giraffe"), "{e}");
        let e = lib.resolve("lighthose").unwrap_err();
        assert!(e.suggestions.iter().any(|s| s == "lighthouse"), "{e}");
        let e = lib.resolve("zqxjv").unwrap_err();
        assert!(e.message.contains("no silhouette"), "{e}");
        assert!(lib.resolve("   ").is_err());
        // A benchmark object without an icon is not suggested as its own way out.
        for o in &lib.objects {
            if let Err(e) = lib.resolve(&o.name) {
                assert!(!e.suggestions.iter().any(|x| o.is_named(x)), "{e}");
            }
        }
    }
}
