//! The BVH against a brute-force test of every triangle, on hard meshes and rays.

use super::*;
use crate::math::Rng;

// ---- meshes ------------------------------------------------------------------------------

fn mesh_of(tris: &[[Vec3; 3]]) -> TriMesh {
    TriMesh {
        positions: tris.iter().flatten().copied().collect(),
        normals: vec![Vec3::Z; tris.len() * 3],
        triangles: (0..tris.len() as u32)
            .map(|i| [3 * i, 3 * i + 1, 3 * i + 2])
            .collect(),
    }
}

fn rand_vec(rng: &mut Rng, lo: f32, hi: f32) -> Vec3 {
    let mut c = || rng.range(lo as f64, hi as f64) as f32;
    Vec3::new(c(), c(), c())
}

fn rand_dir(rng: &mut Rng) -> Vec3 {
    rng.unit_dir().as_vec3()
}

/// `n` random triangles of size about 0.05 to 0.4 in the cube [-1, 1]^3.
fn soup(n: usize, seed: u64) -> TriMesh {
    let mut rng = Rng(seed);
    let tris: Vec<[Vec3; 3]> = (0..n)
        .map(|_| {
            let c = rand_vec(&mut rng, -1.0, 1.0);
            let s = rng.range(0.05, 0.4) as f32;
            [
                c + rand_vec(&mut rng, -s, s),
                c + rand_vec(&mut rng, -s, s),
                c + rand_vec(&mut rng, -s, s),
            ]
        })
        .collect();
    mesh_of(&tris)
}

