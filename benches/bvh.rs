//! Primary rays against a BVH: worldproj's [`Bvh`] against obvhs 0.4's CWBVH (its fastest CPU
//! traversal: 8-wide compressed nodes, SSE) on the same triangles and the same rays.
//!
//! `cargo bench --bench bvh`. Two meshes: Blender's Suzanne (`assets/models/suzanne.glb`, read
//! here with the gltf crate directly, so the bench does not depend on worldproj's model
//! loader) and a procedural icosphere of 20 480 triangles. A pinhole camera at (0, 0, 3)
//! looking down -Z frames each mesh to fill about 60% of a 512x512 image; one ray per pixel,
//! single-threaded, figures in rays per second. The setup checks that both hierarchies give
//! the same distance for every pixel and that worldproj's agrees with brute force on a few
//! hundred pixels, then prints build times and a one-line summary per mesh.

use std::hint::black_box;
use std::time::{Duration, Instant};

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use glam::{Mat4, Vec3, Vec3A};
use obvhs::cwbvh::builder::build_cwbvh_from_tris;
use obvhs::cwbvh::CwBvh;
use obvhs::ray::{Ray, RayHit};
use obvhs::triangle::Triangle;
use obvhs::BvhBuildParams;
use worldproj::scene::bvh::Bvh;
use worldproj::scene::mesh::TriMesh;

const SIZE: usize = 512;
const EYE: Vec3 = Vec3::new(0.0, 0.0, 3.0);

/// The triangles of every mesh in a binary glTF's default scene, node transforms applied
/// (positions only; normals are not needed here).
fn load_glb(path: &str) -> TriMesh {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{path}: {e}"));
    let gltf = gltf::Gltf::from_slice(&bytes).unwrap_or_else(|e| panic!("{path}: {e}"));
    let blob = gltf.blob.as_deref();
    let mut mesh = TriMesh::default();
    let Some(scene) = gltf.default_scene().or_else(|| gltf.scenes().next()) else {
        panic!("{path}: no scene");
    };
    let mut nodes: Vec<(gltf::Node, Mat4)> = scene.nodes().map(|n| (n, Mat4::IDENTITY)).collect();
    while let Some((node, parent)) = nodes.pop() {
        let world_from_node = parent * Mat4::from_cols_array_2d(&node.transform().matrix());
        nodes.extend(node.children().map(|c| (c, world_from_node)));
        let Some(m) = node.mesh() else { continue };
        for primitive in m.primitives() {
            let reader = primitive.reader(|buffer| match buffer.source() {
                gltf::buffer::Source::Bin => blob,
                gltf::buffer::Source::Uri(_) => None,
            });
            let first = mesh.positions.len() as u32;
            let Some(positions) = reader.read_positions() else {
                continue;
            };
            mesh.positions
                .extend(positions.map(|p| world_from_node.transform_point3(Vec3::from(p))));
            let count = mesh.positions.len() as u32 - first;
            let indices: Vec<u32> = match reader.read_indices() {
                Some(i) => i.into_u32().collect(),
                None => (0..count).collect(),
            };
            mesh.triangles.extend(
                indices
                    .chunks_exact(3)
                    .map(|t| [first + t[0], first + t[1], first + t[2]]),
            );
        }
    }
    mesh.normals = vec![Vec3::Z; mesh.positions.len()];
    mesh
}

