//! Reading JSON documents strictly, and quoting document text in messages.
//!
//! Every reader of the engine's formats (`qp/1` here, `mpc-problem/1` in
//! `mpc-qp`, the command line) parses text through [`parse_document`], so
//! that one rule holds everywhere:
//!
//! * **Duplicate keys are refused**, naming the key as a dotted path
//!   (`model.A`): a plain JSON reader keeps the last one silently, even when
//!   the first is the one the author meant.
//! * **Errors name the key.** Invalid JSON (`NaN`, `Infinity`, a number out
//!   of the range of f64 such as `1e999`, a syntax error) is reported with the
//!   dotted path of the value where the reader stopped (`x0[1]`), or
//!   [`DOCUMENT_KEY`] outside every value.
//! * **Messages stay on one line and short.** [`quote`] and [`key_text`]
//!   escape control characters and keep at most [`QUOTE_LIMIT`] characters of
//!   any text taken from a document.
//!
//! Nesting is limited by the JSON reader (128 levels), so no input can
//! exhaust the stack.
//!
//! ```
//! use qp_backends::json::parse_document;
//! let err = parse_document(r#"{"a": {"b": 1, "b": 2}}"#).unwrap_err();
//! assert!(err.to_string().starts_with("a.b: not a valid JSON document: duplicate key"), "{err}");
//! let err = parse_document(r#"{"x0": [0, 1e999]}"#).unwrap_err();
//! assert!(err.to_string().starts_with("x0[1]: not a valid JSON document"), "{err}");
//! ```

use std::fmt;

use serde::de::{DeserializeSeed, Error as _, MapAccess, SeqAccess, Visitor};
use serde_json::{Map, Number, Value};

use crate::error::QpError;

/// The key under which errors about the document as a whole are reported
/// (not JSON, or not an object).
pub const DOCUMENT_KEY: &str = "(document)";

/// The most characters of document text (a value, a key) that a message quotes.
pub const QUOTE_LIMIT: usize = 80;

/// Parses `text` as one JSON value, refusing duplicate keys; an error is a
/// [`QpError::Format`] whose key is the dotted path where the reader stopped
/// (see the module docs).
pub fn parse_document(text: &str) -> Result<Value, QpError> {
    let mut de = serde_json::Deserializer::from_str(text);
    let parsed = Strict
        .deserialize(&mut de)
        .and_then(|v| de.end().map(|()| v));
    parsed.map_err(|e| QpError::Format {
        key: path_at(text, e.line(), e.column()),
        reason: format!("not a valid JSON document: {}", one_line(&e.to_string())),
    })
}

/// `s` in double quotes, control characters escaped, cut after
/// [`QUOTE_LIMIT`] characters (the rest counted): safe to put in a one-line
/// message whatever the document holds.
///
/// ```
/// use qp_backends::json::quote;
/// assert_eq!(quote("line\nbreak"), r#""line\nbreak""#);
/// assert!(quote(&"x".repeat(1000)).ends_with("… (1000 characters)\""));
/// ```
pub fn quote(s: &str) -> String {
    format!("\"{}\"", escaped(s))
}

/// `s` escaped and cut like [`quote`], without the quotes: for a key
/// inside a dotted path.
pub fn key_text(s: &str) -> String {
    escaped(s)
}

fn escaped(s: &str) -> String {
    let mut out = String::new();
    for (count, ch) in s.chars().enumerate() {
        if count == QUOTE_LIMIT {
            let total = s.chars().count();
            out.push_str(&format!("… ({total} characters)"));
            return out;
        }
        match ch {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            c if c.is_control() => out.extend(c.escape_default()),
            c => out.push(c),
        }
    }
    out
}

/// A message on one line: control characters escaped (the JSON reader's
/// messages are, but an error may quote text).
fn one_line(s: &str) -> String {
    s.chars()
        .flat_map(|c| {
            let esc: Vec<char> = if c.is_control() {
                c.escape_default().collect()
            } else {
                vec![c]
            };
            esc
        })
        .collect()
}

/// The seed that builds a [`Value`] and refuses duplicate keys.
struct Strict;

impl<'de> DeserializeSeed<'de> for Strict {
    type Value = Value;
    fn deserialize<D: serde::Deserializer<'de>>(self, d: D) -> Result<Value, D::Error> {
        d.deserialize_any(StrictVisitor)
    }
}

struct StrictVisitor;

impl<'de> Visitor<'de> for StrictVisitor {
    type Value = Value;

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("a JSON value")
    }
    fn visit_bool<E: serde::de::Error>(self, v: bool) -> Result<Value, E> {
        Ok(Value::Bool(v))
    }
    fn visit_i64<E: serde::de::Error>(self, v: i64) -> Result<Value, E> {
        Ok(Value::Number(v.into()))
    }
    fn visit_u64<E: serde::de::Error>(self, v: u64) -> Result<Value, E> {
        Ok(Value::Number(v.into()))
    }
    fn visit_f64<E: serde::de::Error>(self, v: f64) -> Result<Value, E> {
        Number::from_f64(v)
            .map(Value::Number)
            .ok_or_else(|| E::custom(format!("the number {v} is not finite")))
    }
    fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<Value, E> {
        Ok(Value::String(v.to_owned()))
    }
    fn visit_string<E: serde::de::Error>(self, v: String) -> Result<Value, E> {
        Ok(Value::String(v))
    }
    fn visit_unit<E: serde::de::Error>(self) -> Result<Value, E> {
        Ok(Value::Null)
    }
    fn visit_none<E: serde::de::Error>(self) -> Result<Value, E> {
        Ok(Value::Null)
    }
    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Value, A::Error> {
        let mut out = Vec::new();
        while let Some(v) = seq.next_element_seed(Strict)? {
            out.push(v);
        }
        Ok(Value::Array(out))
    }
    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Value, A::Error> {
        let mut out = Map::new();
        while let Some(key) = map.next_key::<String>()? {
            if out.contains_key(&key) {
                return Err(A::Error::custom(format!(
                    "duplicate key {} (each key may appear once in an object)",
                    quote(&key)
                )));
            }
            let v = map.next_value_seed(Strict)?;
            out.insert(key, v);
        }
        Ok(Value::Object(out))
    }
}

