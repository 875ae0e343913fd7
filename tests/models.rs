//! Model loading (`io::model`): the shipped OBJ and glTF files against facts read from the
//! files by other means (the OBJ text, the glTF JSON as python's `json` reads it, the GLB's
//! bytes, the node transforms built again with glam), every file of assets/models/invalid
//! and hand-broken copies refused with the file's name, and mutated files that never panic.

mod common;

use std::path::{Path, PathBuf};

use common::{files_in, proptest_config, repo};
use glam::{Mat4, Quat, Vec3};
use proptest::prelude::*;
use worldproj::io::model::load_model;
use worldproj::scene::mesh::TriMesh;

fn models() -> PathBuf {
    repo().join("assets/models")
}

/// The error message of loading `path`, which must fail.
fn load_err(path: &Path) -> String {
    match load_model(path) {
        Ok(m) => panic!(
            "{} loaded ({} triangles) but must be refused",
            path.display(),
            m.triangles.len()
        ),
        Err(e) => e.to_string(),
    }
}

/// Writes `text` to `name` in `dir` and returns its path.
fn write(dir: &Path, name: &str, bytes: impl AsRef<[u8]>) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, bytes).unwrap();
    path
}

/// The geometric normal of triangle `t` (not normalised: twice its area).
fn face_normal(mesh: &TriMesh, t: [u32; 3]) -> Vec3 {
    let [a, b, c] = t.map(|i| mesh.positions[i as usize]);
    (b - a).cross(c - a)
}

fn is_unit(n: Vec3) -> bool {
    n.is_finite() && (n.length() - 1.0).abs() < 1e-4
}

// ---------------------------------------------------------------------------------------
// box.obj: 8 vertices at (±0.5, ±0.5, ±0.5), 6 quads, no normals or texture coordinates.

#[test]
fn box_obj_has_the_eight_corners_and_twelve_triangles() {
    let mesh = load_model(&models().join("box.obj")).unwrap();
    // Six quads, each cut in two.
    assert_eq!(mesh.triangles.len(), 12);
    // Faces name only positions, so single_index shares each corner among its faces.
    assert_eq!(mesh.positions.len(), 8);
    for p in &mesh.positions {
        for c in p.to_array() {
            assert_eq!(c.abs(), 0.5, "corner {p} is off the box");
        }
    }
    let mut distinct: Vec<[u32; 3]> = mesh
        .positions
        .iter()
        .map(|p| p.to_array().map(f32::to_bits))
        .collect();
    distinct.sort();
    distinct.dedup();
    assert_eq!(distinct.len(), 8);
    assert_eq!(mesh.bounds(), Some((Vec3::splat(-0.5), Vec3::splat(0.5))));
}

#[test]
fn box_obj_winding_faces_outward() {
    let mesh = load_model(&models().join("box.obj")).unwrap();
    for &t in &mesh.triangles {
        let n = face_normal(&mesh, t);
        let centroid = t.map(|i| mesh.positions[i as usize]).iter().sum::<Vec3>() / 3.0;
        // Each triangle's area is 0.5, so |n| = 1; outward means along the centroid.
        assert!(
            (n.length() - 1.0).abs() < 1e-6,
            "triangle {t:?}: |n| = {}",
            n.length()
        );
        assert!(
            n.dot(centroid) > 0.0,
            "triangle {t:?} faces inward: n = {n}"
        );
    }
}

#[test]
fn box_obj_corner_normals_are_the_diagonals() {
    // No normals in the file: computed from the faces. Three faces meet at right angles at
    // each corner, so the smooth normal is the corner's diagonal (±1, ±1, ±1)/√3, however
    // each quad was cut.
    let mesh = load_model(&models().join("box.obj")).unwrap();
    for (p, n) in mesh.positions.iter().zip(&mesh.normals) {
        let diagonal = p.signum() / 3f32.sqrt();
        assert!(
            (*n - diagonal).length() < 1e-5,
            "corner {p}: normal {n}, expected {diagonal}"
        );
    }
}

// ---------------------------------------------------------------------------------------
// suzanne.glb: facts from its JSON chunk, read with python3's json module:
// accessors POSITION count 2111 (min/max below), NORMAL count 2111, indices count 11808
// (u16); bufferView 2 (NORMAL) at byte 42220 of the binary chunk, 25332 bytes long; one
// node with no transform.

const SUZANNE_VERTICES: usize = 2111;
const SUZANNE_TRIANGLES: usize = 11808 / 3;
const SUZANNE_MIN: [f64; 3] = [
    -0.6629674434661865,
    -0.4852431118488312,
    -0.3891330659389496,
];
const SUZANNE_MAX: [f64; 3] = [0.6629674434661865, 0.4696181118488312, 0.4111599922180176];
const SUZANNE_NORMALS_AT: usize = 42220;

#[test]
fn suzanne_glb_counts_and_bounds_match_its_accessors() {
    let mesh = load_model(&models().join("suzanne.glb")).unwrap();
    assert_eq!(mesh.positions.len(), SUZANNE_VERTICES);
    assert_eq!(mesh.triangles.len(), SUZANNE_TRIANGLES);
    let (lo, hi) = mesh.bounds().unwrap();
    assert!(
        (lo - Vec3::from(SUZANNE_MIN.map(|c| c as f32)))
            .abs()
            .max_element()
            < 1e-6,
        "min {lo}"
    );
    assert!(
        (hi - Vec3::from(SUZANNE_MAX.map(|c| c as f32)))
            .abs()
            .max_element()
            < 1e-6,
        "max {hi}"
    );
}

