//! Table I's numbers from ranks: per N, Top-1 accuracy (% of designs whose true
//! label the judge put first, alone), average ranking (mean 1-based rank of the true
//! label; 1 is best, N worst) and relative ranking (average ranking / N, so 1/N is
//! perfect and 1 is always last). Chance levels are given beside them: a judge that
//! guesses has Top-1 100/N % and average ranking (N + 1) / 2.
//!
//! Pure functions on plain numbers, so they are checked against hand-made answers
//! (a perfect judge, a reversed judge, ties) without any model.

use crate::EvalError;
use crate::ranking::is_top1;
use serde::{Deserialize, Serialize};

/// The metrics at one N.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct NMetrics {
    pub n: usize,
    /// Designs judged at this N (a design whose judge call failed is not counted).
    pub designs: usize,
    pub top1: usize,
    pub top1_pct: f64,
    pub average_rank: f64,
    pub relative_rank: f64,
    /// Designs counted as rank N because no ranking could be read from the judge.
    pub unparseable: usize,
    pub chance_top1_pct: f64,
    pub chance_average_rank: f64,
}

/// Metrics of the true labels' ranks at one N (`ranks` in `[1, n]`). With no designs
/// every rate is 0 and `designs` says so.
pub fn summarize(n: usize, ranks: &[f64], unparseable: usize) -> NMetrics {
    let designs = ranks.len();
    let top1 = ranks.iter().filter(|&&r| is_top1(r)).count();
    let (top1_pct, average_rank) = if designs == 0 {
        (0.0, 0.0)
    } else {
        (
            100.0 * top1 as f64 / designs as f64,
            ranks.iter().sum::<f64>() / designs as f64,
        )
    };
    NMetrics {
        n,
        designs,
        top1,
        top1_pct,
        average_rank,
        relative_rank: if n == 0 { 0.0 } else { average_rank / n as f64 },
        unparseable,
        chance_top1_pct: if n == 0 { 0.0 } else { 100.0 / n as f64 },
        chance_average_rank: (n as f64 + 1.0) / 2.0,
    }
}

/// Parses `--n 5,10,15,20`: distinct values of at least 2, kept in ascending order.
pub fn parse_ns(s: &str) -> Result<Vec<usize>, EvalError> {
    let mut out = Vec::new();
    for part in s.split(',').map(str::trim).filter(|p| !p.is_empty()) {
        let n: usize = part
            .parse()
            .map_err(|_| EvalError::NotALabelCount(part.to_owned()))?;
        if n < 2 {
            return Err(EvalError::TooFewLabels(n));
        }
        if !out.contains(&n) {
            out.push(n);
        }
    }
    if out.is_empty() {
        return Err(EvalError::NoLabelCounts);
    }
    out.sort_unstable();
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ranking::{Ranking, parse_ranking};

    /// The rank a judge gives the truth (label 0 of `labels`), through the parser.
    fn judged(answer: &[&str], labels: &[String]) -> f64 {
        let text = serde_json::to_string(answer).unwrap();
        let r = parse_ranking(&text, labels, &vec![vec![]; labels.len()]).unwrap();
        r.rank_of(0).unwrap()
    }

    fn labels(n: usize) -> Vec<String> {
        (0..n).map(|i| format!("thing {i}")).collect()
    }

    #[test]
    fn a_perfect_judge() {
        for n in [5, 10, 15, 20] {
            let l = labels(n);
            let order: Vec<&str> = l.iter().map(String::as_str).collect();
            let ranks: Vec<f64> = (0..30).map(|_| judged(&order, &l)).collect();
            let m = summarize(n, &ranks, 0);
            assert_eq!(m.top1_pct, 100.0);
            assert_eq!(m.average_rank, 1.0);
            assert_eq!(m.relative_rank, 1.0 / n as f64);
        }
    }

    #[test]
    fn a_reversed_judge() {
        for n in [5, 10, 15, 20] {
            let l = labels(n);
            let order: Vec<&str> = l.iter().rev().map(String::as_str).collect();
            let ranks: Vec<f64> = (0..30).map(|_| judged(&order, &l)).collect();
            let m = summarize(n, &ranks, 0);
            assert_eq!(m.top1_pct, 0.0);
            assert_eq!(m.average_rank, n as f64);
            assert_eq!(m.relative_rank, 1.0);
        }
    }

    #[test]
    fn a_mixed_judge_and_ties() {
        // 3 designs at N = 4: truth first; truth tied for first with one other
        // (rank 1.5, not Top-1); truth missing after two given labels (rank 3).
        let l = labels(4);
        let a = judged(&["thing 0", "thing 1", "thing 2", "thing 3"], &l);
        let text = r#"[["thing 1", "thing 0"], "thing 2", "thing 3"]"#;
        let b = parse_ranking(text, &l, &vec![vec![]; 4])
            .unwrap()
            .rank_of(0)
            .unwrap();
        let c = judged(&["thing 2", "thing 3"], &l);
        assert_eq!((a, b, c), (1.0, 1.5, 3.0));
        let m = summarize(4, &[a, b, c], 0);
        assert_eq!(m.top1, 1);
        assert!((m.top1_pct - 100.0 / 3.0).abs() < 1e-12);
        assert!((m.average_rank - 5.5 / 3.0).abs() < 1e-12);
        assert!((m.relative_rank - 5.5 / 12.0).abs() < 1e-12);
        assert_eq!(m.chance_top1_pct, 25.0);
        assert_eq!(m.chance_average_rank, 2.5);
        // A whole tie is the middle: every label rank (n + 1) / 2.
        let all = Ranking {
            groups: vec![vec![0, 1, 2, 3]],
            ..Ranking::default()
        };
        assert_eq!(all.rank_of(0), Some(2.5));
    }

    #[test]
    fn unparseable_answers_count_as_worst() {
        // The caller records rank N for them; the count is reported.
        let m = summarize(10, &[1.0, 10.0], 1);
        assert_eq!((m.top1_pct, m.average_rank, m.unparseable), (50.0, 5.5, 1));
        let empty = summarize(5, &[], 0);
        assert_eq!((empty.designs, empty.top1_pct), (0, 0.0));
    }

    #[test]
    fn n_lists() {
        assert_eq!(parse_ns("20, 5,10,5").unwrap(), vec![5, 10, 20]);
        assert!(parse_ns("1").is_err());
        assert!(parse_ns("").is_err());
        assert!(parse_ns("5,x").is_err());
    }
}
