//! Table I: can a judge tell what a design is? For each finished design of a batch
//! and each N, the judge sees the design's iso render (`best/iso.png`, the picture
//! Phase I rated) and N labels, the true one and N-1 distractors, shuffled, and
//! ranks all N. Any [`Vlm`] can judge; through `CachedVlm` a re-run is free.
//!
//! - **Distractors** are drawn from the whole object list, never the true object
//!   nor any object sharing a name or alias with it. Each (design, N) has its own
//!   generator seeded by (seed, slug, N) ([`blox_core::rng::derive_seed`]), so the labels
//!   do not depend on which other designs exist; the seed is recorded per query.
//! - **The request**: temperature 0, the user's seed, one image, the labels as one
//!   JSON list; the answer asked for is a JSON list of the labels, best first.
//! - **Parsing** ([`crate::ranking`]); an unusable answer is sent back once with the
//!   problem (same conversation, temperature 0); still unusable, it is recorded as
//!   `unparseable` and counts as rank N (worst).
//! - **A call that fails** (network, server) is recorded as `error` and left out of
//!   the metrics (it says nothing about the design); it is not cached, so the next
//!   run asks again. The CLI exits 1 when there are any.

use crate::batch::{object_dir, read_done};
use crate::metrics::{NMetrics, summarize};
use crate::objects::ObjectList;
use crate::ranking::{Ranking, is_top1, parse_ranking};
use crate::{EvalError, write_atomic};
use blox_core::rng::{Sampler, derive_seed};
use blox_vlm::{ChatRequest, ClientStats, Message, Vlm};
use futures::StreamExt;
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

/// Where the results go, under the batch folder.
pub const RESULTS: &str = "eval/recognizability.json";

/// Settings of a recognizability run.
#[derive(Clone)]
pub struct RecognizabilityOptions {
    /// Numbers of labels (paper: 5, 10, 15, 20).
    pub ns: Vec<usize>,
    pub seed: u64,
    pub model: String,
    pub max_tokens: u32,
    /// Repairs of an unusable answer (1).
    pub repairs: usize,
    /// Queries prepared at once (the client's own limit bounds requests in flight).
    pub parallel: usize,
    /// For the report: where the judge is, where its answers are cached.
    pub endpoint: String,
    pub cache_dir: Option<String>,
    /// The judge's HTTP counters, if it is an HTTP client.
    pub http: Option<Arc<ClientStats>>,
}

impl RecognizabilityOptions {
    pub fn new(ns: Vec<usize>, seed: u64, model: impl Into<String>) -> RecognizabilityOptions {
        RecognizabilityOptions {
            ns,
            seed,
            model: model.into(),
            max_tokens: 1024,
            repairs: 1,
            parallel: 32,
            endpoint: String::new(),
            cache_dir: None,
            http: None,
        }
    }
}

/// One question: a design and N labels in the order shown.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Query {
    pub slug: String,
    pub name: String,
    pub category: String,
    pub n: usize,
    /// The seed of this query's distractors and shuffle.
    pub seed: u64,
    pub labels: Vec<String>,
    /// Index of the true label in `labels`.
    pub truth: usize,
}

/// Draws the labels of object `index` at `n` (deterministic in `seed`).
pub fn make_query(
    list: &ObjectList,
    index: usize,
    n: usize,
    seed: u64,
) -> Result<Query, EvalError> {
    let truth = &list.objects()[index];
    let pool: Vec<usize> = list
        .objects()
        .iter()
        .enumerate()
        .filter(|(j, o)| {
            *j != index && !truth.is_named(&o.name) && !o.aliases.iter().any(|a| truth.is_named(a))
        })
        .map(|(j, _)| j)
        .collect();
    if n < 2 || n - 1 > pool.len() {
        return Err(EvalError::Input(format!(
            "N = {n} labels need {} distractors for {:?}, but the list has {} other objects",
            n.saturating_sub(1),
            truth.name,
            pool.len()
        )));
    }
    let qseed = derive_seed(seed, &[&truth.slug(), &n.to_string()]);
    let mut rng = Sampler::new(qseed);
    let mut picked = vec![index];
    picked.extend(rng.sample(&pool, n - 1));
    rng.shuffle(&mut picked);
    Ok(Query {
        slug: truth.slug(),
        name: truth.name.clone(),
        category: truth.category.clone(),
        n,
        seed: qseed,
        labels: picked
            .iter()
            .map(|&j| list.objects()[j].name.clone())
            .collect(),
        truth: picked
            .iter()
            .position(|&j| j == index)
            .expect("truth drawn"),
    })
}

