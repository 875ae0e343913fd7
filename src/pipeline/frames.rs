//! Frame range expressions: `12`, `1-100`, `1-100:5` (every fifth), `1-10,20-30`.

use crate::error::{Error, Result};

/// The frame numbers a render writes: 0 to `i32::MAX`. They name the output files, where a
/// frame below 0 would read `base.-001.exr` and sort out of order, and each EXR frame
/// carries its number as OpenEXR's 32-bit integer.
pub const FRAME_NUMBERS: std::ops::RangeInclusive<i64> = 0..=i32::MAX as i64;

/// Why frame `f` cannot be rendered when it is outside [`FRAME_NUMBERS`].
pub fn frame_number_error(f: i64) -> Option<String> {
    (!FRAME_NUMBERS.contains(&f)).then(|| {
        format!(
            "frame {f} is not from {} to {}: frames number output files, where a frame below 0 \
             would name base.-001.exr, and EXR frames hold their number as a 32-bit integer",
            FRAME_NUMBERS.start(),
            FRAME_NUMBERS.end()
        )
    })
}

/// Largest number of frames one expression may name.
pub const MAX_FRAMES: usize = 1_000_000;

/// Parses a range expression into sorted, de-duplicated frame numbers.
pub fn parse_frames(s: &str) -> Result<Vec<i64>> {
    let bad = |part: &str, why: &str| {
        Error::invalid(format!(
            "frame range {s:?}: {part:?} {why} (expected e.g. 12, 1-100, 1-100:5 or 1-10,20-30)"
        ))
    };
    let mut frames = Vec::new();
    for part in s.split(',').map(str::trim) {
        if part.is_empty() {
            return Err(bad(part, "is empty"));
        }
        let (range, step) = match part.split_once(':') {
            Some((r, st)) => {
                let step: i64 = st.trim().parse().map_err(|_| bad(part, "has a bad step"))?;
                if step <= 0 {
                    return Err(bad(part, "needs a positive step"));
                }
                (r.trim(), step)
            }
            None => (part, 1),
        };
        if range.is_empty() {
            return Err(bad(part, "has no frames"));
        }
        // A leading '-' is a negative number, so split on the first '-' after position 0.
        let split = range[1..].find('-').map(|i| i + 1);
        let (a, b) = match split {
            Some(i) => (&range[..i], &range[i + 1..]),
            None => (range, range),
        };
        let a: i64 = a
            .trim()
            .parse()
            .map_err(|_| bad(part, "has a bad first frame"))?;
        let b: i64 = b
            .trim()
            .parse()
            .map_err(|_| bad(part, "has a bad last frame"))?;
        if a > b {
            return Err(bad(part, "runs backwards"));
        }
        let count = (b as i128 - a as i128) / step as i128 + 1;
        if frames.len() as i128 + count > MAX_FRAMES as i128 {
            return Err(bad(part, "names too many frames"));
        }
        frames.extend((a..=b).step_by(step as usize));
    }
    frames.sort_unstable();
    frames.dedup();
    Ok(frames)
}

/// Sorted frames as the shortest range expression [`parse_frames`] reads back: runs of
/// consecutive frames as `a-b`, single frames alone (`1-12,14,20-21`).
pub fn format_frames(frames: &[i64]) -> String {
    let mut parts: Vec<String> = vec![];
    let mut i = 0;
    while i < frames.len() {
        let mut j = i;
        while j + 1 < frames.len() && frames[j + 1] == frames[j] + 1 {
            j += 1;
        }
        parts.push(if j == i {
            frames[i].to_string()
        } else {
            format!("{}-{}", frames[i], frames[j])
        });
        i = j + 1;
    }
    parts.join(",")
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Formatting is the inverse of parsing, on random sets with runs, gaps and negative
    /// frames; runs are written as ranges.
    #[test]
    fn formatted_frames_parse_back() {
        let mut rng = crate::math::Rng(3);
        for _ in 0..500 {
            let mut frames: Vec<i64> = (0..rng.next_f64().mul_add(40.0, 1.0) as usize)
                .map(|_| (rng.next_f64() * 60.0) as i64 - 20)
                .collect();
            frames.sort_unstable();
            frames.dedup();
            let text = format_frames(&frames);
            assert_eq!(parse_frames(&text).unwrap(), frames, "{text}");
        }
        assert_eq!(format_frames(&[1, 2, 3, 5, 7, 8]), "1-3,5,7-8");
        assert_eq!(format_frames(&[-2, -1, 0]), "-2-0");
    }

    #[test]
    fn ranges() {
        assert_eq!(parse_frames("7").unwrap(), vec![7]);
        assert_eq!(parse_frames("1-5").unwrap(), vec![1, 2, 3, 4, 5]);
        assert_eq!(parse_frames("1-10:4").unwrap(), vec![1, 5, 9]);
        assert_eq!(parse_frames("1-3, 8-9,2").unwrap(), vec![1, 2, 3, 8, 9]);
        assert_eq!(parse_frames("-2-1").unwrap(), vec![-2, -1, 0, 1]);
    }

    #[test]
    fn bad_ranges_say_why() {
        for s in [
            "",
            "5-1",
            "1-10:0",
            "a-b",
            "1-",
            "1,,2",
            "0-2000000",
            ":5",
            "-9223372036854775808-9223372036854775807",
        ] {
            let e = parse_frames(s).unwrap_err().to_string();
            assert!(e.contains("frame range"), "{s}: {e}");
        }
    }
}
