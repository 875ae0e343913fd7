//! Triangle meshes from model files: Wavefront OBJ (read by tobj) and glTF 2.0 (a `.gltf`
//! with its `.bin` files, or one `.glb`), each merged into one [`TriMesh`].
//!
//! Conventions: positions are taken in the file's units and axes, with no axis change (glTF
//! says metres and +Y up; OBJ says nothing and is taken as written). Triangles are
//! counter-clockwise seen from the front, as both formats write them. Only geometry is read:
//! materials, texture coordinates, skins, morph targets, cameras and lights are ignored, so
//! an OBJ's missing `.mtl` or unknown material is no error. A glTF file's meshes are those
//! of its default scene (or its first scene), each placed by its node's world transform
//! (parent * child); normals follow by the inverse transpose. Normals come from the file
//! where every vertex has one, else from the faces ([`TriMesh::smooth_normals`]). glTF
//! primitives may be TRIANGLES, TRIANGLE_STRIP or TRIANGLE_FAN, indexed or not; strips and
//! fans are cut into triangles with the winding glTF gives them ([`primitive_triangles`]).
//! Points and lines are no surface: a file with nothing else is refused, saying so.
//!
//! Every read is bounded: the model file is read once, and at most [`MAX_FILE_BYTES`];
//! counts are checked against [`MAX_TRIANGLES`] and [`MAX_VERTICES`], and against the
//! bytes really present, before anything is allocated for them. No input makes the
//! readers panic: the few inputs on which tobj 4.0.5 or gltf 1.4.1 would panic are refused
//! before those crates see them (`check_obj_text`, `glb_bytes`, `check_position_accessors`
//! and `check_accessor` say which and why).

use std::borrow::Cow;
use std::io::Read;
use std::path::Path;

use glam::{Mat3, Mat4, Vec3};
use gltf::accessor::{DataType, Dimensions};
use gltf::mesh::Mode;

use crate::error::{Error, Result};
use crate::scene::mesh::TriMesh;

/// Largest model (or glTF buffer) file read, in bytes (2 GiB).
pub const MAX_FILE_BYTES: u64 = 1 << 31;
/// Most triangles one model may have, all its meshes together.
pub const MAX_TRIANGLES: usize = 50_000_000;
/// Most vertices one model may have, all its meshes together.
pub const MAX_VERTICES: usize = 50_000_000;

/// The formats [`load_model`] reads, in words.
const FORMATS: &str = "OBJ (.obj) and glTF 2.0 (.gltf, .glb)";

/// A model file format, known from the file's extension.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ModelFormat {
    Obj,
    /// glTF 2.0, as JSON (`.gltf`) or binary (`.glb`): the content tells which.
    Gltf,
}

impl ModelFormat {
    /// The format of `path` from its extension (case-insensitive).
    pub fn of_path(path: &Path) -> Result<ModelFormat> {
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(|e| e.to_ascii_lowercase());
        match ext.as_deref() {
            Some("obj") => Ok(ModelFormat::Obj),
            Some("gltf") | Some("glb") => Ok(ModelFormat::Gltf),
            Some(ext) => Err(Error::decode(
                path,
                format!("is a .{ext} file, not a model format worldproj reads ({FORMATS})"),
            )),
            None => Err(Error::decode(
                path,
                format!("has no extension to tell its format; worldproj reads {FORMATS}"),
            )),
        }
    }
}

/// Loads the triangle mesh of an OBJ, glTF or GLB file (see the module's conventions).
///
/// The result has at least one triangle, only valid indices, finite positions and one unit
/// normal per vertex; every error names the file and the cause.
pub fn load_model(path: &Path) -> Result<TriMesh> {
    let format = ModelFormat::of_path(path)?;
    let bytes = read_bounded(path)?;
    let mut mesh = match format {
        ModelFormat::Obj => obj_mesh(path, &bytes)?,
        ModelFormat::Gltf => gltf_mesh(path, &bytes)?,
    };
    mesh.complete_normals();
    mesh.check().map_err(|msg| Error::decode(path, msg))?;
    Ok(mesh)
}

