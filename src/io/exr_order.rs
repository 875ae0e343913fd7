//! The same frame, the same bytes: an OpenEXR header with its attributes in order of their
//! names, as OpenEXR's own library writes them. The `exr` crate writes a header's other
//! attributes in a hash map's order, which changes from process to process, so without this
//! two renders of one frame differ in their headers (and farm retries, caches and checksums
//! see different files).

use std::path::Path;

/// Rewrites the header of the OpenEXR file at `path` with its attributes in order of their
/// names, as OpenEXR's own library writes them. The `exr` crate writes them in the order of
/// a hash map, which changes from process to process, so the same frame would otherwise be
/// different bytes each run. An attribute's record is moved whole, so the header keeps its
/// length and the offset tables after it stay right.
pub fn sort_exr_attributes(path: &Path) -> std::result::Result<(), String> {
    use std::io::{Read, Seek, SeekFrom, Write};
    let fail = |e: std::io::Error| format!("cannot reorder the OpenEXR header: {e}");
    let mut file = std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .open(path)
        .map_err(fail)?;
    // Headers are small; read more until every header is whole.
    let mut bytes = vec![];
    let mut chunk = 1 << 16;
    let headers = loop {
        let mut more = vec![0u8; chunk];
        let n = file.read(&mut more).map_err(fail)?;
        bytes.extend_from_slice(&more[..n]);
        match exr_header_records(&bytes) {
            Some(h) => break h,
            None if n == 0 => return Err("cannot reorder the OpenEXR header: it ends early".into()),
            None => chunk *= 2,
        }
    };
    let mut sorted = bytes.clone();
    for records in headers {
        let start = records.first().map_or(0, |r| r.start);
        // A record starts with its name, ended by a zero byte.
        let name = |r: &std::ops::Range<usize>| bytes[r.clone()].split(|&c| c == 0).next();
        let mut order = records.clone();
        order.sort_by(|a, b| name(a).cmp(&name(b)));
        let mut at = start;
        for r in order {
            let len = r.len();
            sorted[at..at + len].copy_from_slice(&bytes[r]);
            at += len;
        }
    }
    if sorted != bytes {
        file.seek(SeekFrom::Start(0)).map_err(fail)?;
        file.write_all(&sorted).map_err(fail)?;
    }
    Ok(())
}

/// The byte ranges of each header's attribute records (name, type, size and value) in the
/// start of an OpenEXR file, one list per header (a multi-part file has several, ended by
/// an empty one); `None` if `bytes` ends before the headers do.
fn exr_header_records(bytes: &[u8]) -> Option<Vec<Vec<std::ops::Range<usize>>>> {
    let multipart = bytes.get(4..8)?[1] & 0x10 != 0;
    let cstr_end = |at: usize| {
        bytes
            .get(at..)?
            .iter()
            .position(|&c| c == 0)
            .map(|i| at + i)
    };
    let mut at = 8;
    let mut headers = vec![];
    loop {
        let mut records = vec![];
        loop {
            let name_end = cstr_end(at)?;
            if name_end == at {
                at += 1;
                break;
            }
            let type_end = cstr_end(name_end + 1)?;
            let size = bytes.get(type_end + 1..type_end + 5)?;
            let size = u32::from_le_bytes(size.try_into().ok()?) as usize;
            let end = type_end + 5 + size;
            bytes.get(..end)?;
            records.push(at..end);
            at = end;
        }
        let empty = records.is_empty();
        if !empty {
            headers.push(records);
        }
        if !multipart || empty {
            return Some(headers);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One attribute record: name, type, size, value.
    fn record(name: &str, ty: &str, value: &[u8]) -> Vec<u8> {
        let mut r = [name.as_bytes(), b"\0", ty.as_bytes(), b"\0"].concat();
        r.extend_from_slice(&(value.len() as u32).to_le_bytes());
        r.extend_from_slice(value);
        r
    }

    #[test]
    fn records_are_sorted_by_name_and_the_rest_of_the_file_is_kept() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("h.exr");
        let head = [0x76, 0x2f, 0x31, 0x01, 2, 0, 0, 0];
        let (b, a) = (
            record("zeta", "string", b"last"),
            record("alpha", "int", &[7, 0, 0, 0]),
        );
        let tail = b"\0OFFSETS-AND-PIXELS";
        std::fs::write(&path, [&head[..], &b, &a, tail].concat()).unwrap();
        sort_exr_attributes(&path).unwrap();
        let want = [&head[..], &a, &b, tail].concat();
        assert_eq!(std::fs::read(&path).unwrap(), want);
        // A header that ends early is an error, not a guess.
        std::fs::write(&path, [&head[..], &b[..5]].concat()).unwrap();
        assert!(sort_exr_attributes(&path).is_err());
    }
}
