//! EWA (and trilinear) filtered lookups through `Sampler`, checked against things computed
//! here independently: analytic constants, brute-force solid-angle-weighted sums over level 0
//! (with `mip::plane_solid_angle` per texel), a smooth analytic world evaluated at each
//! pixel's direction, and symmetry of the pixel filter.

mod common;
use common::fill_cube;

use std::f64::consts::{FRAC_PI_2, PI};

use glam::{DMat3, DVec2, DVec3, Vec3};
use worldproj::filter::{render_cube_with, render_flat_with};
use worldproj::filter::{Filter, FilterOptions, Footprint, Sampler};
use worldproj::math::geom::{CubeFace, FaceUv};
use worldproj::math::Rng;
use worldproj::projection::cube::{dir_from_face_uv, dir_jacobian};
use worldproj::projection::{Flat, Lens, View};
use worldproj::world::cubemap::{BelowHorizon, CubeMap};
use worldproj::world::mip::plane_solid_angle;
use worldproj::world::World;

// ---------------------------------------------------------------------------------------------
// Helpers
// ---------------------------------------------------------------------------------------------

/// An orthonormal basis of the tangent plane at unit `d`, built here (not glam's).
fn tangent_pair(d: DVec3) -> (DVec3, DVec3) {
    // Some component of a unit vector is below 0.6 in magnitude (three of 0.6 would exceed 1).
    let helper = if d.x.abs() < 0.6 {
        DVec3::X
    } else if d.y.abs() < 0.6 {
        DVec3::Y
    } else {
        DVec3::Z
    };
    let e1 = d.cross(helper).normalize();
    (e1, d.cross(e1))
}

/// A footprint whose pixel disc maps to an ellipse of semi-axes `a` and `b` (radians) with the
/// `a` axis at angle `phi` in the tangent plane.
fn ellipse(dir: DVec3, a: f64, b: f64, phi: f64) -> Footprint {
    let (e1, e2) = tangent_pair(dir);
    let (c, s) = (phi.cos(), phi.sin());
    Footprint {
        dir,
        dx: (e1 * c + e2 * s) * a,
        dy: (e2 * c - e1 * s) * b,
    }
}

fn sampler(cube: CubeMap, below: BelowHorizon, filter: Filter) -> Sampler {
    Sampler::new(
        World::Cube { cube, below },
        filter,
        FilterOptions::default(),
    )
    .expect("sampler")
}

/// Face-plane coordinate of texel corner `i` of an `n`-texel face.
fn corner(i: usize, n: usize) -> f64 {
    2.0 * i as f64 / n as f64 - 1.0
}

/// Solid angle of texel (x, y) of an `n x n` face.
fn texel_omega(x: usize, y: usize, n: usize) -> f64 {
    plane_solid_angle(
        corner(x, n),
        corner(y, n),
        corner(x + 1, n),
        corner(y + 1, n),
    )
}

fn dv(v: Vec3) -> DVec3 {
    v.as_dvec3()
}

/// The solid-angle-weighted mean of a full cube, by brute force over level 0.
fn sphere_mean(cube: &CubeMap) -> DVec3 {
    assert!(!cube.half);
    let n = cube.size;
    let (mut sum, mut wsum) = (DVec3::ZERO, 0.0);
    for face in CubeFace::ALL {
        let img = cube.face(face);
        for y in 0..n {
            for x in 0..n {
                let w = texel_omega(x, y, n);
                sum += dv(img.get(x, y)) * w;
                wsum += w;
            }
        }
    }
    assert!(
        (wsum - 4.0 * PI).abs() < 1e-9,
        "texel solid angles sum to {wsum}"
    );
    sum / wsum
}

/// Which face a direction lands on, by the largest axis, written out here.
fn face_key(d: DVec3) -> usize {
    let a = d.abs();
    if a.x >= a.y && a.x >= a.z {
        usize::from(d.x < 0.0)
    } else if a.y >= a.z {
        2 + usize::from(d.y < 0.0)
    } else {
        4 + usize::from(d.z < 0.0)
    }
}

fn angle(a: DVec3, b: DVec3) -> f64 {
    a.cross(b).length().atan2(a.dot(b))
}

fn rms(v: &[f64]) -> f64 {
    (v.iter().map(|e| e * e).sum::<f64>() / v.len().max(1) as f64).sqrt()
}

fn percentile(v: &[f64], q: f64) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(|a, b| a.partial_cmp(b).unwrap());
    s[((s.len() as f64 * q) as usize).min(s.len() - 1)]
}

fn maxabs(a: Vec3, b: DVec3) -> f64 {
    (dv(a) - b).abs().max_element()
}

/// Directions on and near the hard places of a cube: face centres, the 8 corners, the 12 edge
/// midpoints, points with face uv exactly 0 or 1, and -0.0 components.
fn hard_dirs() -> Vec<DVec3> {
    let mut v = vec![];
    for face in CubeFace::ALL {
        v.push(face.normal());
    }
    let s3 = 3f64.sqrt();
    let s2 = 2f64.sqrt();
    for sx in [-1.0, 1.0] {
        for sy in [-1.0, 1.0] {
            for sz in [-1.0, 1.0] {
                v.push(DVec3::new(sx, sy, sz) / s3);
            }
        }
    }
    for s1 in [-1.0, 1.0] {
        for s2_ in [-1.0, 1.0] {
            v.push(DVec3::new(s1, 0.0, s2_) / s2);
            v.push(DVec3::new(0.0, s1, s2_) / s2);
            v.push(DVec3::new(s1, s2_, 0.0) / s2);
            // The same with negative zeros.
            v.push(DVec3::new(s1, -0.0, s2_) / s2);
            v.push(DVec3::new(-0.0, s1, s2_) / s2);
            v.push(DVec3::new(s1, s2_, -0.0) / s2);
        }
    }
    v.extend([
        DVec3::new(-0.0, 1.0, -0.0),
        DVec3::new(-0.0, -1.0, -0.0),
        DVec3::new(1.0, -0.0, -0.0),
        DVec3::new(-1.0, -0.0, 0.0),
        DVec3::new(-0.0, -0.0, -1.0),
        DVec3::new(0.0, -0.0, 1.0),
    ]);
    let uvs = [
        (0.0, 0.3),
        (1.0, 0.7),
        (0.25, 0.0),
        (0.6, 1.0),
        (0.0, 0.0),
        (1.0, 1.0),
        (0.0, 1.0),
        (1.0, 0.0),
        (0.5, 0.0),
        (0.0, 0.5),
        (0.5, 1.0),
        (1.0, 0.5),
    ];
    for face in CubeFace::ALL {
        for &(u, w) in &uvs {
            v.push(dir_from_face_uv(FaceUv {
                face,
                uv: DVec2::new(u, w),
            }));
        }
    }
    // A hair's breadth off a corner and an edge.
    v.push((DVec3::new(1.0, 1.0, 1.0) / s3 + DVec3::new(1e-13, 0.0, 0.0)).normalize());
    v.push((DVec3::new(1.0, 0.0, 1.0) / s2 + DVec3::new(0.0, 0.0, 1e-13)).normalize());
    v
}