/// A unit icosphere: the icosahedron with each face split into 4^level, shared vertices.
fn icosphere(level: u32) -> TriMesh {
    let p = (1.0 + 5f32.sqrt()) / 2.0;
    let mut positions: Vec<Vec3> = [
        (-1.0, p, 0.0),
        (1.0, p, 0.0),
        (-1.0, -p, 0.0),
        (1.0, -p, 0.0),
        (0.0, -1.0, p),
        (0.0, 1.0, p),
        (0.0, -1.0, -p),
        (0.0, 1.0, -p),
        (p, 0.0, -1.0),
        (p, 0.0, 1.0),
        (-p, 0.0, -1.0),
        (-p, 0.0, 1.0),
    ]
    .iter()
    .map(|&(x, y, z)| Vec3::new(x, y, z).normalize())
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
                let m = (positions[a as usize] + positions[b as usize]).normalize();
                positions.push(m);
                positions.len() as u32 - 1
            })
        };
        tris = tris
            .iter()
            .flat_map(|&[a, b, c]| {
                let ab = mid(a, b, &mut positions);
                let bc = mid(b, c, &mut positions);
                let ca = mid(c, a, &mut positions);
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

/// An `n` x `n` grid of unit squares, two triangles each (diagonal from (i, j) to (i + 1,
/// j + 1)), in the plane z = 0, its vertices moved by `f`.
fn grid(n: u32, f: impl Fn(Vec3) -> Vec3) -> TriMesh {
    let positions: Vec<Vec3> = (0..=n)
        .flat_map(|j| (0..=n).map(move |i| Vec3::new(i as f32, j as f32, 0.0)))
        .map(f)
        .collect();
    let at = |i: u32, j: u32| j * (n + 1) + i;
    let triangles = (0..n)
        .flat_map(|j| {
            (0..n).flat_map(move |i| {
                [
                    [at(i, j), at(i + 1, j), at(i + 1, j + 1)],
                    [at(i, j), at(i + 1, j + 1), at(i, j + 1)],
                ]
            })
        })
        .collect();
    TriMesh {
        normals: vec![Vec3::Z; positions.len()],
        positions,
        triangles,
    }
}

// ---- the reference -----------------------------------------------------------------------

/// Möller–Trumbore (1997), two-sided, on its own and in `f64` (so that it is the more
/// precise of the two): the closest `(t, triangle)` in `(0, t_max)` over all triangles.
fn brute_force(mesh: &TriMesh, o: Vec3, d: Vec3, t_max: f32) -> Option<(f32, u32)> {
    let (o, d) = (o.as_dvec3(), d.as_dvec3());
    let mut best: Option<(f64, u32)> = None;
    for (i, tri) in mesh.triangles.iter().enumerate() {
        let [p0, p1, p2] = tri.map(|k| mesh.positions[k as usize].as_dvec3());
        let (e1, e2) = (p1 - p0, p2 - p0);
        let pv = d.cross(e2);
        let det = e1.dot(pv);
        if det == 0.0 {
            continue;
        }
        let inv = 1.0 / det;
        let tv = o - p0;
        let u = tv.dot(pv) * inv;
        let qv = tv.cross(e1);
        let v = d.dot(qv) * inv;
        let t = e2.dot(qv) * inv;
        let limit = best.map_or(t_max as f64, |b| b.0);
        if u >= 0.0 && v >= 0.0 && u + v <= 1.0 && t > 0.0 && t < limit {
            best = Some((t, i as u32));
        }
    }
    best.map(|(t, i)| (t as f32, i))
}

/// How close the ray passes to the boundary of triangle `tri`, in `f64`: the smallest
/// barycentric coordinate of its crossing of the triangle's plane (negative outside).
fn edge_margin(mesh: &TriMesh, tri: u32, o: Vec3, d: Vec3) -> f64 {
    let [p0, p1, p2] = mesh.triangles[tri as usize].map(|k| mesh.positions[k as usize].as_dvec3());
    let (o, d) = (o.as_dvec3(), d.as_dvec3());
    let (e1, e2) = (p1 - p0, p2 - p0);
    let pv = d.cross(e2);
    let det = e1.dot(pv);
    let tv = o - p0;
    let u = tv.dot(pv) / det;
    let v = d.dot(tv.cross(e1)) / det;
    u.min(v).min(1.0 - u - v)
}

/// Compares `bvh.intersect` with the brute force on every ray; returns how many differed
/// in a way the reference's rounding near an edge explains (the ray within `1e-5` in
/// barycentrics of the boundary of the triangle one of them hit and the other did not).
/// Any other difference fails.
fn compare(mesh: &TriMesh, bvh: &Bvh, rays: &[(Vec3, Vec3, f32)]) -> usize {
    let mut ambiguous = 0;
    for (n, &(o, d, t_max)) in rays.iter().enumerate() {
        let ours = bvh.intersect(o, d, t_max);
        let reference = brute_force(mesh, o, d, t_max);
        if let Some(h) = ours {
            // The hit lies on the triangle it names, at the barycentrics it gives.
            let [p0, p1, p2] =
                mesh.triangles[h.triangle as usize].map(|k| mesh.positions[k as usize]);
            let p = (1.0 - h.u - h.v) * p0 + h.u * p1 + h.v * p2;
            let q = o + h.t * d;
            let scale = 1.0 + q.abs().max_element();
            assert!(
                (p - q).length() < 1e-4 * scale,
                "ray {n}: hit {h:?} at {q} but barycentrics give {p}"
            );
            assert!(
                h.u >= -1e-6 && h.v >= -1e-6 && h.u + h.v <= 1.0 + 1e-6,
                "ray {n}: {h:?}"
            );
            assert!(
                h.t > 0.0 && h.t < t_max,
                "ray {n}: {h:?} outside (0, {t_max})"
            );
        }
        let agree = match (ours, reference) {
            (None, None) => true,
            // 1e-5 relative, and a few f32 steps of the coordinates for hits very near
            // the origin.
            (Some(h), Some((t, _))) => {
                (h.t - t).abs() <= 1e-5 * t + 1e-6 * (1.0 + o.length()) / d.length()
            }
            _ => false,
        };
        if agree {
            continue;
        }
        // The closer of the two hits must be one the other test could round away.
        let closer = match (ours, reference) {
            (Some(h), Some((t, i))) if t < h.t => i,
            (Some(h), _) => h.triangle,
            (None, Some((_, i))) => i,
            (None, None) => unreachable!(),
        };
        let margin = edge_margin(mesh, closer, o, d);
        assert!(
            margin.abs() < 1e-5,
            "ray {n} ({o}, {d}, t_max {t_max}): ours {ours:?}, brute force {reference:?}, \
             margin {margin:e}"
        );
        ambiguous += 1;
    }
    ambiguous
}

/// The most pairs on a path from the top to a leaf, counted.
fn max_depth(bvh: &Bvh) -> usize {
    let Some(top) = bvh.pairs.first() else {
        return 0;
    };
    let mut deepest = 0;
    let mut stack = vec![(top.link[0], 1)];
    while let Some((link, levels)) = stack.pop() {
        deepest = deepest.max(levels);
        if link.count == 0 {
            for child in bvh.pairs[link.index as usize].link {
                stack.push((child, levels + 1));
            }
        }
    }
    deepest
}

/// Every triangle is in exactly one leaf, each leaf holds 1 to 4, every box contains its
/// triangles and children, pairs and leaves are in depth-first order, and the tree is no
/// deeper than the traversal stack allows.
fn check_structure(mesh: &TriMesh, bvh: &Bvh) {
    let mut seen = vec![0u32; mesh.triangles.len()];
    let contains =
        |(lo, hi): (Vec3, Vec3), (a, b): (Vec3, Vec3)| lo.cmple(a).all() && hi.cmpge(b).all();
    let top = &bvh.pairs[0];
    assert_eq!(top.bounds(1), (Vec3::INFINITY, Vec3::INFINITY));
    let mut stack = vec![(top.link[0], top.bounds(0))];
    let (mut next_pair, mut next_packet) = (1, 0);
    while let Some((link, bounds)) = stack.pop() {
        if link.count > 0 {
            assert!((1..=4).contains(&link.count));
            assert_eq!(link.index, next_packet, "leaves in depth-first order");
            next_packet += 1;
            for l in 0..link.count as usize {
                let id = bvh.ids[link.index as usize][l];
                seen[id as usize] += 1;
                let [a, b, c] = mesh.triangles[id as usize].map(|k| mesh.positions[k as usize]);
                assert!(contains(bounds, (a.min(b).min(c), a.max(b).max(c))));
            }
        } else {
            assert_eq!(link.index, next_pair, "pairs in depth-first order");
            next_pair += 1;
            let pair = &bvh.pairs[link.index as usize];
            for side in [1, 0] {
                assert!(contains(bounds, pair.bounds(side)));
                stack.push((pair.link[side], pair.bounds(side)));
            }
        }
    }
    assert_eq!(next_pair as usize, bvh.pairs.len());
    assert_eq!(next_packet as usize, bvh.packets.len());
    assert!(seen.iter().all(|&s| s == 1), "each triangle in one leaf");
    assert_eq!(max_depth(bvh), bvh.levels);
    assert!(bvh.levels <= MAX_LEVELS);
}

// ---- tests -------------------------------------------------------------------------------

#[test]
fn matches_brute_force_on_a_triangle_soup() {
    let mesh = soup(3000, 1);
    let bvh = Bvh::new(&mesh);
    check_structure(&mesh, &bvh);
    let mut rng = Rng(2);
    let rays: Vec<(Vec3, Vec3, f32)> = (0..5000)
        .map(|k| {
            let o = rand_vec(&mut rng, -2.0, 2.0);
            // Half the rays aimed into the cube, a quarter with a finite t_max.
            let d = if k % 2 == 0 {
                rand_vec(&mut rng, -0.8, 0.8) - o
            } else {
                rand_dir(&mut rng)
            };
            let t_max = if k % 4 == 1 {
                rng.range(0.1, 1.0) as f32
            } else {
                f32::INFINITY
            };
            (o, d, t_max)
        })
        .collect();
    let ambiguous = compare(&mesh, &bvh, &rays);
    let hits = rays
        .iter()
        .filter(|r| bvh.intersect(r.0, r.1, r.2).is_some())
        .count();
    assert!(
        hits > 2000,
        "the rays hit often enough to test something: {hits}"
    );
    assert!(ambiguous <= 5, "{ambiguous} near-edge disagreements");
}

#[test]
fn the_hit_triangle_and_barycentrics_match_the_reference() {
    let mesh = soup(500, 3);
    let bvh = Bvh::new(&mesh);
    let mut rng = Rng(4);
    let mut checked = 0;
    for _ in 0..2000 {
        let o = rand_vec(&mut rng, -2.0, 2.0);
        let d = rand_vec(&mut rng, -0.5, 0.5) - o;
        if let (Some(h), Some((t, i))) = (
            bvh.intersect(o, d, f32::INFINITY),
            brute_force(&mesh, o, d, f32::INFINITY),
        ) {
            if edge_margin(&mesh, i, o, d) > 1e-4 {
                assert_eq!(h.triangle, i);
                assert!((h.t - t).abs() <= 1e-5 * t);
                checked += 1;
            }
        }
    }
    assert!(checked > 500);
}

#[test]
fn hits_on_a_tessellated_sphere_lie_on_it() {
    let mesh = icosphere(5);
    assert_eq!(mesh.triangles.len(), 20480);
    let bvh = Bvh::new(&mesh);
    check_structure(&mesh, &bvh);
    // The nearest any point of the mesh comes to the centre: its faces' plane distances.
    let inner = mesh
        .triangles
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|k| mesh.positions[k as usize]);
            (b - a).cross(c - a).normalize().dot(a).abs()
        })
        .fold(1.0f32, f32::min);
    assert!(inner > 0.999);
    let mut rng = Rng(5);
    let mut rays = Vec::new();
    for k in 0..4000 {
        let (o, target) = if k % 2 == 0 {
            // From outside, aimed inside the sphere: must hit its near side.
            (
                rand_dir(&mut rng) * rng.range(1.5, 4.0) as f32,
                rand_dir(&mut rng) * 0.9 * rng.next_f64() as f32,
            )
        } else {
            // From inside: must hit (the mesh is closed), from behind.
            (
                rand_dir(&mut rng) * 0.8 * rng.next_f64() as f32,
                rand_dir(&mut rng),
            )
        };
        rays.push((o, target - o, f32::INFINITY));
    }
    let ambiguous = compare(&mesh, &bvh, &rays);
    assert!(ambiguous <= 5, "{ambiguous} near-edge disagreements");
    for &(o, d, _) in &rays {
        let Some(h) = bvh.intersect(o, d, f32::INFINITY) else {
            panic!("ray ({o}, {d}) missed a closed sphere");
        };
        let r = (o + h.t * d).length();
        assert!(r > inner - 1e-4 && r < 1.0 + 1e-4, "hit at radius {r}");
        // From outside, the analytic sphere's near hit is a little before the mesh's.
        if o.length() > 1.0 {
            let (b, c) = (
                o.dot(d) / d.length_squared(),
                (o.length_squared() - 1.0) / d.length_squared(),
            );
            let t_sphere = -b - (b * b - c).sqrt();
            assert!(
                h.t >= t_sphere * (1.0 - 1e-5),
                "{} before the sphere at {t_sphere}",
                h.t
            );
        }
    }
}

