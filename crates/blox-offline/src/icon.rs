//! Iconify icon sets: the JSON form of the `@iconify-json/*` npm packages, read into
//! plain data with each icon's attribution.
//!
//! A set is `{"prefix", "info": {"name", "author": {"name", "url"}, "license":
//! {"title", "spdx", "url"}}, "width", "height", "icons": {NAME: {"body", ...}},
//! "aliases": {NAME: {"parent", ...}}}`. Bodies are SVG fragments (`<path d=.../>`,
//! sometimes groups, gradients) drawn in the viewBox `left top width height`.

use crate::OfflineError;
use serde::Serialize;
use serde_json::Value;
use std::collections::BTreeMap;

/// Who made a set and under which licence, as the set's `info` gives it.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct SetInfo {
    pub name: String,
    pub author: String,
    pub author_url: Option<String>,
    pub license: String,
    pub license_spdx: Option<String>,
    pub license_url: Option<String>,
}

/// One icon's drawing: an SVG body in a viewBox (icon units).
#[derive(Clone, Debug, PartialEq)]
pub struct IconData {
    pub body: String,
    pub left: f64,
    pub top: f64,
    pub width: f64,
    pub height: f64,
    /// Mirror left-right / top-bottom and quarter turns, from a transformed alias.
    pub h_flip: bool,
    pub v_flip: bool,
    pub rotate: u8,
}

/// An Iconify set (whole, or the curated subset shipped with bloxnet).
#[derive(Clone, Debug)]
pub struct IconSet {
    pub prefix: String,
    pub info: SetInfo,
    pub icons: BTreeMap<String, IconData>,
    /// Alias name -> (parent, flips/rotation and size overrides as JSON).
    pub aliases: BTreeMap<String, Value>,
    /// Where the set was read from (for messages).
    pub origin: String,
}

/// Where a silhouette came from, as written into designs and reports.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Attribution {
    /// "mdi:sofa", or "block font" for letters and digits.
    pub source: String,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub set: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub set_name: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub icon: Option<String>,
    pub license: String,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub license_url: Option<String>,
    pub author: String,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub url: Option<String>,
}

impl Attribution {
    /// The block font is part of bloxnet (same licence as the code).
    pub fn block_font() -> Attribution {
        Attribution {
            source: "block font".into(),
            set: None,
            set_name: None,
            icon: None,
            license: "MIT OR Apache-2.0 (bloxnet)".into(),
            license_url: None,
            author: "bloxnet".into(),
            url: None,
        }
    }
}

/// A resolved icon: its drawing and its attribution.
#[derive(Clone, Debug)]
pub struct Icon {
    pub set: String,
    pub name: String,
    pub data: IconData,
    pub attribution: Attribution,
}

fn num(v: Option<&Value>) -> Option<f64> {
    v.and_then(Value::as_f64)
}

fn text(v: Option<&Value>) -> Option<String> {
    v.and_then(Value::as_str).map(str::to_owned)
}

impl IconSet {
    /// Reads one Iconify JSON set; `origin` names it in errors.
    pub fn from_json_str(json: &str, origin: &str) -> Result<IconSet, OfflineError> {
        let v: Value = serde_json::from_str(json).map_err(|source| OfflineError::NotJson {
            origin: origin.to_owned(),
            source,
        })?;
        IconSet::from_value(&v, origin)
    }

    pub fn from_value(v: &Value, origin: &str) -> Result<IconSet, OfflineError> {
        let not_a_set = |what| OfflineError::NotIconSet {
            origin: origin.to_owned(),
            what,
        };
        let obj = v
            .as_object()
            .ok_or_else(|| not_a_set("an Iconify set is a JSON object"))?;
        let prefix = text(obj.get("prefix"))
            .filter(|p| !p.trim().is_empty())
            .ok_or_else(|| not_a_set("no \"prefix\" (not an Iconify JSON set?)"))?;
        let icons_v = obj
            .get("icons")
            .and_then(Value::as_object)
            .ok_or_else(|| not_a_set("no \"icons\" object (not an Iconify JSON set?)"))?;
        let dw = num(obj.get("width")).unwrap_or(16.0);
        let dh = num(obj.get("height")).unwrap_or(16.0);
        let dl = num(obj.get("left")).unwrap_or(0.0);
        let dt = num(obj.get("top")).unwrap_or(0.0);
        let mut icons = BTreeMap::new();
        for (name, rec) in icons_v {
            let Some(body) = text(rec.get("body")) else {
                continue;
            };
            icons.insert(
                name.clone(),
                IconData {
                    body,
                    left: num(rec.get("left")).unwrap_or(dl),
                    top: num(rec.get("top")).unwrap_or(dt),
                    width: num(rec.get("width")).unwrap_or(dw),
                    height: num(rec.get("height")).unwrap_or(dh),
                    h_flip: rec.get("hFlip").and_then(Value::as_bool).unwrap_or(false),
                    v_flip: rec.get("vFlip").and_then(Value::as_bool).unwrap_or(false),
                    rotate: (rec.get("rotate").and_then(Value::as_u64).unwrap_or(0) % 4) as u8,
                },
            );
        }
        if icons.is_empty() {
            return Err(OfflineError::NoIconBodies {
                origin: origin.to_owned(),
                prefix,
            });
        }
        let aliases = obj
            .get("aliases")
            .and_then(Value::as_object)
            .map(|m| m.iter().map(|(k, v)| (k.clone(), v.clone())).collect())
            .unwrap_or_default();
        let info = obj.get("info");
        let author = info.and_then(|i| i.get("author"));
        let license = info.and_then(|i| i.get("license"));
        let info = SetInfo {
            name: text(info.and_then(|i| i.get("name"))).unwrap_or_else(|| prefix.clone()),
            author: text(author.and_then(|a| a.get("name"))).unwrap_or_else(|| "unknown".into()),
            author_url: text(author.and_then(|a| a.get("url"))),
            license: text(license.and_then(|l| l.get("title")))
                .unwrap_or_else(|| "unknown (the set's JSON gives none)".into()),
            license_spdx: text(license.and_then(|l| l.get("spdx"))),
            license_url: text(license.and_then(|l| l.get("url"))),
        };
        Ok(IconSet {
            prefix,
            info,
            icons,
            aliases,
            origin: origin.to_owned(),
        })
    }