/// The bytes of a model file, refused before reading when it is a folder or too large.
fn read_bounded(path: &Path) -> Result<Vec<u8>> {
    let meta = std::fs::metadata(path).map_err(|e| Error::io(path, e))?;
    if meta.is_dir() {
        return Err(Error::decode(path, "is a folder, not a model file"));
    }
    if meta.len() > MAX_FILE_BYTES {
        return Err(Error::decode(
            path,
            format!(
                "has {} bytes, more than the {MAX_FILE_BYTES} a model file may have",
                meta.len()
            ),
        ));
    }
    std::fs::read(path).map_err(|e| Error::io(path, e))
}

// ---------------------------------------------------------------------------------------
// OBJ

/// The mesh of an OBJ file's text: every object and group merged, polygons cut into fans.
fn obj_mesh(path: &Path, bytes: &[u8]) -> Result<TriMesh> {
    // Old exporters write names and comments in Latin-1, which tobj (reading UTF-8 lines)
    // would refuse as a whole; undecodable bytes become U+FFFD instead. Numbers are ASCII,
    // so no geometry changes.
    let text = String::from_utf8_lossy(bytes);
    let text = text.strip_prefix('\u{feff}').unwrap_or(&text);
    let scan = check_obj_text(text).map_err(|msg| Error::decode(path, msg))?;
    // tobj reads an `l` line of three or more vertices as a face; lines are no surface, so
    // they are blanked first (keeping the line count).
    let text: Cow<str> = if scan.has_lines {
        Cow::Owned(
            text.lines()
                .map(|l| if first_word(l) == Some("l") { "" } else { l })
                .collect::<Vec<_>>()
                .join("\n"),
        )
    } else {
        Cow::Borrowed(text)
    };
    // tobj's `merging` and `reordering` features add fields, hence the update.
    #[allow(clippy::needless_update)]
    let options = tobj::LoadOptions {
        triangulate: true,
        single_index: true,
        ignore_points: true,
        ignore_lines: true,
        ..Default::default()
    };
    // Materials are not used: the loader reads no `.mtl` and reports none, so a missing
    // library or an unknown `usemtl` name leaves the geometry as it is.
    let (models, _materials) =
        tobj::load_obj_buf(&mut text.as_bytes(), &options, |_| Ok(Default::default()))
            .map_err(|e| Error::decode(path, format!("is not a readable OBJ file: {e}")))?;

    // Faces may combine a vertex with several normals or texture coordinates, and each
    // combination is a vertex of its own: the limit is checked again on what tobj made.
    let vertices: usize = models.iter().map(|m| m.mesh.positions.len() / 3).sum();
    if vertices > MAX_VERTICES {
        return Err(Error::decode(
            path,
            format!("has {vertices} vertices, more than the {MAX_VERTICES} a model may have"),
        ));
    }
    let mut mesh = TriMesh::default();
    for model in &models {
        let m = &model.mesh;
        let base = mesh.positions.len() as u32;
        mesh.positions
            .extend(m.positions.chunks_exact(3).map(Vec3::from_slice));
        // With `single_index`, tobj pushes a normal for each vertex that has one: the lists
        // line up only when every vertex has one. Zero normals are filled in from the faces.
        if m.normals.len() == m.positions.len() {
            mesh.normals.extend(
                m.normals
                    .chunks_exact(3)
                    .map(|n| Vec3::from_slice(n).try_normalize().unwrap_or(Vec3::ZERO)),
            );
        } else {
            mesh.normals.resize(mesh.positions.len(), Vec3::ZERO);
        }
        mesh.triangles.extend(
            m.indices
                .chunks_exact(3)
                .map(|t| [base + t[0], base + t[1], base + t[2]]),
        );
    }
    Ok(mesh)
}

/// What [`check_obj_text`] found besides faults.
struct ObjScan {
    /// The text has `l` (polyline) lines.
    has_lines: bool,
}

fn first_word(line: &str) -> Option<&str> {
    line.split_whitespace().next()
}