#[test]
fn suzanne_glb_normals_are_the_files() {
    let path = models().join("suzanne.glb");
    let mesh = load_model(&path).unwrap();
    // The NORMAL data read straight from the bytes: 12-byte GLB header, JSON chunk (its
    // length, "JSON", the text), binary chunk header (8 bytes), then the buffer.
    let bytes = std::fs::read(&path).unwrap();
    let json_len = u32::from_le_bytes(bytes[12..16].try_into().unwrap()) as usize;
    let bin = &bytes[20 + json_len + 8..];
    for (v, n) in mesh.normals.iter().enumerate() {
        let at = SUZANNE_NORMALS_AT + 12 * v;
        let c = |k: usize| f32::from_le_bytes(bin[at + 4 * k..at + 4 * k + 4].try_into().unwrap());
        let file = Vec3::new(c(0), c(1), c(2)).normalize();
        assert!(is_unit(*n), "normal {v} = {n}");
        assert!(
            (*n - file).length() < 1e-6,
            "normal {v}: {n}, the file has {file}"
        );
    }
}

#[test]
fn suzanne_glb_normals_agree_with_its_faces() {
    // A smooth mesh: the file's normals and those made from the faces point nearly the same
    // way (seams split vertices, so a few differ more: measured median 0.6°, 90% under 3.8°).
    let mesh = load_model(&models().join("suzanne.glb")).unwrap();
    let smooth = mesh.smooth_normals();
    let mut angles: Vec<f32> = mesh
        .normals
        .iter()
        .zip(&smooth)
        .map(|(a, b)| a.angle_between(*b).to_degrees())
        .collect();
    angles.sort_by(f32::total_cmp);
    let median = angles[angles.len() / 2];
    let p90 = angles[angles.len() * 9 / 10];
    assert!(median < 2.0, "median angle {median}°");
    assert!(p90 < 10.0, "90th percentile angle {p90}°");
    assert!(smooth.iter().all(|n| is_unit(*n)));
}

// ---------------------------------------------------------------------------------------
// ground_and_crate.gltf: node "Ground" (a 4x4 plane, accessor min/max ±2 in x and z, y 0)
// translated (0, 0, 1), with child "Crate" (a cube, accessor min/max ±0.5) translated
// (1.5, 0.5, 0), rotated 30° about +Y and scaled (1, 1, 2). 24 + 4 vertices, 12 + 2
// triangles.

/// The crate's eight corners in the world, from the transforms built again here.
fn crate_corners() -> Vec<Vec3> {
    let world_from_ground = Mat4::from_translation(Vec3::new(0.0, 0.0, 1.0));
    let ground_from_crate = Mat4::from_scale_rotation_translation(
        Vec3::new(1.0, 1.0, 2.0),
        Quat::from_rotation_y(30f32.to_radians()),
        Vec3::new(1.5, 0.5, 0.0),
    );
    let world_from_crate = world_from_ground * ground_from_crate;
    (0..8)
        .map(|i| {
            let corner = Vec3::new(
                if i & 1 == 0 { -0.5 } else { 0.5 },
                if i & 2 == 0 { -0.5 } else { 0.5 },
                if i & 4 == 0 { -0.5 } else { 0.5 },
            );
            world_from_crate.transform_point3(corner)
        })
        .collect()
}

#[test]
fn ground_and_crate_node_transforms_are_applied() {
    let mesh = load_model(&models().join("ground_and_crate.gltf")).unwrap();
    assert_eq!(mesh.positions.len(), 24 + 4);
    assert_eq!(mesh.triangles.len(), 12 + 2);
    let corners = crate_corners();
    let on_ground = |p: &Vec3| {
        p.y == 0.0 && p.x.abs() == 2.0 && (p.z == -1.0 || p.z == 3.0) // ±2 around z = 1
    };
    let is_corner = |p: &Vec3| corners.iter().any(|c| (*c - *p).length() < 1e-5);
    for p in &mesh.positions {
        assert!(
            on_ground(p) || is_corner(p),
            "vertex {p} is neither ground nor crate"
        );
    }
    assert_eq!(mesh.positions.iter().filter(|p| on_ground(p)).count(), 4);
    for c in &corners {
        // Each cube corner is in three faces, each with its own vertex.
        let n = mesh
            .positions
            .iter()
            .filter(|p| (**p - *c).length() < 1e-5)
            .count();
        assert_eq!(n, 3, "crate corner {c} appears {n} times");
    }
    // The bounds: the plane's and the transformed crate's together.
    let (lo, hi) = corners.iter().fold(
        (Vec3::new(-2.0, 0.0, -1.0), Vec3::new(2.0, 0.0, 3.0)),
        |(lo, hi), c| (lo.min(*c), hi.max(*c)),
    );
    let (mlo, mhi) = mesh.bounds().unwrap();
    assert!(
        (mlo - lo).abs().max_element() < 1e-5,
        "min {mlo}, expected {lo}"
    );
    assert!(
        (mhi - hi).abs().max_element() < 1e-5,
        "max {mhi}, expected {hi}"
    );
}