#[test]
fn rays_through_the_vertices_and_edges_of_a_closed_mesh_all_hit() {
    let mesh = icosphere(3);
    let bvh = Bvh::new(&mesh);
    let mut misses = 0;
    let mut rays = 0;
    for (k, &origin) in [Vec3::ZERO, Vec3::new(0.1, -0.2, 0.05)].iter().enumerate() {
        for t in &mesh.triangles {
            let [a, b, c] = t.map(|i| mesh.positions[i as usize]);
            for target in [a, (a + b) * 0.5, b + (c - b) * 0.75] {
                rays += 1;
                if bvh
                    .intersect(origin, target - origin, f32::INFINITY)
                    .is_none()
                {
                    misses += 1;
                    eprintln!("origin {k}: missed towards {target}");
                }
            }
        }
    }
    assert!(rays > 5000);
    assert_eq!(misses, 0);
}

/// Rays through the shared edges and vertices of a flat grid of triangles: exactly
/// vertical ones (direction components zero, origins on node box planes) and tilted ones,
/// on an axis-aligned and on a rotated, jittered grid. A watertight test misses none.
#[test]
fn rays_through_shared_edges_of_a_grid_never_miss() {
    let n = 32;
    let flat = grid(n, |p| p);
    let rotation = glam::Quat::from_euler(glam::EulerRot::XYZ, 0.3, -0.5, 0.2);
    let mut jitter = Rng(9);
    let jittered: Vec<Vec3> = (0..(n + 1) * (n + 1))
        .map(|_| {
            Vec3::new(
                jitter.range(-0.3, 0.3) as f32,
                jitter.range(-0.3, 0.3) as f32,
                0.0,
            )
        })
        .collect();
    let tilted = {
        let mut m = grid(n, |p| p);
        for (p, j) in m.positions.iter_mut().zip(&jittered) {
            *p = rotation * (*p + *j) + Vec3::new(0.25, -3.0, 7.0);
        }
        m
    };
    for (name, mesh) in [("flat", &flat), ("rotated, jittered", &tilted)] {
        let bvh = Bvh::new(mesh);
        check_structure(mesh, &bvh);
        let mut misses = 0;
        let mut reference_misses = 0;
        let mut rays = 0;
        // Points on every interior edge and vertex: vertices, edge midpoints, points a
        // third along each edge.
        for tri in &mesh.triangles {
            let [a, b, c] = tri.map(|k| mesh.positions[k as usize]);
            let interior = |p: Vec3| {
                let q = if name == "flat" {
                    p
                } else {
                    rotation.inverse() * (p - Vec3::new(0.25, -3.0, 7.0))
                };
                q.x > 0.5 && q.y > 0.5 && q.x < n as f32 - 0.5 && q.y < n as f32 - 0.5
            };
            for target in [
                a,
                (a + b) * 0.5,
                a + (c - a) / 3.0,
                b + (c - b) * (2.0 / 3.0),
            ] {
                if !interior(target) {
                    continue;
                }
                let normal = (b - a).cross(c - a).normalize();
                for d in [
                    -normal,
                    -normal + 0.3 * (b - a).normalize(),
                    normal + Vec3::new(0.1, 0.7, -0.2),
                ] {
                    let o = target - 2.0 * d;
                    rays += 1;
                    if bvh.intersect(o, d, f32::INFINITY).is_none() {
                        misses += 1;
                    }
                    if brute_force(mesh, o, d, f32::INFINITY).is_none() {
                        reference_misses += 1;
                    }
                }
            }
        }
        eprintln!(
            "{name}: {rays} rays, {misses} misses (Möller-Trumbore misses {reference_misses})"
        );
        assert!(rays > 10_000);
        assert_eq!(
            misses, 0,
            "{name}: {misses} of {rays} rays through shared edges missed"
        );
    }
}