/// Checks an OBJ text before tobj reads it, naming the line of each fault: vertices and
/// normals are three finite numbers; faces have at least three corners; every index in a
/// face is an integer naming a vertex, texture coordinate or normal the file has (counted
/// from 1, or back from the line when negative); the counts stay within the limits.
///
/// tobj reports bad indices without a line, takes index 0 of a texture coordinate or normal
/// silently for "none", and with overflow checks on (debug and test builds) panics on one
/// counted back past the start (`f 1/-5` with one `vt`: `(1 - 5) as usize * 2`), so such
/// indices must not reach it.
fn check_obj_text(text: &str) -> std::result::Result<ObjScan, String> {
    const KINDS: [&str; 3] = ["vertex", "texture coordinate", "normal"];
    const PLURALS: [&str; 3] = ["vertices", "texture coordinates", "normals"];
    // A face may name any vertex of the file, so the totals come first.
    let mut total = [0usize; 3];
    let mut has_lines = false;
    for line in text.lines() {
        match first_word(line) {
            Some("v") => total[0] += 1,
            Some("vt") => total[1] += 1,
            Some("vn") => total[2] += 1,
            Some("l") => has_lines = true,
            _ => {}
        }
    }
    if total[0] > MAX_VERTICES {
        return Err(format!(
            "has {} vertices, more than the {MAX_VERTICES} a model may have",
            total[0]
        ));
    }
    let mut seen = [0usize; 3];
    let mut triangles = 0usize;
    for (i, line) in text.lines().enumerate() {
        let no = i + 1;
        let mut words = line.split_whitespace();
        let kind = match words.next() {
            Some("v") => 0,
            Some("vt") => 1,
            Some("vn") => 2,
            Some("f") => {
                let mut corners = 0usize;
                for word in words {
                    corners += 1;
                    for (k, part) in word.split('/').enumerate() {
                        if part.is_empty() {
                            continue;
                        }
                        if k > 2 {
                            return Err(format!(
                                "line {no}: face corner '{word}' has more than three \
                                 indices (v/vt/vn)"
                            ));
                        }
                        let x: isize = part.parse().map_err(|_| {
                            format!("line {no}: face corner '{word}' is not made of integers")
                        })?;
                        // tobj ignores texture coordinate and normal indices when the file
                        // has none of those; so does this check.
                        if k > 0 && total[k] == 0 {
                            continue;
                        }
                        let (what, many) = (KINDS[k], PLURALS[k]);
                        if x == 0 {
                            return Err(format!(
                                "line {no} refers to {what} 0, but OBJ numbers {many} from 1"
                            ));
                        }
                        if x > 0 && x as usize > total[k] {
                            return Err(format!(
                                "line {no} refers to {what} {x}, but the file has {} {many}",
                                total[k]
                            ));
                        }
                        if x < 0 && x.unsigned_abs() > seen[k] {
                            return Err(format!(
                                "line {no} refers to {what} {x} (counted back), but only {} \
                                 {many} come before it",
                                seen[k]
                            ));
                        }
                    }
                }
                if corners < 3 {
                    return Err(format!(
                        "line {no} is a face with {corners} corners (a face needs at least 3)"
                    ));
                }
                triangles += corners - 2;
                if triangles > MAX_TRIANGLES {
                    return Err(format!(
                        "has more than the {MAX_TRIANGLES} triangles a model may have \
                         (counted to line {no})"
                    ));
                }
                continue;
            }
            _ => continue,
        };
        seen[kind] += 1;
        if kind == 1 {
            continue; // texture coordinates are not used
        }
        // tobj parses the same way (`f32::from_str` of the first three words), so what
        // passes here parses there.
        let mut xyz = [0f32; 3];
        for c in &mut xyz {
            *c = words
                .next()
                .and_then(|w| w.parse().ok())
                .ok_or_else(|| format!("line {no}: a {} needs three numbers", KINDS[kind]))?;
        }
        if !xyz.iter().all(|c| c.is_finite()) {
            let v = Vec3::from_array(xyz);
            return Err(format!(
                "line {no}: {} {} is not finite {v}",
                KINDS[kind], seen[kind]
            ));
        }
    }
    Ok(ObjScan { has_lines })
}

// ---------------------------------------------------------------------------------------
// glTF

/// One triangle primitive of the scene, placed.
struct Draw<'a> {
    primitive: gltf::Primitive<'a>,
    /// Says where it is in the file, for errors: `mesh 0 "Suzanne" primitive 0`.
    label: String,
    world_from_local: Mat4,
}