#[test]
fn ground_and_crate_normals_stay_on_their_faces() {
    // Each face of the plane and the rotated, scaled crate is flat: its file normals, placed,
    // must lie along its placed geometric normal.
    let mesh = load_model(&models().join("ground_and_crate.gltf")).unwrap();
    for &t in &mesh.triangles {
        let face = face_normal(&mesh, t).normalize();
        for i in t {
            let n = mesh.normals[i as usize];
            assert!(is_unit(n));
            assert!(
                n.dot(face) > 0.9999,
                "triangle {t:?}: normal {n}, face {face}"
            );
        }
    }
}

// ---------------------------------------------------------------------------------------
// Bad input

#[test]
fn every_invalid_file_is_refused_naming_it() {
    let dir = models().join("invalid");
    let names = files_in(&dir);
    assert!(names.len() >= 15, "assets/models/invalid has {names:?}");
    for name in &names {
        let msg = load_err(&dir.join(name));
        assert!(msg.contains(name.as_str()), "{name}: {msg}");
        println!("{name}: {msg}");
    }
}

#[test]
fn invalid_files_are_refused_for_their_own_faults() {
    let dir = models().join("invalid");
    let cases = [
        ("empty.obj", "has no triangles"),
        // Its faces name vertices 12 and 0 of 8 (and -1, counting back, which is vertex 8);
        // the first fault is on line 23.
        (
            "malformed.obj",
            "line 23 refers to vertex 12, but the file has 8 vertices",
        ),
        // Its unknown material is no fault (materials are ignored); its empty face is.
        ("malformed2.obj", "line 23 is a face with 0 corners"),
        (
            "empty.3ds",
            "is a .3ds file, not a model format worldproj reads",
        ),
        ("OutOfMemory.off", "OBJ (.obj) and glTF 2.0 (.gltf, .glb)"),
    ];
    for (name, expected) in cases {
        let msg = load_err(&dir.join(name));
        assert!(msg.contains(expected), "{name}: {msg}");
    }
}

#[test]
fn obj_with_missing_material_library_and_material_loads() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(models().join("box.obj")).unwrap();
    let text = format!(
        "mtllib nowhere.mtl\n{}",
        text.replace("usemtl Default", "usemtl Nope")
    );
    let mesh = load_model(&write(dir.path(), "box.obj", text)).unwrap();
    assert_eq!(mesh.triangles.len(), 12);
}

#[test]
fn obj_extension_is_case_insensitive() {
    let dir = tempfile::tempdir().unwrap();
    let bytes = std::fs::read(models().join("box.obj")).unwrap();
    let mesh = load_model(&write(dir.path(), "BOX.Obj", bytes)).unwrap();
    assert_eq!(mesh.triangles.len(), 12);
}

#[test]
fn obj_with_nan_vertex_is_refused_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    let path = write(
        dir.path(),
        "nan.obj",
        "v 0 0 0\nv 1 0 0\nv nan 0 0\nf 1 2 3\n",
    );
    let msg = load_err(&path);
    assert!(
        msg.contains("nan.obj") && msg.contains("line 3: vertex 3"),
        "{msg}"
    );
    let path = write(
        dir.path(),
        "inf.obj",
        "v 0 0 0\nv 1 0 0\nv 0 1e39 0\nf 1 2 3\n",
    );
    let msg = load_err(&path);
    assert!(
        msg.contains("inf.obj") && msg.contains("vertex 3 is not finite"),
        "{msg}"
    );
}

#[test]
fn obj_without_faces_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let path = write(
        dir.path(),
        "points.obj",
        "v 0 0 0\nv 1 0 0\nv 0 1 0\np 1 2 3\n",
    );
    let msg = load_err(&path);
    assert!(msg.contains("points.obj: has no triangles"), "{msg}");
    // A polyline through three vertices is no face either (tobj alone would make it one).
    let path = write(
        dir.path(),
        "line.obj",
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nl 1 2 3\n",
    );
    assert!(load_err(&path).contains("has no triangles"));
}

#[test]
fn obj_bad_normal_and_texture_indices_are_refused_not_panics() {
    let dir = tempfile::tempdir().unwrap();
    // tobj 4.0.5 would take index 0 silently for "no normal".
    let text = "v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nf 1//0 2//1 3//1\n";
    let msg = load_err(&write(dir.path(), "zero.obj", text));
    assert!(msg.contains("line 5 refers to normal 0"), "{msg}");
    // tobj 4.0.5 computes `(1 - 5) as usize * 2` for it: an overflow panic in debug builds.
    let text = "v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nf 1/-5 2/1 3/1\n";
    let msg = load_err(&write(dir.path(), "back.obj", text));
    assert!(
        msg.contains("line 5 refers to texture coordinate -5 (counted back), but only 1"),
        "{msg}"
    );
    let text = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf -4 -2 -1\n";
    let msg = load_err(&write(dir.path(), "back.obj", text));
    assert!(
        msg.contains("line 4 refers to vertex -4 (counted back)"),
        "{msg}"
    );
    let text = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1/1/1/1 2 3\n";
    let msg = load_err(&write(dir.path(), "parts.obj", text));
    assert!(msg.contains("line 4: face corner '1/1/1/1'"), "{msg}");
}

