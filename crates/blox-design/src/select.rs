//! Selection of the best candidate: robust designs first, else merely stable
//! ones, else all; then those with the top rating; then a knockout between them.
//!
//! Robust first is the rule: a robust design (blox-equilibrium: a static margin of
//! at least 0.2 at every step, and standing when its blocks land 1 mm off) beats a
//! merely stable one whatever their ratings, as a stable design beats one that
//! falls. A design that only just stands falls on a real table, and a model of the
//! target that falls is no model of it.
//!
//! Knockout: contenders in index order are paired (1st vs 2nd, 3rd vs 4th, ...);
//! with an odd count, the contender ranked first by the tie-break order below sits
//! the round out (a bye). Every pair is judged twice, once in each order (A shown
//! first, then B first), which cancels the model's bias toward a position. Each
//! judgement is a vote; the design with more votes wins. When the votes are equal
//! (the two orders disagree, or both failed) the tie-break decides, in this order:
//! 1. higher rating (unrated ranks lowest),
//! 2. robust before merely stable before unstable,
//! 3. lower badness (the largest motion of any block in any prefix relative to the
//!    limits: the more margin to the 10 mm / 0.1 rad limits, the better),
//! 4. fewer blocks moved past a limit in the whole design's simulation,
//! 5. lower candidate index.
//!
//! The same order ranks contenders for byes, and picks the winner outright if the
//! knockout cannot run at all. It is deterministic: the same answers give the same
//! winner.

use crate::ask::CallStats;
use crate::judge::{Comparison, Judge};
use crate::parse::Choice;
use crate::progress::Progress;
use crate::views::Standing;
use blox_vlm::Transcript;
use serde::Serialize;
use std::cmp::Ordering;
use std::sync::Arc;

/// A candidate that has a design, as the selection sees it.
#[derive(Clone, Debug)]
pub struct Contender {
    pub index: usize,
    pub rating: Option<u8>,
    pub stable: bool,
    /// Passed the robustness test (it counts only with `stable`).
    pub robust: bool,
    pub badness: f64,
    pub moved_blocks: usize,
    /// The iso render shown in comparisons.
    pub iso_png: Arc<Vec<u8>>,
}

impl Contender {
    pub fn standing(&self) -> Standing {
        Standing::of(self.stable, self.robust)
    }
}

/// The tie-break order: `Less` means `a` ranks before (is better than) `b`.
pub fn rank(a: &Contender, b: &Contender) -> Ordering {
    b.rating
        .unwrap_or(0)
        .cmp(&a.rating.unwrap_or(0))
        .then(b.standing().cmp(&a.standing()))
        .then(a.badness.total_cmp(&b.badness))
        .then(a.moved_blocks.cmp(&b.moved_blocks))
        .then(a.index.cmp(&b.index))
}

/// Which tie-break criterion separated `a` and `b`.
fn tie_break_reason(a: &Contender, b: &Contender) -> &'static str {
    if a.rating.unwrap_or(0) != b.rating.unwrap_or(0) {
        "higher rating"
    } else if a.standing() != b.standing() {
        // "robust" or "stable": what the better one is and the other is not.
        a.standing().max(b.standing()).name()
    } else if a.badness.total_cmp(&b.badness) != Ordering::Equal {
        "larger stability margin"
    } else if a.moved_blocks != b.moved_blocks {
        "fewer blocks moved"
    } else {
        "lower index"
    }
}

/// One pairing of the knockout.
#[derive(Clone, Debug, Serialize)]
pub struct Match {
    pub round: usize,
    pub a: usize,
    pub b: usize,
    /// The answer when `a` was image 1 (A) and `b` image 2 (B).
    pub a_first: Option<Choice>,
    /// The answer when `b` was image 1 (A) and `a` image 2 (B).
    pub b_first: Option<Choice>,
    pub votes_a: u32,
    pub votes_b: u32,
    pub winner: usize,
    /// "both orders agree", "one order answered", or "tie-break: CRITERION".
    pub decided_by: String,
    /// Comparisons that gave no answer, and why.
    pub errors: Vec<String>,
}

/// One round of the knockout.
#[derive(Clone, Debug, Serialize)]
pub struct Round {
    pub number: usize,
    pub entrants: Vec<usize>,
    pub bye: Option<usize>,
    pub matches: Vec<Match>,
}

/// How the best candidate was chosen.
#[derive(Clone, Debug, Serialize)]
pub struct Selection {
    /// Candidates with a design.
    pub considered: Vec<usize>,
    /// Whether only stable designs went on (false when none was stable).
    pub stable_only: bool,
    /// Whether only robust designs went on (false when none was robust).
    pub robust_only: bool,
    pub top_rating: Option<u8>,
    /// Those with the top rating: the knockout's entrants.
    pub finalists: Vec<usize>,
    pub rounds: Vec<Round>,
    pub best: usize,
    pub stats: CallStats,
}

