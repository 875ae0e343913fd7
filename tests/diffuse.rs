//! The diffuse illumination map D (`shading::diffuse`): each method against worlds whose D is
//! known in closed form, Direct against the brute-force sum on a sun and on the shipped HDRIs,
//! and lookups at normals that are no normals at all.
//!
//! D is `(1 / pi) sum L max(0, n . w) dW` over a cube's texels (centre directions, exact solid
//! angles); a closed form for a continuous world differs from that sum by the cube's
//! quadrature error, which the tolerances below state (measured on these cubes, with a
//! margin).

mod common;

use std::f64::consts::PI;

use common::*;
use glam::{DMat3, DVec3, Vec3};
use worldproj::filter::texels::Level;
use worldproj::io::image_file::read_image;
use worldproj::math::geom::{CubeFace, FaceSet};
use worldproj::math::Rng;
use worldproj::projection::{Flat, View};
use worldproj::shading::diffuse::{
    equirect_normals, irradiance_brute, irradiance_brute_at, DiffuseMap, DiffuseMethod,
    DiffuseOptions, LUMINANCE,
};
use worldproj::world::bake::bake;
use worldproj::world::World;

fn lum(c: Vec3) -> f64 {
    LUMINANCE.dot(c.as_dvec3())
}

/// Seeded unit normals, with the axes, the cube's edge midpoints and its corners (where a
/// lookup changes face).
fn normals(count: usize) -> Vec<DVec3> {
    let mut rng = Rng(17);
    let mut v: Vec<DVec3> = (0..count).map(|_| rng.unit_dir()).collect();
    for x in [-1.0, 0.0, 1.0] {
        for y in [-1.0, 0.0, 1.0] {
            for z in [-1.0, 0.0, 1.0] {
                if (x, y, z) != (0.0, 0.0, 0.0) {
                    v.push(DVec3::new(x, y, z).normalize());
                }
            }
        }
    }
    v
}

/// Largest relative error, channel by channel, of `got` against `want`.
fn rel_err(got: Vec3, want: Vec3) -> f64 {
    ((got - want).abs() / want.abs()).max_element() as f64
}

/// The cube's quadrature of the clamped cosine is all that separates D of a constant world
/// from L: about 0.33 / n^2 at worst (at the axes, where the horizon runs along texel rows),
/// 8e-5 at 64^2 faces (the first assertion measures it). SH9 is exact (band 0 is the sum of
/// the solid angles, 4 pi, and the cube's symmetry zeroes bands 1 and 2); Brute and Direct
/// store the quadrature's residue at their own normals, so they give L within it.
#[test]
fn constant_world_gives_its_radiance_by_every_method() {
    let l = Vec3::new(0.5, 1.0, 2.0);
    let cube = fill_cube(64, false, |_| l);
    let ns = normals(500);
    let quadrature = irradiance_brute_at(&cube, &ns)
        .iter()
        .map(|d| rel_err(*d, l))
        .fold(0.0, f64::max);
    eprintln!("constant world: quadrature error {quadrature:.2e}");
    assert!(quadrature < 1e-4, "{quadrature}");
    let d = DiffuseOptions::default().tolerance;
    for (method, tolerance, bound) in [
        (DiffuseMethod::Sh9, d, 1e-6),
        (DiffuseMethod::Brute, d, 1e-4),
        (DiffuseMethod::Direct, 1e-6, 1e-4),
        (DiffuseMethod::Direct, d, 1e-3),
    ] {
        let opts = DiffuseOptions {
            method,
            size: 8,
            tolerance,
            ..DiffuseOptions::default()
        };
        let map = DiffuseMap::compute_with(&cube, &opts);
        assert_eq!(
            map.sources().blocks,
            0,
            "a constant world has no bright spot"
        );
        let worst = ns
            .iter()
            .map(|&n| rel_err(map.eval(n), l))
            .fold(0.0, f64::max);
        eprintln!(
            "{method:?} (tolerance {tolerance}): constant world, worst relative error {worst:.2e}"
        );
        assert!(worst < bound, "{method:?}: {worst}");
    }
}

