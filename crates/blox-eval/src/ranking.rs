//! Reading a judge's ranking of N labels, and the rank it gives the true label.
//!
//! The answer's *last* JSON block is used (the Phase I extractor:
//! `blox_design::parse::extract_last_json_where`), a list of labels best first, or an
//! object holding one (`{"ranking": [...]}`). Labels are matched after
//! normalisation (case, spacing, punctuation, a leading article; a leading "1." or
//! "#1" numbering is dropped), then by an alias of a shown object when that alias is
//! unambiguous. What the judge may get wrong, and what we make of it:
//!
//! - **unknown strings** (not one of the N labels): ignored, recorded;
//! - **duplicates**: the first mention counts, later ones are ignored, recorded;
//! - **missing labels**: ranked after every label the judge gave, in the order they
//!   were shown (that order is a seeded shuffle, so on average this is the middle of
//!   the missing block), recorded;
//! - **ties**: an inner list (`["cat", ["dog", "fox"], "cow"]`) is a group that
//!   shares its places; each member gets the mean of the places the group spans
//!   (mid-rank: dog and fox are both 2.5), and a label tied for first is not Top-1;
//! - **no usable list** (no JSON, or a list naming none of the labels): an error for
//!   the caller, which asks once more and then counts the design as rank N (worst).

use crate::RankingError;
use blox_core::objects::normalise;
use blox_design::parse::extract_last_json_where;
use serde::{Deserialize, Serialize};
use serde_json::Value;

/// A parsed ranking over labels `0..n` (indices into the labels as shown).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Ranking {
    /// The judge's order, best first; a group of more than one label is a tie.
    pub groups: Vec<Vec<usize>>,
    /// Labels the answer did not name, in shown order (ranked after all groups).
    pub missing: Vec<usize>,
    /// Strings that named none of the labels.
    pub unknown: Vec<String>,
    /// Labels named more than once (only the first mention counts).
    pub duplicates: Vec<String>,
}

impl Ranking {
    /// The complete order: the judge's groups, then each missing label alone.
    pub fn order(&self) -> Vec<Vec<usize>> {
        let mut out = self.groups.clone();
        out.extend(self.missing.iter().map(|&i| vec![i]));
        out
    }
    /// 1-based rank of label `i`: a group's members share the mean of its places.
    pub fn rank_of(&self, i: usize) -> Option<f64> {
        let mut first = 1usize;
        for g in self.order() {
            if g.contains(&i) {
                return Some(first as f64 + (g.len() as f64 - 1.0) / 2.0);
            }
            first += g.len();
        }
        None
    }
    /// A ranking that puts the labels in the given order (tests, scripted judges).
    pub fn from_order(order: &[usize], n: usize) -> Ranking {
        let groups: Vec<Vec<usize>> = order.iter().map(|&i| vec![i]).collect();
        let missing = (0..n).filter(|i| !order.contains(i)).collect();
        Ranking {
            groups,
            missing,
            ..Ranking::default()
        }
    }
}

/// Whether label `i` ranks first alone.
pub fn is_top1(rank: f64) -> bool {
    rank == 1.0
}

/// Reads the judge's answer. `labels` as shown; `aliases[i]`: other names of label `i`.
pub fn parse_ranking(
    text: &str,
    labels: &[String],
    aliases: &[Vec<String>],
) -> Result<Ranking, RankingError> {
    let wanted = |v: &Value| v.is_array() || list_in_object(v).is_some();
    let v = extract_last_json_where(text, wanted).map_err(|p| {
        if text.trim().is_empty() {
            RankingError::Empty
        } else {
            RankingError::NoList(Box::new(p))
        }
    })?;
    let list = match &v {
        Value::Array(a) => a.clone(),
        other => list_in_object(other).cloned().unwrap_or_default(),
    };
    let keys: Vec<String> = labels.iter().map(|l| normalise(l)).collect();
    let matcher = |s: &str| -> Option<usize> {
        let k = normalise(strip_numbering(s));
        if k.is_empty() {
            return None;
        }
        if let Some(i) = keys.iter().position(|x| *x == k) {
            return Some(i);
        }
        // An alias counts only if it points at one shown label.
        let hits: Vec<usize> = (0..labels.len())
            .filter(|&i| {
                aliases
                    .get(i)
                    .is_some_and(|a| a.iter().any(|x| normalise(x) == k))
            })
            .collect();
        (hits.len() == 1).then(|| hits[0])
    };
    let mut r = Ranking::default();
    let mut seen = vec![false; labels.len()];
    for item in &list {
        let members: Vec<&Value> = match item {
            Value::Array(inner) => inner.iter().collect(),
            other => vec![other],
        };
        let mut group = Vec::new();
        for m in members {
            let s = match m {
                Value::String(s) => s.clone(),
                Value::Object(o) => match o.get("label").or_else(|| o.get("name")) {
                    Some(Value::String(s)) => s.clone(),
                    _ => m.to_string(),
                },
                other => other.to_string(),
            };
            match matcher(&s) {
                Some(i) if seen[i] => r.duplicates.push(s),
                Some(i) => {
                    seen[i] = true;
                    group.push(i);
                }
                None => r.unknown.push(s),
            }
        }
        if !group.is_empty() {
            r.groups.push(group);
        }
    }
    if r.groups.is_empty() {
        return Err(RankingError::NoLabel(labels.len()));
    }
    r.missing = (0..labels.len()).filter(|&i| !seen[i]).collect();
    Ok(r)
}