/// The dotted path (`model.A[0][1]`) of the innermost value open at the
/// 1-based `line`/`column` (in bytes, as serde_json reports them) of `text`;
/// [`DOCUMENT_KEY`] outside every value. A scan of the text up to that point
/// with an explicit stack: no recursion, no panic on any input. Each key is
/// cut and escaped like [`key_text`], the whole path after 160 characters.
pub fn path_at(text: &str, line: usize, column: usize) -> String {
    enum Frame {
        Object(Option<String>),
        Array(usize),
    }
    let bytes = text.as_bytes();
    let mut start = 0;
    for _ in 1..line {
        match bytes[start..].iter().position(|&b| b == b'\n') {
            Some(i) => start += i + 1,
            None => break,
        }
    }
    let end = start.saturating_add(column).min(bytes.len());
    let mut stack: Vec<Frame> = Vec::new();
    let mut i = 0;
    while i < end {
        match bytes[i] {
            b'{' => stack.push(Frame::Object(None)),
            b'[' => stack.push(Frame::Array(0)),
            b'}' | b']' => {
                stack.pop();
            }
            b',' => match stack.last_mut() {
                Some(Frame::Array(k)) => *k += 1,
                Some(Frame::Object(key)) => *key = None,
                None => {}
            },
            b'"' => {
                let from = i + 1;
                let mut j = from;
                while j < bytes.len() && bytes[j] != b'"' {
                    j += if bytes[j] == b'\\' { 2 } else { 1 };
                }
                let to = j.min(bytes.len());
                if let Some(Frame::Object(key @ None)) = stack.last_mut() {
                    *key = Some(key_text(&String::from_utf8_lossy(&bytes[from..to])));
                }
                i = j;
            }
            _ => {}
        }
        i += 1;
    }
    let mut path = String::new();
    for frame in &stack {
        match frame {
            Frame::Object(Some(key)) => {
                if !path.is_empty() {
                    path.push('.');
                }
                path.push_str(key);
            }
            Frame::Object(None) => break,
            Frame::Array(k) => path.push_str(&format!("[{k}]")),
        }
    }
    if path.is_empty() {
        DOCUMENT_KEY.into()
    } else if path.chars().count() > PATH_LIMIT {
        // a path deeper than any format is garbage: keep its start
        let kept: String = path.chars().take(PATH_LIMIT).collect();
        format!("{kept}… ({} levels)", stack.len())
    } else {
        path
    }
}

/// The most characters of a dotted path a message shows.
const PATH_LIMIT: usize = 2 * QUOTE_LIMIT;

#[cfg(test)]
mod tests {
    use super::*;

    fn key_of(text: &str) -> String {
        match parse_document(text) {
            Err(QpError::Format { key, .. }) => key,
            other => panic!("expected an error for {text}, got {other:?}"),
        }
    }

    #[test]
    fn duplicates_are_refused_at_every_level() {
        assert_eq!(key_of(r#"{"a": 1, "a": 2}"#), "a");
        assert_eq!(key_of(r#"{"m": {"A": [[1]], "B": 2, "A": 3}}"#), "m.A");
        assert_eq!(key_of(r#"{"l": [{"x": 1}, {"y": 1, "y": 1}]}"#), "l[1].y");
        // distinct keys that differ only in escapes are distinct
        assert!(parse_document(r#"{"a": 1, "\u0061b": 2}"#).is_ok());
    }

    #[test]
    fn non_finite_numbers_name_the_key() {
        assert_eq!(key_of(r#"{"x0": [0, 1e999]}"#), "x0[1]");
        assert_eq!(key_of(r#"{"x0": [NaN]}"#), "x0[0]");
        assert_eq!(key_of(r#"{"c": Infinity}"#), "c");
        assert_eq!(key_of("not json"), DOCUMENT_KEY);
        assert_eq!(key_of("{} trailing"), DOCUMENT_KEY);
    }

    #[test]
    fn parses_what_serde_json_parses() {
        let text = r#"{"a": [1, -2, 3.5, null, true, "s"], "b": {"c": {}}}"#;
        let strict = parse_document(text).unwrap();
        let plain: Value = serde_json::from_str(text).unwrap();
        assert_eq!(strict, plain);
    }

    #[test]
    fn quoting_is_one_line_and_short() {
        let q = quote("a\nb\tc\u{7}");
        assert!(
            !q.contains('\n') && !q.contains('\t') && !q.contains('\u{7}'),
            "{q}"
        );
        let long = quote(&"é".repeat(10_000_000));
        assert!(long.chars().count() < 120, "{}", long.len());
        // a deep document is an error, not a stack overflow
        let deep = "[".repeat(100_000);
        assert!(parse_document(&deep).is_err());
        // a newline inside a key stays escaped in the path
        let key = key_of("{\"a\\nb\": {\"c\": 1, \"c\": 2}}");
        assert!(!key.contains('\n'), "{key}");
    }
}