/// The mesh of a glTF or GLB file: every triangle primitive of its scene, placed.
fn gltf_mesh(path: &Path, bytes: &[u8]) -> Result<TriMesh> {
    let bad = |msg: String| Error::decode(path, msg);
    let (document, blob) = parse_gltf(bytes).map_err(bad)?;
    let draws = scene_draws(&document).map_err(bad)?;

    // Check every accessor read against the buffer sizes the file declares, and the totals
    // against the limits, before a buffer is read or anything is allocated.
    let mut used = vec![false; document.buffers().len()];
    let (mut vertices, mut triangles) = (0usize, 0usize);
    for draw in &draws {
        let p = &draw.primitive;
        let at = |msg: String| bad(format!("{}: {msg}", draw.label));
        let pos = p
            .get(&gltf::Semantic::Positions)
            .ok_or_else(|| at("has no POSITION attribute".into()))?;
        check_accessor(&pos, "POSITION", &[DataType::F32], Dimensions::Vec3).map_err(at)?;
        let count = pos.count();
        if let Some(nor) = p.get(&gltf::Semantic::Normals) {
            check_accessor(&nor, "NORMAL", &[DataType::F32], Dimensions::Vec3).map_err(at)?;
            if nor.count() != count {
                return Err(at(format!(
                    "its NORMAL accessor has {} elements for {count} positions",
                    nor.count()
                )));
            }
            used[nor.view().map_or(0, |v| v.buffer().index())] = true;
        }
        let corners = match p.indices() {
            Some(idx) => {
                let types = [DataType::U8, DataType::U16, DataType::U32];
                check_accessor(&idx, "indices", &types, Dimensions::Scalar).map_err(at)?;
                used[idx.view().map_or(0, |v| v.buffer().index())] = true;
                idx.count()
            }
            None => count,
        };
        used[pos.view().map_or(0, |v| v.buffer().index())] = true;
        vertices = vertices.saturating_add(count);
        triangles = triangles.saturating_add(triangle_count(p.mode(), corners).map_err(at)?);
        if vertices > MAX_VERTICES || triangles > MAX_TRIANGLES {
            return Err(bad(format!(
                "has more than {MAX_VERTICES} vertices or {MAX_TRIANGLES} triangles, the \
                 most a model may have (counted to {})",
                draw.label
            )));
        }
    }

    let buffers = load_buffers(path, &document, blob, &used)?;
    let get = |b: gltf::Buffer| buffers.get(b.index()).and_then(|d| d.as_deref());
    let mut mesh = TriMesh {
        positions: Vec::with_capacity(vertices),
        normals: Vec::with_capacity(vertices),
        triangles: Vec::with_capacity(triangles),
    };
    for draw in &draws {
        append_draw(&mut mesh, draw, get).map_err(|msg| bad(format!("{}: {msg}", draw.label)))?;
    }
    Ok(mesh)
}

