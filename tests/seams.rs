//! Seams: bilinear lookups across cube edges and corners, across the lat-long wrap and over its
//! poles, and at the horizon of a half-cube, all on maps filled from a smooth analytic function
//! of direction. Either side of a seam the two lookups may differ only by the function's own
//! change plus a small interpolation allowance, and each lookup must agree with the function
//! within an error bound derived from the function's derivatives. A cube with one face turned
//! by 90 degrees is the control: the same check must catch it.

mod common;
use common::fill_cube;
use std::f64::consts::{PI, TAU};

use glam::{DMat3, DVec2, DVec3, Vec3};
use worldproj::math::geom::{CubeFace, FaceUv};
use worldproj::projection::cube::{dir_from_face_uv, face_uv_from_dir};
use worldproj::projection::{Flat, Mercator, View};
use worldproj::world::cubemap::{BelowHorizon, CubeMap};
use worldproj::world::image::Image;
use worldproj::world::{flat_lookup, Interp, World};

/// A smooth test function of direction, different in each channel.
fn f64s(d: DVec3) -> [f64; 3] {
    let d = d.normalize();
    [
        0.5 + 0.3 * d.x + 0.2 * d.y * d.z,
        0.5 + 0.25 * (2.0 * d.y + d.x).sin(),
        0.4 + 0.3 * d.z * d.z - 0.1 * d.x * d.y,
    ]
}

fn f(d: DVec3) -> Vec3 {
    let [a, b, c] = f64s(d);
    Vec3::new(a as f32, b as f32, c as f32)
}

/// A bound on the gradient of each channel of `f` on the sphere (per radian): the gradients in
/// R^3 are (0.3, 0.2 z, 0.2 y), 0.25 cos(.) (1, 2, 0) and (-0.1 y, -0.1 x, 0.6 z), of length at
/// most 0.37, 0.56 and 0.61.
const G: f64 = 0.62;

/// Rounding of the f32 texels and weights.
const F32: f64 = 4e-6;

fn maxdiff(a: Vec3, b: Vec3) -> f64 {
    (a - b).abs().max_element() as f64
}

fn angle(a: DVec3, b: DVec3) -> f64 {
    a.cross(b).length().atan2(a.dot(b))
}

/// Face axes of the conventions (normal, right, down), written out independently.
fn axes(face: CubeFace) -> (DVec3, DVec3, DVec3) {
    let v = DVec3::new;
    match face {
        CubeFace::PosX => (v(1., 0., 0.), v(0., 0., 1.), v(0., -1., 0.)),
        CubeFace::NegX => (v(-1., 0., 0.), v(0., 0., -1.), v(0., -1., 0.)),
        CubeFace::PosY => (v(0., 1., 0.), v(1., 0., 0.), v(0., 0., -1.)),
        CubeFace::NegY => (v(0., -1., 0.), v(1., 0., 0.), v(0., 0., 1.)),
        CubeFace::PosZ => (v(0., 0., 1.), v(-1., 0., 0.), v(0., -1., 0.)),
        CubeFace::NegZ => (v(0., 0., -1.), v(1., 0., 0.), v(0., -1., 0.)),
    }
}

fn face_of_normal(n: DVec3) -> CubeFace {
    *CubeFace::ALL.iter().find(|&&f| axes(f).0 == n).unwrap()
}

fn look(cube: &CubeMap, d: DVec3) -> Vec3 {
    cube.bilinear(face_uv_from_dir(d))
}

/// Turns `d` by `alpha` towards `to` (which need not be tangent).
fn tilt(d: DVec3, to: DVec3, alpha: f64) -> DVec3 {
    let t = (to - d * to.dot(d)).normalize();
    d * alpha.cos() + t * alpha.sin()
}

/// The 12 edges as pairs of face normals, and the 8 corners.
fn edges() -> Vec<(DVec3, DVec3)> {
    let normals: Vec<DVec3> = CubeFace::ALL.iter().map(|&f| axes(f).0).collect();
    let mut v = vec![];
    for (i, &a) in normals.iter().enumerate() {
        for &b in &normals[i + 1..] {
            if a.dot(b) == 0.0 {
                v.push((a, b));
            }
        }
    }
    assert_eq!(v.len(), 12);
    v
}