/// Judges `a` against `b` in both orders: a knockout match of `round`. `names`
/// name the two in the transcript labels ("{title}: {a} vs {b}").
pub(crate) async fn judge_pair(
    judge: &dyn Judge,
    round: usize,
    title: &str,
    names: [&str; 2],
    a: &Contender,
    b: &Contender,
) -> (Match, Transcript, CallStats) {
    let la = format!("{title}: {} vs {}", names[0], names[1]);
    let lb = format!("{title}: {} vs {}", names[1], names[0]);
    let (mut ta, mut tb) = (Transcript::default(), Transcript::default());
    let (ab, ba): (Comparison, Comparison) = futures::join!(
        judge.compare(&la, &a.iso_png, &b.iso_png, &mut ta),
        judge.compare(&lb, &b.iso_png, &a.iso_png, &mut tb),
    );
    let mut votes = (0u32, 0u32);
    match ab.choice {
        Some(Choice::A) => votes.0 += 1,
        Some(Choice::B) => votes.1 += 1,
        None => {}
    }
    match ba.choice {
        Some(Choice::A) => votes.1 += 1,
        Some(Choice::B) => votes.0 += 1,
        None => {}
    }
    let answered = ab.choice.is_some() as u32 + ba.choice.is_some() as u32;
    let (winner, decided_by) = match votes.0.cmp(&votes.1) {
        Ordering::Greater | Ordering::Less => {
            let w = if votes.0 > votes.1 { a.index } else { b.index };
            let how = if answered == 2 {
                "both orders agree"
            } else {
                "one order answered"
            };
            (w, how.to_owned())
        }
        Ordering::Equal => {
            let (w, other) = if rank(a, b) == Ordering::Less {
                (a, b)
            } else {
                (b, a)
            };
            (
                w.index,
                format!("tie-break: {}", tie_break_reason(w, other)),
            )
        }
    };
    let mut errors = Vec::new();
    for (c, l) in [(&ab, &la), (&ba, &lb)] {
        if let Some(e) = &c.error
            && c.choice.is_none()
        {
            errors.push(format!("{l}: {e}"));
        }
    }
    let mut stats = ab.stats;
    stats.add(&ba.stats);
    ta.extend(tb);
    (
        Match {
            round,
            a: a.index,
            b: b.index,
            a_first: ab.choice,
            b_first: ba.choice,
            votes_a: votes.0,
            votes_b: votes.1,
            winner,
            decided_by,
            errors,
        },
        ta,
        stats,
    )
}