#[test]
fn obj_normals_of_degenerate_vertices_are_finite_units() {
    // Vertex 3 lies only in a zero-area triangle (1, 2, 3 are on a line); vertex 5 in none.
    let dir = tempfile::tempdir().unwrap();
    let text = "v 0 0 0\nv 1 0 0\nv 2 0 0\nv 0 1 0\nv 5 5 5\nf 1 2 4\nf 1 2 3\nf 5 5 5\n";
    let mesh = load_model(&write(dir.path(), "flat.obj", text)).unwrap();
    assert!(
        mesh.normals.iter().all(|n| is_unit(*n)),
        "{:?}",
        mesh.normals
    );
    // The vertices of the real triangle take its normal, +Z.
    for (p, n) in mesh.positions.iter().zip(&mesh.normals) {
        if [Vec3::ZERO, Vec3::X, Vec3::Y].contains(p) {
            assert!((*n - Vec3::Z).length() < 1e-6, "vertex {p}: {n}");
        }
    }
}

#[test]
fn obj_with_latin1_comment_and_byte_order_mark_loads() {
    let dir = tempfile::tempdir().unwrap();
    let mut bytes = b"\xef\xbb\xbf# caf\xe9\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n".to_vec();
    bytes.extend_from_slice(b"vn 0 0 1\n");
    let mesh = load_model(&write(dir.path(), "latin1.obj", bytes)).unwrap();
    assert_eq!(mesh.triangles.len(), 1);
    assert_eq!(mesh.positions.len(), 3);
}

#[test]
fn gltf_without_its_bin_names_the_missing_file() {
    let dir = tempfile::tempdir().unwrap();
    let gltf = std::fs::read(models().join("ground_and_crate.gltf")).unwrap();
    let path = write(dir.path(), "ground_and_crate.gltf", gltf);
    let msg = load_err(&path);
    assert!(
        msg.contains("ground_and_crate.gltf") && msg.contains("ground_and_crate.bin"),
        "{msg}"
    );
}

#[test]
fn gltf_with_truncated_bin_names_the_lengths() {
    let dir = tempfile::tempdir().unwrap();
    let gltf = std::fs::read(models().join("ground_and_crate.gltf")).unwrap();
    let bin = std::fs::read(models().join("ground_and_crate.bin")).unwrap();
    write(dir.path(), "ground_and_crate.bin", &bin[..500]);
    let msg = load_err(&write(dir.path(), "ground_and_crate.gltf", gltf));
    assert!(
        msg.contains("has 500 bytes") && msg.contains("byteLength is 980"),
        "{msg}"
    );
}

#[test]
fn glb_cut_short_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let glb = std::fs::read(models().join("suzanne.glb")).unwrap();
    for len in [0, 5, 11, 12, 19, 100, 5000, glb.len() / 2, glb.len() - 1] {
        let msg = load_err(&write(dir.path(), "cut.glb", &glb[..len]));
        assert!(msg.contains("cut.glb"), "{len} bytes: {msg}");
    }
    let msg = load_err(&write(dir.path(), "cut.glb", &glb[..50_000]));
    assert!(
        msg.contains("declares 92396 bytes, but the file has 50000"),
        "{msg}"
    );
    // A header whose length is smaller than the header itself (gltf would subtract 12).
    let mut lie = glb.clone();
    lie[8..12].copy_from_slice(&4u32.to_le_bytes());
    let msg = load_err(&write(dir.path(), "lie.glb", lie));
    assert!(msg.contains("declares 4 bytes"), "{msg}");
}

/// A one-triangle glTF, (0,0,0) (1,0,0) (0,1,0) counter-clockwise seen from +Z, positions
/// only, not indexed, written as `tri.gltf` + `tri.bin` after `edit` changed its JSON.
fn triangle_gltf(dir: &Path, edit: impl Fn(String) -> String) -> PathBuf {
    let positions: [f32; 9] = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0];
    let bin: Vec<u8> = positions.iter().flat_map(|c| c.to_le_bytes()).collect();
    write(dir, "tri.bin", bin);
    let json = r#"{"asset":{"version":"2.0"},"scene":0,"scenes":[{"nodes":[0]}],
        "nodes":[{"mesh":0}],
        "meshes":[{"primitives":[{"attributes":{"POSITION":0}}]}],
        "accessors":[{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3",
                      "min":[0,0,0],"max":[1,1,0]}],
        "bufferViews":[{"buffer":0,"byteLength":36}],
        "buffers":[{"byteLength":36,"uri":"tri.bin"}]}"#;
    write(dir, "tri.gltf", edit(json.to_string()))
}

#[test]
fn gltf_triangle_without_normals_gets_face_normals() {
    let dir = tempfile::tempdir().unwrap();
    let mesh = load_model(&triangle_gltf(dir.path(), |j| j)).unwrap();
    assert_eq!(mesh.triangles, vec![[0, 1, 2]]);
    assert!(mesh.normals.iter().all(|n| (*n - Vec3::Z).length() < 1e-6));
}