fn corners() -> Vec<DVec3> {
    let mut v = vec![];
    for x in [-1.0, 1.0] {
        for y in [-1.0, 1.0] {
            for z in [-1.0, 1.0] {
                v.push(DVec3::new(x, y, z).normalize());
            }
        }
    }
    v
}

/// The bilinear error bound on a face of `n` texels: (h^2 / 8) (max |g_aa| + max |g_bb|) for
/// g(a, b) = f(n + a r + b d) on the face's plane (spacing h = 2 / n), with the second
/// derivatives bounded by central differences over the face and a texel beyond it.
fn bilinear_bound(n: usize) -> f64 {
    let h = 2.0 / n as f64;
    let e = 1e-3;
    let mut m = 0.0f64;
    for face in CubeFace::ALL {
        let (nn, r, dn) = axes(face);
        let g = |a: f64, b: f64| f64s(nn + r * a + dn * b);
        let k = 40;
        for i in 0..=k {
            for j in 0..=k {
                let a = -1.0 - h + (2.0 + 2.0 * h) * i as f64 / k as f64;
                let b = -1.0 - h + (2.0 + 2.0 * h) * j as f64 / k as f64;
                let (c, pa, ma, pb, mb) =
                    (g(a, b), g(a + e, b), g(a - e, b), g(a, b + e), g(a, b - e));
                for ch in 0..3 {
                    let gaa = (pa[ch] - 2.0 * c[ch] + ma[ch]) / (e * e);
                    let gbb = (pb[ch] - 2.0 * c[ch] + mb[ch]) / (e * e);
                    m = m.max(gaa.abs() + gbb.abs());
                }
            }
        }
    }
    1.2 * h * h / 8.0 * m + F32
}

/// The largest angle between neighbouring texel centres of a face (at the face centre).
fn texel_angle(n: usize) -> f64 {
    2.0 / n as f64
}

struct SeamCheck {
    /// Largest excess of |lookup(d1) - lookup(d2)| over |f(d1) - f(d2)|.
    jump: f64,
    /// Largest |lookup(d) - f(d)| at the probes.
    error: f64,
    failures: Vec<String>,
}

/// Probes every edge and corner of `cube` at `alpha` either side.
fn check_cube_seams(cube: &CubeMap, alpha: f64, jump_allow: f64, corner_allow: f64) -> SeamCheck {
    let mut out = SeamCheck {
        jump: 0.0,
        error: 0.0,
        failures: vec![],
    };
    let mut pair = |d1: DVec3, d2: DVec3, allow: f64, what: String| {
        let (l1, l2) = (look(cube, d1), look(cube, d2));
        let excess = maxdiff(l1, l2) - maxdiff(f(d1), f(d2));
        out.jump = out.jump.max(excess);
        out.error = out.error.max(maxdiff(l1, f(d1))).max(maxdiff(l2, f(d2)));
        if excess > allow {
            out.failures.push(format!(
                "{what}: {l1:?} at {d1:?} vs {l2:?} at {d2:?} (excess {excess:.2e} > {allow:.2e})"
            ));
        }
    };
    for (a, b) in edges() {
        let along = a.cross(b);
        for k in 0..=40 {
            let t = -0.98 + 1.96 * k as f64 / 40.0;
            let e = (a + b + along * t).normalize();
            let (d1, d2) = (tilt(e, a, alpha), tilt(e, b, alpha));
            assert_eq!(face_uv_from_dir(d1).face, face_of_normal(a));
            assert_eq!(face_uv_from_dir(d2).face, face_of_normal(b));
            // Within a texel and a half of a corner the corner allowance applies.
            let near_corner = (1.0 - t.abs()) * cube.size as f64 / 2.0 < 1.5;
            let allow = if near_corner {
                corner_allow
            } else {
                jump_allow
            };
            pair(d1, d2, allow, format!("edge {a} | {b} at {t:.3}"));
        }
    }
    for c in corners() {
        let normals: Vec<DVec3> = [DVec3::X, DVec3::Y, DVec3::Z]
            .iter()
            .map(|&ax| ax * c.dot(ax).signum())
            .collect();
        let probes: Vec<DVec3> = normals.iter().map(|&n| tilt(c, n, alpha)).collect();
        for (i, &n) in normals.iter().enumerate() {
            assert_eq!(face_uv_from_dir(probes[i]).face, face_of_normal(n));
        }
        for i in 0..3 {
            for j in i + 1..3 {
                pair(probes[i], probes[j], corner_allow, format!("corner {c}"));
            }
        }
    }
    out
}