/// Footprints of every kind at `dir`: tiny, moderate, either side of the whole-sphere switch,
/// huge, extremely eccentric, zero, singular, radial, NaN, infinite, and random ones.
fn footprints(dir: DVec3, rng: &mut Rng) -> Vec<(String, Footprint)> {
    let (e1, e2) = tangent_pair(dir);
    let mut out = vec![];
    let mut push = |name: String, dx: DVec3, dy: DVec3| out.push((name, Footprint { dir, dx, dy }));
    for r in [
        1e-12, 1e-6, 1e-4, 1e-3, 1e-2, 0.05, 0.1, 0.3, 0.34, 0.36, 0.5, 1.0, 10.0, 1e6,
    ] {
        push(format!("iso {r}"), e1 * r, e2 * r);
        // The same lengths along arbitrary (not tangent) axes, as the brief's "length 1, 10".
        push(format!("axes {r}"), DVec3::X * r, DVec3::Y * r);
    }
    for (a, b) in [
        (1e-3, 1e-9),
        (1e-2, 1e-8),
        (0.3, 3e-7),
        (1.0, 1e-6),
        (1e6, 1.0),
        (1e-6, 1e-12),
    ] {
        push(format!("eccentric {a} x {b}"), e1 * a, e2 * b);
        push(format!("eccentric {b} x {a}"), (e1 + e2) * b, (e2 - e1) * a);
    }
    push("zero".into(), DVec3::ZERO, DVec3::ZERO);
    push("-zero".into(), -DVec3::ZERO, -DVec3::ZERO);
    for r in [1e-4, 0.2, 0.5, 10.0] {
        push(format!("singular {r}"), e1 * r, e1 * (2.0 * r));
        push(format!("singular-neg {r}"), e2 * r, e2 * (-r));
        push(format!("one axis {r}"), e1 * r, DVec3::ZERO);
    }
    push("radial".into(), dir * 1e6, dir * 3.0);
    let nan = f64::NAN;
    let inf = f64::INFINITY;
    push("nan dx".into(), DVec3::new(nan, 0.0, 0.0), e2 * 1e-3);
    push("nan dy".into(), e1 * 1e-3, DVec3::new(0.0, 0.0, nan));
    push("nan both".into(), DVec3::splat(nan), DVec3::splat(nan));
    push("nan, huge".into(), DVec3::new(nan, 0.0, 0.0), e2 * 1e6);
    push("inf dx".into(), DVec3::new(inf, 0.0, 0.0), e2 * 1e-3);
    push("-inf dy".into(), e1 * 1e-3, DVec3::new(0.0, -inf, 0.0));
    push("inf both".into(), DVec3::splat(inf), DVec3::splat(-inf));
    push("inf and nan".into(), DVec3::new(inf, nan, 0.0), e2);
    push("max".into(), e1 * f64::MAX, e2 * f64::MAX);
    push("min positive".into(), e1 * f64::MIN_POSITIVE, e2 * 5e-324);
    for k in 0..6 {
        let a = rng.log_range(1e-8, 1e3);
        let b = a * rng.log_range(1e-7, 1.0);
        let phi = rng.range(0.0, 2.0 * PI);
        let f = ellipse(dir, a, b, phi);
        push(
            format!("random ellipse {k} ({a:.3e} x {b:.3e})"),
            f.dx,
            f.dy,
        );
        let dx = DVec3::new(rng.normal(), rng.normal(), rng.normal()) * rng.log_range(1e-8, 1e3);
        let dy = DVec3::new(rng.normal(), rng.normal(), rng.normal()) * rng.log_range(1e-8, 1e3);
        push(format!("random 3d {k}"), dx, dy);
    }
    out
}

// ---------------------------------------------------------------------------------------------
// 1. A constant world reads as that constant
// ---------------------------------------------------------------------------------------------

/// Non-power-of-two channels, so products with the weights round (1.0 would hide that).
const C: Vec3 = Vec3::new(0.7, 1.3, 2.9);

/// Relative tolerance for a constant world, as the step's brief asks. The texels are f32 means
/// of the level below (within 3 ulps of C at every level) and EWA sums its taps in f64, so
/// what is left is rounding; any real mistake (a tap read from the wrong place, weights not
/// normalised, a level not a mean) is off by far more.
const TOL_CONSTANT: f64 = 1e-6;

fn check_constant(name: &str, s: &Sampler, rng: &mut Rng) -> f64 {
    let mut dirs = hard_dirs();
    for _ in 0..150 {
        dirs.push(rng.unit_dir());
    }
    let mut worst = 0.0f64;
    let mut fails = vec![];
    let mut count = 0;
    for &d in &dirs {
        for (what, fp) in footprints(d, rng) {
            count += 1;
            let Some(v) = s.sample(&fp) else {
                fails.push(format!("{name}: {what} at {d:?}: refused"));
                continue;
            };
            let rel = ((dv(v) - dv(C)) / dv(C)).abs().max_element();
            let rel = if rel.is_nan() { f64::INFINITY } else { rel };
            worst = worst.max(rel);
            if rel > TOL_CONSTANT {
                fails.push(format!("{name}: {what} at {d:?}: {v:?} (rel {rel:.2e})"));
            }
        }
    }
    eprintln!("{name}: {count} lookups, worst relative error {worst:.2e}");
    assert!(
        fails.is_empty(),
        "{} of {count} lookups off the constant by more than {TOL_CONSTANT:e}:\n{}",
        fails.len(),
        fails[..fails.len().min(25)].join("\n")
    );
    worst
}