/// A unit icosphere: the icosahedron with each face split into 4^level, shared vertices.
fn icosphere(level: u32) -> TriMesh {
    let p = (1.0 + 5f32.sqrt()) / 2.0;
    let mut positions: Vec<Vec3> = [
        [-1.0, p, 0.0],
        [1.0, p, 0.0],
        [-1.0, -p, 0.0],
        [1.0, -p, 0.0],
        [0.0, -1.0, p],
        [0.0, 1.0, p],
        [0.0, -1.0, -p],
        [0.0, 1.0, -p],
        [p, 0.0, -1.0],
        [p, 0.0, 1.0],
        [-p, 0.0, -1.0],
        [-p, 0.0, 1.0],
    ]
    .iter()
    .map(|&v| Vec3::from(v).normalize())
    .collect();
    let mut tris: Vec<[u32; 3]> = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    for _ in 0..level {
        let mut mids = std::collections::HashMap::new();
        let mut mid = |a: u32, b: u32, positions: &mut Vec<Vec3>| {
            *mids.entry((a.min(b), a.max(b))).or_insert_with(|| {
                positions.push((positions[a as usize] + positions[b as usize]).normalize());
                positions.len() as u32 - 1
            })
        };
        tris = tris
            .iter()
            .flat_map(|&[a, b, c]| {
                let (ab, bc, ca) = (
                    mid(a, b, &mut positions),
                    mid(b, c, &mut positions),
                    mid(c, a, &mut positions),
                );
                [[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]
            })
            .collect();
    }
    TriMesh {
        normals: positions.clone(),
        positions,
        triangles: tris,
    }
}

/// Unit directions of a pinhole camera at [`EYE`] looking down -Z, one per pixel centre, row
/// by row, with a field of view that makes the mesh's silhouette span 60% of the image across
/// its larger dimension.
fn primary_dirs(mesh: &TriMesh) -> Vec<Vec3> {
    let extent = mesh
        .positions
        .iter()
        .map(|p| (*p - EYE).truncate().abs().max_element() / (EYE.z - p.z))
        .fold(0.0, f32::max);
    let tan_half = extent / 0.6;
    let mut dirs = Vec::with_capacity(SIZE * SIZE);
    for y in 0..SIZE {
        for x in 0..SIZE {
            let sx = (2.0 * (x as f32 + 0.5) / SIZE as f32 - 1.0) * tan_half;
            let sy = (1.0 - 2.0 * (y as f32 + 0.5) / SIZE as f32) * tan_half;
            dirs.push(Vec3::new(sx, sy, -1.0).normalize());
        }
    }
    dirs
}

/// The same mesh for obvhs: its triangles, in the order of its hierarchy's leaves (so
/// traversal indexes them directly, as obvhs's cornell box example does).
struct Obvhs {
    bvh: CwBvh,
    tris: Vec<Triangle>,
}

fn obvhs_triangles(mesh: &TriMesh) -> Vec<Triangle> {
    mesh.triangles
        .iter()
        .map(|t| {
            let [v0, v1, v2] = t.map(|i| Vec3A::from(mesh.positions[i as usize]));
            Triangle { v0, v1, v2 }
        })
        .collect()
}

fn build_obvhs(tris: &[Triangle], params: BvhBuildParams) -> Obvhs {
    let bvh = build_cwbvh_from_tris(tris, params, &mut Duration::default());
    let tris = bvh
        .primitive_indices
        .iter()
        .map(|&i| tris[i as usize])
        .collect();
    Obvhs { bvh, tris }
}

impl Obvhs {
    /// The closest hit distance, infinity for a miss.
    #[inline]
    fn trace(&self, dir: Vec3) -> f32 {
        let ray = Ray::new_inf(EYE.into(), dir.into());
        let mut hit = RayHit::none();
        self.bvh
            .ray_traverse(ray, &mut hit, |ray, id| self.tris[id].intersect(ray));
        hit.t
    }
}

fn ours_t(bvh: &Bvh, dir: Vec3) -> f32 {
    bvh.intersect(EYE, dir, f32::INFINITY)
        .map_or(f32::INFINITY, |h| h.t)
}

/// The closest hit by testing every triangle (Möller–Trumbore), for a sanity check.
fn brute_force_t(mesh: &TriMesh, o: Vec3, d: Vec3) -> f32 {
    let mut best = f32::INFINITY;
    for t in &mesh.triangles {
        let [p0, p1, p2] = t.map(|i| mesh.positions[i as usize]);
        let (e1, e2) = (p1 - p0, p2 - p0);
        let pv = d.cross(e2);
        let det = e1.dot(pv);
        if det == 0.0 {
            continue;
        }
        let tv = o - p0;
        let u = tv.dot(pv) / det;
        let qv = tv.cross(e1);
        let v = d.dot(qv) / det;
        let t = e2.dot(qv) / det;
        if u >= 0.0 && v >= 0.0 && u + v <= 1.0 && t > 0.0 && t < best {
            best = t;
        }
    }
    best
}

/// The shortest of `runs` timings of `f`.
fn best_time(runs: usize, mut f: impl FnMut()) -> Duration {
    (0..runs)
        .map(|_| {
            let start = Instant::now();
            f();
            start.elapsed()
        })
        .min()
        .unwrap_or_default()
}

fn ms(d: Duration) -> f64 {
    d.as_secs_f64() * 1e3
}

fn primary_rays(c: &mut Criterion) {
    let suzanne = load_glb(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/assets/models/suzanne.glb"
    ));
    let sphere = icosphere(5);
    for (name, mesh) in [("suzanne", &suzanne), ("sphere20k", &sphere)] {
        // Build both, and time the builds (best of several).
        let bvh = Bvh::new(mesh);
        let (lo, hi) = bvh.bounds();
        let ours_build = best_time(10, || drop(black_box(Bvh::new(mesh))));
        let tris = obvhs_triangles(mesh);
        let params = BvhBuildParams::medium_build();
        let theirs = build_obvhs(&tris, params);
        let theirs_build = best_time(10, || drop(black_box(build_obvhs(&tris, params))));
        let dirs = primary_dirs(mesh);

        // Same answers: every pixel against obvhs, a sample of pixels against brute force.
        let mut hits = 0;
        for (i, &d) in dirs.iter().enumerate() {
            let (a, b) = (ours_t(&bvh, d), theirs.trace(d));
            let same = (a == b) || (a - b).abs() <= 1e-4 * a.max(b);
            assert!(same, "{name}: pixel {i}: worldproj t {a}, obvhs t {b}");
            hits += usize::from(a.is_finite());
        }
        for &d in dirs.iter().step_by(997) {
            let (a, b) = (ours_t(&bvh, d), brute_force_t(mesh, EYE, d));
            assert!(
                (a == b) || (a - b).abs() <= 1e-4 * a,
                "{name}: t {a}, brute force {b}"
            );
        }
        let coverage = hits as f64 / dirs.len() as f64;
        println!(
            "{name}: {} triangles, bounds {lo} to {hi}, {:.0}% of pixels hit; build: worldproj \
             {:.2} ms, obvhs cwbvh (medium_build) {:.2} ms",
            mesh.triangles.len(),
            100.0 * coverage,
            ms(ours_build),
            ms(theirs_build),
        );

        // A quick timing of our own for the summary line (criterion's figures follow): frames
        // of the two alternating, the fastest of each, so that both see the same load.
        let frame = |trace: &dyn Fn(Vec3) -> f32| {
            let start = Instant::now();
            for &d in &dirs {
                black_box(trace(black_box(d)));
            }
            start.elapsed()
        };
        let (mut ours, mut obvhs) = (Duration::MAX, Duration::MAX);
        for _ in 0..10 {
            ours = ours.min(frame(&|d| ours_t(&bvh, d)));
            obvhs = obvhs.min(frame(&|d| theirs.trace(d)));
        }
        let rate = |t: Duration| dirs.len() as f64 / t.as_secs_f64() / 1e6;
        let (ours, obvhs) = (rate(ours), rate(obvhs));
        println!(
            "summary {name}: worldproj {ours:.2} Mrays/s, obvhs cwbvh {obvhs:.2} Mrays/s, \
             worldproj/obvhs {:.2}x (one thread, fastest of 10 alternating frames)",
            ours / obvhs
        );

        let mut g = c.benchmark_group(format!("bvh/{name}"));
        g.sample_size(10);
        g.measurement_time(Duration::from_secs(8));
        g.throughput(Throughput::Elements(dirs.len() as u64));
        g.bench_function("worldproj", |b| {
            b.iter(|| {
                for &d in &dirs {
                    black_box(bvh.intersect(EYE, black_box(d), f32::INFINITY));
                }
            })
        });
        g.bench_function("obvhs_cwbvh", |b| {
            b.iter(|| {
                for &d in &dirs {
                    black_box(theirs.trace(black_box(d)));
                }
            })
        });
        g.finish();
    }
}

criterion_group!(benches, primary_rays);
criterion_main!(benches);