const N: usize = 64;

/// 0.05 texel, in angle, at the middle of an edge (where a texel spans about 1 / N radians).
fn probe_angle(n: usize) -> f64 {
    0.05 / n as f64
}

/// Allowances: away from corners, the interpolant can change by at most twice the function's
/// slope (texel differences over a texel, with the cube's up to 2x texel-size distortion) over
/// the 2 alpha between the probes. At a corner three faces meet and bilinear needs four taps,
/// so the fourth (weight 1/4 at the corner) is borrowed from one of the faces, a different
/// one from each side: the lookups may differ by a quarter of a texel's worth of change.
fn allowances(n: usize) -> (f64, f64) {
    let alpha = probe_angle(n);
    let jump = 2.0 * 2.0 * G * 2.0 * alpha + F32;
    let corner = 0.25 * G * texel_angle(n) + jump;
    (jump, corner)
}

#[test]
fn cube_is_seamless_at_edges_and_corners() {
    let cube = fill_cube(N, false, f);
    let (jump, corner) = allowances(N);
    let r = check_cube_seams(&cube, probe_angle(N), jump, corner);
    eprintln!(
        "cube seams: largest excess jump {:.2e} (allowed {jump:.2e} / {corner:.2e} at corners), \
         largest error {:.2e}",
        r.jump, r.error
    );
    assert!(r.failures.is_empty(), "{}", r.failures.join("\n"));
}

/// Lookups just inside an edge, at a corner, and in the interior agree with the function.
#[test]
fn cube_lookups_near_edges_match_the_function() {
    let cube = fill_cube(N, false, f);
    let bound = bilinear_bound(N);
    // A tap beyond an edge is read at its own direction on the neighbouring face, by a
    // bilinear lookup within that face: its value carries that face's interpolation error
    // too (weight at most 1/2), so twice the classic bound holds along edges.
    let seam_bound = 2.0 * bound;
    let alpha = probe_angle(N);
    let mut worst_inside: f64 = 0.0;
    let mut worst_edge: f64 = 0.0;
    for (a, b) in edges() {
        let along = a.cross(b);
        // Along the edge, more than a texel from its corners (those have their own bound).
        for k in 2..=62 {
            let t = -1.0 + 2.0 * k as f64 / 64.0;
            let e = (a + b + along * t).normalize();
            for d in [tilt(e, a, alpha), tilt(e, b, alpha), e] {
                let err = maxdiff(look(&cube, d), f(d));
                worst_edge = worst_edge.max(err);
                assert!(
                    err <= seam_bound,
                    "edge {a} | {b} at {t}: error {err:.2e} > {seam_bound:.2e}"
                );
            }
        }
    }
    // Just inside each face at each corner: the fourth tap is borrowed (weight up to 1/4,
    // about a texel, 1 / N radians, from where it should be).
    let corner_bound = seam_bound + 0.25 * G / N as f64;
    for c in corners() {
        for ax in [DVec3::X, DVec3::Y, DVec3::Z] {
            let d = tilt(c, ax * c.dot(ax).signum(), alpha);
            let err = maxdiff(look(&cube, d), f(d));
            worst_edge = worst_edge.max(err);
            assert!(
                err <= corner_bound,
                "corner {c} towards {ax}: error {err:.2e} > {corner_bound:.2e}"
            );
        }
    }
    // Well inside the faces (more than a texel from every edge) the classic bound holds.
    for face in CubeFace::ALL {
        for i in 0..=50 {
            for j in 0..=50 {
                let m = 1.5 / N as f64;
                let uv = DVec2::new(
                    m + (1.0 - 2.0 * m) * i as f64 / 50.0,
                    m + (1.0 - 2.0 * m) * j as f64 / 50.0,
                );
                let d = dir_from_face_uv(FaceUv { face, uv });
                let err = maxdiff(look(&cube, d), f(d));
                worst_inside = worst_inside.max(err);
                assert!(
                    err <= bound,
                    "{face:?} {uv:?}: error {err:.2e} > {bound:.2e}"
                );
            }
        }
    }
    eprintln!(
        "cube lookups: interior error {worst_inside:.2e} (bound {bound:.2e}), at edges \
         {worst_edge:.2e} (bound {seam_bound:.2e})"
    );
}

