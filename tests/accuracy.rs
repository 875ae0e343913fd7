//! Conversion accuracy: a real HDRI round trip with its error asserted, and an analytic world
//! converted into every projection, compared with the function evaluated at each output
//! pixel's direction (the directions computed here from the conventions, independently of
//! the library where the formula is short).

mod common;

use std::f64::consts::PI;

use common::*;
use glam::{DVec2, DVec3, Vec3};
use worldproj::filter::Filter;
use worldproj::filter::{render_cube, render_flat};
use worldproj::io::image_file::read_image;
use worldproj::math::geom::CubeFace;
use worldproj::projection::{Flat, Lens, LensModel, Mercator, OmnimaxParams, View};
use worldproj::world::cubemap::BelowHorizon;
use worldproj::world::image::Image;
use worldproj::world::World;

/// A smooth world with detail at several scales and an HDR range (0.05 .. ~4).
fn analytic(d: DVec3) -> Vec3 {
    let lon = d.x.atan2(-d.z);
    let lat = d.y.clamp(-1.0, 1.0).asin();
    let a = 1.0 + 0.8 * (3.0 * lon).sin() * lat.cos() + 0.5 * d.y;
    let b = 0.6 + 0.5 * (2.0 * lat).cos() * (2.0 * lon + 1.0).cos();
    let c =
        0.05 + 3.0 * (-(d - DVec3::new(0.6, 0.3, -0.74).normalize()).length_squared() * 2.0).exp();
    Vec3::new(a as f32, b as f32, c as f32)
}

/// Equirect direction straight from the convention table.
fn equirect_dir(u: f64, v: f64) -> DVec3 {
    let lon = (u - 0.5) * 2.0 * PI;
    let lat = (0.5 - v) * PI;
    DVec3::new(lat.cos() * lon.sin(), lat.sin(), -lat.cos() * lon.cos())
}

/// The analytic world stored as a lat-long image sampled at pixel centres.
fn analytic_equirect(w: usize, h: usize) -> Image {
    Image::from_fn(w, h, |x, y| {
        analytic(equirect_dir(
            (x as f64 + 0.5) / w as f64,
            (y as f64 + 0.5) / h as f64,
        ))
    })
}

fn max_rel_err(img: &Image, expect: impl Fn(usize, usize) -> Option<Vec3>) -> (f64, usize) {
    let mut worst = 0.0f64;
    let mut n = 0;
    for y in 0..img.height {
        for x in 0..img.width {
            if let Some(e) = expect(x, y) {
                let got = img.get(x, y);
                let err = ((got - e).abs() / (e.abs() + Vec3::splat(0.05))).max_element() as f64;
                worst = worst.max(err);
                n += 1;
            }
        }
    }
    (worst, n)
}

#[test]
fn analytic_world_into_every_flat_projection() {
    let world = World::Flat {
        image: analytic_equirect(2048, 1024),
        view: View::new(Flat::Equirect, glam::DMat3::IDENTITY),
    };
    let tilt = glam::DMat3::from_rotation_y(0.3) * glam::DMat3::from_rotation_x(-0.2);
    let cases: Vec<(&str, Flat, usize, usize, f64)> = vec![
        ("equirect", Flat::Equirect, 512, 256, 5e-4),
        (
            "mercator",
            Flat::Mercator(Mercator::square()),
            384,
            384,
            5e-4,
        ),
        (
            "perspective",
            Flat::Lens(Lens::perspective(1.4, 16.0 / 9.0, DVec2::new(0.1, -0.05))),
            320,
            180,
            5e-4,
        ),
        (
            "fisheye-equidistant-360",
            Flat::Lens(Lens::fisheye(LensModel::Equidistant, 2.0 * PI, 1.0)),
            256,
            256,
            5e-4,
        ),
        (
            "fisheye-equisolid",
            Flat::Lens(Lens::fisheye(LensModel::Equisolid, 3.0, 1.0)),
            256,
            256,
            5e-4,
        ),
        (
            "fisheye-stereographic",
            Flat::Lens(Lens::fisheye(LensModel::Stereographic, 3.5, 1.5)),
            384,
            256,
            5e-4,
        ),
        (
            "fisheye-orthographic",
            Flat::Lens(Lens::fisheye(LensModel::Orthographic, PI, 1.0)),
            256,
            256,
            5e-4,
        ),
        ("dome", Flat::Lens(Lens::dome()), 256, 256, 5e-4),
        (
            "omnimax",
            Flat::Lens(Lens::omnimax(OmnimaxParams::default())),
            335,
            250,
            5e-4,
        ),
    ];
    for (name, flat, w, h, tol) in cases {
        let view = View::new(flat, tilt);
        let img = render_flat(&world, &view, w, h, Filter::Bilinear).unwrap();
        let uv = |x: usize, y: usize| {
            DVec2::new((x as f64 + 0.5) / w as f64, (y as f64 + 0.5) / h as f64)
        };
        let (err, n) = max_rel_err(&img, |x, y| view.dir_from_uv(uv(x, y)).map(analytic));
        eprintln!("{name}: max relative error {err:.2e} over {n} pixels");
        assert!(n > w * h / 2, "{name}: only {n} pixels covered");
        assert!(err < tol, "{name}: max relative error {err}");
    }
}