#[test]
fn gltf_mirrored_node_keeps_triangles_counter_clockwise() {
    // Mirrored in x, the triangle still faces +Z; glTF says a negative determinant turns
    // the winding over, and the loader turns it back.
    let dir = tempfile::tempdir().unwrap();
    let path = triangle_gltf(dir.path(), |j| {
        j.replace(
            r#""nodes":[{"mesh":0}]"#,
            r#""nodes":[{"mesh":0,"scale":[-1,1,1]}]"#,
        )
    });
    let mesh = load_model(&path).unwrap();
    let face = face_normal(&mesh, mesh.triangles[0]).normalize();
    assert!((face - Vec3::Z).length() < 1e-6, "face normal {face}");
    assert!(mesh.normals.iter().all(|n| (*n - Vec3::Z).length() < 1e-6));
    assert!(mesh.positions.contains(&Vec3::new(-1.0, 0.0, 0.0)));
}

#[test]
fn gltf_normals_follow_the_inverse_transpose() {
    // A sloped triangle, normal (0, -1, 1)/√2, scaled (1, 1, 2): its placed geometric normal
    // is along (0, -2, 1); normals moved like positions would lean the other way, (0, -1, 2).
    let dir = tempfile::tempdir().unwrap();
    let n = std::f32::consts::FRAC_1_SQRT_2;
    let positions = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 1.0];
    let normals = [0.0, -n, n, 0.0, -n, n, 0.0, -n, n];
    let bin: Vec<u8> = positions
        .iter()
        .chain(&normals)
        .flat_map(|c: &f32| c.to_le_bytes())
        .collect();
    write(dir.path(), "slope.bin", bin);
    let json = r#"{"asset":{"version":"2.0"},"scenes":[{"nodes":[0]}],
        "nodes":[{"mesh":0,"scale":[1,1,2]}],
        "meshes":[{"primitives":[{"attributes":{"POSITION":0,"NORMAL":1}}]}],
        "accessors":[
            {"bufferView":0,"componentType":5126,"count":3,"type":"VEC3",
             "min":[0,0,0],"max":[1,1,1]},
            {"bufferView":0,"byteOffset":36,"componentType":5126,"count":3,"type":"VEC3"}],
        "bufferViews":[{"buffer":0,"byteLength":72}],
        "buffers":[{"byteLength":72,"uri":"slope.bin"}]}"#;
    let mesh = load_model(&write(dir.path(), "slope.gltf", json)).unwrap();
    let expected = Vec3::new(0.0, -2.0, 1.0).normalize();
    let face = face_normal(&mesh, mesh.triangles[0]).normalize();
    assert!((face - expected).length() < 1e-6, "face normal {face}");
    for m in &mesh.normals {
        assert!(
            (*m - expected).length() < 1e-6,
            "normal {m}, expected {expected}"
        );
    }
}