/// `L(w) = a + b . w` (each texel the value at its centre): D(n) = a + (2/3) b . n. SH9 holds
/// bands 0 and 1 exactly, and the cube's symmetry makes the sums of w and w w^T over its texel
/// centres exact (`sum w dW = 0`, `sum w w^T dW = (4 pi / 3) I`), so SH9 is exact to
/// rounding; Brute, and Direct refined to a tight tolerance, store D less these exact bands,
/// so they differ from the closed form only by the quadrature of the clamp; Direct at its
/// default tolerance is within its own error, a tenth of a percent.
#[test]
fn linear_world_gives_a_plus_two_thirds_b_dot_n() {
    let a = DVec3::new(1.0, 2.0, 1.5);
    // Column k is channel k's b; |b| < a keeps the radiance positive.
    let b = DMat3::from_cols(
        DVec3::new(0.3, -0.5, 0.2),
        DVec3::new(-0.9, 0.4, 1.1),
        DVec3::new(0.0, 0.7, -0.6),
    );
    let radiance = |w: DVec3| {
        DVec3::new(
            a.x + b.x_axis.dot(w),
            a.y + b.y_axis.dot(w),
            a.z + b.z_axis.dot(w),
        )
    };
    let cube = fill_cube(64, false, |w| radiance(w).as_vec3());
    let want = |n: DVec3| (a + (radiance(n) - a) * (2.0 / 3.0)).as_vec3();
    let ns = normals(500);
    let options = |method, tolerance| DiffuseOptions {
        method,
        size: 8,
        tolerance,
        ..DiffuseOptions::default()
    };
    let d = DiffuseOptions::default().tolerance;
    for (opts, bound) in [
        (options(DiffuseMethod::Sh9, d), 1e-6),
        (options(DiffuseMethod::Brute, d), 5e-5),
        (options(DiffuseMethod::Direct, 1e-6), 5e-5),
        (options(DiffuseMethod::Direct, d), 2e-3),
    ] {
        let map = DiffuseMap::compute_with(&cube, &opts);
        let worst = ns
            .iter()
            .map(|&n| rel_err(map.eval(n), want(n)))
            .fold(0.0, f64::max);
        eprintln!(
            "{:?} (tolerance {}): linear world, worst relative error {worst:.2e}",
            opts.method, opts.tolerance
        );
        assert!(worst < bound, "{opts:?}: {worst}");
    }
}

/// For an even face edge, the horizon y = 0 runs along texel edges: the side faces' middle
/// row boundary (b = 0) is their horizon, and +Y and -Y lie wholly above and below, so every
/// texel is wholly on one side (for an odd edge the middle row straddles it). A world of 1
/// above and 0 below then has D(n) = (1 + n_y) / 2 up to the quadrature of the cosine alone
/// (measured 6.5e-4 at worst at 64^2 faces, on normals whose D is at least 0.05; the error
/// of the centre rule grows as the terminator nears the hemisphere's edge).
#[test]
fn brute_force_gives_the_hemisphere_in_closed_form() {
    for n in [16usize, 64] {
        for face in [
            CubeFace::PosX,
            CubeFace::NegX,
            CubeFace::PosZ,
            CubeFace::NegZ,
        ] {
            for y in 0..n {
                let corner_y = |j: usize| -(2.0 * j as f64 / n as f64 - 1.0) * face.down().y.abs();
                let (top, bottom) = (corner_y(y), corner_y(y + 1));
                assert!(
                    top * bottom >= 0.0,
                    "face {face:?} row {y} of {n} straddles y = 0"
                );
            }
        }
    }
    let odd = 15usize;
    let middle = (2.0 * (odd / 2) as f64 + 1.0) / odd as f64 - 1.0;
    assert_eq!(
        middle, 0.0,
        "an odd face's middle row is centred on the horizon"
    );

    let cube = fill_cube(64, false, |w| {
        Vec3::splat(if w.y > 0.0 { 1.0 } else { 0.0 })
    });
    let mut worst = 0.0f64;
    for n in normals(300) {
        let want = (1.0 + n.y) / 2.0;
        if want < 0.05 {
            continue;
        }
        let got = irradiance_brute(&cube, n).x as f64;
        worst = worst.max((got - want).abs() / want);
    }
    eprintln!("hemisphere: brute force worst relative error {worst:.2e}");
    assert!(worst < 1e-3, "{worst}");
    // Straight down sees nothing; straight up sees the hemisphere's cosine-weighted whole.
    assert_eq!(irradiance_brute(&cube, DVec3::NEG_Y), Vec3::ZERO);
    assert!((irradiance_brute(&cube, DVec3::Y).x - 1.0).abs() < 2e-4);
}