#[test]
fn constant_world_reads_the_constant_for_every_footprint() {
    let mut rng = Rng(1);
    for n in [64usize, 37] {
        for filter in [Filter::Ewa, Filter::Trilinear] {
            let full = sampler(fill_cube(n, false, |_| C), BelowHorizon::Error, filter);
            check_constant(&format!("cube {n} {filter:?}"), &full, &mut rng);
            let half = sampler(fill_cube(n, true, |_| C), BelowHorizon::Extend, filter);
            check_constant(&format!("half-cube {n} {filter:?} extend"), &half, &mut rng);
        }
    }
}

/// A NaN or infinite direction has no meaning: every filter reads black there (as outside a
/// lens's image), never NaN; a finite direction with NaN, zero or huge derivatives still
/// reads the world (a constant world's constant).
#[test]
fn non_finite_direction_reads_black_and_bad_derivatives_read_the_world() {
    for filter in [
        Filter::Ewa,
        Filter::Trilinear,
        Filter::Bilinear,
        Filter::Nearest,
    ] {
        let s = sampler(fill_cube(16, false, |_| C), BelowHorizon::Error, filter);
        let derivatives = [
            DVec3::ZERO,
            DVec3::X * 1e-3,
            DVec3::X * 1e6,
            DVec3::splat(f64::NAN),
            DVec3::new(0.0, f64::INFINITY, 0.0),
        ];
        for dx in derivatives {
            for dir in [
                DVec3::splat(f64::NAN),
                DVec3::new(f64::NAN, 0.0, 1.0),
                DVec3::new(0.0, f64::INFINITY, 0.0),
                DVec3::ZERO,
            ] {
                let v = s.sample(&Footprint { dir, dx, dy: dx });
                assert_eq!(v, Some(Vec3::ZERO), "{filter:?} dir {dir:?} dx {dx:?}");
            }
            let dir = DVec3::new(0.3, -0.2, 0.9).normalize();
            let v = s
                .sample(&Footprint { dir, dx, dy: dx })
                .expect("a full cube");
            assert!(maxabs(v, dv(C)) < 1e-5, "{filter:?} dx {dx:?}: {v:?}");
        }
    }
}

// ---------------------------------------------------------------------------------------------
// 2. Hard cases are finite and sane
// ---------------------------------------------------------------------------------------------

const FIREFLY: f32 = 1e6;

/// A cube of zeros with one texel of 1e6.
fn firefly_cube(n: usize, face: CubeFace, x: usize, y: usize) -> CubeMap {
    let mut cube = CubeMap::new(n, false);
    cube.faces[face.index()].set(x, y, Vec3::splat(FIREFLY));
    cube
}

fn texel_dir(face: CubeFace, x: f64, y: f64, n: usize) -> DVec3 {
    dir_from_face_uv(FaceUv {
        face,
        uv: DVec2::new(x / n as f64, y / n as f64),
    })
}

#[test]
fn hdr_firefly_stays_finite_and_in_range() {
    let n = 64;
    let mut rng = Rng(2);
    // One firefly inside a face, one in the corner texel of a face (touching a cube corner).
    for (face, x, y) in [(CubeFace::PosX, 20, 30), (CubeFace::PosY, 0, 0)] {
        let cube = firefly_cube(n, face, x, y);
        let mut dirs = hard_dirs();
        let (cx, cy) = (x as f64 + 0.5, y as f64 + 0.5);
        for (ox, oy) in [
            (0.0, 0.0),
            (0.5, 0.5),
            (-0.5, -0.5),
            (0.5, 0.0),
            (0.25, -0.1),
            (1.0, 0.0),
            (0.0, -1.5),
            (3.0, 2.0),
            (-3.0, 0.7),
            (8.0, -8.0),
        ] {
            dirs.push(texel_dir(face, cx + ox, cy + oy, n));
        }
        for _ in 0..40 {
            dirs.push(texel_dir(
                face,
                cx + rng.range(-4.0, 4.0),
                cy + rng.range(-4.0, 4.0),
                n,
            ));
        }
        for filter in [Filter::Ewa, Filter::Trilinear] {
            let s = sampler(cube.clone(), BelowHorizon::Error, filter);
            let mut fails = vec![];
            let mut peak = 0.0f32;
            for &d in &dirs {
                for (what, fp) in footprints(d, &mut rng) {
                    let v = s.sample(&fp).expect("a full cube never refuses");
                    peak = peak.max(v.max_element());
                    let sane = v.is_finite()
                        && v.min_element() >= 0.0
                        && v.max_element() <= FIREFLY * (1.0 + 1e-6);
                    if !sane {
                        fails.push(format!("{filter:?} {what} at {d:?}: {v:?}"));
                    }
                }
            }
            eprintln!("firefly {face:?} ({x}, {y}) {filter:?}: peak read {peak:.4e}");
            assert!(
                fails.is_empty(),
                "{} insane values:\n{}",
                fails.len(),
                fails[..fails.len().min(25)].join("\n")
            );
            // The firefly is seen at all: a small footprint on it reads most of it.
            assert!(peak > 0.1 * FIREFLY, "peak {peak}");
        }
    }
}

/// A cube rendered from the firefly world with matching footprints keeps the firefly's energy
/// (its solid-angle integral): each output texel normalises its own weights, so the energy is
/// spread, not created or lost, except that the weights a source texel receives from all
/// output texels sum to 1 only approximately (no exact partition of unity): 5% allowed.
#[test]
fn firefly_energy_is_kept_by_a_filtered_cube() {
    let n = 64;
    let (face, x, y) = (CubeFace::NegZ, 37, 22);
    let cube = firefly_cube(n, face, x, y);
    let energy = FIREFLY as f64 * texel_omega(x, y, n);
    let s = sampler(cube, BelowHorizon::Error, Filter::Ewa);
    for m in [64usize, 32, 16] {
        let out = render_cube_with(&s, m, false, DMat3::IDENTITY).expect("render");
        let mut e = 0.0;
        for f in CubeFace::ALL {
            for yy in 0..m {
                for xx in 0..m {
                    let v = out.face(f).get(xx, yy);
                    assert!(v.is_finite() && v.min_element() >= 0.0);
                    e += v.x as f64 * texel_omega(xx, yy, m);
                }
            }
        }
        let ratio = e / energy;
        eprintln!("firefly energy through an EWA cube of {m}: {ratio:.4} of the original");
        assert!((ratio - 1.0).abs() < 0.05, "energy ratio {ratio} at {m}");
    }
}

