//! Judges: rate a design's resemblance to the target and compare two designs.
//!
//! [`VlmJudge`] rates in two turns of one conversation (temperature 0 by default):
//! first the model, not told the target, describes the renders (iso and front) and
//! lists 10 guesses; then it is told the target and rates 1-5 against a rubric. An unreadable
//! rating is asked for once more; a failed call is retried once. A rating that still
//! cannot be had is recorded as `None` (ranked below every rating) and the run goes on.

use crate::ask::{Asker, CallStats};
use crate::config::DesignConfig;
use crate::parse::{Choice, parse_choice, parse_guesses, parse_rating};
use crate::prompts;
use blox_vlm::{ChatResponse, Message, Transcript, Vlm, VlmError};
use futures::future::BoxFuture;
use serde::Serialize;
use std::sync::Arc;

/// The rating of one candidate.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Rating {
    /// 1-5, or `None` when no rating could be had.
    pub score: Option<u8>,
    /// What the model saw before it knew the target.
    pub description: Option<String>,
    pub guesses: Vec<String>,
    /// Whether a guess names the target (a recognisability hint; not used to select).
    pub target_in_guesses: bool,
    /// Where the first guess naming the target is (1 = the first guess).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub target_rank: Option<usize>,
    pub reason: Option<String>,
    /// Why there is no score.
    pub error: Option<String>,
    pub stats: CallStats,
}

/// One comparison: which image looks more like the target.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Comparison {
    pub choice: Option<Choice>,
    pub error: Option<String>,
    pub stats: CallStats,
}

impl Rating {
    /// Why this rating asks for a look-and-revise round, or `None` when the target
    /// was the first guess and the score is 4 or more (or there is nothing to go
    /// on: no guesses and no score).
    pub fn miss(&self, target: &str) -> Option<String> {
        let first = match (self.guesses.first(), self.target_rank) {
            (None, _) => None,
            (Some(_), Some(1)) => None,
            (Some(g), Some(r)) => Some(format!(
                "the first guess was {g:?}, the target only guess {r}"
            )),
            (Some(g), None) => Some(format!(
                "the first guess was {g:?}, the target not among the guesses"
            )),
        };
        let low = self
            .score
            .filter(|s| *s < 4)
            .map(|s| format!("rated {s} of 5"));
        match (first, low, target.is_empty()) {
            (_, _, true) | (None, None, _) => None,
            (Some(a), Some(b), _) => Some(format!("{a}; {b}")),
            (Some(a), None, _) | (None, Some(a), _) => Some(a),
        }
    }
}

/// Where the first guess naming `target` is among `guesses` (1 = first): a guess
/// names it when one contains the other, ignoring case ("giraffe" and "a giraffe").
pub fn target_rank(target: &str, guesses: &[String]) -> Option<usize> {
    let target = target.trim().to_lowercase();
    guesses
        .iter()
        .position(|g| {
            let g = g.trim().to_lowercase();
            !g.is_empty() && (g.contains(&target) || target.contains(&g))
        })
        .map(|i| i + 1)
}

/// Rates and compares designs from their renders.
pub trait Judge: Send + Sync {
    /// Rates candidate `index` from `views` (iso first, then front when there is
    /// one); `tag` prefixes the transcript labels ("look-1 " for a revision).
    fn rate<'a>(
        &'a self,
        index: usize,
        tag: &'a str,
        views: &'a [&'a [u8]],
        transcript: &'a mut Transcript,
    ) -> BoxFuture<'a, Rating>;
    /// `first` is shown as image 1 ("A"), `second` as image 2 ("B").
    fn compare<'a>(
        &'a self,
        label: &'a str,
        first: &'a [u8],
        second: &'a [u8],
        transcript: &'a mut Transcript,
    ) -> BoxFuture<'a, Comparison>;
}

/// The VLM judge.
pub struct VlmJudge {
    vlm: Arc<dyn Vlm>,
    config: Arc<DesignConfig>,
}

impl VlmJudge {
    pub fn new(vlm: Arc<dyn Vlm>, config: Arc<DesignConfig>) -> VlmJudge {
        VlmJudge { vlm, config }
    }
}

fn system_judge() -> String {
    "You look at pictures of small structures built from blocks on a table and answer briefly \
and honestly, in the JSON form asked for."
        .to_owned()
}

/// A call retried once more when it fails for good.
async fn ask_twice(
    asker: &mut Asker,
    label: &str,
    conv: &str,
    messages: &[Message],
    t: f64,
) -> Result<ChatResponse, VlmError> {
    match asker.ask(label, conv, messages, t).await {
        Ok(a) => Ok(a),
        Err(_) => {
            asker
                .ask(&format!("{label} (retry)"), conv, messages, t)
                .await
        }
    }
}