/// Turns a face image by 90 degrees (counter-clockwise).
fn rotate_90(img: &Image) -> Image {
    Image::from_fn(img.width, img.height, |x, y| img.get(img.width - 1 - y, x))
}

#[test]
fn control_a_face_turned_90_degrees_is_caught() {
    let (jump, corner) = allowances(N);
    for face in CubeFace::ALL {
        let mut cube = fill_cube(N, false, f);
        let turned = rotate_90(cube.face(face));
        cube.faces[face.index()] = turned;
        let r = check_cube_seams(&cube, probe_angle(N), jump, corner);
        // All four edges of the turned face must show it.
        let (n, _, _) = axes(face);
        for (a, b) in edges() {
            if a == n || b == n {
                let tag = format!("edge {a} | {b}");
                let caught = r.failures.iter().filter(|s| s.starts_with(&tag)).count();
                assert!(
                    caught > 10,
                    "{face:?} turned: {tag} caught at only {caught} probes"
                );
            }
        }
        assert!(
            r.jump > 10.0 * jump,
            "{face:?}: largest jump only {:.2e}",
            r.jump
        );
    }
}

// ---------------------------------------------------------------------------------------------
// Lat-long: the wrap seam and the poles.

/// The lat-long formula of the conventions.
fn equirect_dir(uv: DVec2) -> DVec3 {
    let lon = (uv.x - 0.5) * TAU;
    let lat = (0.5 - uv.y) * PI;
    DVec3::new(lat.cos() * lon.sin(), lat.sin(), -lat.cos() * lon.cos())
}

fn lat_lon(lat: f64, lon: f64) -> DVec3 {
    DVec3::new(lat.cos() * lon.sin(), lat.sin(), -lat.cos() * lon.cos())
}

fn equirect_image(w: usize, h: usize, f: impl Fn(DVec3) -> Vec3) -> Image {
    Image::from_fn(w, h, |i, j| {
        f(equirect_dir(DVec2::new(
            (i as f64 + 0.5) / w as f64,
            (j as f64 + 0.5) / h as f64,
        )))
    })
}

/// The tensor-product linear interpolation bound in the (u, v) chart, which continues over
/// the poles (latitudes past 90 degrees are the other side): (du^2 / 8) max |g_uu| +
/// (dv^2 / 8) max |g_vv|.
fn equirect_bound(w: usize, h: usize) -> f64 {
    let e = 1e-4;
    let (mut muu, mut mvv) = (0.0f64, 0.0f64);
    let g = |u: f64, v: f64| f64s(equirect_dir(DVec2::new(u, v)));
    for i in 0..=200 {
        for j in 0..=100 {
            let (u, v) = (i as f64 / 200.0, -0.02 + 1.04 * j as f64 / 100.0);
            let (c, pu, mu, pv, mv) = (g(u, v), g(u + e, v), g(u - e, v), g(u, v + e), g(u, v - e));
            for ch in 0..3 {
                muu = muu.max(((pu[ch] - 2.0 * c[ch] + mu[ch]) / (e * e)).abs());
                mvv = mvv.max(((pv[ch] - 2.0 * c[ch] + mv[ch]) / (e * e)).abs());
            }
        }
    }
    let (du, dv) = (1.0 / w as f64, 1.0 / h as f64);
    1.2 * (du * du / 8.0 * muu + dv * dv / 8.0 * mvv) + F32
}