#[test]
fn whole_world_footprint_reads_the_solid_angle_mean() {
    let n = 64;
    let mut rng = Rng(3);
    let mut random = CubeMap::new(n, false);
    for f in CubeFace::ALL {
        // A different level per face, so the mean depends on every face being weighted right.
        let base = 1.0 + f.index() as f64;
        for y in 0..n {
            for x in 0..n {
                let v = base * rng.range(0.0, 2.0);
                random.faces[f.index()].set(x, y, Vec3::new(v as f32, 1.0, (v * v) as f32));
            }
        }
    }
    let worlds = [
        ("firefly", firefly_cube(n, CubeFace::PosX, 20, 30)),
        ("random", random),
    ];
    for (name, cube) in worlds {
        let mean = sphere_mean(&cube);
        let s = sampler(cube, BelowHorizon::Error, Filter::Ewa);
        let mut dirs = hard_dirs();
        for _ in 0..20 {
            dirs.push(rng.unit_dir());
        }
        let mut worst = 0.0f64;
        for &d in &dirs {
            for fp in [
                ellipse(d, 1e6, 1e6, 0.3),
                ellipse(d, 1e9, 1e8, 1.0),
                Footprint {
                    dir: d,
                    dx: DVec3::splat(f64::INFINITY),
                    dy: DVec3::ZERO,
                },
            ] {
                let v = dv(s.sample(&fp).expect("full cube"));
                let rel = ((v - mean) / mean).abs().max_element();
                worst = worst.max(rel);
                // The brief asks for a few percent; a pixel this wide weights every texel of
                // the level it reads by its solid angle times a Gaussian that varies by
                // (pi / 1e6)^2 over the sphere, so the mean is exact but for f32 rounding.
                assert!(rel < 1e-3, "{name} at {d:?}: {v:?} vs mean {mean:?}");
            }
        }
        eprintln!(
            "{name}: whole-world footprints within {worst:.2e} of the solid-angle mean {mean:?}"
        );
    }
}

/// Regression: a wide footprint centred below a half-cube's horizon (policy `Extend`) covers
/// no stored texel; the whole-sphere filter's fallback used to look up the -Y face, which a
/// half-cube does not store, and panicked ("min > max" in a clamp).
#[test]
fn wide_footprint_below_a_half_cube_horizon() {
    let n = 64;
    let mut rng = Rng(8);
    let mut cube = CubeMap::new(n, true);
    for f in CubeFace::ALL {
        for p in &mut cube.faces[f.index()].pixels {
            *p = Vec3::splat(rng.range(0.5, 1.5) as f32);
        }
    }
    let s = sampler(cube, BelowHorizon::Extend, Filter::Ewa);
    for d in [
        DVec3::NEG_Y,
        DVec3::new(0.1, -1.0, 0.05).normalize(),
        DVec3::new(1.0, -3.0, -1.0).normalize(),
    ] {
        for r in [0.36, 0.5, 0.8, 1.2] {
            let v = s
                .sample(&ellipse(d, r, r, 0.4))
                .expect("extend never refuses");
            assert!(
                v.is_finite() && v.min_element() >= 0.5 && v.max_element() <= 1.5,
                "{d:?} {r}: {v:?}"
            );
        }
    }
}

// ---------------------------------------------------------------------------------------------
// 3. Convergence on a smooth world
// ---------------------------------------------------------------------------------------------

/// The smooth analytic world, a different polynomial per channel.
fn smooth(d: DVec3) -> DVec3 {
    DVec3::new(
        1.0 + 0.5 * d.x + 0.3 * d.y * d.z,
        1.0 + 0.4 * d.y - 0.2 * d.x * d.z,
        0.8 + 0.3 * d.z + 0.2 * d.x * d.y,
    )
}

fn smooth32(d: DVec3) -> Vec3 {
    smooth(d).as_vec3()
}

/// Largest gradient of any channel of `smooth` on the unit sphere (the tangential gradient is
/// at most the R^3 one): channel 1 has (0.5, 0.3 z, 0.3 y), |.|^2 <= 0.25 + 0.09 = 0.34;
/// channel 2 (-0.2 z, 0.4, -0.2 x), |.|^2 <= 0.2; channel 3 (0.2 y, 0.2 x, 0.3), <= 0.13.
const G: f64 = 0.584;

/// Any value that is a convex combination of texel values whose centres lie within angle r of
/// a direction d differs from f(d) by at most G r. On a face of n texels a texel is 2/n of
/// face plane, and a step of plane length s turns the direction by at most s radians (the
/// gnomonic map's derivative is at most 1, at the face centre), so "k texels away in the
/// plane" is at most 2k/n radians.
fn convex_bound(n: usize, texels: f64) -> f64 {
    G * texels * 2.0 / n as f64 + 1e-6
}

/// The smooth world in a 256^2 cube, the three samplers, the test directions (random and
/// hard) and a random footprint orientation for each.
struct Smooth {
    n: usize,
    ewa: Sampler,
    nearest: Sampler,
    bilinear: Sampler,
    dirs: Vec<DVec3>,
    phis: Vec<f64>,
}

fn smooth_setup() -> Smooth {
    let n = 256;
    let world = World::Cube {
        cube: fill_cube(n, false, smooth32),
        below: BelowHorizon::Error,
    };
    let make = |f| Sampler::new(world.clone(), f, FilterOptions::default()).unwrap();
    let mut rng = Rng(4);
    let mut dirs = hard_dirs();
    for _ in 0..3000 {
        dirs.push(rng.unit_dir());
    }
    let phis = dirs.iter().map(|_| rng.range(0.0, PI)).collect();
    Smooth {
        n,
        ewa: make(Filter::Ewa),
        nearest: make(Filter::Nearest),
        bilinear: make(Filter::Bilinear),
        dirs,
        phis,
    }
}

