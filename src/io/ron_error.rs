//! RON parse errors in the words of a shot file: the field the error is in (`camera.keys.yaw`)
//! and what it accepts, instead of serde's and ron's words for Rust types ("Expected float",
//! "Integer is out of bounds", "in enum `KeyInterp`", "in `Entry`").

use std::path::Path;

use crate::error::Error;

/// The error at `e`'s place in `text` (the file at `path`), said in the shot file's terms.
pub fn ron_error(path: &Path, text: &str, e: &ron::error::SpannedError) -> Error {
    let (line, col) = (e.span.start.line, e.span.start.col);
    let offset = offset_of(text, line, col);
    let fields = fields_at(text, offset);
    Error::Shot {
        path: path.to_path_buf(),
        line,
        col,
        msg: message(&e.code, text, offset, &fields),
    }
}

/// The byte offset of 1-based `line` and `col` (in characters), clamped to the text.
fn offset_of(text: &str, line: usize, col: usize) -> usize {
    let start: usize = text
        .split_inclusive('\n')
        .take(line.saturating_sub(1))
        .map(str::len)
        .sum();
    let rest = &text[start.min(text.len())..];
    start
        + rest
            .char_indices()
            .nth(col.saturating_sub(1))
            .map_or(rest.len(), |(i, _)| i)
}

/// Where `offset` lies in the RON structure: the fields of the groups around it, outermost
/// first, and the field whose value it is in, if any (`(["camera", "keys"], Some("yaw"))`).
/// Strings and comments are skipped, so a colon or a bracket in them does not count.
fn fields_at(text: &str, offset: usize) -> (Vec<Option<String>>, Option<String>) {
    let bytes = text.as_bytes();
    let end = offset.min(bytes.len());
    let mut groups: Vec<Option<String>> = vec![];
    let mut pending: Option<String> = None;
    let mut i = 0;
    while i < end {
        let c = bytes[i];
        match c {
            b'/' if bytes.get(i + 1) == Some(&b'/') => {
                while i < end && bytes[i] != b'\n' {
                    i += 1;
                }
                continue;
            }
            b'/' if bytes.get(i + 1) == Some(&b'*') => {
                i += 2;
                while i + 1 < end && !(bytes[i] == b'*' && bytes[i + 1] == b'/') {
                    i += 1;
                }
                i += 2;
                continue;
            }
            b'"' => {
                i += 1;
                while i < end && bytes[i] != b'"' {
                    i += if bytes[i] == b'\\' { 2 } else { 1 };
                }
            }
            b'(' | b'[' | b'{' => groups.push(pending.take()),
            b')' | b']' | b'}' => {
                groups.pop();
                pending = None;
            }
            b',' => pending = None,
            c if c.is_ascii_alphabetic() || c == b'_' => {
                let start = i;
                while i < end && (bytes[i].is_ascii_alphanumeric() || bytes[i] == b'_') {
                    i += 1;
                }
                let word = &text[start..i];
                let mut j = i;
                while j < bytes.len() && bytes[j].is_ascii_whitespace() {
                    j += 1;
                }
                if bytes.get(j) == Some(&b':') && j < end {
                    pending = Some(word.to_string());
                    i = j + 1;
                }
                continue;
            }
            _ => {}
        }
        i += 1;
    }
    (groups, pending)
}

/// `groups` and `field` as a dotted path (`camera.keys.yaw`), or `None` at the top level.
fn path_of(groups: &[Option<String>], field: Option<&String>) -> Option<String> {
    let names: Vec<&str> = groups
        .iter()
        .flatten()
        .chain(field)
        .map(String::as_str)
        .collect();
    (!names.is_empty()).then(|| names.join("."))
}

/// Names as a user writes them: ron shows names that are not plain identifiers as raw ones
/// (`r#half-cube`).
fn plain(name: &str) -> &str {
    name.strip_prefix("r#").unwrap_or(name)
}

/// `a`, `a or b`, `a, b or c`.
fn one_of(names: &[&str]) -> String {
    let names: Vec<String> = names.iter().map(|n| format!("`{}`", plain(n))).collect();
    match names.as_slice() {
        [] => "nothing".into(),
        [a] => a.clone(),
        [rest @ .., last] => format!("{} or {last}", rest.join(", ")),
    }
}