/// A half-cube sums only the texels it stores: below its horizon counts as black, so a
/// constant half-cube is the hemisphere world, by every method.
#[test]
fn half_cube_counts_below_the_horizon_as_black() {
    let half = fill_cube(64, false, |_| Vec3::ONE).upper_half();
    for method in DiffuseMethod::ALL {
        let map = DiffuseMap::compute(&half, method, 8);
        for n in normals(200) {
            let want = (1.0 + n.y) / 2.0;
            let got = map.eval(n).x as f64;
            // SH9 rings at the hemisphere's edge; the others hold the closed form.
            let tolerance = if method == DiffuseMethod::Sh9 {
                0.15
            } else {
                2e-3
            };
            assert!(
                (got - want).abs() < tolerance,
                "{method:?} {n}: {got} {want}"
            );
        }
    }
}

/// One bright texel (a sun, 10^5 times the background, far the largest part of D wherever it
/// is above the horizon) on a dim constant world: Direct's lookups stay within the 0.5% goal
/// of the brute-force sum everywhere, and on normals crossing the sun's terminator, where D
/// has its kink. The sun's block is taken out as an exact source; without it the kink, stored
/// in the cube, is far off (the second half shows the test can tell).
#[test]
fn a_sun_on_a_dim_world_is_exact_across_its_terminator() {
    let n = 64;
    let sun = DVec3::new(0.3, 0.8, -0.52).normalize();
    let p = worldproj::projection::cube::face_uv_from_dir(sun);
    let (sx, sy) = ((p.uv.x * n as f64) as usize, (p.uv.y * n as f64) as usize);
    let mut cube = fill_cube(n, false, |_| Vec3::splat(0.1));
    cube.faces[p.face.index()].set(sx, sy, Vec3::new(1.0e4, 0.9e4, 0.8e4));
    // The sun's texel centre, and normals on great circles across its terminator.
    let centre = worldproj::projection::cube::dir_from_face_uv(worldproj::math::geom::FaceUv {
        face: p.face,
        uv: glam::DVec2::new((sx as f64 + 0.5) / n as f64, (sy as f64 + 0.5) / n as f64),
    });
    let (u, v) = centre.any_orthonormal_pair();
    let mut ns = normals(400);
    for k in 0..48 {
        let phi = k as f64 * PI / 24.0;
        let across = u * phi.cos() + v * phi.sin();
        for off in [-0.02, -0.005, -0.001, 0.0, 0.001, 0.005, 0.02] {
            ns.push((across + centre * off).normalize());
        }
    }
    let reference = irradiance_brute_at(&cube, &ns);
    let worst = |map: &DiffuseMap| {
        ns.iter()
            .zip(&reference)
            .map(|(&n, r)| (lum(map.eval(n)) - lum(*r)).abs() / lum(*r))
            .fold(0.0, f64::max)
    };
    let direct = DiffuseMap::compute(&cube, DiffuseMethod::Direct, 32);
    assert_eq!(
        direct.sources().blocks,
        1,
        "the sun's block is the one source"
    );
    let with = worst(&direct);
    let without = worst(&DiffuseMap::compute_with(
        &cube,
        &DiffuseOptions {
            max_sources: 0,
            ..DiffuseOptions::default()
        },
    ));
    eprintln!("sun: worst relative error {with:.2e} with its source, {without:.2e} without");
    assert!(with < 5e-3, "{with}");
    assert!(
        without > 2e-2,
        "{without}: the kink should show without the source"
    );
}