/// Errors against the function of `s` with isotropic footprints of radius `r`.
fn smooth_errors(w: &Smooth, s: &Sampler, r: f64) -> Vec<f64> {
    w.dirs
        .iter()
        .zip(&w.phis)
        .map(|(&d, &phi)| maxabs(s.sample(&ellipse(d, r, r, phi)).unwrap(), smooth(d)))
        .collect()
}

#[test]
fn ewa_converges_to_the_function_on_a_smooth_world() {
    let w = smooth_setup();
    let n = w.n;
    let r = 1e-4;
    let ee = smooth_errors(&w, &w.ewa, r);
    // At 1e-4 rad (0.016 texel of 256) every tap lies within the reconstruction disc, whose
    // semi-axis is held at one level-0 texel, plus, across an edge, one more texel for the
    // neighbour's bilinear read: within 2 texels of the centre.
    let be = convex_bound(n, 2.0);
    // Nearest reads one texel whose centre is within half a texel diagonal (sqrt(2)/2 texels)
    // of d; bilinear a convex combination of texel centres within one texel diagonal (sqrt 2;
    // crossing an edge adds one more texel). So any two agree within the sum of their bounds.
    let bn = convex_bound(n, 0.5 * 2f64.sqrt());
    let bb = convex_bound(n, 2f64.sqrt() + 1.0);
    let en = smooth_errors(&w, &w.nearest, r);
    let eb = smooth_errors(&w, &w.bilinear, r);
    let (mut d_ne, mut d_be) = (vec![], vec![]);
    for (&d, &phi) in w.dirs.iter().zip(&w.phis) {
        let fp = ellipse(d, r, r, phi);
        let ve = w.ewa.sample(&fp).unwrap();
        d_ne.push(maxabs(w.nearest.sample(&fp).unwrap(), dv(ve)));
        d_be.push(maxabs(w.bilinear.sample(&fp).unwrap(), dv(ve)));
    }
    let mx = |v: &[f64]| percentile(v, 1.0);
    eprintln!(
        "footprint {r:.0e}: EWA rms {:.3e} max {:.3e} (bound {be:.3e}); nearest rms {:.3e} max {:.3e} \
         (bound {bn:.3e}); bilinear rms {:.3e} max {:.3e} (bound {bb:.3e})",
        rms(&ee),
        mx(&ee),
        rms(&en),
        mx(&en),
        rms(&eb),
        mx(&eb)
    );
    eprintln!(
        "|nearest - EWA| max {:.3e} (allowed {:.3e}); |bilinear - EWA| max {:.3e} (allowed {:.3e})",
        mx(&d_ne),
        bn + be,
        mx(&d_be),
        bb + be
    );
    assert!(mx(&ee) < be, "EWA beyond its bound");
    assert!(mx(&en) < bn, "nearest beyond its bound");
    assert!(mx(&eb) < bb, "bilinear beyond its bound");
    assert!(mx(&d_ne) < bn + be, "nearest and EWA disagree");
    assert!(mx(&d_be) < bb + be, "bilinear and EWA disagree");
    // EWA averages neighbouring texels: on a smooth world it beats the nearest texel.
    assert!(rms(&ee) < rms(&en), "EWA rms not below nearest's");
}

/// As the footprint shrinks from 3e-3 to 1e-4 rad (0.38 to 0.013 texels of 256), EWA hands
/// over to bilinear reconstruction and the filtered value tends to the function: each step's
/// error may not exceed the previous step's (5% slack plus f32 rounding). A footprint of 1e-2
/// rad (1.3 texels, minified) reads a convex combination of texels within its kernel, whose
/// semi-axis is at most 1.5 texels, plus a texel across an edge: within that bound.
#[test]
fn ewa_error_does_not_grow_as_the_footprint_shrinks() {
    let w = smooth_setup();
    let radii = [1e-2, 3e-3, 1e-3, 3e-4, 1e-4];
    let mut stats = vec![];
    for &r in &radii {
        let e = smooth_errors(&w, &w.ewa, r);
        let b = smooth_errors(&w, &w.bilinear, r);
        eprintln!(
            "footprint {r:.0e} rad: EWA rms error {:.3e}, max {:.3e}  (bilinear: rms {:.3e}, max {:.3e})",
            rms(&e),
            percentile(&e, 1.0),
            rms(&b),
            percentile(&b, 1.0)
        );
        stats.push((r, rms(&e), percentile(&e, 1.0)));
    }
    let minified = stats[0].2;
    let bound = convex_bound(w.n, 2.5);
    assert!(
        minified < bound,
        "a 1e-2 rad footprint reads beyond its kernel: max error {minified:.3e}, bound {bound:.3e}"
    );
    for s in stats[1..].windows(2) {
        let ((r0, rms0, max0), (r1, rms1, max1)) = (s[0], s[1]);
        assert!(
            rms1 <= rms0 * 1.05 + 1e-6 && max1 <= max0 * 1.05 + 1e-6,
            "EWA error grew as the footprint shrank from {r0} (rms {rms0:.3e}, max {max0:.3e}) \
             to {r1} (rms {rms1:.3e}, max {max1:.3e})"
        );
    }
}

fn look_along(forward: DVec3) -> DMat3 {
    let f = forward.normalize();
    let right = f.cross(DVec3::Y).normalize();
    let up = right.cross(f);
    DMat3::from_cols(right, up, -f)
}

struct SeamStats {
    faces: usize,
    edge: Vec<f64>,
    interior: Vec<f64>,
}

