//! The benchmark: the 200 objects of the paper's evaluation (`data/objects.json`:
//! name, category, aliases, colour regions), how their names are compared and how
//! they name folders.
//!
//! It is data, so it lives here: the offline designer looks objects up in it and
//! `blox-eval` lists and judges them, and neither reads it through the other.

use serde::{Deserialize, Serialize};
use serde_json::Value;

/// The benchmark object list (200 objects), as shipped.
pub const OBJECTS_JSON: &str = include_str!("../../../data/objects.json");
/// One benchmark object.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Object {
    /// What is designed and what a judge is shown ("letter A", "Big Ben").
    pub name: String,
    pub category: String,
    /// Other names of the same thing.
    #[serde(default)]
    pub aliases: Vec<String>,
    /// Its colours by region, for icons without colours (see [`ColorRegion`]).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub colors: Vec<ColorRegion>,
}

impl Object {
    /// Whether `label` (any case or spacing) names this object, by name or alias.
    pub fn is_named(&self, label: &str) -> bool {
        let l = normalise(label);
        normalise(&self.name) == l || self.aliases.iter().any(|a| normalise(a) == l)
    }
    /// Its folder name in a batch: lower case, runs of other characters as one `-`.
    pub fn slug(&self) -> String {
        folder_slug(&self.name)
    }
}

/// `"Leaning Tower of Pisa"` -> `"leaning-tower-of-pisa"`.
pub fn folder_slug(name: &str) -> String {
    let mut s = String::new();
    for c in name.trim().chars().flat_map(char::to_lowercase) {
        if c.is_ascii_alphanumeric() {
            s.push(c);
        } else if !s.is_empty() && !s.ends_with('-') {
            s.push('-');
        }
    }
    while s.ends_with('-') {
        s.pop();
    }
    s
}

/// Lower case, `-`/`_` as spaces, apostrophes dropped, other punctuation as spaces,
/// single spaces, no leading article.
pub fn normalise(s: &str) -> String {
    let s: String = s
        .trim()
        .to_lowercase()
        .chars()
        .filter(|c| *c != '\'' && *c != '’')
        .map(|c| if c.is_alphanumeric() { c } else { ' ' })
        .collect();
    let mut words: Vec<&str> = s.split_whitespace().collect();
    while words.len() > 1 && matches!(words[0], "a" | "an" | "the") {
        words.remove(0);
    }
    words.join(" ")
}

/// One coloured part of an object.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ColorRegion {
    /// `#RRGGBB`.
    pub color: String,
    /// Bottom and top of the region, as fractions of the silhouette's height.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub z: Option<[f64; 2]>,
    /// Left and right, as fractions of its width.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub x: Option<[f64; 2]>,
}

impl ColorRegion {
    /// Whether the point (fractions of width and height) lies in the region.
    pub fn holds(&self, fx: f64, fz: f64) -> bool {
        let inside = |r: Option<[f64; 2]>, v: f64| r.is_none_or(|[a, b]| v >= a && v <= b);
        inside(self.x, fx) && inside(self.z, fz)
    }
}