/// The system prompt of the judge.
pub fn system_prompt() -> String {
    "You judge pictures of structures built from toy blocks on a table. Answer exactly in the format asked for.".into()
}

/// The question: the labels as one JSON list on its own line.
pub fn prompt(labels: &[String]) -> String {
    let n = labels.len();
    format!(
        "# Step: recognizability\n\nThe image shows a structure built from toy blocks. It was built to look like one of these {n} things:\n\n{}\n\nRank all {n} labels from the most likely to the least likely to be what the structure shows. Use every label once, exactly as written. Answer with one JSON list of the {n} labels, most likely first, in a ```json fenced block.",
        serde_json::to_string(labels).expect("labels serialise")
    )
}

/// The one repair: the problem, and the format again.
pub fn repair_prompt(problem: &str, n: usize) -> String {
    format!(
        "# Step: recognizability (again)\n\nYour answer could not be read: {problem}. Answer again with only a ```json fenced block holding one JSON list of all {n} labels exactly as written above, most likely first."
    )
}

/// One judged query.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Judged {
    #[serde(flatten)]
    pub query: Query,
    /// "ok", "repaired" (read after the repair), "unparseable" (rank N), "error" (not counted).
    pub status: String,
    pub answers: Vec<String>,
    /// Why an answer could not be read.
    pub problems: Vec<String>,
    /// The complete order as read (inner lists are ties; missing labels at the end).
    pub order: Vec<Vec<String>>,
    pub missing: Vec<String>,
    pub unknown: Vec<String>,
    pub duplicates: Vec<String>,
    pub rank: Option<f64>,
    pub top1: Option<bool>,
    pub error: Option<String>,
    pub calls: u32,
    pub cache_hits: u32,
}

impl Judged {
    fn new(query: Query) -> Judged {
        Judged {
            query,
            status: "error".into(),
            answers: vec![],
            problems: vec![],
            order: vec![],
            missing: vec![],
            unknown: vec![],
            duplicates: vec![],
            rank: None,
            top1: None,
            error: None,
            calls: 0,
            cache_hits: 0,
        }
    }
    fn ranked(&mut self, r: &Ranking, status: &str) {
        let l = &self.query.labels;
        let names = |v: &[usize]| v.iter().map(|&i| l[i].clone()).collect::<Vec<_>>();
        self.order = r.order().iter().map(|g| names(g)).collect();
        self.missing = names(&r.missing);
        self.unknown = r.unknown.clone();
        self.duplicates = r.duplicates.clone();
        let rank = r.rank_of(self.query.truth).expect("every label is ranked");
        self.rank = Some(rank);
        self.top1 = Some(is_top1(rank));
        self.status = status.into();
    }
}