/// Chooses the best of `contenders` (at least one), asking `judge` to compare.
pub async fn select(
    contenders: Vec<Contender>,
    judge: &dyn Judge,
    transcript: &mut Transcript,
    progress: &dyn Progress,
) -> Option<Selection> {
    if contenders.is_empty() {
        return None;
    }
    let considered: Vec<usize> = contenders.iter().map(|c| c.index).collect();
    // Only the best standing goes on: robust ones if any, else stable ones if any.
    let kept = contenders
        .iter()
        .map(Contender::standing)
        .max()
        .expect("non-empty");
    let pool: Vec<Contender> = contenders
        .into_iter()
        .filter(|c| c.standing() == kept)
        .collect();
    let top_rating = pool.iter().filter_map(|c| c.rating).max();
    let mut alive: Vec<Contender> = pool
        .into_iter()
        .filter(|c| c.rating == top_rating)
        .collect();
    alive.sort_by_key(|c| c.index);
    let finalists: Vec<usize> = alive.iter().map(|c| c.index).collect();
    let mut rounds = Vec::new();
    let mut stats = CallStats::default();
    while alive.len() > 1 {
        let number = rounds.len() + 1;
        progress.note(&format!("knockout round {number}: {} designs", alive.len()));
        let entrants: Vec<usize> = alive.iter().map(|c| c.index).collect();
        let bye = if alive.len() % 2 == 1 {
            let best = alive
                .iter()
                .min_by(|a, b| rank(a, b))
                .expect("non-empty")
                .index;
            Some(best)
        } else {
            None
        };
        let playing: Vec<&Contender> = alive.iter().filter(|c| Some(c.index) != bye).collect();
        let title = format!("round {number}");
        let names: Vec<[String; 2]> = playing
            .chunks(2)
            .map(|p| [p[0].index.to_string(), p[1].index.to_string()])
            .collect();
        let futs = playing
            .chunks(2)
            .zip(&names)
            .map(|(p, n)| judge_pair(judge, number, &title, [&n[0], &n[1]], p[0], p[1]));
        let results = futures::future::join_all(futs).await;
        let mut next: Vec<Contender> = Vec::new();
        if let Some(b) = bye {
            next.push(alive.iter().find(|c| c.index == b).expect("bye").clone());
        }
        let mut matches = Vec::new();
        for (m, t, s) in results {
            next.push(
                alive
                    .iter()
                    .find(|c| c.index == m.winner)
                    .expect("winner")
                    .clone(),
            );
            transcript.extend(t);
            stats.add(&s);
            matches.push(m);
        }
        next.sort_by_key(|c| c.index);
        rounds.push(Round {
            number,
            entrants,
            bye,
            matches,
        });
        alive = next;
    }
    Some(Selection {
        considered,
        stable_only: kept >= Standing::Stable,
        robust_only: kept == Standing::Robust,
        top_rating,
        finalists,
        rounds,
        best: alive[0].index,
        stats,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::judge::{Comparison, Rating};
    use futures::future::BoxFuture;
    use std::sync::atomic::{AtomicUsize, Ordering as AtomicOrdering};

    /// Prefers image A, and counts the comparisons.
    #[derive(Default)]
    struct PrefersA(AtomicUsize);

    impl Judge for PrefersA {
        fn rate<'a>(
            &'a self,
            _: usize,
            _: &'a str,
            _: &'a [&'a [u8]],
            _: &'a mut Transcript,
        ) -> BoxFuture<'a, Rating> {
            Box::pin(async { Rating::default() })
        }
        fn compare<'a>(
            &'a self,
            _: &'a str,
            _: &'a [u8],
            _: &'a [u8],
            _: &'a mut Transcript,
        ) -> BoxFuture<'a, Comparison> {
            self.0.fetch_add(1, AtomicOrdering::SeqCst);
            Box::pin(async {
                Comparison {
                    choice: Some(Choice::A),
                    ..Comparison::default()
                }
            })
        }
    }

    fn contender(index: usize, rating: u8, stable: bool, robust: bool) -> Contender {
        Contender {
            index,
            rating: Some(rating),
            stable,
            robust,
            badness: 0.1,
            moved_blocks: 0,
            iso_png: Arc::new(vec![index as u8]),
        }
    }

    async fn choose(contenders: Vec<Contender>, judge: &PrefersA) -> Selection {
        select(
            contenders,
            judge,
            &mut Transcript::default(),
            &crate::progress::Silent,
        )
        .await
        .expect("a selection")
    }

    /// Robust first is the rule: a robust design rated 3 beats merely stable ones
    /// rated 5 (and an unstable one), with no comparison needed.
    #[tokio::test]
    async fn a_robust_design_beats_better_rated_stable_ones() {
        let judge = PrefersA::default();
        let sel = choose(
            vec![
                contender(0, 5, true, false),
                contender(1, 3, true, true),
                contender(2, 5, true, false),
                contender(3, 5, false, false),
            ],
            &judge,
        )
        .await;
        assert_eq!(sel.best, 1);
        assert!(sel.robust_only && sel.stable_only);
        assert_eq!((sel.top_rating, sel.finalists.clone()), (Some(3), vec![1]));
        assert_eq!(judge.0.load(AtomicOrdering::SeqCst), 0);
        // Without a robust one, the stable ones go on: the top-rated pair meets.
        let judge = PrefersA::default();
        let sel = choose(
            vec![
                contender(0, 5, true, false),
                contender(2, 5, true, false),
                contender(3, 5, false, false),
            ],
            &judge,
        )
        .await;
        assert!(sel.stable_only && !sel.robust_only);
        assert_eq!(sel.finalists, vec![0, 2]);
        assert_eq!(judge.0.load(AtomicOrdering::SeqCst), 2, "both orders");
    }

    /// In the tie-break order robust comes after the rating and before the badness,
    /// and is named as the reason.
    #[test]
    fn the_tie_break_names_robust() {
        let (a, mut b) = (contender(0, 4, true, true), contender(1, 4, true, false));
        b.badness = 0.0;
        assert_eq!(rank(&a, &b), Ordering::Less);
        assert_eq!(tie_break_reason(&a, &b), "robust");
        let c = contender(2, 4, false, false);
        assert_eq!(tie_break_reason(&b, &c), "stable");
        let d = contender(3, 5, true, false);
        assert_eq!(rank(&d, &a), Ordering::Less, "the rating first");
    }
}