/// What is wrong with an object list or its colours (messages name the entry and
/// field, and say what is allowed).
#[derive(Debug, thiserror::Error)]
pub enum ObjectsError {
    #[error("colour {0:?} is not a hex colour (allowed: \"#RRGGBB\", e.g. \"#1c1c1c\")")]
    BadColour(String),
    #[error(
        "colors: {0} (allowed: a list of {{\"color\": \"#RRGGBB\", \"z\"?: [lo, hi], \"x\"?: [lo, hi]}})"
    )]
    /// serde's message, shortened (it quotes the offending value whole).
    ColorsShape(String),
    #[error("{}", .0.join("; "))]
    BadColors(Vec<String>),
    #[error("objects.json: {0}")]
    Json(#[source] serde_json::Error),
    #[error("objects.json: {0}")]
    Shape(&'static str),
    #[error("objects.json: {name:?}: {source}")]
    Object {
        name: String,
        #[source]
        source: Box<ObjectsError>,
    },
}

/// `#RRGGBB` (or `RRGGBB`) as RGBA in 0-1.
pub fn parse_hex(s: &str) -> Result<[f64; 4], ObjectsError> {
    let h = s.trim().trim_start_matches('#');
    if h.len() != 6 || !h.chars().all(|c| c.is_ascii_hexdigit()) {
        return Err(ObjectsError::BadColour(crate::error::shorten(
            s.to_owned(),
            40,
        )));
    }
    let byte = |i: usize| u8::from_str_radix(&h[i..i + 2], 16).expect("checked hex") as f64 / 255.0;
    Ok([byte(0), byte(2), byte(4), 1.0])
}

/// Every problem with a list of regions, each naming the entry and field.
pub fn validate(regions: &[ColorRegion]) -> Vec<String> {
    let mut out = Vec::new();
    for (i, r) in regions.iter().enumerate() {
        if let Err(e) = parse_hex(&r.color) {
            out.push(format!("colors[{i}].color: {e}"));
        }
        for (field, range) in [("z", r.z), ("x", r.x)] {
            if let Some([a, b]) = range
                && !(a.is_finite()
                    && b.is_finite()
                    && (0.0..=1.0).contains(&a)
                    && a <= b
                    && b <= 1.0)
            {
                out.push(format!(
                    "colors[{i}].{field}: [{a}, {b}] is not a range of fractions (allowed: [lo, hi] with 0 <= lo <= hi <= 1)"
                ));
            }
        }
    }
    out
}

/// Reads an object's `"colors"` (absent: none); problems name the field.
pub fn parse_colors(v: &Value) -> Result<Vec<ColorRegion>, ObjectsError> {
    if v.is_null() {
        return Ok(Vec::new());
    }
    let regions: Vec<ColorRegion> = serde_json::from_value(v.clone())
        .map_err(|e| ObjectsError::ColorsShape(crate::error::shorten(e.to_string(), 300)))?;
    let problems = validate(&regions);
    if problems.is_empty() {
        Ok(regions)
    } else {
        Err(ObjectsError::BadColors(problems))
    }
}

/// Reads `[{"name", "category", "aliases"?, "colors"?}, ...]`.
pub fn parse_objects(json: &str) -> Result<Vec<Object>, ObjectsError> {
    let v: Value = serde_json::from_str(json).map_err(ObjectsError::Json)?;
    let list = v.as_array().ok_or(ObjectsError::Shape("expected a list"))?;
    list.iter()
        .map(|o| {
            let name = o["name"]
                .as_str()
                .ok_or(ObjectsError::Shape("an entry has no name"))?;
            Ok(Object {
                name: name.to_owned(),
                category: o["category"].as_str().unwrap_or("other").to_owned(),
                aliases: o["aliases"]
                    .as_array()
                    .map(|a| {
                        a.iter()
                            .filter_map(|x| x.as_str().map(str::to_owned))
                            .collect()
                    })
                    .unwrap_or_default(),
                colors: parse_colors(&o["colors"]).map_err(|e| ObjectsError::Object {
                    name: name.to_owned(),
                    source: Box::new(e),
                })?,
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bad_regions_are_named() {
        let bad: Vec<ColorRegion> =
            serde_json::from_str(r##"[{"color": "red"}, {"color": "#000000", "z": [0.5, 0.2]}]"##)
                .unwrap();
        let p = validate(&bad);
        assert_eq!(p.len(), 2, "{p:?}");
        assert!(p[0].starts_with("colors[0].color") && p[0].contains("#RRGGBB"));
        assert!(p[1].starts_with("colors[1].z"));
        // Unknown fields are refused when read.
        assert!(
            serde_json::from_str::<ColorRegion>(r##"{"color": "#000000", "y": [0, 1]}"##).is_err()
        );
    }

    #[test]
    fn names_and_slugs() {
        assert_eq!(normalise("  The Letter-U "), "letter u");
        assert_eq!(normalise("Rubik's cube"), "rubiks cube");
        assert_eq!(
            folder_slug("Leaning Tower of Pisa"),
            "leaning-tower-of-pisa"
        );
        let objects = parse_objects(OBJECTS_JSON).unwrap();
        assert_eq!(objects.len(), 200);
        assert!(objects.iter().any(|o| o.is_named("the couch")));
    }
}