/// The list inside `{"ranking": [...]}` (or any object whose only list is it).
fn list_in_object(v: &Value) -> Option<&Vec<Value>> {
    let o = v.as_object()?;
    for k in ["ranking", "labels", "answer", "order"] {
        if let Some(Value::Array(a)) = o.get(k) {
            return Some(a);
        }
    }
    let lists: Vec<&Vec<Value>> = o.values().filter_map(Value::as_array).collect();
    (lists.len() == 1).then(|| lists[0])
}

/// "1. cat", "1) cat", "#1 cat", "1: cat", "1 - cat" -> "cat".
fn strip_numbering(s: &str) -> &str {
    let t = s.trim();
    let t2 = t.trim_start_matches('#');
    let digits = t2.chars().take_while(char::is_ascii_digit).count();
    if digits == 0 || digits == t2.len() {
        return t;
    }
    let rest = &t2[digits..];
    let rest2 = rest.trim_start();
    for sep in [".", ")", ":", "-"] {
        if let Some(r) = rest2.strip_prefix(sep) {
            return r.trim_start();
        }
    }
    // "#3 cat" is numbered; "3 cat" may be a name ("3 little pigs").
    if t2.len() < t.len() && rest2.len() < rest.len() {
        return rest2;
    }
    t
}

#[cfg(test)]
mod tests {
    use super::*;

    fn labels() -> Vec<String> {
        ["giraffe", "letter A", "Big Ben", "sofa", "cup"]
            .iter()
            .map(|s| s.to_string())
            .collect()
    }
    fn aliases() -> Vec<Vec<String>> {
        vec![vec![], vec![], vec![], vec!["couch".into()], vec![]]
    }

    #[test]
    fn a_clean_answer() {
        let r = parse_ranking(
            "Sure.\n```json\n[\"sofa\", \"giraffe\", \"cup\", \"Big Ben\", \"letter A\"]\n```",
            &labels(),
            &aliases(),
        )
        .unwrap();
        assert_eq!(r.groups, vec![vec![3], vec![0], vec![4], vec![2], vec![1]]);
        assert!(r.missing.is_empty() && r.unknown.is_empty());
        assert_eq!(r.rank_of(3), Some(1.0));
        assert_eq!(r.rank_of(1), Some(5.0));
    }

    #[test]
    fn case_spacing_numbering_aliases_and_the_last_block() {
        let text = "First try: [\"cup\"]\nFinal:\n```\n{\"ranking\": [\"  BIG   ben \", \"1. Couch\", \"#3 LETTER-A\", \"the giraffe\", \"Cup.\"]}\n```";
        let r = parse_ranking(text, &labels(), &aliases()).unwrap();
        assert_eq!(r.groups, vec![vec![2], vec![3], vec![1], vec![0], vec![4]]);
    }

    #[test]
    fn duplicates_unknown_and_missing() {
        let r = parse_ranking(
            "[\"cup\", \"zebra\", \"cup\", \"sofa\"]",
            &labels(),
            &aliases(),
        )
        .unwrap();
        assert_eq!(r.groups, vec![vec![4], vec![3]]);
        assert_eq!(r.unknown, vec!["zebra"]);
        assert_eq!(r.duplicates, vec!["cup"]);
        // Missing in shown order, after the given ones.
        assert_eq!(r.missing, vec![0, 1, 2]);
        assert_eq!(r.rank_of(0), Some(3.0));
        assert_eq!(r.rank_of(2), Some(5.0));
    }

    #[test]
    fn ties_share_the_mean_place() {
        let r = parse_ranking(
            "[[\"cup\", \"sofa\"], \"giraffe\", [\"Big Ben\", \"letter A\"]]",
            &labels(),
            &aliases(),
        )
        .unwrap();
        assert_eq!(r.rank_of(4), Some(1.5));
        assert_eq!(r.rank_of(3), Some(1.5));
        assert!(!is_top1(r.rank_of(4).unwrap()));
        assert_eq!(r.rank_of(0), Some(3.0));
        assert_eq!(r.rank_of(2), Some(4.5));
    }

    #[test]
    fn unusable_answers_are_errors() {
        for text in [
            "",
            "I think it is a giraffe.",
            "[\"zebra\", \"horse\"]",
            "```json\n[\"cup\", \n```",
            "{\"best\": \"cup\"}",
        ] {
            assert!(
                parse_ranking(text, &labels(), &aliases()).is_err(),
                "{text:?}"
            );
        }
    }

    #[test]
    fn numbering_is_only_a_prefix() {
        assert_eq!(strip_numbering("1. cat"), "cat");
        assert_eq!(strip_numbering("12) cat"), "cat");
        assert_eq!(strip_numbering("#2 - cat"), "cat");
        assert_eq!(strip_numbering("42"), "42");
        assert_eq!(strip_numbering("7up"), "7up");
    }
}