impl Judge for VlmJudge {
    fn rate<'a>(
        &'a self,
        index: usize,
        tag: &'a str,
        views: &'a [&'a [u8]],
        transcript: &'a mut Transcript,
    ) -> BoxFuture<'a, Rating> {
        Box::pin(async move {
            let cfg = &self.config;
            let t = cfg.temperatures.rating;
            let mut asker = Asker::new(
                self.vlm.clone(),
                &cfg.model,
                cfg.max_tokens,
                Some(cfg.candidate_seed(index)),
            );
            let mut rating = Rating::default();
            let mut conv = vec![
                Message::system(system_judge()),
                Message::user_with_images(prompts::rate_describe(), views),
            ];
            let conversation = format!("{tag}rating");
            let label = |l: &str| format!("{tag}{l}");
            match ask_twice(&mut asker, &label("rate-describe"), &conversation, &conv, t).await {
                Ok(a) => {
                    let (d, g) = parse_guesses(&a.text);
                    rating.description = d;
                    rating.guesses = g;
                    conv.push(Message::assistant(a.text));
                }
                Err(e) => {
                    rating.error = Some(format!("rate-describe: {e}"));
                }
            }
            if rating.error.is_none() {
                // With a reference picture the score is how well the render matches it
                // (the blind first turn does not see it: it would give the answer away).
                conv.push(match &cfg.reference {
                    Some(r) => {
                        Message::user_with_images(prompts::rate_match(&cfg.target), &[&r.png])
                    }
                    None => Message::user(prompts::rate_score(&cfg.target)),
                });
                let mut tries = 0;
                loop {
                    tries += 1;
                    let l = label(if tries == 1 {
                        "rate-score"
                    } else {
                        "rate-score (again)"
                    });
                    match ask_twice(&mut asker, &l, &conversation, &conv, t).await {
                        Ok(a) => {
                            if let Some(s) = parse_rating(&a.text) {
                                rating.score = Some(s);
                                if let Ok(serde_json::Value::Object(o)) =
                                    crate::parse::extract_last_json(&a.text)
                                {
                                    rating.reason =
                                        o.get("reason").and_then(|r| r.as_str()).map(str::to_owned);
                                }
                                break;
                            }
                            if tries >= 2 {
                                rating.error = Some(format!(
                                    "rate-score: no rating from 1 to 5 in the answer {:?}",
                                    a.text.chars().take(120).collect::<String>()
                                ));
                                break;
                            }
                            conv.push(Message::assistant(a.text));
                            conv.push(Message::user(prompts::answer_again(
                                "{\"rating\": <1 to 5>, \"reason\": \"...\"}",
                            )));
                        }
                        Err(e) => {
                            rating.error = Some(format!("rate-score: {e}"));
                            break;
                        }
                    }
                }
            }
            rating.target_rank = target_rank(&cfg.target, &rating.guesses);
            rating.target_in_guesses = rating.target_rank.is_some();
            rating.stats = asker.stats;
            transcript.extend(asker.transcript);
            rating
        })
    }

    fn compare<'a>(
        &'a self,
        label: &'a str,
        first: &'a [u8],
        second: &'a [u8],
        transcript: &'a mut Transcript,
    ) -> BoxFuture<'a, Comparison> {
        Box::pin(async move {
            let cfg = &self.config;
            let t = cfg.temperatures.compare;
            let mut asker = Asker::new(
                self.vlm.clone(),
                &cfg.model,
                cfg.max_tokens,
                Some(cfg.compare_seed()),
            );
            let mut out = Comparison::default();
            let mut conv = vec![
                Message::system(system_judge()),
                match &cfg.reference {
                    Some(r) => Message::user_with_images(
                        prompts::compare_reference(&cfg.target),
                        &[first, second, &r.png],
                    ),
                    None => {
                        Message::user_with_images(prompts::compare(&cfg.target), &[first, second])
                    }
                },
            ];
            for tries in 1..=2 {
                let l = if tries == 1 {
                    label.to_owned()
                } else {
                    format!("{label} (again)")
                };
                match ask_twice(&mut asker, &l, label, &conv, t).await {
                    Ok(a) => {
                        if let Some(c) = parse_choice(&a.text) {
                            out.choice = Some(c);
                            out.error = None;
                            break;
                        }
                        out.error = Some(format!(
                            "no choice of A or B in the answer {:?}",
                            a.text.chars().take(120).collect::<String>()
                        ));
                        conv.push(Message::assistant(a.text));
                        conv.push(Message::user(prompts::answer_again(
                            "{\"better\": \"A\" or \"B\", \"reason\": \"...\"}",
                        )));
                    }
                    Err(e) => {
                        out.error = Some(e.to_string());
                        break;
                    }
                }
            }
            out.stats = asker.stats;
            transcript.extend(asker.transcript);
            out
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_target_is_found_among_the_guesses() {
        let g = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<Vec<_>>();
        assert_eq!(target_rank("giraffe", &g(&["chair", "A Giraffe"])), Some(2));
        assert_eq!(target_rank("letter U", &g(&["U", "magnet"])), Some(1));
        assert_eq!(target_rank("giraffe", &g(&["", "horse"])), None);
    }

    /// A round is asked for when the target is not the first guess or the score is
    /// below 4, and not when there is nothing to go on.
    #[test]
    fn a_miss_is_a_wrong_first_guess_or_a_low_score() {
        let rating = |guesses: &[&str], score: Option<u8>| {
            let guesses: Vec<String> = guesses.iter().map(|s| s.to_string()).collect();
            Rating {
                target_rank: target_rank("giraffe", &guesses),
                guesses,
                score,
                ..Rating::default()
            }
        };
        assert_eq!(rating(&["giraffe", "horse"], Some(4)).miss("giraffe"), None);
        assert_eq!(
            rating(&["chair", "giraffe"], Some(4))
                .miss("giraffe")
                .as_deref(),
            Some("the first guess was \"chair\", the target only guess 2")
        );
        assert_eq!(
            rating(&["giraffe"], Some(3)).miss("giraffe").as_deref(),
            Some("rated 3 of 5")
        );
        assert_eq!(
            rating(&["bench"], Some(2)).miss("giraffe").as_deref(),
            Some("the first guess was \"bench\", the target not among the guesses; rated 2 of 5")
        );
        assert_eq!(rating(&[], None).miss("giraffe"), None);
    }
}