/// Renders `cube` through a 90-degree perspective view looking along `forward`, and sorts each
/// pixel's error against `truth` into "within 2 pixels of a projected cube edge" or interior.
fn seam_errors(
    cube: CubeMap,
    forward: DVec3,
    size: usize,
    truth: impl Fn(DVec3) -> DVec3,
) -> SeamStats {
    let view = View::new(
        Flat::Lens(Lens::perspective(FRAC_PI_2, 1.0, DVec2::ZERO)),
        look_along(forward),
    );
    let centre = view.dir_from_uv(DVec2::splat(0.5)).unwrap();
    assert!(
        angle(centre, forward.normalize()) < 1e-12,
        "view axis {centre:?}"
    );
    let s = sampler(cube, BelowHorizon::Error, Filter::Ewa);
    let img = render_flat_with(&s, &view, size, size).expect("render");
    let dir = |x: usize, y: usize| {
        view.dir_from_uv(DVec2::new(
            (x as f64 + 0.5) / size as f64,
            (y as f64 + 0.5) / size as f64,
        ))
        .unwrap()
    };
    let keys: Vec<usize> = (0..size * size)
        .map(|i| face_key(dir(i % size, i / size)))
        .collect();
    let mut seen = keys.clone();
    seen.sort_unstable();
    seen.dedup();
    let mut st = SeamStats {
        faces: seen.len(),
        edge: vec![],
        interior: vec![],
    };
    for y in 0..size {
        for x in 0..size {
            let k = keys[y * size + x];
            let near_edge = (y.saturating_sub(2)..(y + 3).min(size)).any(|yy| {
                (x.saturating_sub(2)..(x + 3).min(size)).any(|xx| keys[yy * size + xx] != k)
            });
            let e = maxabs(img.get(x, y), truth(dir(x, y)));
            if near_edge {
                st.edge.push(e);
            } else {
                st.interior.push(e);
            }
        }
    }
    st
}

#[test]
fn no_seam_at_projected_cube_edges() {
    let n = 128;
    let views = [
        ("corner (1,1,1)", DVec3::new(1.0, 1.0, 1.0)),
        ("corner (-1,1,-1)", DVec3::new(-1.0, 1.0, -1.0)),
        ("corner (1,-1,-1)", DVec3::new(1.0, -1.0, -1.0)),
        // The +X/+Z edge projects onto the centre column; the top of the frame reaches +Y.
        ("edge x=z", DVec3::new(1.0, 0.25, 1.0)),
    ];
    // 160 pixels over 90 degrees magnify the 128^2 cube (0.8 texel per pixel at a face
    // centre: level 0, the reconstruction kernel); 48 minify it (2.7 texels per pixel: levels
    // 1 and 2, read across the edges at those levels).
    for (size, (name, fwd)) in [160usize, 48]
        .into_iter()
        .flat_map(|s| views.into_iter().map(move |v| (s, v)))
    {
        let name = format!("{name} at {size}^2");
        let st = seam_errors(fill_cube(n, false, smooth32), fwd, size, smooth);
        let (e_rms, i_rms) = (rms(&st.edge), rms(&st.interior));
        let (e99, i99) = (percentile(&st.edge, 0.99), percentile(&st.interior, 0.99));
        eprintln!(
            "{name}: {} faces; edge pixels {} rms {e_rms:.3e} p99 {e99:.3e}; interior {} rms \
             {i_rms:.3e} p99 {i99:.3e}; ratio rms {:.3} p99 {:.3}",
            st.faces,
            st.edge.len(),
            st.interior.len(),
            e_rms / i_rms,
            e99 / i99
        );
        assert!(st.faces >= 3 && st.edge.len() > 4 * size && st.interior.len() > size * size / 2);
        assert!(
            e_rms <= 1.5 * i_rms,
            "{name}: seam: edge rms {e_rms} vs interior {i_rms}"
        );
        assert!(
            e99 <= 1.5 * i99,
            "{name}: seam: edge p99 {e99} vs interior {i99}"
        );

        // Control: the texels of the face the view centre lands on carry an offset of 0.05, and
        // the truth knows it; filtering across the step must show up at the edges as a large
        // error.
        let offset = 0.05;
        let k = face_key(fwd);
        let mut ctrl = fill_cube(n, false, smooth32);
        for p in &mut ctrl.faces[CubeFace::from_index(k).index()].pixels {
            *p += Vec3::splat(offset as f32);
        }
        let truth =
            |d: DVec3| smooth(d) + DVec3::splat(if face_key(d) == k { offset } else { 0.0 });
        let c = seam_errors(ctrl, fwd, size, truth);
        let (ce, ci) = (rms(&c.edge), rms(&c.interior));
        eprintln!(
            "{name} control (face {k} offset {offset}): edge rms {ce:.3e}, interior rms {ci:.3e}, ratio {:.2}",
            ce / ci
        );
        assert!(
            ce > 3.0 * ci && ce > 5.0 * e_rms,
            "{name}: the control's seam went unseen"
        );
    }
}

// ---------------------------------------------------------------------------------------------
// 5. Energy and level consistency
// ---------------------------------------------------------------------------------------------

/// The pixel filter's weight at normalised radius^2 `r2` (1 at the edge of the pixel disc).
fn pixel_weight(r2: f64) -> f64 {
    if r2 < 1.0 {
        (-2.0 * r2).exp() - (-2.0f64).exp()
    } else {
        0.0
    }
}