/// Appends a checked primitive's vertices (placed), normals and triangles to `mesh`.
fn append_draw<'a, 's, F>(
    mesh: &mut TriMesh,
    draw: &'a Draw<'a>,
    get: F,
) -> std::result::Result<(), String>
where
    F: Clone + Fn(gltf::Buffer<'a>) -> Option<&'s [u8]>,
{
    let reader = draw.primitive.reader(get);
    let base = mesh.positions.len();
    let local: Vec<Vec3> = reader
        .read_positions()
        .ok_or("its POSITION data cannot be read")?
        .map(Vec3::from_array)
        .collect();
    if let Some(v) = local.iter().position(|p| !p.is_finite()) {
        return Err(format!("POSITION {v} is not finite {}", local[v]));
    }
    let count = local.len();
    let world = draw.world_from_local;
    mesh.positions
        .extend(local.iter().map(|&p| world.transform_point3(p)));

    // Normals follow the inverse transpose; a singular transform (a zero scale) leaves none
    // to follow, and then they come from the faces like missing ones.
    let linear = Mat3::from_mat4(world);
    let det = linear.determinant();
    let normal_from_local =
        (det.is_finite() && det.abs() > f32::MIN_POSITIVE).then(|| linear.inverse().transpose());
    if let (Some(normals), Some(m)) = (reader.read_normals(), normal_from_local) {
        for (v, n) in normals.map(Vec3::from_array).enumerate() {
            if !n.is_finite() {
                return Err(format!("NORMAL {v} is not finite {n}"));
            }
            mesh.normals
                .push((m * n).try_normalize().unwrap_or(Vec3::ZERO));
        }
    }
    mesh.normals.resize(mesh.positions.len(), Vec3::ZERO);

    let corners: Vec<u32> = match reader.read_indices() {
        Some(indices) => indices.into_u32().collect(),
        None => (0..count as u32).collect(),
    };
    if let Some(&i) = corners.iter().find(|&&i| i as usize >= count) {
        return Err(format!(
            "an index is {i}, but the primitive has {count} vertices"
        ));
    }
    // glTF: a transform with a negative determinant (a mirror) turns the winding over;
    // swapping two corners keeps the triangles counter-clockwise from the front.
    let mirrored = det < 0.0;
    mesh.triangles.extend(
        primitive_triangles(draw.primitive.mode(), &corners).map(|t| {
            let [a, b, c] = t.map(|i| (base + i as usize) as u32);
            if mirrored {
                [a, c, b]
            } else {
                [a, b, c]
            }
        }),
    );
    Ok(())
}

/// The number of triangles a primitive of `mode` with `corners` indices (or vertices) makes,
/// as [`primitive_triangles`] lists them (stitches included), or why it makes none.
fn triangle_count(mode: Mode, corners: usize) -> std::result::Result<usize, String> {
    match mode {
        Mode::Triangles if corners.is_multiple_of(3) => Ok(corners / 3),
        Mode::Triangles => Err(format!(
            "has {corners} triangle corners, not a multiple of 3"
        )),
        Mode::TriangleStrip | Mode::TriangleFan if corners >= 3 => Ok(corners - 2),
        _ => Err(format!(
            "is a {} of {corners} corners (it needs at least 3)",
            mode_name(mode)
        )),
    }
}

/// The triangles of a TRIANGLES, TRIANGLE_STRIP or TRIANGLE_FAN primitive's corners, each
/// counter-clockwise from the front as the file's winding says (glTF 2.0, 3.7.2.1):
///
/// - a list: every three corners;
/// - a strip: triangle i is (v_i, v_i+1, v_i+2) for even i and (v_i, v_i+2, v_i+1) for odd
///   i, since every second triangle of a strip runs the other way round;
/// - a fan: triangle i is (v_i+1, v_i+2, v_0), around the first corner.
///
/// In a strip or a fan, a triangle that names one vertex twice is no surface but a stitch
/// (exporters join strips by repeating a corner): it is left out, after it has counted for
/// the alternation. Lists are read as they are.
fn primitive_triangles(mode: Mode, corners: &[u32]) -> Box<dyn Iterator<Item = [u32; 3]> + '_> {
    let surface = |t: &[u32; 3]| t[0] != t[1] && t[1] != t[2] && t[0] != t[2];
    match mode {
        Mode::TriangleStrip => Box::new(
            corners
                .windows(3)
                .enumerate()
                .map(|(i, w)| {
                    if i % 2 == 0 {
                        [w[0], w[1], w[2]]
                    } else {
                        [w[0], w[2], w[1]]
                    }
                })
                .filter(surface),
        ),
        Mode::TriangleFan => {
            let first = corners.first().copied().unwrap_or(0);
            Box::new(
                corners
                    .get(1..)
                    .unwrap_or(&[])
                    .windows(2)
                    .map(move |w| [w[0], w[1], first])
                    .filter(surface),
            )
        }
        _ => Box::new(corners.chunks_exact(3).map(|t| [t[0], t[1], t[2]])),
    }
}

/// A primitive mode as glTF's specification names it.
fn mode_name(mode: Mode) -> &'static str {
    match mode {
        Mode::Points => "POINTS",
        Mode::Lines => "LINES",
        Mode::LineLoop => "LINE_LOOP",
        Mode::LineStrip => "LINE_STRIP",
        Mode::Triangles => "TRIANGLES",
        Mode::TriangleStrip => "TRIANGLE_STRIP",
        Mode::TriangleFan => "TRIANGLE_FAN",
    }
}

/// A glTF document and the GLB binary chunk, if any.
type ParsedGltf<'a> = (gltf::Document, Option<Cow<'a, [u8]>>);

