//! Where a value stands in the shot text: the line and column errors found after parsing
//! point at (a field's name, a list's n-th entry), found outside strings and comments.

/// The 1-based line and column of byte `offset` in `text`.
pub(super) fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    // Columns count characters, as RON's own errors do.
    let col = before[before.rfind('\n').map_or(0, |i| i + 1)..]
        .chars()
        .count()
        + 1;
    (line, col)
}

/// Byte offsets where `field` is used as a field or variant name: a whole word followed by
/// `:` or `(`, outside strings and `//` comments, so the same word in a name, a pattern or a
/// comment does not count.
pub(super) fn field_offsets<'a>(text: &'a str, field: &'a str) -> impl Iterator<Item = usize> + 'a {
    let is_word = |c: char| c.is_alphanumeric() || c == '_';
    text.match_indices(field).map(|(i, _)| i).filter(move |&i| {
        let line = &text[text[..i].rfind('\n').map_or(0, |j| j + 1)..i];
        let before = text[..i].chars().next_back();
        let after = text[i + field.len()..].trim_start().chars().next();
        !before.is_some_and(is_word)
            && !line.contains("//")
            && line.matches('"').count().is_multiple_of(2)
            && matches!(after, Some(':' | '('))
    })
}

/// The place of the first occurrence of `needle` after the field name `field`, or of the
/// field itself; (1, 1) if neither is found.
pub(super) fn place_of(text: &str, field: &str, needle: &str) -> (usize, usize) {
    let start = field_offsets(text, field).next().unwrap_or(0);
    match text[start..].find(needle) {
        Some(i) => line_col(text, start + i),
        None => line_col(text, start),
    }
}

/// Byte offset of the `i`-th object's `name` field (each object has exactly one), or of the
/// `objects` field when it cannot be found.
pub(super) fn object_start(text: &str, start: usize, i: usize) -> usize {
    field_offsets(text, "name")
        .filter(|&at| at > start)
        .nth(i)
        .unwrap_or(start)
}

/// The byte offset of a `Scene` world's `objects` field: the first after the `Scene(` that
/// follows the `world` field.
pub(super) fn scene_objects_field(text: &str) -> Option<usize> {
    let world = field_offsets(text, "world").next()?;
    let scene = world + text[world..].find("Scene")?;
    field_offsets(text, "objects").find(|&at| at > scene)
}

/// The place of the first `field` after byte `start`, or of `start` itself.
/// The byte offset of the `i`-th light's variant name after the `lights` field (the field
/// itself when it is not found).
pub(super) fn nth_light_start(text: &str, i: usize) -> usize {
    let start = field_offsets(text, "lights").next().unwrap_or(0);
    let rest = &text[start..];
    let mut found = (0..rest.len())
        .filter(|&k| {
            let r = &rest[k..];
            let boundary = k == 0 || !rest.as_bytes()[k - 1].is_ascii_alphanumeric();
            boundary && (r.starts_with("Point") || r.starts_with("Directional"))
        })
        .map(|k| start + k);
    found.nth(i).unwrap_or(start)
}

pub(super) fn place_after(text: &str, start: usize, field: &str) -> (usize, usize) {
    let at = field_offsets(text, field)
        .find(|&at| at >= start)
        .unwrap_or(start);
    line_col(text, at)
}

/// Place of the `i`-th `frame:` field in the text, for key errors.
pub(super) fn nth_key_place(text: &str, i: usize) -> (usize, usize) {
    let camera = field_offsets(text, "camera").next().unwrap_or(0);
    let start = field_offsets(text, "keys")
        .find(|&k| k > camera)
        .unwrap_or(0);
    match field_offsets(text, "frame").filter(|&at| at > start).nth(i) {
        Some(at) => line_col(text, at),
        None => line_col(text, start),
    }
}