    /// Every icon and alias name.
    pub fn names(&self) -> impl Iterator<Item = &str> {
        self.icons
            .keys()
            .map(String::as_str)
            .chain(self.aliases.keys().map(String::as_str))
    }

    pub fn contains(&self, name: &str) -> bool {
        self.icons.contains_key(name) || self.aliases.contains_key(name)
    }

    /// The icon `name`, aliases followed (with their flips and rotation), or `None`.
    pub fn get(&self, name: &str) -> Option<Icon> {
        let data = self.resolve(name, 0)?;
        Some(Icon {
            set: self.prefix.clone(),
            name: name.to_owned(),
            data,
            attribution: self.attribution(name),
        })
    }

    fn resolve(&self, name: &str, depth: u32) -> Option<IconData> {
        if let Some(d) = self.icons.get(name) {
            return Some(d.clone());
        }
        if depth > 8 {
            return None;
        }
        let a = self.aliases.get(name)?;
        let parent = a.get("parent")?.as_str()?;
        let mut d = self.resolve(parent, depth + 1)?;
        if a.get("hFlip").and_then(Value::as_bool).unwrap_or(false) {
            d.h_flip = !d.h_flip;
        }
        if a.get("vFlip").and_then(Value::as_bool).unwrap_or(false) {
            d.v_flip = !d.v_flip;
        }
        d.rotate =
            ((d.rotate as u64 + a.get("rotate").and_then(Value::as_u64).unwrap_or(0)) % 4) as u8;
        for (k, slot) in [
            ("left", &mut d.left),
            ("top", &mut d.top),
            ("width", &mut d.width),
            ("height", &mut d.height),
        ] {
            if let Some(x) = num(a.get(k)) {
                *slot = x;
            }
        }
        Some(d)
    }

    pub fn attribution(&self, icon: &str) -> Attribution {
        Attribution {
            source: format!("{}:{icon}", self.prefix),
            set: Some(self.prefix.clone()),
            set_name: Some(self.info.name.clone()),
            icon: Some(icon.to_owned()),
            license: self.info.license.clone(),
            license_url: self.info.license_url.clone(),
            author: self.info.author.clone(),
            url: self.info.author_url.clone(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SET: &str = r#"{"prefix": "t", "width": 24, "height": 24,
        "info": {"name": "Test", "author": {"name": "Me", "url": "https://x"},
                 "license": {"title": "CC0", "spdx": "CC0-1.0"}},
        "icons": {"box": {"body": "<path d='M2 2h20v20H2z'/>"},
                  "wide": {"body": "<path d='M0 0h32v8H0z'/>", "width": 32, "height": 8}},
        "aliases": {"square": {"parent": "box"}, "flipped": {"parent": "box", "hFlip": true}}}"#;

    #[test]
    fn reads_icons_aliases_and_attribution() {
        let s = IconSet::from_json_str(SET, "test").unwrap();
        assert_eq!(s.prefix, "t");
        assert_eq!(s.icons["box"].width, 24.0);
        assert_eq!(s.icons["wide"].width, 32.0);
        let a = s.get("square").unwrap();
        assert_eq!(a.data.body, s.icons["box"].body);
        assert!(!a.data.h_flip);
        assert!(s.get("flipped").unwrap().data.h_flip);
        assert_eq!(a.attribution.source, "t:square");
        assert_eq!(a.attribution.license, "CC0");
        assert_eq!(a.attribution.author, "Me");
        assert!(s.get("nope").is_none());
    }

    #[test]
    fn refuses_what_is_not_a_set() {
        assert!(IconSet::from_json_str("[1]", "x").is_err());
        assert!(
            IconSet::from_json_str(r#"{"prefix": "a"}"#, "x")
                .unwrap_err()
                .to_string()
                .contains("icons")
        );
        assert!(
            IconSet::from_json_str("{", "x")
                .unwrap_err()
                .to_string()
                .contains("not JSON")
        );
    }
}