/// The document and the GLB binary chunk (if any) of a `.gltf` or `.glb` file's bytes.
///
/// This is `gltf::Gltf::from_slice` in its steps, with two guards between them: the GLB
/// header is checked first ([`glb_bytes`]), and so are the primitives' POSITION indices
/// ([`check_position_accessors`]), since gltf 1.4.1 panics on a bad one of either.
fn parse_gltf(bytes: &[u8]) -> std::result::Result<ParsedGltf<'_>, String> {
    let invalid = |e: &dyn std::fmt::Display| format!("is not a valid glTF 2.0 file: {e}");
    let (root, blob) = if bytes.starts_with(b"glTF") {
        let gltf::Glb { json, bin, .. } =
            gltf::Glb::from_slice(glb_bytes(bytes)?).map_err(|e| invalid(&e))?;
        (gltf::json::Root::from_slice(&json), bin)
    } else {
        (gltf::json::Root::from_slice(bytes), None)
    };
    let root = root.map_err(|e| invalid(&e))?;
    check_position_accessors(&root).map_err(|e| invalid(&e))?;
    let document = gltf::Document::from_json(root).map_err(|e| invalid(&e))?;
    Ok((document, blob))
}

/// The bytes of a GLB file that its header declares, after checking the header.
///
/// gltf 1.4.1 subtracts the header's size from the declared length unchecked (a panic under
/// overflow checks when it is under 12) and reads past a declared length shorter than the
/// file, so the header is checked here first.
fn glb_bytes(bytes: &[u8]) -> std::result::Result<&[u8], String> {
    let word = |at: usize| {
        bytes
            .get(at..at + 4)
            .map(|w| u32::from_le_bytes([w[0], w[1], w[2], w[3]]))
    };
    let (Some(version), Some(length)) = (word(4), word(8)) else {
        return Err(format!(
            "its GLB header is cut short ({} of 12 bytes)",
            bytes.len()
        ));
    };
    if version != 2 {
        return Err(format!(
            "it is GLB version {version}; only version 2 is read"
        ));
    }
    let length = length as usize;
    if length < 20 {
        return Err(format!(
            "its GLB header declares {length} bytes, too few for a JSON chunk"
        ));
    }
    if length > bytes.len() {
        return Err(format!(
            "its GLB header declares {length} bytes, but the file has {} (cut short?)",
            bytes.len()
        ));
    }
    Ok(&bytes[..length])
}

/// Refuses primitives whose POSITION names a missing accessor: gltf-json 1.4.1's validation
/// (`primitive_validate_hook`) indexes the accessors with it before checking it, a panic.
fn check_position_accessors(root: &gltf::json::Root) -> std::result::Result<(), String> {
    use gltf::json::validation::Checked;
    let key = Checked::Valid(gltf::Semantic::Positions);
    for (m, mesh) in root.meshes.iter().enumerate() {
        for (p, primitive) in mesh.primitives.iter().enumerate() {
            if let Some(a) = primitive.attributes.get(&key) {
                if a.value() >= root.accessors.len() {
                    return Err(format!(
                        "meshes[{m}].primitives[{p}] has POSITION accessor {}, but there are \
                         {} accessors",
                        a.value(),
                        root.accessors.len()
                    ));
                }
            }
        }
    }
    Ok(())
}