/// Asks the judge one query (with at most `opts.repairs` repairs).
pub async fn judge_query(
    vlm: &dyn Vlm,
    q: Query,
    aliases: &[Vec<String>],
    png: &[u8],
    opts: &RecognizabilityOptions,
) -> Judged {
    let mut out = Judged::new(q);
    let mut messages = vec![
        Message::system(system_prompt()),
        Message::user_with_images(prompt(&out.query.labels), &[png]),
    ];
    for attempt in 0..=opts.repairs {
        let req = ChatRequest::new(opts.model.clone(), messages.clone())
            .temperature(0.0)
            .max_tokens(opts.max_tokens)
            .seed(Some(opts.seed));
        out.calls += 1;
        let answer = match vlm.chat(&req).await {
            Ok(a) => a,
            Err(e) => {
                out.status = "error".into();
                out.error = Some(e.to_string());
                return out;
            }
        };
        if answer.cached {
            out.cache_hits += 1;
        }
        out.answers.push(answer.text.clone());
        match parse_ranking(&answer.text, &out.query.labels, aliases) {
            Ok(r) => {
                out.ranked(&r, if attempt == 0 { "ok" } else { "repaired" });
                return out;
            }
            Err(e) => {
                // The judge is told in plain words; the record keeps the same words.
                let problem = e.to_string();
                out.problems.push(problem.clone());
                messages.push(Message::assistant(answer.text));
                messages.push(Message::user(repair_prompt(&problem, out.query.n)));
            }
        }
    }
    // Still unreadable: the worst rank, recorded as such.
    out.status = "unparseable".into();
    out.rank = Some(out.query.n as f64);
    out.top1 = Some(false);
    out.order = vec![];
    out
}

/// Top-1 and average ranking of one category, per N (in the order of `ns`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CategoryMetrics {
    pub category: String,
    pub designs: usize,
    pub metrics: Vec<NMetrics>,
}

/// `eval/recognizability.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RecognizabilityReport {
    pub format: String,
    pub ns: Vec<usize>,
    pub seed: u64,
    pub model: String,
    pub endpoint: String,
    pub cache_dir: Option<String>,
    pub temperature: f64,
    pub repairs: usize,
    /// Designs judged (finished objects of the batch).
    pub designs: usize,
    /// Objects of the list without a finished design (not judged).
    pub not_designed: Vec<String>,
    /// Table I: one row per N.
    pub metrics: Vec<NMetrics>,
    pub by_category: Vec<CategoryMetrics>,
    /// Queries whose judge call failed (left out of the metrics).
    pub errors: usize,
    pub calls: u32,
    pub cache_hits: u32,
    pub http_requests: Option<u64>,
    pub wall_seconds: f64,
    pub queries: Vec<Judged>,
}