#[test]
fn equirect_output_directions_follow_the_convention_table() {
    // Here the expected direction comes from the table, not from the library.
    let world = World::Function(std::sync::Arc::new(analytic));
    let (w, h) = (96, 48);
    let img = render_flat(
        &world,
        &View::new(Flat::Equirect, glam::DMat3::IDENTITY),
        w,
        h,
        Filter::Nearest,
    )
    .unwrap();
    let (err, _) = max_rel_err(&img, |x, y| {
        Some(analytic(equirect_dir(
            (x as f64 + 0.5) / w as f64,
            (y as f64 + 0.5) / h as f64,
        )))
    });
    assert!(err < 1e-5, "{err}");
}

#[test]
fn analytic_world_into_cube_faces_follows_the_face_table() {
    let world = World::Flat {
        image: analytic_equirect(2048, 1024),
        view: View::new(Flat::Equirect, glam::DMat3::IDENTITY),
    };
    let n = 64;
    let cube = render_cube(&world, n, false, glam::DMat3::IDENTITY, Filter::Bilinear).unwrap();
    // (normal, right, down) from docs/conventions.md's face table.
    let table = [
        (DVec3::X, DVec3::Z, DVec3::NEG_Y),
        (DVec3::NEG_X, DVec3::NEG_Z, DVec3::NEG_Y),
        (DVec3::Y, DVec3::X, DVec3::NEG_Z),
        (DVec3::NEG_Y, DVec3::X, DVec3::Z),
        (DVec3::Z, DVec3::NEG_X, DVec3::NEG_Y),
        (DVec3::NEG_Z, DVec3::X, DVec3::NEG_Y),
    ];
    for face in CubeFace::ALL {
        let (nrm, r, d) = table[face.index()];
        let (err, _) = max_rel_err(cube.face(face), |x, y| {
            let a = 2.0 * (x as f64 + 0.5) / n as f64 - 1.0;
            let b = 2.0 * (y as f64 + 0.5) / n as f64 - 1.0;
            Some(analytic((nrm + r * a + d * b).normalize()))
        });
        assert!(err < 0.003, "{face:?}: {err}");
    }
    // A half-cube stores exactly the upper halves of the same faces.
    let half = render_cube(&world, n, true, glam::DMat3::IDENTITY, Filter::Bilinear).unwrap();
    assert_eq!(half.face(CubeFace::NegY).width, 0);
    let side = half.face(CubeFace::NegZ);
    assert_eq!((side.width, side.height), (n, n / 2));
    assert_eq!(
        side.pixels[..],
        cube.face(CubeFace::NegZ).pixels[..n * n / 2]
    );
    let _ = BelowHorizon::Error;
}

/// The real HDRI through a cube at matched resolution (1024 wide -> 256 faces) and back.
/// Both legs are bilinear; the figure asserted is the measured one with a margin.
#[test]
fn real_hdri_equirect_cube_equirect_round_trip() {
    let original = read_image(&courtyard()).unwrap();
    let world = World::Flat {
        image: original.clone(),
        view: View::new(Flat::Equirect, glam::DMat3::IDENTITY),
    };
    let round_trip = |size: usize| {
        let cube =
            render_cube(&world, size, false, glam::DMat3::IDENTITY, Filter::Bilinear).unwrap();
        let cube = World::Cube {
            cube,
            below: BelowHorizon::Error,
        };
        let view = View::new(Flat::Equirect, glam::DMat3::IDENTITY);
        render_flat(&cube, &view, 1024, 512, Filter::Bilinear).unwrap()
    };
    let back = round_trip(256);
    let d = diff(&back, &original);
    // Tone-mapped error, as the report will judge it, so the sun does not dominate.
    let dt = diff(&to_unit_range(&back), &to_unit_range(&original));
    eprintln!("round trip linear: {d:?}\nround trip tone-mapped: {dt:?}");
    assert!(
        dt.rel_rmse < 0.11,
        "tone-mapped relative RMSE {}",
        dt.rel_rmse
    );
    assert!(dt.mean_abs < 0.006, "tone-mapped mean abs {}", dt.mean_abs);
    // Energy is kept: the mean radiance changes by under 1%.
    let (m0, m1) = (original.stats().mean, back.stats().mean);
    assert!((m1 / m0 - 1.0).abs() < 0.01, "mean {m0} -> {m1}");
    // Control: the same round trip with a cube half the size must be clearly worse.
    let back_small = round_trip(128);
    let ds = diff(&to_unit_range(&back_small), &to_unit_range(&original));
    assert!(ds.rel_rmse > 1.3 * dt.rel_rmse, "{ds:?} vs {dt:?}");
}