/// The token at `offset` (ron's errors point where the value's parse began, before its
/// whitespace; a sign just before it is part of it), for quoting what was found.
fn token_at(text: &str, offset: usize) -> &str {
    let offset = offset.min(text.len());
    let signed = if text[..offset].ends_with('-') {
        offset - 1
    } else {
        offset
    };
    let rest = text[signed..].trim_start();
    let end = rest
        .find(|c: char| c.is_whitespace() || matches!(c, ',' | ')' | ']' | '}'))
        .unwrap_or(rest.len());
    &rest[..end]
}

/// " in camera.keys", or " in the Shot(...)" for the file's own struct (named as the file
/// names it), or nothing.
fn in_group(within: Option<String>, outer: &Option<String>) -> String {
    match (within, outer.as_deref()) {
        (Some(w), _) => format!(" in {w}"),
        (None, Some(o @ ("Shot" | "Sequence"))) => format!(" in the {o}(...)"),
        (None, _) => String::new(),
    }
}

fn message(
    code: &ron::Error,
    text: &str,
    offset: usize,
    (groups, field): &(Vec<Option<String>>, Option<String>),
) -> String {
    use ron::Error as E;
    let value = path_of(groups, field.as_ref());
    let here = |what: String| match &value {
        Some(p) => format!("{p}: {what}"),
        None => what,
    };
    // Of a field name: the group it is in.
    let within = path_of(groups, None);
    let found = token_at(text, offset);
    match code {
        E::ExpectedFloat => here(format!("expected a number, found `{found}`")),
        E::ExpectedInteger => here(format!("expected a whole number, found `{found}`")),
        E::IntegerOutOfBounds => here(format!(
            "{found} is out of range for a whole number here (negative, or too large)",
        )),
        E::InvalidIntegerDigit { .. } => here(format!("`{found}` is not a whole number")),
        E::ExpectedComma if found.starts_with('.') => here(
            "expected a whole number, found a decimal point (give this value without one)".into(),
        ),
        E::ExpectedBoolean => here(format!("expected true or false, found `{found}`")),
        E::ExpectedString | E::ExpectedStringEnd => {
            here(format!("expected text in double quotes, found `{found}`"))
        }
        E::NoSuchEnumVariant {
            expected, found, ..
        } => here(format!(
            "`{}` is not one of the choices: {}",
            plain(found),
            one_of(expected)
        )),
        E::InvalidIdentifier(s) | E::SuggestRawIdentifier(s) => {
            here(format!("`{}` is not a name this field takes", plain(s)))
        }
        E::NoSuchStructField {
            expected,
            found,
            outer,
        } => format!(
            "unknown field `{}`{}: the fields here are {}",
            plain(found),
            in_group(within, outer),
            one_of(expected)
        ),
        E::MissingStructField { field, outer } => format!(
            "missing field `{}`{}",
            plain(field),
            in_group(within, outer)
        ),
        E::DuplicateStructField { field, outer } => format!(
            "field `{}` is given twice{}",
            plain(field),
            in_group(within, outer)
        ),
        E::ExpectedDifferentStructName { expected, found } => format!(
            "this file is a `{}(...)`, where a `{}(...)` is wanted",
            plain(found),
            plain(expected)
        ),
        E::InvalidValueForType { expected, found } => {
            here(format!("expected {expected}, found {found}"))
        }
        E::ExpectedDifferentLength { expected, found } => {
            here(format!("expected {expected}, found {found} values"))
        }
        E::Message(m) => here(m.clone()),
        other => here(other.to_string()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fields_are_found_through_groups_strings_and_comments() {
        let text = "Shot(\n  name: \"a: (b\", // c: [d\n  camera: (keys: [(frame: 1, yaw: X)]),\n)";
        let at = text.find('X').unwrap();
        let (groups, field) = fields_at(text, at);
        assert_eq!(
            path_of(&groups, field.as_ref()).as_deref(),
            Some("camera.keys.yaw")
        );
        let at = text.find("frame").unwrap();
        let (groups, field) = fields_at(text, at);
        assert_eq!(path_of(&groups, None).as_deref(), Some("camera.keys"));
        assert_eq!(field, None);
    }

    #[test]
    fn offsets_count_characters() {
        let text = "ab\nçé: x\n";
        assert_eq!(&text[offset_of(text, 2, 5)..], "x\n");
        assert_eq!(offset_of(text, 9, 1), text.len());
    }
}