#[test]
fn growing_footprints_converge_to_the_sphere_mean() {
    let n = 64;
    let mut rng = Rng(5);
    let mut cube = CubeMap::new(n, false);
    for f in CubeFace::ALL {
        for p in &mut cube.faces[f.index()].pixels {
            *p = Vec3::splat(rng.next_f64() as f32);
        }
    }
    let sigma = (1.0f64 / 12.0).sqrt(); // of uniform [0, 1)
    let mean = sphere_mean(&cube).x;
    // Texel directions and solid angles, for the ideal (level-0) filter's noise level.
    let mut texels = vec![];
    for f in CubeFace::ALL {
        for y in 0..n {
            for x in 0..n {
                texels.push((
                    texel_dir(f, x as f64 + 0.5, y as f64 + 0.5, n),
                    texel_omega(x, y, n),
                ));
            }
        }
    }
    let s = sampler(cube, BelowHorizon::Error, Filter::Ewa);
    let mut centres: Vec<DVec3> = CubeFace::ALL.iter().map(|f| f.normal()).collect();
    for _ in 0..10 {
        centres.push(rng.unit_dir());
    }
    let texel = FRAC_PI_2 / n as f64;
    let radii = [
        0.5 * texel,
        texel,
        2.0 * texel,
        4.0 * texel,
        0.2,
        0.34,
        0.36,
        0.6,
        1.0,
        2.0,
        10.0,
        1e6,
    ];
    let mut first = 0.0;
    for (i, &r) in radii.iter().enumerate() {
        let mut errs = vec![];
        let mut sig = vec![];
        for &c in &centres {
            let v = s.sample(&ellipse(c, r, r, 0.0)).unwrap().x as f64;
            errs.push(v - mean);
            // The noise left by the ideal filter: sigma * |w|_2 / |w|_1 over level-0 texels
            // (solid angle times the pixel filter of the angular distance). The texel under
            // the centre always counts (the reconstruction).
            let (mut w1, mut w2) = (0.0, 0.0);
            for &(d, om) in &texels {
                let r2 = (angle(c, d) / r).powi(2);
                let w = om * pixel_weight(r2);
                w1 += w;
                w2 += w * w;
            }
            sig.push(if w1 > 0.0 {
                sigma * w2.sqrt() / w1
            } else {
                sigma
            });
        }
        let (e, sg) = (rms(&errs), rms(&sig).min(sigma));
        // The mean itself carries the noise of all 6 n^2 texels.
        let allow = 3.0 * sg + 3.0 * sigma / (6.0 * (n * n) as f64).sqrt();
        eprintln!(
            "footprint {r:.3e} rad: rms |EWA - sphere mean| {e:.3e}; ideal filter's noise {sg:.3e}; allowed {allow:.3e}"
        );
        if i == 0 {
            first = e;
        }
        assert!(e <= allow, "footprint {r}: {e} > {allow}");
    }
    // Near a texel it sees one texel's noise; the whole world sees the mean.
    assert!(
        first > 0.25 * sigma,
        "the smallest footprint should see texel noise: {first}"
    );
    let last = s.sample(&ellipse(DVec3::Z, 1e6, 1e6, 0.0)).unwrap().x as f64;
    assert!((last - mean).abs() < 1e-5, "{last} vs {mean}");
}

/// Level 0 made of 4 x 4 blocks whose solid-angle-weighted mean is the face's constant M_f,
/// with zero-mean noise inside each block. A correct (solid-angle-weighted) pyramid then holds
/// exactly M_f in every texel of level 2 (16 x 16 faces) and coarser; the block means are
/// computed here by brute force from the stored level 0.
#[test]
fn coarse_texel_footprints_read_the_block_average() {
    let n = 64;
    let b = 4;
    let mut rng = Rng(6);
    let m: Vec<f64> = (0..6).map(|_| rng.range(1.0, 2.0)).collect();
    let mut cube = CubeMap::new(n, false);
    let mut unweighted_dev = 0.0f64;
    for f in CubeFace::ALL {
        for by in 0..n / b {
            for bx in 0..n / b {
                let noise: Vec<f64> = (0..b * b).map(|_| rng.range(-0.4, 0.4)).collect();
                let (mut s, mut w) = (0.0, 0.0);
                for (k, z) in noise.iter().enumerate() {
                    let om = texel_omega(bx * b + k % b, by * b + k / b, n);
                    s += z * om;
                    w += om;
                }
                let shift = s / w;
                for (k, z) in noise.iter().enumerate() {
                    let v = m[f.index()] + z - shift;
                    cube.faces[f.index()].set(
                        bx * b + k % b,
                        by * b + k / b,
                        Vec3::splat(v as f32),
                    );
                }
                let plain = noise.iter().sum::<f64>() / (b * b) as f64 - shift;
                unweighted_dev = unweighted_dev.max(plain.abs());
            }
        }
    }
    let block_mean = |f: CubeFace, x0: usize, y0: usize, k: usize| {
        let (mut s, mut w) = (0.0, 0.0);
        for y in y0..y0 + k {
            for x in x0..x0 + k {
                let om = texel_omega(x, y, n);
                s += cube.face(f).get(x, y).x as f64 * om;
                w += om;
            }
        }
        s / w
    };
    // An unweighted pyramid would be off by this much: far above the tolerance used below.
    eprintln!("largest |unweighted block mean - weighted|: {unweighted_dev:.3e}");
    assert!(unweighted_dev > 1e-3);
    let lo = m.iter().cloned().fold(f64::INFINITY, f64::min);
    let hi = m.iter().cloned().fold(0.0, f64::max);
    let s = sampler(cube.clone(), BelowHorizon::Error, Filter::Ewa);
    // f32 texels and sums: ~1e-7 relative of values up to 2.8.
    let tol = 2e-5;

    // Footprints of k level-0 texels at the centres of a k x k grid (a cube of n / k), for one
    // and two coarse texels. Two coarse texels (8 level-0 texels) is level 3 by the footprint:
    // any lod bias in [-1, 0] octaves still reads only levels 2 and up, all of which hold M_f,
    // so interior texels (whose filter stays on the face) read the brute-force block mean, and
    // texels at a face edge read a convex combination of the faces' constants.
    for (k, ring) in [(4usize, 2usize), (8, 1)] {
        let m_out = n / k;
        let out = render_cube_with(&s, m_out, false, DMat3::IDENTITY).unwrap();
        let (mut dev, mut worst_edge) = (vec![], 0.0f64);
        for f in CubeFace::ALL {
            for cy in 0..m_out {
                for cx in 0..m_out {
                    let v = out.face(f).get(cx, cy).x as f64;
                    let interior =
                        (ring..m_out - ring).contains(&cx) && (ring..m_out - ring).contains(&cy);
                    if interior {
                        dev.push(v - block_mean(f, cx * k, cy * k, k));
                    } else {
                        worst_edge = worst_edge.max((lo - v).max(v - hi));
                    }
                }
            }
        }
        let (r, mx) = (rms(&dev), dev.iter().fold(0.0f64, |a, d| a.max(d.abs())));
        eprintln!(
            "footprint of {k} level-0 texels: interior |EWA - block mean| rms {r:.3e} max {mx:.3e}; \
             edge texels beyond [min M, max M] by {worst_edge:.3e}"
        );
        if k == 8 {
            assert!(
                mx < tol,
                "two-coarse-texel footprints off the block mean by {mx}"
            );
            assert!(
                worst_edge < tol,
                "edge texels outside the faces' constants by {worst_edge}"
            );
        } else {
            // One coarse texel: the lod bias may blend in level 1, whose texels are 2 x 2
            // means with noise sigma / 2 (sigma = 0.8 / sqrt 12 = 0.23), further averaged
            // over the filter's taps; it must stay far below what a one-texel footprint sees.
            assert!(r < 0.25 * 0.23, "one-coarse-texel footprints: rms {r}");
        }
    }
    // At a face centre, footprints of 8 to 11 level-0 texels (0.25 to 0.34 rad, below the
    // whole-sphere switch) read levels 2 and 3 only, whose filters stay on the face.
    for f in CubeFace::ALL {
        for k in [8.0, 9.0, 10.0, 11.0] {
            let j = dir_jacobian(FaceUv {
                face: f,
                uv: DVec2::splat(0.5),
            });
            let fp = Footprint {
                dir: j.dir,
                dx: j.d_du * (k / n as f64),
                dy: j.d_dv * (k / n as f64),
            };
            let v = s.sample(&fp).unwrap().x as f64;
            let want = block_mean(f, 0, 0, n);
            assert!((v - want).abs() < tol, "{f:?} {k} texels: {v} vs {want}");
        }
    }
    // Control: a one-texel footprint sees the level-0 noise.
    let fine = render_cube_with(&s, n, false, DMat3::IDENTITY).unwrap();
    let mut dev = vec![];
    for f in CubeFace::ALL {
        for y in b..n - b {
            for x in b..n - b {
                dev.push(fine.face(f).get(x, y).x as f64 - m[f.index()]);
            }
        }
    }
    eprintln!(
        "one-level-0-texel footprints: rms deviation from M {:.3e}",
        rms(&dev)
    );
    assert!(
        rms(&dev) > 0.05,
        "a one-texel footprint should see the noise"
    );
}