#[test]
fn gltf_faults_are_refused_not_panics() {
    let dir = tempfile::tempdir().unwrap();
    let cases: &[(&str, &str, &str)] = &[
        (
            r#""attributes":{"POSITION":0}"#,
            r#""attributes":{"POSITION":0},"mode":0"#,
            "points or lines",
        ),
        (
            r#""count":3"#,
            r#""count":1000000000"#,
            "needs 12000000000 bytes",
        ),
        (r#""count":3"#, r#""count":0"#, "has no elements"),
        (r#""count":3"#, r#""count":2"#, "not a multiple of 3"),
        // gltf's validation itself would index the accessors with 5 (a panic).
        (r#""POSITION":0"#, r#""POSITION":5"#, "POSITION accessor 5"),
        // gltf's reader would assert on 4-byte steps of 12-byte elements (a panic).
        (
            r#""buffer":0,"byteLength":36"#,
            r#""buffer":0,"byteLength":36,"byteStride":4"#,
            "steps 4 bytes",
        ),
        (
            r#""uri":"tri.bin""#,
            r#""uri":"data:application/octet-stream;base64,AAAA""#,
            "data: URI",
        ),
        (
            r#""nodes":[{"mesh":0}]"#,
            r#""nodes":[{"mesh":0,"children":[0]}]"#,
            "reached twice",
        ),
        (
            r#""nodes":[{"mesh":0}]"#,
            r#""nodes":[{"children":[1],"scale":[1e38,1,1]},{"mesh":0,"scale":[1e38,1,1]}]"#,
            "non-finite transform",
        ),
        (
            r#""min":[0,0,0]"#,
            r#""sparse":{"count":1,"indices":{"bufferView":0,"componentType":5125},"values":{"bufferView":0}},"min":[0,0,0]"#,
            "is sparse",
        ),
    ];
    for &(from, to, expected) in cases {
        let path = triangle_gltf(dir.path(), |j| {
            assert!(j.contains(from), "{from}");
            j.replace(from, to)
        });
        let msg = load_err(&path);
        assert!(
            msg.contains("tri.gltf") && msg.contains(expected),
            "{to}: {msg}"
        );
    }
}

// ---------------------------------------------------------------------------------------
// Triangle strips and fans (glTF 2.0, 3.7.2.1): the same surfaces as lists, judged by their
// areas, their signed volumes (the divergence theorem: a closed surface wound outward
// encloses its volume with a + sign) and their face normals against the shapes' own.

/// One primitive of a glTF written by [`gltf_of`]: its own positions, optional u16 indices
/// and its glTF `mode` number (0 points ... 4 triangles, 5 strip, 6 fan).
struct Prim {
    positions: Vec<Vec3>,
    indices: Option<Vec<u16>>,
    mode: u32,
}

/// Writes `NAME.gltf` and `NAME.bin` in `dir`: one node, one mesh, the primitives `prims`.
fn gltf_of(dir: &Path, name: &str, prims: &[Prim]) -> PathBuf {
    let mut bin: Vec<u8> = Vec::new();
    let (mut views, mut accessors, mut primitives) = (vec![], vec![], vec![]);
    for p in prims {
        let (lo, hi) = p.positions.iter().fold(
            (Vec3::splat(f32::MAX), Vec3::splat(f32::MIN)),
            |(lo, hi), &q| (lo.min(q), hi.max(q)),
        );
        let start = bin.len();
        bin.extend(
            p.positions
                .iter()
                .flat_map(|q| q.to_array())
                .flat_map(f32::to_le_bytes),
        );
        views.push(format!(
            r#"{{"buffer":0,"byteOffset":{start},"byteLength":{}}}"#,
            bin.len() - start
        ));
        accessors.push(format!(
            r#"{{"bufferView":{},"componentType":5126,"count":{},"type":"VEC3","min":[{},{},{}],"max":[{},{},{}]}}"#,
            views.len() - 1,
            p.positions.len(),
            lo.x, lo.y, lo.z, hi.x, hi.y, hi.z
        ));
        let position = accessors.len() - 1;
        let indices = match &p.indices {
            Some(idx) => {
                let start = bin.len();
                bin.extend(idx.iter().flat_map(|i| i.to_le_bytes()));
                views.push(format!(
                    r#"{{"buffer":0,"byteOffset":{start},"byteLength":{}}}"#,
                    bin.len() - start
                ));
                // The next view starts on a 4-byte boundary, as glTF asks of floats.
                bin.resize(bin.len().next_multiple_of(4), 0);
                accessors.push(format!(
                    r#"{{"bufferView":{},"componentType":5123,"count":{},"type":"SCALAR"}}"#,
                    views.len() - 1,
                    idx.len()
                ));
                format!(r#","indices":{}"#, accessors.len() - 1)
            }
            None => String::new(),
        };
        primitives.push(format!(
            r#"{{"attributes":{{"POSITION":{position}}}{indices},"mode":{}}}"#,
            p.mode
        ));
    }
    write(dir, &format!("{name}.bin"), &bin);
    let json = format!(
        r#"{{"asset":{{"version":"2.0"}},"scene":0,"scenes":[{{"nodes":[0]}}],"nodes":[{{"mesh":0}}],
            "meshes":[{{"primitives":[{}]}}],"accessors":[{}],"bufferViews":[{}],
            "buffers":[{{"byteLength":{},"uri":"{name}.bin"}}]}}"#,
        primitives.join(","),
        accessors.join(","),
        views.join(","),
        bin.len()
    );
    write(dir, &format!("{name}.gltf"), json)
}

/// The mesh's triangles as position triples, each turned (keeping its winding) to start at
/// its smallest corner, sorted: two meshes with the same surface, wound the same way, and
/// any vertex numbering give the same list.
fn triangle_set(mesh: &TriMesh) -> Vec<[[u32; 3]; 3]> {
    let mut set: Vec<[[u32; 3]; 3]> = mesh
        .triangles
        .iter()
        .map(|t| {
            let c = t.map(|i| mesh.positions[i as usize].to_array().map(f32::to_bits));
            let k = (0..3).min_by_key(|&k| c[k]).unwrap();
            [c[k], c[(k + 1) % 3], c[(k + 2) % 3]]
        })
        .collect();
    set.sort();
    set
}

/// The signed volume the triangles enclose: sum of a . (b x c) / 6.
fn signed_volume(mesh: &TriMesh) -> f32 {
    mesh.triangles
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|i| mesh.positions[i as usize]);
            a.dot(b.cross(c)) / 6.0
        })
        .sum()
}

fn area(mesh: &TriMesh) -> f32 {
    mesh.triangles
        .iter()
        .map(|&t| face_normal(mesh, t).length() / 2.0)
        .sum()
}