#[test]
fn axis_parallel_rays_match_brute_force() {
    let mesh = soup(1000, 11);
    let bvh = Bvh::new(&mesh);
    let mut rng = Rng(12);
    let mut rays = Vec::new();
    for k in 0..3000 {
        let mut d = Vec3::ZERO;
        d[k % 3] = if k % 2 == 0 { 1.0 } else { -1.0 };
        let mut o = rand_vec(&mut rng, -1.2, 1.2);
        o[k % 3] = -2.0 * d[k % 3];
        rays.push((o, d, f32::INFINITY));
        // Two zero components, one of them negative zero.
        let mut d2 = d;
        d2[(k + 1) % 3] = -0.0;
        rays.push((o, d2, f32::INFINITY));
    }
    let ambiguous = compare(&mesh, &bvh, &rays);
    assert!(ambiguous <= 5);
    // Axis-parallel rays lying exactly in the face planes of node boxes: the slab test's
    // corner case for zero direction components (`0 * inf` without the floor).
    let mut on_planes = Vec::new();
    for (p, pair) in bvh.pairs.iter().enumerate() {
        for side in 0..2 - usize::from(p == 0) {
            let (lo, hi) = pair.bounds(side);
            for axis in 0..3 {
                let (b, c) = ((axis + 1) % 3, (axis + 2) % 3);
                for (on_b, on_c) in [
                    (lo[b], lo[c]),
                    (hi[b], hi[c]),
                    (lo[b], (lo[c] + hi[c]) * 0.5),
                    ((lo[b] + hi[b]) * 0.5, hi[c]),
                ] {
                    let (mut o, mut d) = (Vec3::ZERO, Vec3::ZERO);
                    o[axis] = -3.0;
                    o[b] = on_b;
                    o[c] = on_c;
                    d[axis] = 1.0;
                    on_planes.push((o, d, f32::INFINITY));
                }
            }
        }
    }
    let hits = on_planes
        .iter()
        .filter(|r| brute_force(&mesh, r.0, r.1, r.2).is_some())
        .count();
    assert!(
        hits > 1000,
        "{hits} of {} rays on box planes hit",
        on_planes.len()
    );
    assert!(compare(&mesh, &bvh, &on_planes) <= 5);
}

