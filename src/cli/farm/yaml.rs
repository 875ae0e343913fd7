//! A small block-style YAML writer: the job template's YAML form, written from its JSON
//! document (which serde_json writes from the typed structs), so the two forms cannot say
//! different things.
//!
//! The JSON is read back into a [`Node`], which keeps each object's members in the order the
//! document has them (serde_json's own `Value` sorts them, unless a feature that brings a
//! further crate is on), and written in block style. Every string is a double-quoted scalar,
//! and mapping keys are plain only when they are identifiers that YAML 1.1 reads as strings
//! (PyYAML, which openjd-cli uses, is YAML 1.1: there `yes`, `on` or `null` unquoted are not
//! strings). Escapes are the ones JSON and YAML share (`\"`, `\\`, `\n`, `\r`, `\t`,
//! `\uXXXX`), used for every control character and for the characters YAML 1.1 reads as line
//! breaks inside a scalar (U+2028, U+2029), which would otherwise be folded into spaces;
//! everything else is written as itself (UTF-8).
//!
//! Numbers are written as JSON writes them. The templates hold only integers, which read the
//! same in both; a float such as `1e300` would be a string to a YAML 1.1 reader.

use std::fmt::{self, Write as _};

use serde::de::{Deserialize, Deserializer, MapAccess, SeqAccess, Visitor};
use serde_json::Number;

/// A JSON value, its objects' members in document order.
#[derive(Debug, PartialEq)]
pub enum Node {
    Null,
    Bool(bool),
    Number(Number),
    String(String),
    Array(Vec<Node>),
    Object(Vec<(String, Node)>),
}

/// The JSON document `json` as a YAML document (block style, two-space indents, a final
/// newline).
pub fn from_json(json: &str) -> serde_json::Result<String> {
    Ok(to_yaml(&serde_json::from_str(json)?))
}

/// `node` as a YAML document.
pub fn to_yaml(node: &Node) -> String {
    let mut out = String::new();
    match node {
        Node::Object(m) if !m.is_empty() => mapping(&mut out, m, 0, false),
        Node::Array(a) if !a.is_empty() => sequence(&mut out, a, 0, false),
        v => {
            out.push_str(&scalar(v));
            out.push('\n');
        }
    }
    out
}

/// A mapping's entries at `indent`; `inline` when its first line continues a `- ` already
/// written.
fn mapping(out: &mut String, m: &[(String, Node)], indent: usize, inline: bool) {
    for (i, (k, v)) in m.iter().enumerate() {
        if i > 0 || !inline {
            pad(out, indent);
        }
        out.push_str(&key(k));
        out.push(':');
        match v {
            Node::Object(m) if !m.is_empty() => {
                out.push('\n');
                mapping(out, m, indent + 2, false);
            }
            Node::Array(a) if !a.is_empty() => {
                out.push('\n');
                sequence(out, a, indent + 2, false);
            }
            v => {
                out.push(' ');
                out.push_str(&scalar(v));
                out.push('\n');
            }
        }
    }
}

/// A sequence's items at `indent` (`- ITEM`); `inline` as for [`mapping`].
fn sequence(out: &mut String, a: &[Node], indent: usize, inline: bool) {
    for (i, v) in a.iter().enumerate() {
        if i > 0 || !inline {
            pad(out, indent);
        }
        out.push_str("- ");
        match v {
            // A mapping's or a sequence's first line goes beside its dash, the rest under it.
            Node::Object(m) if !m.is_empty() => mapping(out, m, indent + 2, true),
            Node::Array(a) if !a.is_empty() => sequence(out, a, indent + 2, true),
            v => {
                out.push_str(&scalar(v));
                out.push('\n');
            }
        }
    }
}

fn pad(out: &mut String, indent: usize) {
    out.extend(std::iter::repeat_n(' ', indent));
}

/// A scalar, or an empty collection in flow style.
fn scalar(v: &Node) -> String {
    match v {
        Node::Null => "null".into(),
        Node::Bool(b) => b.to_string(),
        Node::Number(n) => n.to_string(),
        Node::String(s) => quoted(s),
        Node::Array(_) => "[]".into(),
        Node::Object(_) => "{}".into(),
    }
}