/// The triangle primitives of the document's default scene (or its first; or, in a file
/// without scenes, of the roots of its nodes), each with its world transform. Primitives of
/// other modes (points and lines: no surface) are skipped; none left is an error.
fn scene_draws(document: &gltf::Document) -> std::result::Result<Vec<Draw<'_>>, String> {
    let roots: Vec<gltf::Node> = match document
        .default_scene()
        .or_else(|| document.scenes().next())
    {
        Some(scene) => scene.nodes().collect(),
        None => {
            let mut child = vec![false; document.nodes().len()];
            for node in document.nodes() {
                for c in node.children() {
                    child[c.index()] = true;
                }
            }
            document.nodes().filter(|n| !child[n.index()]).collect()
        }
    };
    // Walk the node trees with a stack, not recursion: a file may nest nodes deeply. A node
    // met twice (glTF forbids it) would make a cycle or a second parent, and is refused.
    let mut visited = vec![false; document.nodes().len()];
    let mut stack: Vec<(gltf::Node, Mat4)> = roots
        .into_iter()
        .rev()
        .map(|n| (n, Mat4::IDENTITY))
        .collect();
    let mut draws = Vec::new();
    let mut skipped = 0usize;
    while let Some((node, world_from_parent)) = stack.pop() {
        let name = |n: &gltf::Node| match n.name() {
            Some(s) => format!("node {} {s:?}", n.index()),
            None => format!("node {}", n.index()),
        };
        if std::mem::replace(&mut visited[node.index()], true) {
            return Err(format!(
                "{} is reached twice from the scene (glTF nodes form trees)",
                name(&node)
            ));
        }
        let local = Mat4::from_cols_array_2d(&node.transform().matrix());
        let world_from_local = world_from_parent * local;
        if !world_from_local.is_finite() {
            return Err(format!("{} has a non-finite transform", name(&node)));
        }
        if let Some(mesh) = node.mesh() {
            for primitive in mesh.primitives() {
                let surface = matches!(
                    primitive.mode(),
                    Mode::Triangles | Mode::TriangleStrip | Mode::TriangleFan
                );
                if !surface {
                    skipped += 1;
                    continue;
                }
                let label = match mesh.name() {
                    Some(s) => format!(
                        "mesh {} {s:?} primitive {}",
                        mesh.index(),
                        primitive.index()
                    ),
                    None => format!("mesh {} primitive {}", mesh.index(), primitive.index()),
                };
                draws.push(Draw {
                    primitive,
                    label,
                    world_from_local,
                });
            }
        }
        let children: Vec<gltf::Node> = node.children().collect();
        stack.extend(children.into_iter().rev().map(|c| (c, world_from_local)));
    }
    if draws.is_empty() {
        return Err(if skipped > 0 {
            format!(
                "has no triangles: its scene's {skipped} primitives are points or lines \
                 (only TRIANGLES, TRIANGLE_STRIP and TRIANGLE_FAN primitives are read)"
            )
        } else {
            "has no triangles (its scene has no meshes)".to_string()
        });
    }
    Ok(draws)
}

/// Checks that an accessor can be read as `what` without sparse storage, and that all its
/// elements lie inside its buffer view and the view inside its buffer (as declared).
///
/// gltf's reader slices with unchecked arithmetic (`count - 1`, `stride * ...`) and asserts
/// on element sizes: what passes here reads without panics and allocates no more than
/// the buffer holds.
fn check_accessor(
    accessor: &gltf::Accessor,
    what: &str,
    types: &[DataType],
    dims: Dimensions,
) -> std::result::Result<(), String> {
    let label = format!("its {what} accessor {}", accessor.index());
    if accessor.sparse().is_some() {
        return Err(format!("{label} is sparse, which is not read"));
    }
    if !types.contains(&accessor.data_type()) || accessor.dimensions() != dims {
        return Err(format!(
            "{label} holds {:?} {:?}, but {what} must be {dims:?} of {types:?}",
            accessor.dimensions(),
            accessor.data_type()
        ));
    }
    let Some(view) = accessor.view() else {
        return Err(format!("{label} has no buffer view"));
    };
    let count = accessor.count();
    if count == 0 {
        return Err(format!("{label} has no elements"));
    }
    let size = accessor.size();
    let stride = view.stride().unwrap_or(size);
    if stride < size {
        return Err(format!(
            "{label} has elements of {size} bytes, but its buffer view {} steps {stride} bytes",
            view.index()
        ));
    }
    // In u128, so no file's numbers can overflow.
    let needed = accessor.offset() as u128 + stride as u128 * (count as u128 - 1) + size as u128;
    if needed > view.length() as u128 {
        return Err(format!(
            "{label} needs {needed} bytes ({count} elements of {size} bytes, {stride} apart, \
             from byte {}), but its buffer view {} has {}",
            accessor.offset(),
            view.index(),
            view.length()
        ));
    }
    let buffer = view.buffer();
    let end = view.offset() as u128 + view.length() as u128;
    if end > buffer.length() as u128 {
        return Err(format!(
            "buffer view {} ends at byte {end}, past the {} bytes of buffer {}",
            view.index(),
            buffer.length(),
            buffer.index()
        ));
    }
    Ok(())
}

