//! The chat request and response of the OpenAI wire format, reduced to what bloxnet
//! uses: text and image parts, temperature, max_tokens, seed; answer text and usage.

use crate::error::WireError;
use base64::Engine;
use serde::{Deserialize, Serialize};
use serde_json::{Map, Value, json};

/// Who speaks a message.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Role {
    System,
    User,
    Assistant,
}

/// A piece of a message: text, or an image given as a URL (we always send PNG data URLs).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum ContentPart {
    Text { text: String },
    ImageUrl { image_url: ImageUrl },
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ImageUrl {
    pub url: String,
}

impl ContentPart {
    pub fn text(t: impl Into<String>) -> ContentPart {
        ContentPart::Text { text: t.into() }
    }
    /// A PNG as a `data:image/png;base64,...` URL.
    pub fn png(png: &[u8]) -> ContentPart {
        ContentPart::ImageUrl {
            image_url: ImageUrl {
                url: png_data_url(png),
            },
        }
    }
}

/// `data:image/png;base64,...` for the given PNG bytes.
pub fn png_data_url(png: &[u8]) -> String {
    format!(
        "data:image/png;base64,{}",
        base64::engine::general_purpose::STANDARD.encode(png)
    )
}

/// The bytes of a base64 data URL, if `url` is one.
pub fn decode_data_url(url: &str) -> Option<(String, Vec<u8>)> {
    let rest = url.strip_prefix("data:")?;
    let (mime, data) = rest.split_once(";base64,")?;
    let bytes = base64::engine::general_purpose::STANDARD
        .decode(data)
        .ok()?;
    Some((mime.to_owned(), bytes))
}

/// One message of a conversation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Message {
    pub role: Role,
    pub content: Vec<ContentPart>,
}

impl Message {
    pub fn new(role: Role, content: Vec<ContentPart>) -> Message {
        Message { role, content }
    }
    pub fn system(text: impl Into<String>) -> Message {
        Message::new(Role::System, vec![ContentPart::text(text)])
    }
    pub fn user(text: impl Into<String>) -> Message {
        Message::new(Role::User, vec![ContentPart::text(text)])
    }
    pub fn assistant(text: impl Into<String>) -> Message {
        Message::new(Role::Assistant, vec![ContentPart::text(text)])
    }
    /// A user message: the text, then the images (PNG bytes) in order.
    pub fn user_with_images(text: impl Into<String>, pngs: &[&[u8]]) -> Message {
        let mut content = vec![ContentPart::text(text)];
        content.extend(pngs.iter().map(|p| ContentPart::png(p)));
        Message::new(Role::User, content)
    }
    /// All text parts joined by newlines.
    pub fn text(&self) -> String {
        self.content
            .iter()
            .filter_map(|p| match p {
                ContentPart::Text { text } => Some(text.as_str()),
                ContentPart::ImageUrl { .. } => None,
            })
            .collect::<Vec<_>>()
            .join("\n")
    }
    pub fn image_count(&self) -> usize {
        self.content
            .iter()
            .filter(|p| matches!(p, ContentPart::ImageUrl { .. }))
            .count()
    }
    /// Wire form: plain string content when the message is one text part (what every
    /// OpenAI-compatible server accepts), else the list of parts.
    fn to_wire(&self) -> Value {
        let content = match self.content.as_slice() {
            [ContentPart::Text { text }] => Value::String(text.clone()),
            parts => serde_json::to_value(parts).expect("parts serialise"),
        };
        json!({"role": self.role, "content": content})
    }
}

/// A chat-completion request.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ChatRequest {
    pub model: String,
    pub messages: Vec<Message>,
    pub temperature: f64,
    pub max_tokens: u32,
    /// Sampling seed (OpenAI's best-effort determinism). bloxnet gives each candidate
    /// its own, so candidates with equal prompts are distinct requests (and cache keys).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seed: Option<u64>,
}

impl ChatRequest {
    pub fn new(model: impl Into<String>, messages: Vec<Message>) -> ChatRequest {
        ChatRequest {
            model: model.into(),
            messages,
            temperature: 0.0,
            max_tokens: 4096,
            seed: None,
        }
    }
    pub fn temperature(mut self, t: f64) -> ChatRequest {
        self.temperature = t;
        self
    }
    pub fn max_tokens(mut self, n: u32) -> ChatRequest {
        self.max_tokens = n;
        self
    }
    pub fn seed(mut self, s: Option<u64>) -> ChatRequest {
        self.seed = s;
        self
    }
    /// The JSON body sent to `/chat/completions`.
    pub fn to_wire(&self) -> Value {
        let mut m = Map::new();
        m.insert("model".into(), json!(self.model));
        m.insert(
            "messages".into(),
            Value::Array(self.messages.iter().map(Message::to_wire).collect()),
        );
        m.insert("temperature".into(), json!(self.temperature));
        m.insert("max_tokens".into(), json!(self.max_tokens));
        if let Some(s) = self.seed {
            m.insert("seed".into(), json!(s));
        }
        Value::Object(m)
    }
}

