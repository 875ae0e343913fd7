//! File-name patterns: output and preview patterns (`{shot}`, `{frame:04}`), and a world
//! sequence's `{frame}` pattern.

use std::path::Path;

use crate::io::image_file::Format;

/// Checks a world sequence's file pattern: `{frame}` or `{frame:NN}` and nothing else in
/// braces.
pub(super) fn check_sequence_pattern(p: &str) -> std::result::Result<(), String> {
    if !p.contains("{frame") {
        return Err(format!(
            "world path {p:?} has braces but no {{frame}} or {{frame:04}}"
        ));
    }
    let mut rest = p;
    while let Some(i) = rest.find('{') {
        let end = rest[i..]
            .find('}')
            .ok_or_else(|| format!("world path {p:?} has an unclosed '{{'"))?;
        let tok = &rest[i + 1..i + end];
        let ok = tok == "frame"
            || tok.strip_prefix("frame:").is_some_and(|w| {
                !w.is_empty() && w.len() <= 2 && w.chars().all(|c| c.is_ascii_digit())
            });
        if !ok {
            return Err(format!(
                "world path {p:?}: unknown placeholder {{{tok}}} (expected {{frame}} or {{frame:04}})"
            ));
        }
        rest = &rest[i + end + 1..];
    }
    Ok(())
}

/// Checks an output pattern: a known image extension (PNG only for previews) and a frame
/// placeholder when there is more than one frame.
pub(super) fn check_pattern(p: &str, many: bool, preview: bool) -> std::result::Result<(), String> {
    let fmt = Format::of_path(Path::new(p))
        .map_err(|_| format!("output pattern {p:?} must end in .exr, .hdr or .png"))?;
    if preview && !matches!(fmt, Format::Png | Format::Jpeg) {
        return Err(format!("preview pattern {p:?} must end in .png or .jpg"));
    }
    if fmt == Format::Jpeg && !preview {
        return Err(format!(
            "output pattern {p:?}: JPEG is for previews; use .exr"
        ));
    }
    if many && !p.contains("{frame") {
        return Err(format!(
            "output pattern {p:?} has no {{frame}} or {{frame:04}}, so frames would overwrite each other"
        ));
    }
    let mut rest = p;
    while let Some(i) = rest.find('{') {
        let end = rest[i..]
            .find('}')
            .ok_or_else(|| format!("output pattern {p:?} has an unclosed '{{'"))?;
        let tok = &rest[i + 1..i + end];
        let ok = tok == "shot"
            || tok == "frame"
            || tok.strip_prefix("frame:").is_some_and(|w| {
                !w.is_empty() && w.len() <= 2 && w.chars().all(|c| c.is_ascii_digit())
            });
        if !ok {
            return Err(format!(
                "output pattern {p:?}: unknown placeholder {{{tok}}} (expected {{shot}}, {{frame}} or {{frame:04}})"
            ));
        }
        rest = &rest[i + end + 1..];
    }
    Ok(())
}

/// Expands `{shot}`, `{frame}` and `{frame:0N}` in a checked pattern.
pub fn expand_pattern(p: &str, shot: &str, frame: i64) -> String {
    let mut out = String::new();
    let mut rest = p;
    while let Some(i) = rest.find('{') {
        out.push_str(&rest[..i]);
        let end = rest[i..].find('}').map_or(rest.len() - i, |e| e);
        let tok = &rest[i + 1..i + end];
        if tok == "shot" {
            out.push_str(shot);
        } else if tok == "frame" {
            out.push_str(&frame.to_string());
        } else if let Some(w) = tok.strip_prefix("frame:") {
            let width: usize = w.parse().unwrap_or(0);
            out.push_str(&format!("{frame:0width$}"));
        }
        rest = &rest[(i + end + 1).min(rest.len())..];
    }
    out.push_str(rest);
    out
}