/// A normal that is no direction reads D(+Y); huge and tiny finite vectors are normalised;
/// normals on face edges and corners read what their neighbours do.
#[test]
fn lookups_are_finite_for_every_input() {
    let cube = fill_cube(32, false, |w| {
        Vec3::new(1.0 + w.x as f32, 1.0, 1.0 - 0.5 * w.y as f32)
    });
    for method in DiffuseMethod::ALL {
        let map = DiffuseMap::compute(&cube, method, 8);
        let up = map.eval(DVec3::Y);
        for bad in [
            DVec3::ZERO,
            DVec3::NAN,
            DVec3::new(f64::NAN, 1.0, 0.0),
            DVec3::new(f64::INFINITY, 0.0, 0.0),
            DVec3::new(f64::NEG_INFINITY, f64::INFINITY, 1.0),
        ] {
            assert_eq!(map.eval(bad), up, "{method:?} {bad}");
        }
        for (big, unit) in [
            (DVec3::new(1e308, -1e308, 1e308), DVec3::new(1.0, -1.0, 1.0)),
            (DVec3::new(1e-310, 0.0, 0.0), DVec3::X),
            (DVec3::new(0.0, -3e-320, 3e-320), DVec3::new(0.0, -1.0, 1.0)),
        ] {
            let got = map.eval(big);
            assert!(got.is_finite());
            assert!(
                rel_err(got, map.eval(unit.normalize())) < 1e-6,
                "{method:?} {big}"
            );
        }
        // On an edge and a corner, and a hair to either side (on another face), lookups
        // hold D: each face's values, border included, are D at their own normals, so the
        // faces meet within the method's error.
        for edge in [
            DVec3::new(1.0, 1.0, 0.0),
            DVec3::new(-1.0, 1.0, 1.0),
            DVec3::new(0.0, -1.0, 1.0),
        ] {
            let e = edge.normalize();
            let want = irradiance_brute(&cube, e);
            for d in [
                DVec3::ZERO,
                DVec3::X,
                DVec3::Y,
                DVec3::Z,
                -DVec3::X,
                -DVec3::Y,
                -DVec3::Z,
            ] {
                let got = map.eval((e + d * 1e-9).normalize());
                assert!(
                    rel_err(got, want) < 2e-3,
                    "{method:?} {edge} {d}: {got} {want}"
                );
            }
        }
    }
}

/// The sampler's padded pyramid level and the plain cube hold the same texels, so they give
/// the same map.
#[test]
fn a_pyramid_level_and_its_cube_give_the_same_map() {
    let cube = fill_cube(48, false, |w| {
        Vec3::new(1.0 + w.x as f32, 2.0 + (3.0 * w.y).sin() as f32, 1.0)
    });
    let level = Level::pad(&cube, FaceSet::ALL);
    let (a, b) = (
        DiffuseMap::compute(&cube, DiffuseMethod::Direct, 16),
        DiffuseMap::compute(&level, DiffuseMethod::Direct, 16),
    );
    for n in normals(200) {
        assert_eq!(a.eval(n), b.eval(n), "{n}");
    }
}

/// The shipped HDRIs baked as the sampler bakes its base level (modest 128^2 faces here):
/// Direct's lookups within the 0.5% goal of the brute-force sum at the 64 x 32 lat-long grid.
#[test]
fn shipped_hdris_within_half_a_percent_of_brute_force() {
    for name in ["courtyard", "sunset"] {
        let image = read_image(&repo().join(format!("assets/hdri/{name}.exr"))).unwrap();
        let world = World::Flat {
            image,
            view: View::new(Flat::Equirect, DMat3::IDENTITY),
        };
        let cube = bake(&world, 128, FaceSet::ALL);
        let ns = equirect_normals(64, 32);
        let reference = irradiance_brute_at(&cube, &ns);
        let map = DiffuseMap::compute(&cube, DiffuseMethod::Direct, 32);
        let worst = ns
            .iter()
            .zip(&reference)
            .map(|(&n, r)| (lum(map.eval(n)) - lum(*r)).abs() / lum(*r))
            .fold(0.0, f64::max);
        eprintln!(
            "{name}: worst relative error {worst:.2e}, sources {:?}",
            map.sources()
        );
        assert!(worst < 5e-3, "{name}: {worst}");
    }
}