#[test]
fn a_ray_on_an_axis_aligned_face_plane_hits_a_crossing_triangle() {
    // Triangle 1 lies in z = 0 and makes the mesh's bounds end at x = 1 exactly; triangle 2
    // crosses the plane x = 1 at its edge. A ray running in the plane x = 1 (dx = 0) from
    // an origin on the root box's face must still hit triangle 2's edge region.
    let mesh = mesh_of(&[
        [
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(0.0, 1.0, 0.0),
        ],
        [
            Vec3::new(1.0, -1.0, 2.0),
            Vec3::new(1.0, 1.0, 2.0),
            Vec3::new(0.0, 0.0, 2.0),
        ],
    ]);
    let bvh = Bvh::new(&mesh);
    let h = bvh.intersect(
        Vec3::new(1.0, 0.0, 5.0),
        Vec3::new(0.0, 0.0, -1.0),
        f32::INFINITY,
    );
    assert_eq!(h.map(|h| (h.triangle, h.t)), Some((1, 3.0)));
    // Beyond the edge, it misses.
    assert_eq!(
        bvh.intersect(
            Vec3::new(1.0 + 1e-5, 0.0, 5.0),
            Vec3::new(0.0, 0.0, -1.0),
            f32::INFINITY
        ),
        None
    );
}