/// Runs Table I over the finished designs of the batch in `dir` and writes
/// [`RESULTS`].
pub async fn run_recognizability(
    dir: &Path,
    list: &ObjectList,
    judge: Arc<dyn Vlm>,
    opts: &RecognizabilityOptions,
) -> Result<RecognizabilityReport, EvalError> {
    if opts.ns.is_empty() || opts.ns.iter().any(|&n| n < 2) {
        return Err(EvalError::Input(
            "give numbers of labels of at least 2, e.g. --n 5,10,15,20".into(),
        ));
    }
    let started = Instant::now();
    let before = opts.http.as_ref().map(|h| h.requests());
    let mut work = Vec::new();
    let mut not_designed = Vec::new();
    for (i, o) in list.objects().iter().enumerate() {
        let Some(m) = read_done(dir, &o.slug()) else {
            not_designed.push(o.name.clone());
            continue;
        };
        let path = object_dir(dir, &o.slug()).join(&m.iso);
        let png = blox_core::json::read_bytes(&path)?;
        let png = Arc::new(png);
        for &n in &opts.ns {
            work.push((i, make_query(list, i, n, opts.seed)?, png.clone()));
        }
    }
    if work.is_empty() {
        return Err(EvalError::Input(format!(
            "{} has no finished designs to judge (run `bloxnet batch --out {}` first)",
            dir.display(),
            dir.display()
        )));
    }
    let designs = work.len() / opts.ns.len();
    let judged: Vec<(usize, Judged)> = futures::stream::iter(work)
        .map(|(i, q, png)| {
            let judge = judge.clone();
            async move {
                let aliases: Vec<Vec<String>> = q
                    .labels
                    .iter()
                    .map(|l| {
                        list.find(l)
                            .map(|j| list.objects()[j].aliases.clone())
                            .unwrap_or_default()
                    })
                    .collect();
                (i, judge_query(&*judge, q, &aliases, &png, opts).await)
            }
        })
        .buffer_unordered(opts.parallel.max(1))
        .collect()
        .await;
    let mut judged = judged;
    judged.sort_by_key(|(i, j)| (*i, j.query.n));
    let queries: Vec<Judged> = judged.into_iter().map(|(_, j)| j).collect();
    let metrics_of = |qs: &[&Judged], n: usize| {
        let at: Vec<&&Judged> = qs.iter().filter(|q| q.query.n == n).collect();
        let ranks: Vec<f64> = at.iter().filter_map(|q| q.rank).collect();
        let unparseable = at.iter().filter(|q| q.status == "unparseable").count();
        summarize(n, &ranks, unparseable)
    };
    let all: Vec<&Judged> = queries.iter().collect();
    let metrics = opts.ns.iter().map(|&n| metrics_of(&all, n)).collect();
    let by_category = list
        .categories()
        .into_iter()
        .filter_map(|(c, _)| {
            let qs: Vec<&Judged> = queries.iter().filter(|q| q.query.category == c).collect();
            if qs.is_empty() {
                return None;
            }
            Some(CategoryMetrics {
                designs: qs.len() / opts.ns.len(),
                metrics: opts.ns.iter().map(|&n| metrics_of(&qs, n)).collect(),
                category: c,
            })
        })
        .collect();
    let report = RecognizabilityReport {
        format: "bloxnet-recognizability/1".into(),
        ns: opts.ns.clone(),
        seed: opts.seed,
        model: opts.model.clone(),
        endpoint: opts.endpoint.clone(),
        cache_dir: opts.cache_dir.clone(),
        temperature: 0.0,
        repairs: opts.repairs,
        designs,
        not_designed,
        metrics,
        by_category,
        errors: queries.iter().filter(|q| q.status == "error").count(),
        calls: queries.iter().map(|q| q.calls).sum(),
        cache_hits: queries.iter().map(|q| q.cache_hits).sum(),
        http_requests: opts
            .http
            .as_ref()
            .map(|h| h.requests() - before.unwrap_or(0)),
        wall_seconds: started.elapsed().as_secs_f64(),
        queries,
    };
    let text = serde_json::to_string_pretty(&report).expect("report serialises");
    write_atomic(&dir.join(RESULTS), text.as_bytes())?;
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::*;
    use blox_vlm::{ChatResponse, Usage, VlmError, VlmFuture};
    use std::sync::Mutex;

    #[test]
    fn queries_are_seeded_and_exclude_the_truth_and_its_aliases() {
        let list = ObjectList::builtin();
        let sofa = list.find("sofa").unwrap();
        for n in [5, 10, 15, 20] {
            let q = make_query(&list, sofa, n, 7).unwrap();
            assert_eq!(q.labels.len(), n);
            assert_eq!(q.labels[q.truth], "sofa");
            assert_eq!(q.labels.iter().filter(|l| *l == "sofa").count(), 1);
            let mut u = q.labels.clone();
            u.sort();
            u.dedup();
            assert_eq!(u.len(), n, "distinct labels");
            assert_eq!(q, make_query(&list, sofa, n, 7).unwrap());
        }
        assert_ne!(
            make_query(&list, sofa, 10, 7).unwrap().labels,
            make_query(&list, sofa, 10, 8).unwrap().labels
        );
        // The truth is not always in the same place.
        let places: std::collections::HashSet<usize> = (0..20)
            .map(|s| make_query(&list, sofa, 5, s).unwrap().truth)
            .collect();
        assert!(places.len() >= 3, "{places:?}");
        // An alias shared with another object keeps that object out.
        let l = ObjectList::parse(
            r#"[{"name": "sofa", "aliases": ["couch"]}, {"name": "couch"}, "cup", "key"]"#,
            "t",
        );
        assert!(l.is_err(), "an alias may not be another object's name");
        let l = ObjectList::parse(
            r#"[{"name": "sofa", "aliases": ["settee"]}, {"name": "divan", "aliases": ["settee"]}, "cup", "key"]"#,
            "t",
        )
        .unwrap();
        for s in 0..10 {
            let q = make_query(&l, 0, 3, s).unwrap();
            assert!(!q.labels.contains(&"divan".to_owned()), "{q:?}");
        }
        assert!(make_query(&l, 0, 4, 0).is_err(), "too few distractors");
    }

    /// An answer from the labels shown and the number of messages so far.
    type Answer = Box<dyn Fn(&[String], usize) -> String + Send + Sync>;

    /// A judge that answers from a function of the labels shown.
    struct Scripted {
        answer: Answer,
        calls: Mutex<usize>,
    }
    impl Vlm for Scripted {
        fn chat<'a>(&'a self, r: &'a ChatRequest) -> VlmFuture<'a> {
            Box::pin(async move {
                *self.calls.lock().unwrap() += 1;
                let text = r.messages[1].text();
                let line = text.lines().find(|l| l.starts_with('[')).unwrap();
                let labels: Vec<String> = serde_json::from_str(line).unwrap();
                Ok::<_, VlmError>(ChatResponse {
                    text: (self.answer)(&labels, r.messages.len()),
                    usage: Usage::default(),
                    model: None,
                    finish_reason: None,
                    cached: false,
                    attempts: 1,
                })
            })
        }
        fn endpoint(&self) -> String {
            "scripted".into()
        }
    }

    fn run_one(judge: &Scripted, n: usize) -> Judged {
        let list = ObjectList::builtin();
        let q = make_query(&list, list.find("giraffe").unwrap(), n, 1).unwrap();
        let opts = RecognizabilityOptions::new(vec![n], 1, "m");
        let rt = tokio::runtime::Builder::new_current_thread()
            .build()
            .unwrap();
        rt.block_on(judge_query(judge, q, &vec![vec![]; n], b"png", &opts))
    }

    #[test]
    fn perfect_reversed_and_unreadable_judges() {
        let perfect = Scripted {
            answer: Box::new(|l, _| {
                let mut v = l.to_vec();
                v.sort_by_key(|x| x != "giraffe");
                format!("```json\n{}\n```", serde_json::to_string(&v).unwrap())
            }),
            calls: Mutex::new(0),
        };
        let j = run_one(&perfect, 10);
        assert_eq!(
            (j.status.as_str(), j.rank, j.top1),
            ("ok", Some(1.0), Some(true))
        );
        let reversed = Scripted {
            answer: Box::new(|l, _| {
                let mut v = l.to_vec();
                v.sort_by_key(|x| x == "giraffe");
                serde_json::to_string(&v).unwrap()
            }),
            calls: Mutex::new(0),
        };
        assert_eq!(run_one(&reversed, 15).rank, Some(15.0));
        // Unreadable first, readable after the repair.
        let late = Scripted {
            answer: Box::new(|l, turns| {
                if turns <= 2 {
                    "It is a giraffe!".into()
                } else {
                    serde_json::to_string(&["GIRAFFE ", &l[0]]).unwrap()
                }
            }),
            calls: Mutex::new(0),
        };
        let j = run_one(&late, 5);
        assert_eq!((j.status.as_str(), j.calls), ("repaired", 2));
        assert_eq!(j.rank, Some(1.0));
        let never = Scripted {
            answer: Box::new(|_, _| "no idea".into()),
            calls: Mutex::new(0),
        };
        let j = run_one(&never, 20);
        assert_eq!(
            (j.status.as_str(), j.rank, j.calls),
            ("unparseable", Some(20.0), 2)
        );
        assert_eq!(j.problems.len(), 2);
    }
}