/// The data of the buffers marked `used` (others stay `None`): the GLB binary chunk for a
/// buffer without a URI, else the file its URI names, relative to the model's folder. Each
/// is refused when it holds fewer bytes than the buffer declares, and cut to that length.
fn load_buffers<'a>(
    path: &Path,
    document: &gltf::Document,
    mut blob: Option<Cow<'a, [u8]>>,
    used: &[bool],
) -> Result<Vec<Option<Cow<'a, [u8]>>>> {
    let folder = path.parent().unwrap_or(Path::new(""));
    let mut buffers = Vec::with_capacity(used.len());
    for buffer in document.buffers() {
        if !used[buffer.index()] {
            buffers.push(None);
            continue;
        }
        let (i, declared) = (buffer.index(), buffer.length());
        let data = match buffer.source() {
            gltf::buffer::Source::Bin => {
                let Some(bin) = blob.take() else {
                    return Err(Error::decode(
                        path,
                        format!(
                            "buffer {i} has no URI, and the file has no GLB binary chunk (left)"
                        ),
                    ));
                };
                if bin.len() < declared {
                    return Err(Error::decode(
                        path,
                        format!(
                            "buffer {i} declares {declared} bytes, but the GLB binary chunk \
                             has {}",
                            bin.len()
                        ),
                    ));
                }
                match bin {
                    Cow::Borrowed(b) => Cow::Borrowed(&b[..declared]),
                    Cow::Owned(mut b) => {
                        b.truncate(declared);
                        Cow::Owned(b)
                    }
                }
            }
            gltf::buffer::Source::Uri(uri) => {
                Cow::Owned(read_buffer_file(path, folder, i, uri, declared)?)
            }
        };
        buffers.push(Some(data));
    }
    Ok(buffers)
}

/// The first `declared` bytes of the file that buffer `i`'s URI names.
fn read_buffer_file(
    path: &Path,
    folder: &Path,
    i: usize,
    uri: &str,
    declared: usize,
) -> Result<Vec<u8>> {
    let bad = |msg: String| Error::decode(path, format!("buffer {i}: {msg}"));
    if uri.starts_with("data:") {
        return Err(bad(
            "is embedded as a data: URI, which is not read (export the glTF with a separate \
             .bin file, or as .glb)"
                .into(),
        ));
    }
    if uri.contains("://") {
        return Err(bad(format!("{uri:?} is not a file beside the model")));
    }
    let file = folder.join(percent_decode(uri).ok_or_else(|| {
        bad(format!(
            "{uri:?} is not a valid URI (bad %-escape or not UTF-8)"
        ))
    })?);
    let shown = file.display();
    let meta = std::fs::metadata(&file).map_err(|e| bad(format!("cannot read {shown}: {e}")))?;
    if (declared as u64) > MAX_FILE_BYTES {
        return Err(bad(format!(
            "declares {declared} bytes, more than the {MAX_FILE_BYTES} a buffer may have"
        )));
    }
    if meta.len() < declared as u64 {
        return Err(bad(format!(
            "{shown} has {} bytes, but the buffer's byteLength is {declared}",
            meta.len()
        )));
    }
    let mut data = Vec::with_capacity(declared);
    std::fs::File::open(&file)
        .and_then(|f| f.take(declared as u64).read_to_end(&mut data))
        .map_err(|e| bad(format!("cannot read {shown}: {e}")))?;
    if data.len() < declared {
        return Err(bad(format!(
            "{shown} has {} bytes, but the buffer's byteLength is {declared}",
            data.len()
        )));
    }
    Ok(data)
}

/// A URI reference's `%XX` escapes decoded (glTF writes a space in a file name as `%20`).
fn percent_decode(uri: &str) -> Option<String> {
    let bytes = uri.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i] == b'%' {
            let hex = std::str::from_utf8(bytes.get(i + 1..i + 3)?).ok()?;
            out.push(u8::from_str_radix(hex, 16).ok()?);
            i += 3;
        } else {
            out.push(bytes[i]);
            i += 1;
        }
    }
    String::from_utf8(out).ok()
}