#[test]
fn one_triangle_two_sided() {
    let mesh = mesh_of(&[[Vec3::ZERO, Vec3::X, Vec3::Y]]);
    let bvh = Bvh::new(&mesh);
    check_structure(&mesh, &bvh);
    assert_eq!(bvh.bounds(), (Vec3::ZERO, Vec3::new(1.0, 1.0, 0.0)));
    let front = bvh.intersect(
        Vec3::new(0.25, 0.5, 2.0),
        Vec3::new(0.0, 0.0, -2.0),
        f32::INFINITY,
    );
    let Some(h) = front else {
        panic!("missed from the front")
    };
    assert_eq!((h.t, h.triangle), (1.0, 0));
    assert!(
        (h.u - 0.25).abs() < 1e-6 && (h.v - 0.5).abs() < 1e-6,
        "{h:?}"
    );
    let back = bvh.intersect(Vec3::new(0.25, 0.5, -1.0), Vec3::Z, f32::INFINITY);
    assert_eq!(back.map(|h| h.t), Some(1.0));
    // t_max is exclusive, t_min is 0 exclusive.
    assert_eq!(
        bvh.intersect(Vec3::new(0.25, 0.5, -1.0), Vec3::Z, 1.0),
        None
    );
    assert!(bvh
        .intersect(Vec3::new(0.25, 0.5, -1.0), Vec3::Z, 1.0001)
        .is_some());
    assert_eq!(
        bvh.intersect(Vec3::new(0.25, 0.5, 0.5), Vec3::Z, f32::INFINITY),
        None
    );
    // Outside, parallel, in the plane along an edge, degenerate directions: no hit.
    assert_eq!(
        bvh.intersect(Vec3::new(0.8, 0.8, 1.0), -Vec3::Z, f32::INFINITY),
        None
    );
    assert_eq!(
        bvh.intersect(Vec3::new(0.2, 0.2, 1.0), Vec3::X, f32::INFINITY),
        None
    );
    assert_eq!(
        bvh.intersect(Vec3::new(-1.0, 0.0, 0.0), Vec3::X, f32::INFINITY),
        None
    );
    assert_eq!(
        bvh.intersect(Vec3::new(0.2, 0.2, 1.0), Vec3::ZERO, f32::INFINITY),
        None
    );
    assert_eq!(
        bvh.intersect(Vec3::new(0.2, 0.2, 1.0), Vec3::NAN, f32::INFINITY),
        None
    );
    assert_eq!(bvh.intersect(Vec3::INFINITY, -Vec3::Z, f32::INFINITY), None);
    // Through a vertex and along an edge's line from above: hits.
    for p in [
        Vec3::ZERO,
        Vec3::X,
        Vec3::Y,
        Vec3::new(0.5, 0.5, 0.0),
        Vec3::new(0.5, 0.0, 0.0),
    ] {
        assert!(
            bvh.intersect(p + Vec3::Z, -Vec3::Z, f32::INFINITY)
                .is_some(),
            "through {p}"
        );
    }
    // Tiny and huge directions give the same hit, t scaled.
    let small = bvh.intersect(
        Vec3::new(0.25, 0.5, 2.0),
        Vec3::new(1e-21, 0.0, -1e-20),
        f32::INFINITY,
    );
    assert!(
        small.is_some_and(|h| (h.t / 2e20 - 1.0).abs() < 1e-5),
        "{small:?}"
    );
}

#[test]
fn empty_and_unusable_meshes() {
    for mesh in [
        TriMesh::default(),
        TriMesh {
            positions: vec![Vec3::ZERO, Vec3::X, Vec3::NAN],
            normals: vec![Vec3::Z; 3],
            triangles: vec![[0, 1, 2], [0, 1, 7]],
        },
    ] {
        let bvh = Bvh::new(&mesh);
        assert_eq!(bvh.triangle_count(), 0);
        assert_eq!(bvh.intersect(Vec3::Z, -Vec3::Z, f32::INFINITY), None);
        let (lo, hi) = bvh.bounds();
        assert!(lo.x > hi.x);
    }
    // The usable triangles of a mesh with broken ones are kept, with their own indices.
    let mesh = TriMesh {
        positions: vec![Vec3::ZERO, Vec3::X, Vec3::Y, Vec3::NAN],
        normals: vec![Vec3::Z; 4],
        triangles: vec![[0, 1, 3], [0, 1, 9], [0, 1, 2]],
    };
    let bvh = Bvh::new(&mesh);
    assert_eq!(bvh.triangle_count(), 1);
    let h = bvh.intersect(Vec3::new(0.2, 0.2, 1.0), -Vec3::Z, f32::INFINITY);
    assert_eq!(h.map(|h| h.triangle), Some(2));
}