// ---------------------------------------------------------------------------------------------
// 6. The pixel filter is symmetric
// ---------------------------------------------------------------------------------------------

#[test]
fn footprint_sign_and_swap_do_not_matter() {
    let n = 64;
    let mut rng = Rng(7);
    let mut cube = CubeMap::new(n, false);
    for f in CubeFace::ALL {
        for p in &mut cube.faces[f.index()].pixels {
            *p = Vec3::new(rng.next_f64() as f32, rng.next_f64() as f32 * 5.0, 1.0);
        }
    }
    for filter in [Filter::Ewa, Filter::Trilinear] {
        let s = sampler(cube.clone(), BelowHorizon::Error, filter);
        let mut dirs = hard_dirs();
        for _ in 0..300 {
            dirs.push(rng.unit_dir());
        }
        let mut worst = 0.0f64;
        let mut count = 0;
        for &d in &dirs {
            for _ in 0..4 {
                let a = rng.log_range(1e-4, 3.0);
                let fp = ellipse(d, a, a * rng.log_range(0.01, 1.0), rng.range(0.0, PI));
                let (dx, dy) = (fp.dx, fp.dy);
                let base = s.sample(&fp).unwrap();
                for (name, dx2, dy2) in [
                    ("(-dx, dy)", -dx, dy),
                    ("(dx, -dy)", dx, -dy),
                    ("(-dx, -dy)", -dx, -dy),
                    ("(dy, dx)", dy, dx),
                    ("(-dy, dx)", -dy, dx),
                ] {
                    let v = s
                        .sample(&Footprint {
                            dir: d,
                            dx: dx2,
                            dy: dy2,
                        })
                        .unwrap();
                    let diff = (v - base).abs().max_element() as f64;
                    worst = worst.max(diff);
                    count += 1;
                    assert!(
                        diff <= 1e-6 * base.abs().max_element() as f64,
                        "{filter:?} {name} at {d:?} ({a}): {v:?} vs {base:?}"
                    );
                }
            }
        }
        eprintln!("{filter:?}: {count} sign/swap variants, worst difference {worst:.2e}");
    }
}

/// EWA changes continuously as a footprint grows into coarser levels: over a sweep of
/// footprint sizes (1.5 to 40 texels, 4000 steps), the largest change between neighbouring
/// sizes stays within a small multiple of the typical change. The control, one level with a
/// hard switch (`level_blend` 0), jumps at each switch, so the test can fail.
#[test]
fn ewa_is_continuous_across_level_switches() {
    let n = 256;
    let mut rng = Rng(23);
    let mut cube = CubeMap::new(n, false);
    for f in cube.faces.iter_mut() {
        for p in f.pixels.iter_mut() {
            *p = Vec3::splat(rng.next_f64() as f32);
        }
    }
    let dir = texel_dir(CubeFace::PosZ, 100.3, 140.7, n);
    let texel = 2.0 / n as f64; // face-plane units per texel at the face centre (about)
    let worst_ratio = |level_blend: f64| {
        let s = Sampler::new(
            World::Cube {
                cube: cube.clone(),
                below: BelowHorizon::Error,
            },
            Filter::Ewa,
            FilterOptions {
                level_blend,
                ..FilterOptions::default()
            },
        )
        .unwrap();
        let steps = 4000;
        let values: Vec<f64> = (0..=steps)
            .map(|k| {
                let r = 1.5 * (40.0f64 / 1.5).powf(k as f64 / steps as f64) * texel;
                let v = s.sample(&ellipse(dir, r, r, 0.3)).unwrap();
                v.x as f64
            })
            .collect();
        let mut d: Vec<f64> = values.windows(2).map(|w| (w[1] - w[0]).abs()).collect();
        let worst = d.iter().cloned().fold(0.0, f64::max);
        d.sort_by(|a, b| a.total_cmp(b));
        worst / d[d.len() * 9 / 10]
    };
    let blended = worst_ratio(FilterOptions::default().level_blend);
    let hard = worst_ratio(0.0);
    eprintln!("largest step / 90th-percentile step: default {blended:.1}, hard switch {hard:.1}");
    assert!(
        hard > 3.0 * blended,
        "the control does not jump: {hard} vs {blended}"
    );
    assert!(
        blended < 25.0,
        "EWA jumps as the footprint grows: {blended}"
    );
}
