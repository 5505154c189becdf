//! A record of every exchange with the model, written as Markdown.
//!
//! Entries belong to named conversations; a later request of the same conversation
//! only prints the messages that are new since the previous one. Images in the
//! requests are written as files (or referenced by the name the caller already saved
//! them under) and linked, so the transcript stays small and readable.

use crate::cache::hex;
use crate::types::{ChatRequest, ChatResponse, ContentPart, Role, decode_data_url};
use serde::Serialize;
use sha2::{Digest, Sha256};
use std::collections::HashMap;
use std::fmt::Write as _;
use std::path::Path;

/// One exchange: what was asked and what came back.
#[derive(Clone, Debug, Serialize)]
pub struct TranscriptEntry {
    /// What the exchange was for, e.g. `positions (repair 1)`.
    pub label: String,
    /// Requests of one conversation share this id.
    pub conversation: String,
    #[serde(skip)]
    pub request: ChatRequest,
    /// The answer, or the error text.
    pub outcome: Result<ChatResponse, String>,
    pub seconds: f64,
}

/// The exchanges of one candidate (or of the knockout), in order.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Transcript {
    pub entries: Vec<TranscriptEntry>,
}

/// SHA-256 (hex) of image bytes: how [`Transcript::write_markdown`] recognises images
/// the caller already saved.
pub fn image_digest(png: &[u8]) -> String {
    hex(&Sha256::digest(png))
}

impl Transcript {
    pub fn push(
        &mut self,
        label: impl Into<String>,
        conversation: impl Into<String>,
        request: &ChatRequest,
        outcome: Result<ChatResponse, String>,
        seconds: f64,
    ) {
        self.entries.push(TranscriptEntry {
            label: label.into(),
            conversation: conversation.into(),
            request: request.clone(),
            outcome,
            seconds,
        });
    }

    pub fn extend(&mut self, other: Transcript) {
        self.entries.extend(other.entries);
    }

    /// Writes `dir/file_name`. `known` maps [`image_digest`]s to file names (relative to
    /// `dir`) already on disk; other images go to `dir/images/<digest16>.png`.
    pub fn write_markdown(
        &self,
        dir: &Path,
        file_name: &str,
        title: &str,
        known: &HashMap<String, String>,
    ) -> std::io::Result<()> {
        let mut out = String::new();
        let _ = writeln!(out, "# {title}\n");
        let mut printed: HashMap<&str, usize> = HashMap::new();
        for (i, e) in self.entries.iter().enumerate() {
            let r = &e.request;
            let mut meta = format!("model {}, temperature {}", r.model, r.temperature);
            if let Some(s) = r.seed {
                let _ = write!(meta, ", seed {s}");
            }
            match &e.outcome {
                Ok(a) => {
                    let _ = write!(
                        meta,
                        ", {} + {} tokens, {}",
                        a.usage.prompt_tokens,
                        a.usage.completion_tokens,
                        if a.cached {
                            "from the cache".to_owned()
                        } else {
                            format!("{} attempt(s), {:.2} s", a.attempts, e.seconds)
                        }
                    );
                }
                Err(_) => {
                    let _ = write!(meta, ", failed after {:.2} s", e.seconds);
                }
            }
            let _ = writeln!(out, "## {}. {}\n\n_{meta}_\n", i + 1, e.label);
            let from = printed.get(e.conversation.as_str()).copied().unwrap_or(0);
            let from = if from <= r.messages.len() { from } else { 0 };
            if from > 0 {
                let _ = writeln!(out, "_(continues the conversation above)_\n");
            }
            for m in &r.messages[from..] {
                let who = match m.role {
                    Role::System => "system",
                    Role::User => "user",
                    Role::Assistant => "assistant",
                };
                let _ = writeln!(out, "**{who}:**\n");
                let mut n_img = 0;
                for part in &m.content {
                    match part {
                        ContentPart::Text { text } => {
                            let _ = writeln!(out, "{}\n", quote(text));
                        }
                        ContentPart::ImageUrl { image_url } => {
                            n_img += 1;
                            let link = match decode_data_url(&image_url.url) {
                                Some((_, bytes)) => {
                                    let d = image_digest(&bytes);
                                    match known.get(&d) {
                                        Some(name) => name.clone(),
                                        None => {
                                            let name = format!("images/{}.png", &d[..16]);
                                            let path = dir.join(&name);
                                            if !path.exists() {
                                                std::fs::create_dir_all(dir.join("images"))?;
                                                blox_core::atomic::write_atomic(&path, &bytes)?;
                                            }
                                            name
                                        }
                                    }
                                }
                                None => image_url.url.clone(),
                            };
                            let _ = writeln!(out, "![image {n_img}]({link})\n");
                        }
                    }
                }
            }
            match &e.outcome {
                Ok(a) => {
                    let _ = writeln!(out, "**assistant (answer):**\n\n{}\n", quote(&a.text));
                }
                Err(err) => {
                    let _ = writeln!(out, "**error:** {err}\n");
                }
            }
            printed.insert(&e.conversation, r.messages.len() + 1);
        }
        blox_core::atomic::write_atomic(&dir.join(file_name), out.as_bytes())
    }
}

/// Text as a Markdown block quote, so answers with their own headings or fences do not
/// break the transcript's structure.
fn quote(text: &str) -> String {
    text.lines()
        .map(|l| {
            if l.is_empty() {
                ">".to_owned()
            } else {
                format!("> {l}")
            }
        })
        .collect::<Vec<_>>()
        .join("\n")
}