/// Token counts reported by the server (0 when it reports none).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Usage {
    pub prompt_tokens: u64,
    pub completion_tokens: u64,
}

impl Usage {
    pub fn total(&self) -> u64 {
        self.prompt_tokens + self.completion_tokens
    }
    pub fn add(&mut self, o: Usage) {
        self.prompt_tokens += o.prompt_tokens;
        self.completion_tokens += o.completion_tokens;
    }
}

/// The answer to a [`ChatRequest`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ChatResponse {
    /// The assistant's text (first choice).
    pub text: String,
    pub usage: Usage,
    /// Model name the server reported.
    #[serde(default)]
    pub model: Option<String>,
    #[serde(default)]
    pub finish_reason: Option<String>,
    /// True when served from the cache (no HTTP request made).
    #[serde(default)]
    pub cached: bool,
    /// HTTP attempts this answer took (0 from the cache).
    #[serde(default)]
    pub attempts: u32,
}

impl ChatResponse {
    /// Reads an OpenAI chat-completion body; `Err` says what is missing.
    pub fn from_wire(body: &Value) -> Result<ChatResponse, WireError> {
        let choice = body
            .get("choices")
            .and_then(|c| c.get(0))
            .ok_or(WireError::NoChoice)?;
        let msg = choice.get("message").ok_or(WireError::NoMessage)?;
        let text = match msg.get("content") {
            Some(Value::String(s)) => s.clone(),
            // Some servers answer with a list of parts.
            Some(Value::Array(parts)) => parts
                .iter()
                .filter_map(|p| p.get("text").and_then(Value::as_str))
                .collect::<Vec<_>>()
                .join(""),
            Some(Value::Null) | None => {
                return Err(WireError::NoContent);
            }
            Some(_) => return Err(WireError::ContentNotText),
        };
        let usage = body
            .get("usage")
            .map(|u| Usage {
                prompt_tokens: u.get("prompt_tokens").and_then(Value::as_u64).unwrap_or(0),
                completion_tokens: u
                    .get("completion_tokens")
                    .and_then(Value::as_u64)
                    .unwrap_or(0),
            })
            .unwrap_or_default();
        Ok(ChatResponse {
            text,
            usage,
            model: body.get("model").and_then(Value::as_str).map(str::to_owned),
            finish_reason: choice
                .get("finish_reason")
                .and_then(Value::as_str)
                .map(str::to_owned),
            cached: false,
            attempts: 0,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wire_form_has_image_parts_as_data_urls() {
        let r = ChatRequest::new(
            "m",
            vec![
                Message::system("s"),
                Message::user_with_images("look", &[&[1u8, 2, 3]]),
            ],
        )
        .temperature(0.5)
        .seed(Some(7));
        let w = r.to_wire();
        assert_eq!(w["messages"][0]["content"], "s");
        assert_eq!(w["messages"][1]["content"][0]["type"], "text");
        assert_eq!(w["messages"][1]["content"][1]["type"], "image_url");
        let url = w["messages"][1]["content"][1]["image_url"]["url"]
            .as_str()
            .unwrap();
        assert!(url.starts_with("data:image/png;base64,"));
        assert_eq!(decode_data_url(url).unwrap().1, vec![1, 2, 3]);
        assert_eq!(w["temperature"], 0.5);
        assert_eq!(w["seed"], 7);
    }

    #[test]
    fn reads_answers_and_says_what_is_missing() {
        let ok = json!({"model": "x", "choices": [{"message": {"content": "hi"}, "finish_reason": "stop"}],
                        "usage": {"prompt_tokens": 3, "completion_tokens": 2}});
        let r = ChatResponse::from_wire(&ok).unwrap();
        assert_eq!((r.text.as_str(), r.usage.total()), ("hi", 5));
        assert!(ChatResponse::from_wire(&json!({"choices": []})).is_err());
        assert!(ChatResponse::from_wire(&json!({"choices": [{"message": {}}]})).is_err());
    }
}