/// A mapping key: plain when it is an identifier YAML 1.1 reads as that string, else quoted.
fn key(k: &str) -> String {
    const SPECIAL: [&str; 11] = [
        "y", "n", "yes", "no", "on", "off", "true", "false", "null", "nan", "inf",
    ];
    let identifier = k.chars().next().is_some_and(|c| c.is_ascii_alphabetic())
        && k.chars().all(|c| c.is_ascii_alphanumeric() || c == '_');
    if identifier && !SPECIAL.contains(&k.to_ascii_lowercase().as_str()) {
        k.to_string()
    } else {
        quoted(k)
    }
}

/// `s` as a YAML double-quoted scalar, with escapes JSON reads alike.
pub fn quoted(s: &str) -> String {
    let mut out = String::with_capacity(s.len() + 2);
    out.push('"');
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            '\n' => out.push_str("\\n"),
            '\r' => out.push_str("\\r"),
            '\t' => out.push_str("\\t"),
            // Control characters (C0, DEL, C1: NEL is a line break to YAML), the Unicode line
            // and paragraph separators, the byte-order mark and the two non-characters YAML
            // does not allow as text.
            c if c.is_control()
                || matches!(
                    c,
                    '\u{2028}' | '\u{2029}' | '\u{feff}' | '\u{fffe}' | '\u{ffff}'
                ) =>
            {
                let _ = write!(out, "\\u{:04X}", c as u32);
            }
            c => out.push(c),
        }
    }
    out.push('"');
    out
}

impl<'de> Deserialize<'de> for Node {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Node, D::Error> {
        d.deserialize_any(NodeVisitor)
    }
}

struct NodeVisitor;

impl<'de> Visitor<'de> for NodeVisitor {
    type Value = Node;

    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("a JSON value")
    }
    fn visit_unit<E>(self) -> Result<Node, E> {
        Ok(Node::Null)
    }
    fn visit_bool<E>(self, b: bool) -> Result<Node, E> {
        Ok(Node::Bool(b))
    }
    fn visit_i64<E>(self, n: i64) -> Result<Node, E> {
        Ok(Node::Number(n.into()))
    }
    fn visit_u64<E>(self, n: u64) -> Result<Node, E> {
        Ok(Node::Number(n.into()))
    }
    fn visit_f64<E: serde::de::Error>(self, x: f64) -> Result<Node, E> {
        Number::from_f64(x)
            .map(Node::Number)
            .ok_or_else(|| E::custom("a number that is not finite"))
    }
    fn visit_str<E>(self, s: &str) -> Result<Node, E> {
        Ok(Node::String(s.to_string()))
    }
    fn visit_string<E>(self, s: String) -> Result<Node, E> {
        Ok(Node::String(s))
    }
    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Node, A::Error> {
        let mut items = vec![];
        while let Some(item) = seq.next_element()? {
            items.push(item);
        }
        Ok(Node::Array(items))
    }
    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Node, A::Error> {
        let mut members = vec![];
        while let Some(member) = map.next_entry()? {
            members.push(member);
        }
        Ok(Node::Object(members))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn block_style_in_document_order_with_every_string_double_quoted() {
        let json = r#"{
            "name": "a \"b\" \\ ü",
            "count": 3,
            "list": ["x", 1],
            "steps": [{"name": "s", "args": ["-a", "b"], "inner": {"k": true}}],
            "empty": [],
            "on": null
        }"#;
        let expected = "name: \"a \\\"b\\\" \\\\ ü\"\n\
                        count: 3\n\
                        list:\n  - \"x\"\n  - 1\n\
                        steps:\n  - name: \"s\"\n    args:\n      - \"-a\"\n      - \"b\"\n    \
                        inner:\n      k: true\n\
                        empty: []\n\
                        \"on\": null\n";
        assert_eq!(from_json(json).unwrap(), expected);
    }

    #[test]
    fn control_characters_and_line_separators_are_escaped() {
        assert_eq!(
            quoted("a\tb\u{7}c\u{85}d\u{2028}e"),
            "\"a\\tb\\u0007c\\u0085d\\u2028e\""
        );
        // A sequence of sequences: the inner one's first item beside the dash.
        assert_eq!(
            from_json(r#"[["a", "b"], []]"#).unwrap(),
            "- - \"a\"\n  - \"b\"\n- []\n"
        );
    }
}