#[test]
fn equirect_wrap_seam_and_poles_are_seamless() {
    let (w, h) = (256, 128);
    let img = equirect_image(w, h, f);
    let world = World::Flat {
        image: img.clone(),
        view: View::new(Flat::Equirect, DMat3::IDENTITY),
    };
    let look = |d: DVec3| {
        let uv = Flat::Equirect.uv_from_dir(d).unwrap();
        let a = flat_lookup(&img, &Flat::Equirect, uv, Interp::Bilinear);
        let b = world.sample(d, Interp::Bilinear).unwrap();
        assert_eq!(a, b, "World::sample and flat_lookup disagree at {d:?}");
        a
    };
    let bound = equirect_bound(w, h);
    // Pixel spacing in angle: 2 pi / w across (at the equator), pi / h down.
    let slope_allow = |sep: f64| 4.0 * G * sep + F32;
    let mut worst_jump: f64 = 0.0;
    let mut worst_err: f64 = 0.0;

    // The wrap seam is the +Z meridian: probes 0.05 pixel either side of it.
    let dlon = 0.05 * TAU / w as f64;
    for k in 0..=60 {
        let lat = (-89.0 + 178.0 * k as f64 / 60.0).to_radians();
        let (d1, d2) = (lat_lon(lat, PI - dlon), lat_lon(lat, -PI + dlon));
        let (u1, u2) = (
            Flat::Equirect.uv_from_dir(d1).unwrap().x,
            Flat::Equirect.uv_from_dir(d2).unwrap().x,
        );
        assert!(
            u1 > 0.999 && u2 < 0.001,
            "probes not either side of the seam"
        );
        let (l1, l2) = (look(d1), look(d2));
        let excess = maxdiff(l1, l2) - maxdiff(f(d1), f(d2));
        worst_jump = worst_jump.max(excess);
        assert!(
            excess <= slope_allow(angle(d1, d2)),
            "seam at lat {lat}: {l1:?} vs {l2:?}"
        );
        for (l, d) in [
            (l1, d1),
            (l2, d2),
            (look(lat_lon(lat, PI)), lat_lon(lat, PI)),
        ] {
            let err = maxdiff(l, f(d));
            worst_err = worst_err.max(err);
            assert!(
                err <= bound,
                "seam at lat {lat}: error {err:.2e} > {bound:.2e}"
            );
        }
    }

    // Over the poles: probes 0.05 pixel from the pole on opposite sides, at many azimuths.
    let dlat = 0.05 * PI / h as f64;
    for pole in [1.0, -1.0] {
        for k in 0..32 {
            let lon = -PI + TAU * (k as f64 + 0.3) / 32.0;
            let lat = pole * (PI / 2.0 - dlat);
            let (d1, d2) = (lat_lon(lat, lon), lat_lon(lat, lon + PI));
            let (l1, l2) = (look(d1), look(d2));
            let excess = maxdiff(l1, l2) - maxdiff(f(d1), f(d2));
            worst_jump = worst_jump.max(excess);
            assert!(
                excess <= slope_allow(angle(d1, d2)),
                "pole {pole} at lon {lon}: {l1:?} vs {l2:?}"
            );
            for (l, d) in [(l1, d1), (l2, d2)] {
                let err = maxdiff(l, f(d));
                worst_err = worst_err.max(err);
                assert!(
                    err <= bound,
                    "pole {pole} lon {lon}: error {err:.2e} > {bound:.2e}"
                );
            }
            // Within the top half-row, the lookup reads across the pole.
            let d = lat_lon(pole * (PI / 2.0 - 0.3 * PI / h as f64), lon);
            let err = maxdiff(look(d), f(d));
            worst_err = worst_err.max(err);
            assert!(
                err <= bound,
                "pole {pole} lon {lon}: error {err:.2e} > {bound:.2e}"
            );
        }
        // The pole itself.
        let d = DVec3::new(0.0, pole, 0.0);
        assert!(maxdiff(look(d), f(d)) <= bound, "pole {pole}");
    }
    eprintln!("equirect: largest excess jump {worst_jump:.2e}, largest error {worst_err:.2e} (bound {bound:.2e})");

    // Control: an image whose right half is upside down has a visible seam.
    let mut broken = img.clone();
    for j in 0..h {
        for i in w / 2..w {
            broken.set(i, j, img.get(i, h - 1 - j));
        }
    }
    let d1 = lat_lon(0.5, PI - dlon);
    let d2 = lat_lon(0.5, -PI + dlon);
    let get = |d: DVec3| {
        flat_lookup(
            &broken,
            &Flat::Equirect,
            Flat::Equirect.uv_from_dir(d).unwrap(),
            Interp::Bilinear,
        )
    };
    let excess = maxdiff(get(d1), get(d2)) - maxdiff(f(d1), f(d2));
    assert!(
        excess > 4.0 * slope_allow(angle(d1, d2)),
        "control not caught: {excess}"
    );
}