#[test]
fn gltf_quad_as_strip_and_fan_is_the_same_as_a_list() {
    // A 2 x 3 rectangle in the z = 0 plane, facing +Z: area 6. Strip, fan and list all cut
    // it along the diagonal from (2, 0) to (0, 3).
    let (bl, br) = (Vec3::new(0.0, 0.0, 0.0), Vec3::new(2.0, 0.0, 0.0));
    let (tr, tl) = (Vec3::new(2.0, 3.0, 0.0), Vec3::new(0.0, 3.0, 0.0));
    let corners = vec![bl, br, tr, tl];
    let quads = [
        ("list", vec![bl, br, tl, br, tr, tl], None, 4),
        ("strip", vec![bl, br, tl, tr], None, 5),
        ("strip_indexed", corners.clone(), Some(vec![0, 1, 3, 2]), 5),
        ("fan", vec![br, tr, tl, bl], None, 6),
        ("fan_indexed", corners.clone(), Some(vec![1, 2, 3, 0]), 6),
    ];
    let dir = tempfile::tempdir().unwrap();
    let mut sets = vec![];
    for (name, positions, indices, mode) in quads {
        let path = gltf_of(
            dir.path(),
            name,
            &[Prim {
                positions,
                indices,
                mode,
            }],
        );
        let mesh = load_model(&path).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(mesh.triangles.len(), 2, "{name}: {:?}", mesh.triangles);
        assert!(
            (area(&mesh) - 6.0).abs() < 1e-5,
            "{name}: area {}",
            area(&mesh)
        );
        for &t in &mesh.triangles {
            let n = face_normal(&mesh, t).normalize();
            assert!(
                (n - Vec3::Z).length() < 1e-6,
                "{name}: triangle {t:?} faces {n}"
            );
        }
        assert!(
            mesh.normals.iter().all(|n| (*n - Vec3::Z).length() < 1e-6),
            "{name}"
        );
        sets.push((name, triangle_set(&mesh)));
    }
    for (name, set) in &sets[1..] {
        assert_eq!(set, &sets[0].1, "{name} against the list");
    }
}

#[test]
fn gltf_cube_as_one_strip_is_closed_and_wound_outward() {
    // The unit cube's corners, numbered x * 4 + y * 2 + z, as one 14-index strip (found by
    // a search over strips whose triangles alternate as glTF says; the assertions below are
    // the cube's, not the search's).
    let positions: Vec<Vec3> = (0..8)
        .map(|i| Vec3::new((i >> 2) as f32, ((i >> 1) & 1) as f32, (i & 1) as f32))
        .collect();
    let strip = vec![0, 1, 2, 3, 7, 1, 5, 0, 4, 2, 6, 7, 4, 5];
    let dir = tempfile::tempdir().unwrap();
    let path = gltf_of(
        dir.path(),
        "cube",
        &[Prim {
            positions,
            indices: Some(strip),
            mode: 5,
        }],
    );
    let mesh = load_model(&path).unwrap();
    assert_eq!(mesh.triangles.len(), 12);
    assert_eq!(mesh.open_edges(), 0, "the strip's triangles close the cube");
    assert!(
        (signed_volume(&mesh) - 1.0).abs() < 1e-6,
        "volume {}",
        signed_volume(&mesh)
    );
    assert!((area(&mesh) - 6.0).abs() < 1e-6);
    let centre = Vec3::splat(0.5);
    for &t in &mesh.triangles {
        let n = face_normal(&mesh, t).normalize();
        let at = t.map(|i| mesh.positions[i as usize]).iter().sum::<Vec3>() / 3.0;
        // Each triangle lies on a face: its normal is that face's outward axis.
        let axis = (at - centre).abs().max_position();
        let mut outward = Vec3::ZERO;
        outward[axis] = (at - centre)[axis].signum();
        assert!(
            (n - outward).length() < 1e-6,
            "triangle {t:?} faces {n}, not {outward}"
        );
    }
    // Corner normals from the faces: the diagonals, pointing out.
    for (p, n) in mesh.positions.iter().zip(&mesh.normals) {
        let diagonal = (*p - centre).normalize();
        assert!((*n - diagonal).length() < 1e-5, "normal {n} at {p}");
    }
}

#[test]
fn gltf_octahedron_as_two_fans_is_closed_and_wound_outward() {
    // The octahedron of the six unit axis points: a fan around +Y (not indexed) and one
    // around -Y (indexed), the ring going the other way round. Volume 4/3; eight
    // equilateral faces of edge sqrt(2), area sqrt(3)/2 each.
    let ring = [Vec3::X, Vec3::NEG_Z, Vec3::NEG_X, Vec3::Z];
    let top = vec![Vec3::Y, ring[0], ring[1], ring[2], ring[3], ring[0]];
    let bottom = vec![Vec3::NEG_Y, ring[0], ring[1], ring[2], ring[3]];
    let dir = tempfile::tempdir().unwrap();
    let path = gltf_of(
        dir.path(),
        "octahedron",
        &[
            Prim {
                positions: top,
                indices: None,
                mode: 6,
            },
            Prim {
                positions: bottom,
                indices: Some(vec![0, 1, 4, 3, 2, 1]),
                mode: 6,
            },
        ],
    );
    let mesh = load_model(&path).unwrap();
    assert_eq!(mesh.triangles.len(), 8);
    assert_eq!(mesh.open_edges(), 0);
    let volume = signed_volume(&mesh);
    assert!((volume - 4.0 / 3.0).abs() < 1e-6, "volume {volume}");
    for &t in &mesh.triangles {
        let n = face_normal(&mesh, t);
        assert!((n.length() / 2.0 - 3f32.sqrt() / 2.0).abs() < 1e-6);
        // A face of the octahedron has the outward normal (+-1, +-1, +-1)/sqrt(3) of the
        // octant its centre is in.
        let at = t.map(|i| mesh.positions[i as usize]).iter().sum::<Vec3>() / 3.0;
        let outward = at.signum() / 3f32.sqrt();
        assert!((n.normalize() - outward).length() < 1e-6, "{t:?} faces {n}");
    }
}