#[test]
fn identical_triangles_build_a_shallow_tree() {
    let tri = [
        Vec3::new(0.0, 0.0, 0.0),
        Vec3::new(1.0, 0.0, 0.5),
        Vec3::new(0.0, 1.0, 0.5),
    ];
    let mesh = mesh_of(&vec![tri; 20_000]);
    let bvh = Bvh::new(&mesh);
    check_structure(&mesh, &bvh);
    assert!(max_depth(&bvh) <= 14, "depth {}", max_depth(&bvh));
    let h = bvh.intersect(Vec3::new(0.2, 0.2, 2.0), -Vec3::Z, f32::INFINITY);
    let Some(h) = h else { panic!("missed") };
    assert!((h.t - 1.8).abs() < 1e-5 && h.triangle < 20_000, "{h:?}");
}

#[test]
fn zero_area_triangles_are_harmless() {
    let mut mesh = soup(800, 21);
    let mut rng = Rng(22);
    for k in 0..400u32 {
        let a = rand_vec(&mut rng, -1.0, 1.0);
        let b = rand_vec(&mut rng, -1.0, 1.0);
        let first = mesh.positions.len() as u32;
        // A point, a doubled vertex, a segment (collinear), and a copy of a real triangle.
        mesh.positions.extend([a, a, a, b, (a + b) * 0.5]);
        mesh.normals.extend([Vec3::Z; 5]);
        mesh.triangles.push([first, first + 1, first + 2]);
        mesh.triangles.push([first, first + 3, first + 3]);
        mesh.triangles.push([first, first + 4, first + 3]);
        mesh.triangles.push(mesh.triangles[(k % 800) as usize]);
    }
    let bvh = Bvh::new(&mesh);
    check_structure(&mesh, &bvh);
    let mut rays = Vec::new();
    for _ in 0..3000 {
        let o = rand_vec(&mut rng, -2.0, 2.0);
        rays.push((o, rand_vec(&mut rng, -0.8, 0.8) - o, f32::INFINITY));
    }
    let ambiguous = compare(&mesh, &bvh, &rays);
    assert!(ambiguous <= 5);
    for &(o, d, t) in &rays {
        if let Some(h) = bvh.intersect(o, d, t) {
            let [a, b, c] = mesh.triangles[h.triangle as usize].map(|k| mesh.positions[k as usize]);
            assert!(
                a != b && b != c && a != c,
                "a triangle with a repeated vertex was hit"
            );
        }
    }
}

#[test]
fn a_huge_coplanar_grid_builds_and_is_found() {
    let mesh = grid(400, |p| p * 0.01); // 320 000 triangles in z = 0
    let start = std::time::Instant::now();
    let bvh = Bvh::new(&mesh);
    let built = start.elapsed();
    check_structure(&mesh, &bvh);
    assert!(max_depth(&bvh) <= 30, "depth {}", max_depth(&bvh));
    eprintln!(
        "320k coplanar triangles: built in {built:?}, depth {}",
        max_depth(&bvh)
    );
    let mut rng = Rng(31);
    for _ in 0..2000 {
        let p = Vec3::new(rng.range(0.0, 4.0) as f32, rng.range(0.0, 4.0) as f32, 0.0);
        let o = p + Vec3::new(0.3, -0.2, 1.0);
        let h = bvh.intersect(o, p - o, f32::INFINITY);
        assert!(h.is_some_and(|h| (h.t - 1.0).abs() < 1e-5), "{h:?}");
    }
}