/// Faces whose edge is no multiple of the leaf block (ragged blocks at their far edges):
/// Direct still agrees with the brute-force sum, on a smooth world at 29^2 faces and with a
/// small sun at 37^2 and 61^2. Tiny cubes are not asked for accuracy: each texel is a point
/// source to the texel-by-texel reference, whose D has a kink at every texel's terminator,
/// large when texels are (at 5^2 faces a smooth world's lookups err by 1.5%); a cube of
/// single-texel faces and an empty cube give finite values, and nothing panics.
#[test]
fn awkward_face_sizes() {
    let smooth = |w: DVec3| Vec3::new(0.2 + 0.1 * w.x as f32, 0.3, 0.25 - 0.1 * w.y as f32);
    let sunny = |w: DVec3| {
        let sun = (w.dot(DVec3::new(0.6, 0.3, -0.74).normalize()) - 0.999).max(0.0) * 2e5;
        smooth(w) + Vec3::splat(sun as f32)
    };
    let ns = normals(300);
    let cases: [(usize, &dyn Fn(DVec3) -> Vec3); 3] = [(29, &smooth), (37, &sunny), (61, &sunny)];
    for (n, world) in cases {
        let cube = fill_cube(n, false, world);
        let reference = irradiance_brute_at(&cube, &ns);
        let map = DiffuseMap::compute(&cube, DiffuseMethod::Direct, 16);
        let worst = ns
            .iter()
            .zip(&reference)
            .map(|(&n, r)| (lum(map.eval(n)) - lum(*r)).abs() / lum(*r))
            .fold(0.0, f64::max);
        eprintln!(
            "{n}^2 faces: worst relative error {worst:.2e}, sources {:?}",
            map.sources()
        );
        assert!(worst < 5e-3, "{n}: {worst}");
    }
    for n in [1, 5] {
        let tiny = DiffuseMap::compute(&fill_cube(n, false, sunny), DiffuseMethod::Direct, 16);
        assert!(ns.iter().all(|&n| tiny.eval(n).is_finite()));
    }
    let empty = worldproj::world::CubeMap::new(0, false);
    for method in DiffuseMethod::ALL {
        assert_eq!(
            DiffuseMap::compute(&empty, method, 4).eval(DVec3::X),
            Vec3::ZERO
        );
    }
}

/// Diffuse keys: at a key the blend is the key's map exactly; between two constant worlds a
/// linear blend is the constant in between; a static world's keys give its map everywhere.
#[test]
fn interpolated_diffuse_maps_at_keys_between_constants_and_for_a_static_world() {
    use worldproj::shading::diffuse_keys::{key_frames, DiffuseBlend, KeyInterp};
    let (l1, l2) = (Vec3::new(0.5, 1.0, 2.0), Vec3::new(3.0, 0.2, 1.0));
    let m1 = DiffuseMap::compute(&fill_cube(32, false, |_| l1), DiffuseMethod::default(), 32);
    let m2 = DiffuseMap::compute(&fill_cube(32, false, |_| l2), DiffuseMethod::default(), 32);
    let varied = |d: DVec3| Vec3::new(1.0 + d.x as f32, 1.0 + 0.5 * d.y as f32, 1.5);
    let m3 = DiffuseMap::compute(&fill_cube(32, false, varied), DiffuseMethod::default(), 32);
    let keys = key_frames(1, 21, 10);
    assert_eq!(keys, vec![1, 10, 20, 21]);
    let ns = normals(200);
    // Keys 1 and 10 constant L1 and L2, the rest the varied world.
    let maps = [&m1, &m2, &m3, &m3];
    for interp in [KeyInterp::Linear, KeyInterp::Cubic] {
        for (i, &k) in keys.iter().enumerate() {
            let blend = DiffuseBlend::of_keys(&maps, &keys, k as f64, interp);
            for &n in &ns {
                assert_eq!(blend.eval(n), maps[i].eval(n), "{interp:?} key {k}");
            }
        }
    }
    // Linear between keys 1 and 10: (1 - s) D1 + s D2, and D of a constant world is it.
    for t in [1.5, 4.0, 9.9] {
        let s = ((t - 1.0) / 9.0) as f32;
        let blend = DiffuseBlend::of_keys(&maps, &keys, t, KeyInterp::Linear);
        let want = l1 * (1.0 - s) + l2 * s;
        for &n in &ns {
            assert!(
                rel_err(blend.eval(n), want) < 1e-3,
                "{t}: {} vs {want}",
                blend.eval(n)
            );
        }
    }
    // A static world: every key the same map, every frame reads it (to float rounding).
    let same = [&m3, &m3, &m3, &m3];
    for interp in [KeyInterp::Linear, KeyInterp::Cubic] {
        for t in [2.0, 7.3, 15.0, 20.5] {
            let blend = DiffuseBlend::of_keys(&same, &keys, t, interp);
            for &n in &ns {
                assert!(rel_err(blend.eval(n), m3.eval(n)) < 1e-6, "{interp:?} {t}");
            }
        }
    }
}