#[test]
fn gltf_strips_joined_by_repeated_corners_leave_out_the_joins() {
    // Two unit quads, x in [0, 1] and [3, 4], as one strip joined the usual way: the last
    // corner of the first and the first of the second repeated (0 1 2 3 3 4 4 5 6 7). The
    // four joining triangles have no area and are left out; the second quad's triangles
    // keep the alternation (they start at an even place) and face +Z like the first's.
    let quad = |x: f32| {
        [(0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (1.0, 1.0)].map(|(u, v)| Vec3::new(x + u, v, 0.0))
    };
    let positions: Vec<Vec3> = quad(0.0).into_iter().chain(quad(3.0)).collect();
    let dir = tempfile::tempdir().unwrap();
    let path = gltf_of(
        dir.path(),
        "joined",
        &[Prim {
            positions,
            indices: Some(vec![0, 1, 2, 3, 3, 4, 4, 5, 6, 7]),
            mode: 5,
        }],
    );
    let mesh = load_model(&path).unwrap();
    assert_eq!(mesh.triangles.len(), 4, "{:?}", mesh.triangles);
    assert!((area(&mesh) - 2.0).abs() < 1e-6);
    for &t in &mesh.triangles {
        assert!(t[0] != t[1] && t[1] != t[2] && t[0] != t[2], "{t:?}");
        let n = face_normal(&mesh, t).normalize();
        assert!((n - Vec3::Z).length() < 1e-6, "triangle {t:?} faces {n}");
    }
}

#[test]
fn gltf_points_and_lines_are_refused_by_name_and_short_strips_too() {
    let dir = tempfile::tempdir().unwrap();
    let positions = vec![Vec3::ZERO, Vec3::X, Vec3::Y, Vec3::ONE];
    // POINTS, LINES, LINE_LOOP, LINE_STRIP.
    for mode in 0..4 {
        let prim = Prim {
            positions: positions.clone(),
            indices: None,
            mode,
        };
        let msg = load_err(&gltf_of(dir.path(), &format!("mode{mode}"), &[prim]));
        assert!(
            msg.contains(&format!("mode{mode}.gltf")) && msg.contains("points or lines"),
            "mode {mode}: {msg}"
        );
    }
    for (mode, name) in [(5, "TRIANGLE_STRIP"), (6, "TRIANGLE_FAN")] {
        let prim = Prim {
            positions: positions[..2].to_vec(),
            indices: None,
            mode,
        };
        let msg = load_err(&gltf_of(dir.path(), "short", &[prim]));
        assert!(
            msg.contains("short.gltf") && msg.contains(&format!("{name} of 2 corners")),
            "{msg}"
        );
    }
}

// ---------------------------------------------------------------------------------------
// Mutated files

/// What a load of a mutated file may give: a valid mesh, or an error naming the file.
fn check_mutant(path: &Path) -> std::result::Result<(), TestCaseError> {
    match load_model(path) {
        Ok(mesh) => {
            prop_assert!(!mesh.triangles.is_empty());
            prop_assert!(mesh.positions.iter().all(|p| p.is_finite()));
            prop_assert!(mesh.normals.iter().all(|n| is_unit(*n)));
            let n = mesh.positions.len();
            prop_assert!(mesh.triangles.iter().flatten().all(|&i| (i as usize) < n));
        }
        Err(e) => {
            let name = path.file_name().unwrap().to_string_lossy().into_owned();
            prop_assert!(e.to_string().contains(&name), "{}", e);
        }
    }
    Ok(())
}

/// Byte edits: (position as a fraction, 0 flip / 1 cut there / 2 insert, a byte).
fn byte_edits() -> impl Strategy<Value = Vec<(f64, u8, u8)>> {
    prop::collection::vec((0.0f64..1.0, 0u8..3, any::<u8>()), 1..8)
}

fn mutate(mut bytes: Vec<u8>, edits: &[(f64, u8, u8)]) -> Vec<u8> {
    for &(at, op, byte) in edits {
        let i = ((at * bytes.len() as f64) as usize).min(bytes.len());
        match op {
            0 if i < bytes.len() => bytes[i] ^= byte.max(1),
            1 => bytes.truncate(i),
            _ => bytes.insert(i, byte),
        }
    }
    bytes
}

proptest! {
    #![proptest_config(proptest_config(64))]

    #[test]
    fn mutated_models_never_panic(which in 0usize..3, edits in byte_edits()) {
        let dir = tempfile::tempdir().unwrap();
        let name = ["box.obj", "suzanne.glb", "ground_and_crate.gltf"][which];
        let bytes = std::fs::read(models().join(name)).unwrap();
        let bin = std::fs::read(models().join("ground_and_crate.bin")).unwrap();
        write(dir.path(), "ground_and_crate.bin", bin);
        let path = write(dir.path(), name, mutate(bytes, &edits));
        check_mutant(&path)?;
    }

    #[test]
    fn mutated_bin_buffers_never_panic(edits in byte_edits()) {
        let dir = tempfile::tempdir().unwrap();
        let gltf = std::fs::read(models().join("ground_and_crate.gltf")).unwrap();
        let bin = std::fs::read(models().join("ground_and_crate.bin")).unwrap();
        write(dir.path(), "ground_and_crate.bin", mutate(bin, &edits));
        check_mutant(&write(dir.path(), "ground_and_crate.gltf", gltf))?;
    }
}