/// A Mercator map spans all longitudes too: its left and right edges meet at the +Z meridian.
#[test]
fn mercator_wrap_seam_is_seamless() {
    let m = Mercator::square();
    let flat = Flat::Mercator(m);
    let (w, h) = (256, 256);
    // The Mercator formula of the docs: y = ln tan(pi / 4 + lat / 2), v = 0.5 - y / (2 y_max).
    let y_max = (PI / 4.0 + m.max_lat / 2.0).tan().ln();
    let merc_dir = |uv: DVec2| {
        let y = (0.5 - uv.y) * 2.0 * y_max;
        lat_lon(2.0 * y.exp().atan() - PI / 2.0, (uv.x - 0.5) * TAU)
    };
    let img = Image::from_fn(w, h, |i, j| {
        f(merc_dir(DVec2::new(
            (i as f64 + 0.5) / w as f64,
            (j as f64 + 0.5) / h as f64,
        )))
    });
    let world = World::Flat {
        image: img.clone(),
        view: View::new(flat, DMat3::IDENTITY),
    };
    // Interpolation bound in the (u, v) chart, as for lat-long, over latitudes within 80
    // degrees (where the probes are).
    let (e, mut muu, mut mvv) = (1e-4, 0.0f64, 0.0f64);
    let v80 = 0.5 - (PI / 4.0 + 80f64.to_radians() / 2.0).tan().ln() / (2.0 * y_max);
    for i in 0..=200 {
        for j in 0..=100 {
            let u = i as f64 / 200.0;
            let v = v80 - 0.01 + (1.0 - 2.0 * v80 + 0.02) * j as f64 / 100.0;
            let g = |u: f64, v: f64| f64s(merc_dir(DVec2::new(u, v)));
            let (c, pu, mu, pv, mv) = (g(u, v), g(u + e, v), g(u - e, v), g(u, v + e), g(u, v - e));
            for ch in 0..3 {
                muu = muu.max(((pu[ch] - 2.0 * c[ch] + mu[ch]) / (e * e)).abs());
                mvv = mvv.max(((pv[ch] - 2.0 * c[ch] + mv[ch]) / (e * e)).abs());
            }
        }
    }
    let (du, dv) = (1.0 / w as f64, 1.0 / h as f64);
    let bound = 1.2 * (du * du / 8.0 * muu + dv * dv / 8.0 * mvv) + F32;
    let dlon = 0.05 * TAU / w as f64;
    for k in 0..=40 {
        let lat = (-80.0 + 160.0 * k as f64 / 40.0).to_radians();
        let (d1, d2) = (lat_lon(lat, PI - dlon), lat_lon(lat, -PI + dlon));
        let (l1, l2) = (
            world.sample(d1, Interp::Bilinear).unwrap(),
            world.sample(d2, Interp::Bilinear).unwrap(),
        );
        let excess = maxdiff(l1, l2) - maxdiff(f(d1), f(d2));
        assert!(
            excess <= 4.0 * G * angle(d1, d2) + F32,
            "seam at lat {lat}: {l1:?} vs {l2:?}"
        );
        for (l, d) in [(l1, d1), (l2, d2)] {
            let err = maxdiff(l, f(d));
            assert!(
                err <= bound,
                "seam at lat {lat}: error {err:.2e} > {bound:.2e}"
            );
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Half-cube: the horizon and the below-horizon policies.

#[test]
fn half_cube_is_seamless_above_the_horizon() {
    let half = fill_cube(N, true, f);
    let full = fill_cube(N, false, f);
    assert_eq!(half.face(CubeFace::PosX).height, N / 2);
    assert_eq!(half.face(CubeFace::NegY).width, 0);
    let (jump, corner) = allowances(N);
    let alpha = probe_angle(N);
    let texel = 1.0 / N as f64; // a texel at the middle of a side face's vertical edge, in angle
    for (a, b) in edges() {
        if a.y != 0.0 || b.y != 0.0 {
            continue; // only the four vertical edges between side faces
        }
        for elev_texels in [0.0, 0.05, 0.3, 0.7, 2.0, 10.0] {
            let e = (a + b).normalize();
            let e = tilt(e, DVec3::Y, elev_texels * texel);
            let (d1, d2) = (tilt(e, a, alpha), tilt(e, b, alpha));
            let (l1, l2) = (look(&half, d1), look(&half, d2));
            let excess = maxdiff(l1, l2) - maxdiff(f(d1), f(d2));
            let allow = if elev_texels < 1.5 { corner } else { jump };
            assert!(
                excess <= allow,
                "edge {a} | {b} at {elev_texels} texels up: {l1:?} vs {l2:?} ({excess:.2e} > {allow:.2e})"
            );
            // Above the lowest stored row, the half-cube reads what the full cube reads (an
            // off-face tap may still touch the clamped horizon row with a tiny weight).
            if elev_texels >= 2.0 {
                assert!(
                    maxdiff(l1, look(&full, d1)) < 1e-5,
                    "{elev_texels}: {l1:?} {:?} {d1}",
                    look(&full, d1)
                );
            }
            // At the horizon the lowest row is repeated downwards: half a texel's worth of
            // the function's change at most, beyond the interpolation error.
            let bound = bilinear_bound(N) + 0.5 * G * texel_angle(N);
            assert!(
                maxdiff(l1, f(d1)) <= bound,
                "edge {a} | {b}: {l1:?} vs {:?}",
                f(d1)
            );
        }
    }
    // The upper edges and corners of the half-cube are those of the full cube.
    for (a, b) in edges() {
        if a.y > 0.0 || b.y > 0.0 {
            let along = a.cross(b);
            for k in 0..=20 {
                let e = (a + b + along * (-0.9 + 1.8 * k as f64 / 20.0)).normalize();
                for d in [tilt(e, a, alpha), tilt(e, b, alpha)] {
                    assert_eq!(look(&half, d), look(&full, d), "{d:?}");
                }
            }
        }
    }
    // Along the horizon, everywhere, lookups stay within the horizon bound.
    let bound = bilinear_bound(N) + 0.5 * G * texel_angle(N);
    for k in 0..720 {
        let az = TAU * k as f64 / 720.0;
        let d = DVec3::new(az.sin(), 0.0, -az.cos());
        let err = maxdiff(look(&half, d), f(d));
        assert!(
            err <= bound,
            "horizon at {az}: error {err:.2e} > {bound:.2e}"
        );
    }
}

#[test]
fn below_horizon_policies() {
    let half = fill_cube(N, true, f);
    let world = |below| World::Cube {
        cube: half.clone(),
        below,
    };
    let err_world = world(BelowHorizon::Error);
    let c = Vec3::new(0.25, -1.0, 7.5);
    let const_world = world(BelowHorizon::Constant(c));
    let ext_world = world(BelowHorizon::Extend);
    let horizon_bound = bilinear_bound(N) + 0.5 * G * texel_angle(N);
    for k in 0..48 {
        let az = TAU * (k as f64 + 0.5) / 48.0;
        for elev in [-89.0f64, -45.0, -10.0, -0.5, -1e-9] {
            let el = elev.to_radians();
            let d = DVec3::new(el.cos() * az.sin(), el.sin(), -el.cos() * az.cos()) * 3.0;
            for filter in [Interp::Bilinear, Interp::Nearest] {
                assert_eq!(err_world.sample(d, filter), None, "{d:?}");
                assert_eq!(const_world.sample(d, filter), Some(c), "{d:?}");
                let h = DVec3::new(d.x, 0.0, d.z).normalize();
                let e = ext_world.sample(d, filter).unwrap();
                assert!(
                    maxdiff(e, ext_world.sample(h, filter).unwrap()) < 1e-6,
                    "{d:?}"
                );
                if filter == Interp::Bilinear {
                    assert!(
                        maxdiff(e, f(h)) <= horizon_bound,
                        "{d:?}: {e:?} vs {:?}",
                        f(h)
                    );
                }
            }
        }
        // On and above the horizon every policy reads the cube.
        for elev in [0.0f64, 1e-9, 0.5, 30.0, 90.0] {
            let el = elev.to_radians();
            let d = DVec3::new(el.cos() * az.sin(), el.sin(), -el.cos() * az.cos());
            let want = look(&half, d);
            for w in [&err_world, &const_world, &ext_world] {
                assert_eq!(w.sample(d, Interp::Bilinear), Some(want), "{d:?}");
            }
        }
    }
    // -0.0 is on the horizon, not below it.
    let d = DVec3::new(1.0, -0.0, 0.2);
    assert!(err_world.sample(d, Interp::Bilinear).is_some());
    // Straight down has no azimuth; extending still gives a horizon value.
    let e = ext_world.sample(DVec3::NEG_Y, Interp::Bilinear).unwrap();
    assert!(e.is_finite());
    // A full cube ignores the policy.
    let full = World::Cube {
        cube: fill_cube(N, false, f),
        below: BelowHorizon::Error,
    };
    let d = DVec3::new(0.2, -0.9, 0.1);
    assert!(maxdiff(full.sample(d, Interp::Bilinear).unwrap(), f(d)) <= bilinear_bound(N));
}

/// Nearest lookups return the texel whose square contains the direction.
#[test]
fn nearest_reads_the_containing_texel() {
    let cube = fill_cube(N, false, f);
    let world = World::Cube {
        cube: cube.clone(),
        below: BelowHorizon::Error,
    };
    for k in 0..2000 {
        // A deterministic spiral over the sphere.
        let z = 1.0 - 2.0 * (k as f64 + 0.5) / 2000.0;
        let phi = k as f64 * 2.399_963_229_728_653;
        let r = (1.0 - z * z).sqrt();
        let d = DVec3::new(r * phi.cos(), r * phi.sin(), z);
        let m = d.abs().max_element();
        let (face, (n, rt, dn)) = CubeFace::ALL
            .iter()
            .map(|&fc| (fc, axes(fc)))
            .find(|(_, (n, _, _))| d.dot(*n) == m)
            .unwrap();
        let uv = DVec2::new(
            (d.dot(rt) / d.dot(n) + 1.0) / 2.0,
            (d.dot(dn) / d.dot(n) + 1.0) / 2.0,
        );
        let (i, j) = (
            ((uv.x * N as f64).floor() as usize).min(N - 1),
            ((uv.y * N as f64).floor() as usize).min(N - 1),
        );
        let centre = DVec2::new((i as f64 + 0.5) / N as f64, (j as f64 + 0.5) / N as f64);
        let want = f((n + rt * (2.0 * centre.x - 1.0) + dn * (2.0 * centre.y - 1.0)).normalize());
        assert_eq!(
            world.sample(d, Interp::Nearest),
            Some(want),
            "{d:?} on {face:?}"
        );
    }
}