#[test]
fn unbalanced_geometry_stays_within_the_stack() {
    // Triangles at x = 2^-k: SAH peels one off per level; the depth limit takes over.
    let tris: Vec<[Vec3; 3]> = (0..3000)
        .map(|k| {
            let x = 2f32.powi(-(k % 120)) * (1.0 + (k / 120) as f32 * 1e-3);
            [
                Vec3::new(x, 0.0, 0.0),
                Vec3::new(x, 1.0, 0.0),
                Vec3::new(x, 0.0, 1.0),
            ]
        })
        .collect();
    let mesh = mesh_of(&tris);
    let bvh = Bvh::new(&mesh);
    check_structure(&mesh, &bvh);
    // The SAH level limit is reached and median splits finish the tree.
    assert!(bvh.levels > SAH_LEVELS, "{} levels", bvh.levels);
    let mut rng = Rng(41);
    let rays: Vec<_> = (0..500)
        .map(|_| {
            let o = Vec3::new(
                -1.0,
                rng.next_f64() as f32 * 0.5,
                rng.next_f64() as f32 * 0.5,
            );
            (
                o,
                Vec3::new(1.0, rng.range(-0.01, 0.01) as f32, 0.0),
                f32::INFINITY,
            )
        })
        .collect();
    assert!(compare(&mesh, &bvh, &rays) <= 5);
}

/// Whether the ray meets a triangle by the brute force, with every triangle shrunk (`grow`
/// negative) or grown by `grow` in barycentrics and the distance range narrowed or widened by
/// a relative `grow`: the answers a correct any-hit test must lie between.
fn brute_any(mesh: &TriMesh, o: Vec3, d: Vec3, t_max: f32, grow: f64) -> bool {
    let (o, d) = (o.as_dvec3(), d.as_dvec3());
    mesh.triangles.iter().any(|tri| {
        let [p0, p1, p2] = tri.map(|k| mesh.positions[k as usize].as_dvec3());
        let (e1, e2) = (p1 - p0, p2 - p0);
        let pv = d.cross(e2);
        let det = e1.dot(pv);
        if det == 0.0 {
            return false;
        }
        let tv = o - p0;
        let u = tv.dot(pv) / det;
        let qv = tv.cross(e1);
        let v = d.dot(qv) / det;
        let t = e2.dot(qv) / det;
        let t_max = t_max as f64;
        u.min(v).min(1.0 - u - v) >= -grow && t > -grow * t_max && t < t_max * (1.0 + grow)
    })
}

/// The any-hit query against the brute force on random rays, short and long, through a soup
/// and around a closed sphere: a ray the shrunk triangles block is occluded, and one the
/// grown triangles do not block is not.
#[test]
fn occluded_matches_brute_force() {
    let mut rng = Rng(17);
    for (mesh, name) in [(soup(300, 5), "soup"), (icosphere(3), "icosphere")] {
        let bvh = Bvh::new(&mesh);
        let (mut blocked, mut open) = (0, 0);
        for n in 0..20_000 {
            let o = rand_vec(&mut rng, -1.5, 1.5);
            let d = rand_dir(&mut rng) * (0.5 + rng.next_f64() as f32);
            let t_max = [0.05, 0.5, 2.0, f32::INFINITY][n % 4];
            let ours = bvh.occluded(o, d, t_max);
            let t_cap = t_max.min(1e6);
            if brute_any(&mesh, o, d, t_cap, -1e-5) {
                assert!(
                    ours,
                    "{name} ray {n}: ({o}, {d}, {t_max}) blocked by the brute force"
                );
                blocked += 1;
            } else if !brute_any(&mesh, o, d, t_cap, 1e-5) {
                assert!(
                    !ours,
                    "{name} ray {n}: ({o}, {d}, {t_max}) open by the brute force"
                );
                open += 1;
            }
            assert_eq!(
                ours,
                bvh.intersect(o, d, t_max).is_some(),
                "{name} ray {n}: any-hit and closest hit disagree"
            );
        }
        // Both answers are common, so both are tested.
        assert!(
            blocked > 1000 && open > 1000,
            "{name}: {blocked} blocked, {open} open"
        );
    }
    let empty = Bvh::new(&mesh_of(&[]));
    assert!(!empty.occluded(Vec3::ZERO, Vec3::X, f32::INFINITY));
    let one = Bvh::new(&mesh_of(&[[Vec3::X, Vec3::Y, Vec3::Z]]));
    assert!(!one.occluded(Vec3::ZERO, Vec3::ZERO, 1.0));
    assert!(!one.occluded(Vec3::splat(f32::NAN), Vec3::ONE, 1.0));
    assert!(one.occluded(Vec3::ZERO, Vec3::ONE, 1.0));
    assert!(!one.occluded(Vec3::ZERO, Vec3::ONE, 0.3));
}
