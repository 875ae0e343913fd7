//! Flat and cube projections: round trips on hard cases and random points, the conventions of
//! the crate docs checked against tables and formulas written here from those conventions, and
//! the exact (dual-number) Jacobians checked against central finite differences.
//!
//! Nothing here compares with values produced by the code under test: expected directions and
//! image points come from closed forms re-derived in this file (the equirect formula, the radial
//! lens formula r = R f(theta) / f(fov / 2), the cube face axes table) or from the inverse map.

mod common;

use common::proptest_config;

use std::f64::consts::{FRAC_PI_2, PI, TAU};

use glam::{DMat3, DQuat, DVec2, DVec3};
use proptest::prelude::*;
use worldproj::math::geom::{CubeFace, FaceUv};
use worldproj::projection::cube::{
    dir_from_face_uv, dir_jacobian, face_uv_from_dir, uv_gradient_on,
};
use worldproj::projection::{Flat, Lens, LensModel, Mercator, OmnimaxParams, RayView, View};

// ---------------------------------------------------------------------------------------------
// The projections under test, and independent descriptions of them.

const MODELS: [LensModel; 5] = [
    LensModel::Rectilinear,
    LensModel::Equidistant,
    LensModel::Equisolid,
    LensModel::Stereographic,
    LensModel::Orthographic,
];

fn deg(x: f64) -> f64 {
    x.to_radians()
}

/// Every flat projection, with a name for messages.
fn flats() -> Vec<(String, Flat)> {
    let mut v = vec![
        ("equirect".to_string(), Flat::Equirect),
        ("mercator".to_string(), Flat::Mercator(Mercator::square())),
        (
            "perspective 90 16:9".to_string(),
            Flat::Lens(Lens::perspective(deg(90.0), 16.0 / 9.0, DVec2::ZERO)),
        ),
        (
            "perspective 120 3:2 shifted".to_string(),
            Flat::Lens(Lens::perspective(deg(120.0), 1.5, DVec2::new(0.2, -0.1))),
        ),
    ];
    for model in MODELS {
        let fovs: &[f64] = match model {
            LensModel::Rectilinear => &[100.0, 170.0],
            LensModel::Equidistant => &[180.0, 250.0, 360.0],
            LensModel::Equisolid => &[180.0, 360.0],
            LensModel::Stereographic => &[180.0, 300.0],
            LensModel::Orthographic => &[120.0, 180.0],
        };
        for &fov in fovs {
            for aspect in [1.0, 1.5] {
                v.push((
                    format!("fisheye {model:?} {fov} aspect {aspect}"),
                    Flat::Lens(Lens::fisheye(model, deg(fov), aspect)),
                ));
            }
        }
    }
    v.push(("dome".to_string(), Flat::Lens(Lens::dome())));
    v.push((
        "omnimax".to_string(),
        Flat::Lens(Lens::omnimax(OmnimaxParams::default())),
    ));
    v
}

/// The radial mapping of each model, written from the `LensModel` docs.
fn radial(model: LensModel, theta: f64) -> f64 {
    match model {
        LensModel::Rectilinear => theta.tan(),
        LensModel::Equidistant => theta,
        LensModel::Equisolid => 2.0 * (theta / 2.0).sin(),
        LensModel::Stereographic => 2.0 * (theta / 2.0).tan(),
        LensModel::Orthographic => theta.sin(),
    }
}

fn lens_axis(l: &Lens) -> DVec3 {
    l.camera_from_lens * DVec3::NEG_Z
}

fn angle(a: DVec3, b: DVec3) -> f64 {
    a.cross(b).length().atan2(a.dot(b))
}

fn lat_of(d: DVec3) -> f64 {
    let d = d.normalize();
    d.y.atan2((d.x * d.x + d.z * d.z).sqrt())
}

/// Whether `d` is in the projection's domain, from its geometry alone; `None` within `margin`
/// of the boundary.
fn expected_in_domain(flat: &Flat, d: DVec3, margin: f64) -> Option<bool> {
    let (x, limit) = match flat {
        Flat::Equirect => return Some(true),
        Flat::Mercator(m) => (lat_of(d).abs(), m.max_lat),
        Flat::Lens(l) => {
            let t = angle(d, lens_axis(l));
            if l.circular {
                (t, l.fov / 2.0)
            } else {
                // A pinhole shows the half-space in front of it (beyond the frame too).
                (t, FRAC_PI_2)
            }
        }
    };
    if (x - limit).abs() <= margin {
        None
    } else {
        Some(x < limit)
    }
}

/// The image point of `d`, from the conventions: lat-long and Mercator formulas, and for lenses
/// the radial formula in half-heights about the optical centre.
fn expected_uv(flat: &Flat, d: DVec3) -> DVec2 {
    let d = d.normalize();
    match flat {
        Flat::Equirect => {
            let lon = d.x.atan2(-d.z);
            DVec2::new(lon / TAU + 0.5, 0.5 - lat_of(d) / PI)
        }
        Flat::Mercator(m) => {
            let lon = d.x.atan2(-d.z);
            let y = (PI / 4.0 + lat_of(d) / 2.0).tan().ln();
            let y_max = (PI / 4.0 + m.max_lat / 2.0).tan().ln();
            DVec2::new(lon / TAU + 0.5, 0.5 - 0.5 * y / y_max)
        }
        Flat::Lens(l) => {
            let ld = l.camera_from_lens.transpose() * d;
            let theta = angle(ld, DVec3::NEG_Z);
            let phi = ld.y.atan2(ld.x);
            let r = l.radius * radial(l.model, theta) / radial(l.model, l.fov / 2.0);
            let x = l.centre.x + r * phi.cos();
            let y = l.centre.y + r * phi.sin();
            DVec2::new(0.5 + x / (2.0 * l.aspect), 0.5 - y / 2.0)
        }
    }
}

/// The image-plane distance (half-heights) of `uv` from a lens's optical centre.
fn lens_r(l: &Lens, uv: DVec2) -> f64 {
    let x = (uv.x - 0.5) * 2.0 * l.aspect - l.centre.x;
    let y = (0.5 - uv.y) * 2.0 - l.centre.y;
    x.hypot(y)
}

fn lens_uv(l: &Lens, r: f64, phi: f64) -> DVec2 {
    let x = l.centre.x + r * phi.cos();
    let y = l.centre.y + r * phi.sin();
    DVec2::new(0.5 + x / (2.0 * l.aspect), 0.5 - y / 2.0)
}

/// Round-trip tolerance for directions. Models built on asin lose precision near their rim
/// (d theta = dr / cos theta), which is conditioning, not a bug.
fn dir_tol(flat: &Flat) -> f64 {
    match flat {
        Flat::Lens(l)
            if l.model == LensModel::Orthographic
                || (l.model == LensModel::Equisolid && l.fov > deg(300.0)) =>
        {
            1e-7
        }
        _ => 1e-10,
    }
}

fn is_full_circle(flat: &Flat) -> bool {
    matches!(flat, Flat::Lens(l) if l.fov >= TAU - 1e-12)
}

/// Image points that show the same direction as another point of the image: the lat-long
/// poles and seam, and the rim of a 360-degree fisheye (all of it is straight back).
fn is_ambiguous(flat: &Flat, uv: DVec2) -> bool {
    match flat {
        Flat::Equirect => uv.y <= 1e-9 || uv.y >= 1.0 - 1e-9 || uv.x <= 1e-9 || uv.x >= 1.0 - 1e-9,
        Flat::Mercator(_) => uv.x <= 1e-9 || uv.x >= 1.0 - 1e-9,
        Flat::Lens(l) if is_full_circle(flat) => (lens_r(l, uv) - l.radius).abs() < 1e-6,
        _ => false,
    }
}

fn s(x: f64, y: f64, z: f64) -> DVec3 {
    DVec3::new(x, y, z)
}

/// Poles, axes with signed zeros, cube edges and corners.
fn hard_dirs() -> Vec<DVec3> {
    let mut v = vec![
        s(0.0, 1.0, 0.0),
        s(0.0, -1.0, 0.0),
        s(-0.0, 1.0, -0.0),
        s(-0.0, -1.0, -0.0),
        s(0.0, -1.0, -0.0),
        s(1.0, 0.0, 0.0),
        s(-1.0, 0.0, 0.0),
        s(1.0, -0.0, -0.0),
        s(-1.0, -0.0, 0.0),
        s(0.0, 0.0, -1.0),
        s(-0.0, 0.0, -1.0),
        s(0.0, -0.0, -1.0),
        s(-0.0, -0.0, -1.0),
        s(0.0, 0.0, 1.0),
        s(-0.0, 0.0, 1.0),
        s(-0.0, -0.0, 1.0),
        s(1e-300, 0.0, -1.0),
        s(-1e-300, 1e-300, 1.0),
    ];
    let r2 = std::f64::consts::FRAC_1_SQRT_2;
    for a in [-1.0, 1.0] {
        for b in [-1.0, 1.0] {
            v.push(s(a * r2, b * r2, 0.0));
            v.push(s(a * r2, -0.0, b * r2));
            v.push(s(0.0, a * r2, b * r2));
            v.push(s(-0.0, a * r2, b * r2));
            for c in [-1.0, 1.0] {
                v.push(s(a, b, c) / 3f64.sqrt());
            }
        }
    }
    v
}

/// Per lens: the axis, points on and just inside/outside the rim, and straight back.
fn lens_dirs(l: &Lens) -> Vec<(DVec3, &'static str)> {
    let mut v = vec![(lens_axis(l), "axis")];
    let half = l.fov / 2.0;
    for k in 0..16 {
        let phi = k as f64 * TAU / 16.0;
        for (t, what) in [
            (half, "rim"),
            (half - 1e-7, "inside rim"),
            (half + 1e-7, "outside rim"),
            (1e-9, "near axis"),
        ] {
            let ld = s(t.sin() * phi.cos(), t.sin() * phi.sin(), -t.cos());
            v.push((l.camera_from_lens * ld, what));
        }
    }
    v.push((l.camera_from_lens * DVec3::Z, "straight back"));
    v
}

fn check_dir_round_trip(name: &str, flat: &Flat, d: DVec3, what: &str) -> Result<(), String> {
    let expect = expected_in_domain(flat, d, 1e-9);
    let uv = flat.uv_from_dir(d);
    match (expect, uv) {
        (Some(true), None) => return Err(format!("{name}: {what} {d:?} should be in the image")),
        (Some(false), Some(uv)) => {
            return Err(format!(
                "{name}: {what} {d:?} should not be shown, got {uv:?}"
            ))
        }
        _ => {}
    }
    let Some(uv) = uv else { return Ok(()) };
    if !uv.is_finite() {
        return Err(format!("{name}: {what} {d:?} -> non-finite {uv:?}"));
    }
    // The image point agrees with the formula (skipping points where the formula's own
    // atan2 picks one of several equivalent answers).
    let straight_back = is_full_circle(flat) && angle(d, lens_axis_of(flat)) > PI - 1e-6;
    let skip = is_ambiguous(flat, uv) || straight_back;
    if !skip {
        // Relative beyond 1: directions near 90 degrees off a perspective axis land
        // thousands of frames out, where f64 keeps about 12 digits of the point.
        let e = expected_uv(flat, d);
        if (e - uv).length() > 1e-9 * e.length().max(1.0) {
            return Err(format!(
                "{name}: {what} {d:?} -> {uv:?}, formula says {e:?}"
            ));
        }
    }
    let Some(back) = flat.dir_from_uv(uv) else {
        return Err(format!("{name}: {what} {d:?} -> {uv:?} -> no direction"));
    };
    let err = (back - d.normalize()).length();
    if err > dir_tol(flat) {
        return Err(format!(
            "{name}: {what} {d:?} -> {uv:?} -> {back:?} (error {err:e})"
        ));
    }
    Ok(())
}

fn lens_axis_of(flat: &Flat) -> DVec3 {
    match flat {
        Flat::Lens(l) => lens_axis(l),
        _ => DVec3::NEG_Z,
    }
}

/// Whether `uv` shows anything, from the geometry: inside a fisheye circle, within a
/// Mercator cut-off; `None` within `margin` of the boundary.
fn expected_uv_shown(flat: &Flat, uv: DVec2, margin: f64) -> Option<bool> {
    match flat {
        Flat::Equirect => Some(true),
        Flat::Mercator(_) => {
            if uv.y.abs() <= margin || (uv.y - 1.0).abs() <= margin {
                None
            } else {
                Some((0.0..=1.0).contains(&uv.y))
            }
        }
        Flat::Lens(l) => {
            let r = lens_r(l, uv);
            let mut limit = f64::INFINITY;
            if l.circular {
                limit = l.radius;
            }
            if (r - limit).abs() <= margin {
                None
            } else {
                Some(r < limit)
            }
        }
    }
}

fn check_uv_round_trip(name: &str, flat: &Flat, uv: DVec2, what: &str) -> Result<(), String> {
    let expect = expected_uv_shown(flat, uv, 1e-9);
    let d = flat.dir_from_uv(uv);
    match (expect, d) {
        (Some(true), None) => return Err(format!("{name}: {what} {uv:?} should show something")),
        (Some(false), Some(d)) => {
            return Err(format!(
                "{name}: {what} {uv:?} should show nothing, got {d:?}"
            ))
        }
        _ => {}
    }
    let Some(d) = d else { return Ok(()) };
    if !d.is_finite() || (d.length() - 1.0).abs() > 1e-12 {
        return Err(format!(
            "{name}: {what} {uv:?} -> {d:?} is not a unit direction"
        ));
    }
    let Some(back) = flat.uv_from_dir(d) else {
        return Err(format!("{name}: {what} {uv:?} -> {d:?} -> no image point"));
    };
    if (back - uv).length() <= 1e-9 {
        return Ok(());
    }
    if is_ambiguous(flat, uv) {
        // Another point showing the same direction.
        let again = flat.dir_from_uv(back).map(|d2| (d2 - d).length());
        if again.is_some_and(|e| e < 1e-7) {
            return Ok(());
        }
    }
    Err(format!(
        "{name}: {what} {uv:?} -> {d:?} -> {back:?} (error {:e})",
        (back - uv).length()
    ))
}

fn hard_uvs(flat: &Flat) -> Vec<(DVec2, &'static str)> {
    let mut v = vec![];
    for &u in &[0.0, 1e-12, 0.25, 0.5, 0.75, 1.0 - 1e-12, 1.0] {
        for &w in &[0.0, 1e-12, 0.5, 1.0 - 1e-12, 1.0] {
            v.push((DVec2::new(u, w), "edge"));
        }
    }
    // Pixel centres of a small image at the projection's aspect.
    let (nw, nh) = (24, ((24.0 / flat.natural_aspect()).round() as usize).max(2));
    for j in 0..nh {
        for i in 0..nw {
            v.push((
                DVec2::new((i as f64 + 0.5) / nw as f64, (j as f64 + 0.5) / nh as f64),
                "pixel centre",
            ));
        }
    }
    if let Flat::Lens(l) = flat {
        v.push((lens_uv(l, 0.0, 0.0), "optical centre"));
        for k in 0..16 {
            let phi = k as f64 * TAU / 16.0;
            v.push((lens_uv(l, l.radius, phi), "rim"));
            v.push((lens_uv(l, l.radius * (1.0 - 1e-7), phi), "inside rim"));
            v.push((lens_uv(l, l.radius * (1.0 + 1e-7), phi), "outside rim"));
            v.push((lens_uv(l, 1e-10, phi), "near centre"));
        }
    }
    v
}

// ---------------------------------------------------------------------------------------------
// Round trips of the flat projections.

#[test]
fn flat_round_trips_direction_image_direction_on_hard_cases() {
    let mut errors = vec![];
    for (name, flat) in flats() {
        for d in hard_dirs() {
            if let Err(e) = check_dir_round_trip(&name, &flat, d, "hard") {
                errors.push(e);
            }
        }
        if let Flat::Lens(l) = &flat {
            for (d, what) in lens_dirs(l) {
                if let Err(e) = check_dir_round_trip(&name, &flat, d, what) {
                    errors.push(e);
                }
            }
            // The rim itself is part of a circular image.
            if l.circular {
                for (d, what) in lens_dirs(l) {
                    if what == "rim" && flat.uv_from_dir(d).is_none() {
                        errors.push(format!("{name}: rim direction {d:?} not shown"));
                    }
                }
            }
        }
    }
    assert!(
        errors.is_empty(),
        "{} failures:\n{}",
        errors.len(),
        errors.join("\n")
    );
}

#[test]
fn flat_round_trips_image_direction_image_on_hard_cases() {
    let mut errors = vec![];
    for (name, flat) in flats() {
        for (uv, what) in hard_uvs(&flat) {
            if let Err(e) = check_uv_round_trip(&name, &flat, uv, what) {
                errors.push(e);
            }
        }
        // The rim shows the edge of the field of view.
        if let Flat::Lens(l) = &flat {
            if l.circular {
                for k in 0..16 {
                    let uv = lens_uv(l, l.radius, k as f64 * TAU / 16.0);
                    match flat.dir_from_uv(uv) {
                        None => errors.push(format!("{name}: rim point {uv:?} shows nothing")),
                        Some(d) => {
                            let t = angle(d, lens_axis(l));
                            if (t - l.fov / 2.0).abs() > 1e-7 {
                                errors.push(format!(
                                    "{name}: rim point {uv:?} is {t} from the axis, not {}",
                                    l.fov / 2.0
                                ));
                            }
                        }
                    }
                }
            }
        }
    }
    assert!(
        errors.is_empty(),
        "{} failures:\n{}",
        errors.len(),
        errors.join("\n")
    );
}

#[test]
fn views_round_trip_and_rotate() {
    let q = DQuat::from_axis_angle(s(0.3, -1.0, 0.5).normalize(), 1.234);
    let m = DMat3::from_quat(q);
    for (name, flat) in flats() {
        let view = View::new(flat, m);
        for (uv, _) in hard_uvs(&flat) {
            let Some(dw) = view.dir_from_uv(uv) else {
                assert!(flat.dir_from_uv(uv).is_none(), "{name}");
                continue;
            };
            let dv = flat.dir_from_uv(uv).unwrap();
            // Independent: the world direction is the rotation applied to the view direction.
            assert!((dw - q * dv).length() < 1e-12, "{name}: {uv:?}");
            let back = view.uv_from_dir(dw).unwrap();
            if !is_ambiguous(&flat, uv) {
                assert!((back - uv).length() < 1e-9, "{name}: {uv:?} -> {back:?}");
            }
        }
        for d in hard_dirs() {
            let dw = q * d;
            if let Some(shown) = expected_in_domain(&flat, d, 1e-9) {
                assert_eq!(view.uv_from_dir(dw).is_some(), shown, "{name}: {d:?}");
            }
            if let Some(uv) = view.uv_from_dir(dw) {
                let back = view.dir_from_uv(uv).unwrap();
                assert!(
                    (back - dw).length() < dir_tol(&flat) * 10.0,
                    "{name}: {d:?}"
                );
            }
        }
    }
}

/// A view prepared for many rays traces the view's own rays, bit for bit (the view's rays are
/// checked against the closed forms above), everywhere including rims and outside the image.
#[test]
fn prepared_views_trace_the_views_rays() {
    let m = DMat3::from_quat(DQuat::from_axis_angle(s(-0.2, 1.0, 0.4).normalize(), 0.7));
    for (name, flat) in flats() {
        let view = View::new(flat, m);
        let rays = RayView::new(view);
        let mut uvs: Vec<DVec2> = hard_uvs(&flat).into_iter().map(|(uv, _)| uv).collect();
        uvs.extend([
            DVec2::new(-0.3, 0.5),
            DVec2::new(1.2, -0.1),
            DVec2::new(0.5, 1.5),
        ]);
        for uv in uvs {
            // Debug text tells every f64 apart (and NaN equals NaN there).
            let same = |a: String, b: String| assert_eq!(a, b, "{name}: {uv:?}");
            same(
                format!("{:?}", rays.dir_from_uv(uv)),
                format!("{:?}", view.dir_from_uv(uv)),
            );
            same(
                format!("{:?}", rays.dir_jacobian(uv)),
                format!("{:?}", view.dir_jacobian(uv)),
            );
        }
    }
}

fn unit_dir() -> impl Strategy<Value = DVec3> {
    (-1.0f64..=1.0, 0.0f64..TAU).prop_map(|(z, phi)| {
        let r = (1.0 - z * z).max(0.0).sqrt();
        DVec3::new(r * phi.cos(), r * phi.sin(), z)
    })
}

proptest! {
    #![proptest_config(proptest_config(512))]

    #[test]
    fn flat_round_trip_random_directions(d in unit_dir(), len in 0.01f64..100.0) {
        for (name, flat) in flats() {
            let r = check_dir_round_trip(&name, &flat, d * len, "random");
            prop_assert!(r.is_ok(), "{}", r.unwrap_err());
        }
    }

    #[test]
    fn flat_round_trip_random_uv(u in 0.0f64..=1.0, v in 0.0f64..=1.0) {
        for (name, flat) in flats() {
            let r = check_uv_round_trip(&name, &flat, DVec2::new(u, v), "random");
            prop_assert!(r.is_ok(), "{}", r.unwrap_err());
        }
    }

    #[test]
    fn cube_round_trip_random_directions(d in unit_dir(), len in 0.01f64..100.0) {
        let r = check_cube_round_trip(d * len);
        prop_assert!(r.is_ok(), "{}", r.unwrap_err());
    }
}

// ---------------------------------------------------------------------------------------------
// Conventions of the flat projections, from the crate docs.

fn dir_eq(a: Option<DVec3>, b: DVec3, tol: f64) -> bool {
    a.is_some_and(|a| (a - b.normalize()).length() < tol)
}

/// The lat-long formula of the docs: longitude (u - 0.5) 2 pi, latitude (0.5 - v) pi,
/// direction (cos lat sin lon, sin lat, -cos lat cos lon).
fn equirect_formula(uv: DVec2) -> DVec3 {
    let lon = (uv.x - 0.5) * TAU;
    let lat = (0.5 - uv.y) * PI;
    s(lat.cos() * lon.sin(), lat.sin(), -lat.cos() * lon.cos())
}

#[test]
fn equirect_convention_table() {
    let e = Flat::Equirect;
    let table = [
        ((0.5, 0.5), s(0.0, 0.0, -1.0)),
        ((0.75, 0.5), s(1.0, 0.0, 0.0)),
        ((0.25, 0.5), s(-1.0, 0.0, 0.0)),
        ((0.0, 0.5), s(0.0, 0.0, 1.0)),
        ((1.0, 0.5), s(0.0, 0.0, 1.0)),
        ((0.5, 0.0), s(0.0, 1.0, 0.0)),
        ((0.13, 1.0), s(0.0, -1.0, 0.0)),
        ((0.5, 0.25), s(0.0, 1.0, -1.0)),
        ((0.625, 0.5), s(1.0, 0.0, -1.0)),
        ((0.875, 0.75), s(1.0, -2f64.sqrt(), 1.0)),
    ];
    for ((u, v), want) in table {
        let uv = DVec2::new(u, v);
        assert!(
            dir_eq(e.dir_from_uv(uv), want, 1e-12),
            "{uv:?}: {:?}",
            e.dir_from_uv(uv)
        );
        if !is_ambiguous(&e, uv) {
            let back = e.uv_from_dir(want).unwrap();
            assert!((back - uv).length() < 1e-12, "{want:?} -> {back:?}");
        }
    }
    // Pixel centres of a 4096 x 2048 image: the centre column pair straddles -Z, column 3072
    // starts at +X, the top row is within half a row of +Y.
    let (w, h) = (4096.0, 2048.0);
    let px = |i: f64, j: f64| {
        e.dir_from_uv(DVec2::new((i + 0.5) / w, (j + 0.5) / h))
            .unwrap()
    };
    let c = px(2047.0, 1023.0) + px(2048.0, 1024.0);
    assert!((c.normalize() - DVec3::NEG_Z).length() < 1e-12);
    let pix = PI / h; // one pixel, in angle, both ways
    assert!((angle(px(3072.0, 1023.5), DVec3::X) - 0.5 * pix).abs() < 1e-12);
    assert!((angle(px(1023.0, 1023.5), DVec3::NEG_X) - 0.5 * pix).abs() < 1e-12);
    assert!((angle(px(17.0, 0.0), DVec3::Y) - 0.5 * pix).abs() < 1e-12);
    assert!((angle(px(17.0, 2047.0), DVec3::NEG_Y) - 0.5 * pix).abs() < 1e-12);
    // Every pixel of a small image against the formula, both ways.
    let (w, h) = (16, 8);
    for j in 0..h {
        for i in 0..w {
            let uv = DVec2::new((i as f64 + 0.5) / w as f64, (j as f64 + 0.5) / h as f64);
            let want = equirect_formula(uv);
            assert!(dir_eq(e.dir_from_uv(uv), want, 1e-14), "{uv:?}");
            assert!(
                (e.uv_from_dir(want).unwrap() - uv).length() < 1e-14,
                "{uv:?}"
            );
        }
    }
}

#[test]
fn mercator_is_square_and_conformal_in_its_formula() {
    let m = Mercator::square();
    // atan(sinh(pi)) in degrees, as documented.
    assert!((m.max_lat.to_degrees() - 85.051_128_779_806_6).abs() < 1e-9);
    let f = Flat::Mercator(m);
    assert!((f.natural_aspect() - 1.0).abs() < 1e-12);
    // On the equator Mercator and lat-long agree; the top edge is the cut-off latitude.
    for u in [0.1, 0.5, 0.75] {
        let uv = DVec2::new(u, 0.5);
        assert!(dir_eq(f.dir_from_uv(uv), equirect_formula(uv), 1e-14));
        let top = f.dir_from_uv(DVec2::new(u, 0.0)).unwrap();
        assert!((lat_of(top) - m.max_lat).abs() < 1e-12);
        let bottom = f.dir_from_uv(DVec2::new(u, 1.0)).unwrap();
        assert!((lat_of(bottom) + m.max_lat).abs() < 1e-12);
    }
    // A square map spans 2 pi in both directions: v = 0.25 is at y = pi / 2.
    let d = f.dir_from_uv(DVec2::new(0.5, 0.25)).unwrap();
    assert!((lat_of(d) - (FRAC_PI_2.sinh()).atan()).abs() < 1e-12);
    assert!(f.dir_from_uv(DVec2::new(0.5, -1e-9)).is_none());
    assert!(f.dir_from_uv(DVec2::new(0.5, 1.0 + 1e-9)).is_none());
    assert!(f.uv_from_dir(DVec3::Y).is_none());
    assert!(f.uv_from_dir(DVec3::NEG_Y).is_none());
}

#[test]
fn lens_models_accept_their_documented_fields_of_view() {
    // (model, largest fov in degrees, whether that bound itself is allowed)
    let table = [
        (LensModel::Rectilinear, 180.0, false),
        (LensModel::Equidistant, 360.0, true),
        (LensModel::Equisolid, 360.0, true),
        (LensModel::Stereographic, 360.0, false),
        (LensModel::Orthographic, 180.0, true),
    ];
    for (model, max, inclusive) in table {
        assert!((model.max_fov() - deg(max)).abs() < 1e-12, "{model:?}");
        assert_eq!(model.accepts_fov(deg(max)), inclusive, "{model:?}");
        assert!(model.accepts_fov(deg(max) - 1e-9), "{model:?}");
        assert!(!model.accepts_fov(deg(max) + 1e-9), "{model:?}");
        assert!(model.accepts_fov(deg(1.0)), "{model:?}");
        assert!(
            !model.accepts_fov(0.0) && !model.accepts_fov(-1.0),
            "{model:?}"
        );
    }
}

#[test]
fn lens_conventions() {
    // Perspective: right edge at hfov / 2 to the right, top edge at the vertical half-angle.
    let (h, a) = (deg(90.0), 16.0 / 9.0);
    let p = Flat::Lens(Lens::perspective(h, a, DVec2::ZERO));
    let t = (h / 2.0).tan();
    assert!(dir_eq(
        p.dir_from_uv(DVec2::new(0.5, 0.5)),
        DVec3::NEG_Z,
        1e-15
    ));
    assert!(dir_eq(
        p.dir_from_uv(DVec2::new(1.0, 0.5)),
        s(t, 0.0, -1.0),
        1e-15
    ));
    assert!(dir_eq(
        p.dir_from_uv(DVec2::new(0.0, 0.5)),
        s(-t, 0.0, -1.0),
        1e-15
    ));
    assert!(dir_eq(
        p.dir_from_uv(DVec2::new(0.5, 0.0)),
        s(0.0, t / a, -1.0),
        1e-15
    ));
    assert!(dir_eq(
        p.dir_from_uv(DVec2::new(1.0, 1.0)),
        s(t, -t / a, -1.0),
        1e-15
    ));
    assert!(p.uv_from_dir(DVec3::Z).is_none());
    assert!(p.uv_from_dir(DVec3::X).is_none());
    // Lens shift: the frame centre looks at the shifted point of the unshifted image plane.
    let (sx, sy) = (0.2, -0.1);
    let (h, a) = (deg(120.0), 1.5);
    let t = (h / 2.0).tan();
    let p = Flat::Lens(Lens::perspective(h, a, DVec2::new(sx, sy)));
    let c = s(2.0 * t * sx, 2.0 * t * sy / a, -1.0);
    assert!(dir_eq(p.dir_from_uv(DVec2::new(0.5, 0.5)), c, 1e-14));
    let right = c + s(t, 0.0, 0.0);
    assert!(dir_eq(p.dir_from_uv(DVec2::new(1.0, 0.5)), right, 1e-14));

    // Fisheyes: the circle's diameter is the frame height; its rim is at fov / 2.
    for model in MODELS {
        for (fov, aspect) in [(deg(160.0), 1.0), (deg(170.0), 1.5)] {
            let f = Flat::Lens(Lens::fisheye(model, fov, aspect));
            let hf = fov / 2.0;
            assert!(dir_eq(
                f.dir_from_uv(DVec2::new(0.5, 0.5)),
                DVec3::NEG_Z,
                1e-15
            ));
            let rim_r = s(hf.sin(), 0.0, -hf.cos());
            let u_r = 0.5 + 0.5 / aspect;
            assert!(
                dir_eq(f.dir_from_uv(DVec2::new(u_r, 0.5)), rim_r, 1e-12),
                "{model:?}"
            );
            let rim_up = s(0.0, hf.sin(), -hf.cos());
            assert!(
                dir_eq(f.dir_from_uv(DVec2::new(0.5, 0.0)), rim_up, 1e-12),
                "{model:?}"
            );
            // Half-way out: theta solves f(theta) = f(fov / 2) / 2.
            let target = radial(model, hf) / 2.0;
            let (mut lo, mut hi) = (0.0, hf);
            for _ in 0..200 {
                let mid = 0.5 * (lo + hi);
                if radial(model, mid) < target {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            let th = 0.5 * (lo + hi);
            let want = s(0.0, -th.sin(), -th.cos());
            assert!(
                dir_eq(f.dir_from_uv(DVec2::new(0.5, 0.75)), want, 1e-12),
                "{model:?}"
            );
            // Outside the circle: nothing.
            assert!(
                f.dir_from_uv(DVec2::new(u_r + 1e-6, 0.5)).is_none(),
                "{model:?}"
            );
            assert!(f.dir_from_uv(DVec2::new(0.5, -1e-6)).is_none(), "{model:?}");
        }
    }
    // 360-degree fisheyes show straight back on the whole rim.
    for model in [LensModel::Equidistant, LensModel::Equisolid] {
        let f = Flat::Lens(Lens::fisheye(model, TAU, 1.0));
        for uv in [(1.0, 0.5), (0.5, 0.0), (0.0, 0.5), (0.5, 1.0)] {
            assert!(
                dir_eq(f.dir_from_uv(DVec2::from(uv)), DVec3::Z, 1e-7),
                "{model:?} {uv:?}"
            );
        }
        let r = radial(model, FRAC_PI_2) / radial(model, PI);
        let uv = f.uv_from_dir(DVec3::X).unwrap();
        assert!(
            (uv - DVec2::new(0.5 + r / 2.0, 0.5)).length() < 1e-12,
            "{model:?}"
        );
        assert!(f.uv_from_dir(DVec3::Z).is_some());
    }

    // Dome master: centre is the zenith, bottom edge forward, right edge +X, top edge back.
    let d = Flat::Lens(Lens::dome());
    assert!(dir_eq(d.dir_from_uv(DVec2::new(0.5, 0.5)), DVec3::Y, 1e-15));
    assert!(dir_eq(
        d.dir_from_uv(DVec2::new(0.5, 1.0)),
        DVec3::NEG_Z,
        1e-15
    ));
    assert!(dir_eq(d.dir_from_uv(DVec2::new(0.5, 0.0)), DVec3::Z, 1e-15));
    assert!(dir_eq(d.dir_from_uv(DVec2::new(1.0, 0.5)), DVec3::X, 1e-15));
    assert!(dir_eq(
        d.dir_from_uv(DVec2::new(0.0, 0.5)),
        DVec3::NEG_X,
        1e-15
    ));
    assert!(dir_eq(
        d.dir_from_uv(DVec2::new(0.5, 0.75)),
        s(0.0, 1.0, -1.0),
        1e-15
    ));
    assert!(d.dir_from_uv(DVec2::new(0.02, 0.02)).is_none());
    assert!(d.uv_from_dir(s(0.0, -0.01, -1.0)).is_none());
    assert!((d.natural_aspect() - 1.0).abs() < 1e-15);

    // Omnimax: 180 degrees across at the circle centre's height, the top of the circle on the
    // top edge (tilt past the zenith), about 110 above and 24 below the horizon.
    let p = OmnimaxParams::default();
    assert!((p.aspect - 70.41 / 52.63).abs() < 1e-15);
    let o = Flat::Lens(Lens::omnimax(p));
    let vc = 0.5 + p.centre_drop / 2.0;
    let tilt = deg(20.0);
    let axis = s(0.0, tilt.sin(), -tilt.cos());
    assert!(dir_eq(o.dir_from_uv(DVec2::new(0.5, vc)), axis, 1e-15));
    assert!(dir_eq(o.dir_from_uv(DVec2::new(1.0, vc)), DVec3::X, 1e-15));
    assert!(dir_eq(
        o.dir_from_uv(DVec2::new(0.0, vc)),
        DVec3::NEG_X,
        1e-15
    ));
    let top = s(0.0, tilt.cos(), tilt.sin());
    assert!(dir_eq(o.dir_from_uv(DVec2::new(0.5, 0.0)), top, 1e-15));
    let bottom = o.dir_from_uv(DVec2::new(0.5, 1.0)).unwrap();
    let below = 90.0 * (2.0 - p.aspect) / p.aspect - 20.0;
    assert!((lat_of(bottom).to_degrees() + below).abs() < 1e-12);
    assert!((below - 24.5).abs() < 0.5, "{below}");
    assert!((lat_of(top).to_degrees() - 70.0).abs() < 1e-12); // 110 degrees up = 70 past zenith
    assert!(o.dir_from_uv(DVec2::new(0.02, 0.02)).is_none());
    assert!((o.natural_aspect() - p.aspect).abs() < 1e-15);
}

// ---------------------------------------------------------------------------------------------
// Cube projection.

/// The face axes of the conventions, written out: (face, normal, right, down). Each face is
/// the natural 90-degree view from the centre; up is +Y for the side faces, +Z for +Y and -Z
/// for -Y.
fn face_table() -> [(CubeFace, DVec3, DVec3, DVec3); 6] {
    [
        (CubeFace::PosX, s(1., 0., 0.), s(0., 0., 1.), s(0., -1., 0.)),
        (
            CubeFace::NegX,
            s(-1., 0., 0.),
            s(0., 0., -1.),
            s(0., -1., 0.),
        ),
        (CubeFace::PosY, s(0., 1., 0.), s(1., 0., 0.), s(0., 0., -1.)),
        (CubeFace::NegY, s(0., -1., 0.), s(1., 0., 0.), s(0., 0., 1.)),
        (
            CubeFace::PosZ,
            s(0., 0., 1.),
            s(-1., 0., 0.),
            s(0., -1., 0.),
        ),
        (
            CubeFace::NegZ,
            s(0., 0., -1.),
            s(1., 0., 0.),
            s(0., -1., 0.),
        ),
    ]
}

fn table_of(face: CubeFace) -> (DVec3, DVec3, DVec3) {
    let t = face_table();
    let (_, n, r, d) = t[t.iter().position(|e| e.0 == face).unwrap()];
    (n, r, d)
}

/// Face coordinates of `d` on `face` by the gnomonic projection of the table.
fn table_uv(face: CubeFace, d: DVec3) -> DVec2 {
    let (n, r, dn) = table_of(face);
    DVec2::new(
        (d.dot(r) / d.dot(n) + 1.0) / 2.0,
        (d.dot(dn) / d.dot(n) + 1.0) / 2.0,
    )
}

fn table_dir(face: CubeFace, uv: DVec2) -> DVec3 {
    let (n, r, d) = table_of(face);
    (n + r * (2.0 * uv.x - 1.0) + d * (2.0 * uv.y - 1.0)).normalize()
}

fn check_cube_round_trip(d: DVec3) -> Result<(), String> {
    let p = face_uv_from_dir(d);
    let (n, _, _) = table_of(p.face);
    let m = d.abs().max_element();
    // The face is one whose axis carries the largest component, with the right sign.
    if (d.dot(n) - m).abs() > 1e-15 * m || d.dot(n) <= 0.0 {
        return Err(format!("{d:?} on face {:?}", p.face));
    }
    if !(0.0..=1.0).contains(&p.uv.x) || !(0.0..=1.0).contains(&p.uv.y) {
        return Err(format!("{d:?} -> {p:?} outside the face"));
    }
    let e = table_uv(p.face, d);
    if (e - p.uv).length() > 1e-14 {
        return Err(format!("{d:?} -> {p:?}, table says {e:?}"));
    }
    let back = dir_from_face_uv(p);
    if (back - d.normalize()).length() > 1e-14 {
        return Err(format!("{d:?} -> {p:?} -> {back:?}"));
    }
    Ok(())
}

#[test]
fn cube_round_trips_on_edges_corners_and_signed_zeros() {
    for d in hard_dirs() {
        check_cube_round_trip(d).unwrap();
    }
    // Documented tie-break on edges and corners: X before Y before Z.
    let r2 = std::f64::consts::FRAC_1_SQRT_2;
    let r3 = 1.0 / 3f64.sqrt();
    let ties = [
        (s(r2, r2, 0.0), CubeFace::PosX, (0.5, 0.0)),
        (s(-r2, r2, 0.0), CubeFace::NegX, (0.5, 0.0)),
        (s(r2, 0.0, r2), CubeFace::PosX, (1.0, 0.5)),
        (s(r2, 0.0, -r2), CubeFace::PosX, (0.0, 0.5)),
        (s(0.0, r2, -r2), CubeFace::PosY, (0.5, 1.0)),
        (s(0.0, -r2, -r2), CubeFace::NegY, (0.5, 0.0)),
        (s(0.0, r2, r2), CubeFace::PosY, (0.5, 0.0)),
        (s(r3, r3, r3), CubeFace::PosX, (1.0, 0.0)),
        (s(-r3, -r3, -r3), CubeFace::NegX, (1.0, 1.0)),
        (s(-0.0, 1.0, -0.0), CubeFace::PosY, (0.5, 0.5)),
        (s(-0.0, -0.0, -1.0), CubeFace::NegZ, (0.5, 0.5)),
        (s(-0.0, 0.0, 1.0), CubeFace::PosZ, (0.5, 0.5)),
        (s(-1.0, -0.0, 0.0), CubeFace::NegX, (0.5, 0.5)),
    ];
    for (d, face, uv) in ties {
        let p = face_uv_from_dir(d);
        assert_eq!(p.face, face, "{d:?}");
        assert!((p.uv - DVec2::from(uv)).length() < 1e-15, "{d:?}: {p:?}");
    }
    // Every corner of every face reaches the right cube corner.
    for (face, n, r, dn) in face_table() {
        for (u, v) in [
            (0.0, 0.0),
            (1.0, 0.0),
            (0.0, 1.0),
            (1.0, 1.0),
            (0.5, 0.0),
            (0.0, 0.5),
        ] {
            let uv = DVec2::new(u, v);
            let want = (n + r * (2.0 * u - 1.0) + dn * (2.0 * v - 1.0)).normalize();
            let got = dir_from_face_uv(FaceUv { face, uv });
            assert!((got - want).length() < 1e-15, "{face:?} {uv:?}");
            check_cube_round_trip(got).unwrap();
        }
    }
}

#[test]
fn cube_face_axes_table_at_corner_texels() {
    // Spelled out for a few faces, so the table itself is checked against the conventions:
    // the -Z face has +X on its right, +X has +Z, +Y has +X (and -Z at its bottom).
    let n = 64.0;
    let c = 0.5 / n;
    let a = 1.0 - 2.0 * c; // |face coordinate| of a corner texel centre
    let cases = [
        // (face, texel uv, expected unnormalised direction)
        (CubeFace::NegZ, (c, c), s(-a, a, -1.0)),
        (CubeFace::NegZ, (1.0 - c, c), s(a, a, -1.0)),
        (CubeFace::NegZ, (c, 1.0 - c), s(-a, -a, -1.0)),
        (CubeFace::PosZ, (c, c), s(a, a, 1.0)),
        (CubeFace::PosZ, (1.0 - c, 1.0 - c), s(-a, -a, 1.0)),
        (CubeFace::PosX, (c, c), s(1.0, a, -a)),
        (CubeFace::PosX, (1.0 - c, c), s(1.0, a, a)),
        (CubeFace::NegX, (c, c), s(-1.0, a, a)),
        (CubeFace::NegX, (1.0 - c, 1.0 - c), s(-1.0, -a, -a)),
        (CubeFace::PosY, (c, c), s(-a, 1.0, a)),
        (CubeFace::PosY, (c, 1.0 - c), s(-a, 1.0, -a)),
        (CubeFace::PosY, (1.0 - c, 1.0 - c), s(a, 1.0, -a)),
        (CubeFace::NegY, (c, c), s(-a, -1.0, -a)),
        (CubeFace::NegY, (1.0 - c, 1.0 - c), s(a, -1.0, a)),
    ];
    for (face, uv, want) in cases {
        let got = dir_from_face_uv(FaceUv {
            face,
            uv: DVec2::from(uv),
        });
        assert!(
            (got - want.normalize()).length() < 1e-14,
            "{face:?} {uv:?}: {got:?}"
        );
    }
    for (face, n_, r, d) in face_table() {
        // Natural (unmirrored) view from the centre: right x down = outward normal.
        assert_eq!(r.cross(d), n_, "{face:?}");
        for (i, j) in [(0, 0), (63, 0), (0, 63), (63, 63), (31, 0), (0, 32)] {
            let uv = DVec2::new((i as f64 + 0.5) / n, (j as f64 + 0.5) / n);
            let got = dir_from_face_uv(FaceUv { face, uv });
            assert!(
                (got - table_dir(face, uv)).length() < 1e-14,
                "{face:?} ({i},{j})"
            );
            let back = face_uv_from_dir(got);
            assert_eq!(back.face, face);
            assert!((back.uv - uv).length() < 1e-14);
        }
        // A point beyond the face continues the face's plane.
        let uv = DVec2::new(1.25, -0.1);
        let got = dir_from_face_uv(FaceUv { face, uv });
        assert!(
            (got - table_dir(face, uv)).length() < 1e-14,
            "{face:?} beyond"
        );
    }
}

// ---------------------------------------------------------------------------------------------
// Jacobians against central differences.

const H: f64 = 1e-6;

fn close(a: DVec3, b: DVec3, scale: f64, tol: f64) -> bool {
    (a - b).length() <= tol * scale.max(1.0)
}

/// Directions near which a projection's derivatives are singular or the finite difference
/// would cross a discontinuity or the boundary.
fn derivative_safe_dir(flat: &Flat, d: DVec3) -> bool {
    let d = d.normalize();
    match flat {
        Flat::Equirect => {
            let uv = expected_uv(flat, d);
            d.y.abs() < 0.999 && uv.x > 1e-3 && uv.x < 1.0 - 1e-3
        }
        Flat::Mercator(m) => {
            let uv = expected_uv(flat, d);
            lat_of(d).abs() < m.max_lat - 1e-3 && uv.x > 1e-3 && uv.x < 1.0 - 1e-3
        }
        Flat::Lens(l) => {
            let t = angle(d, lens_axis(l));
            let limit = if l.circular {
                l.fov / 2.0
            } else {
                FRAC_PI_2 - 0.05
            };
            t < limit - 1e-3 && t < PI - 1e-3
        }
    }
}

fn derivative_safe_uv(flat: &Flat, uv: DVec2) -> bool {
    match flat {
        Flat::Equirect => true,
        Flat::Mercator(_) => uv.y > 1e-3 && uv.y < 1.0 - 1e-3,
        // asin-based models have an infinite derivative at r = 1 or 2: keep further away.
        Flat::Lens(l) if dir_tol(flat) > 1e-9 => lens_r(l, uv) < l.radius * (1.0 - 1e-2),
        Flat::Lens(l) => !l.circular || lens_r(l, uv) < l.radius * (1.0 - 1e-3),
    }
}

fn check_dir_jacobian(
    name: &str,
    j: Option<worldproj::projection::DirJacobian>,
    f: impl Fn(DVec2) -> Option<DVec3>,
    uv: DVec2,
) -> Result<bool, String> {
    let (Some(j), Some(d0)) = (j, f(uv)) else {
        return Err(format!("{name}: no Jacobian at {uv:?}"));
    };
    if (j.dir - d0).length() > 1e-13 {
        return Err(format!("{name}: Jacobian value {:?} vs {d0:?}", j.dir));
    }
    let fd = |e: DVec2| -> Option<DVec3> { Some((f(uv + e * H)? - f(uv - e * H)?) / (2.0 * H)) };
    let (Some(du), Some(dv)) = (fd(DVec2::X), fd(DVec2::Y)) else {
        return Ok(false);
    };
    let scale = du.length().max(dv.length());
    if !close(j.d_du, du, scale, 1e-6) || !close(j.d_dv, dv, scale, 1e-6) {
        return Err(format!(
            "{name} at {uv:?}: d/du {:?} vs {du:?}, d/dv {:?} vs {dv:?}",
            j.d_du, j.d_dv
        ));
    }
    // A unit direction's derivatives are tangent to the sphere.
    if j.d_du.dot(d0).abs() > 1e-12 * scale.max(1.0)
        || j.d_dv.dot(d0).abs() > 1e-12 * scale.max(1.0)
    {
        return Err(format!("{name} at {uv:?}: derivatives not tangent"));
    }
    Ok(true)
}

fn check_uv_gradient(
    name: &str,
    g: Option<worldproj::projection::UvGradient>,
    f: impl Fn(DVec3) -> Option<DVec2>,
    d: DVec3,
) -> Result<bool, String> {
    let (Some(g), Some(uv0)) = (g, f(d)) else {
        return Err(format!("{name}: no gradient at {d:?}"));
    };
    if (g.uv - uv0).length() > 1e-13 * uv0.length().max(1.0) {
        return Err(format!("{name}: gradient value {:?} vs {uv0:?}", g.uv));
    }
    let mut gu = DVec3::ZERO;
    let mut gv = DVec3::ZERO;
    for i in 0..3 {
        let mut e = DVec3::ZERO;
        e[i] = H;
        let (Some(a), Some(b)) = (f(d + e), f(d - e)) else {
            return Ok(false);
        };
        let q = (a - b) / (2.0 * H);
        gu[i] = q.x;
        gv[i] = q.y;
    }
    let scale = gu.length().max(gv.length());
    if !close(g.grad_u, gu, scale, 1e-6) || !close(g.grad_v, gv, scale, 1e-6) {
        return Err(format!(
            "{name} at {d:?}: grad u {:?} vs {gu:?}, grad v {:?} vs {gv:?}",
            g.grad_u, g.grad_v
        ));
    }
    let dn = d.normalize();
    if g.grad_u.dot(dn).abs() > 1e-10 * scale.max(1.0)
        || g.grad_v.dot(dn).abs() > 1e-10 * scale.max(1.0)
    {
        return Err(format!(
            "{name} at {d:?}: gradients {:?} {:?} not tangent",
            g.grad_u, g.grad_v
        ));
    }
    Ok(true)
}

/// grad(uv) at dir(uv) composed with d dir / d uv is the 2 x 2 identity.
fn check_inverse_pair(
    name: &str,
    j: worldproj::projection::DirJacobian,
    g: worldproj::projection::UvGradient,
) -> Result<(), String> {
    let m = [
        [g.grad_u.dot(j.d_du), g.grad_u.dot(j.d_dv)],
        [g.grad_v.dot(j.d_du), g.grad_v.dot(j.d_dv)],
    ];
    let scale = (j.d_du.length() + j.d_dv.length()) * (g.grad_u.length() + g.grad_v.length());
    let err = (m[0][0] - 1.0).abs() + m[0][1].abs() + m[1][0].abs() + (m[1][1] - 1.0).abs();
    if err > 1e-10 * scale.max(1.0) {
        return Err(format!("{name}: grad . J = {m:?}"));
    }
    Ok(())
}

/// Checks all derivatives of `flat` and `view` at `uv`; `Ok(true)` when the finite differences
/// could be taken (so the check was not skipped).
fn check_flat_derivatives_at_uv(
    name: &str,
    flat: &Flat,
    view: &View,
    uv: DVec2,
) -> Result<bool, String> {
    if !derivative_safe_uv(flat, uv) {
        return Ok(false);
    }
    let Some(d) = flat.dir_from_uv(uv) else {
        return Ok(false);
    };
    if !derivative_safe_dir(flat, d) {
        return Ok(false);
    }
    let mut checked = check_dir_jacobian(name, flat.dir_jacobian(uv), |p| flat.dir_from_uv(p), uv)?;
    checked &= check_uv_gradient(name, flat.uv_gradient(d), |q| flat.uv_from_dir(q), d)?;
    check_inverse_pair(
        name,
        flat.dir_jacobian(uv).unwrap(),
        flat.uv_gradient(d).unwrap(),
    )?;
    let vname = format!("{name} (view)");
    let dw = view.dir_from_uv(uv).unwrap();
    check_dir_jacobian(&vname, view.dir_jacobian(uv), |p| view.dir_from_uv(p), uv)?;
    check_uv_gradient(&vname, view.uv_gradient(dw), |q| view.uv_from_dir(q), dw)?;
    check_inverse_pair(
        &vname,
        view.dir_jacobian(uv).unwrap(),
        view.uv_gradient(dw).unwrap(),
    )?;
    // The view's gradient is the rotated flat gradient (independent composition).
    let m = view.world_from_view;
    let gw = view.uv_gradient(dw).unwrap();
    let gf = flat.uv_gradient(d).unwrap();
    // (Rounding in the rotation is amplified by the second derivative near singular points.)
    let scale = gf.grad_u.length().max(1.0);
    if (gw.grad_u - m * gf.grad_u).length() > 1e-10 * scale * scale {
        return Err(format!("{vname}: gradient not rotated"));
    }
    Ok(checked)
}

fn test_view(flat: Flat) -> View {
    let q = DQuat::from_axis_angle(s(-0.4, 0.8, 0.2).normalize(), 2.1);
    View::new(flat, DMat3::from_quat(q))
}

#[test]
fn flat_jacobians_at_hard_points() {
    let mut errors = vec![];
    for (name, flat) in flats() {
        let view = test_view(flat);
        let mut uvs: Vec<DVec2> = hard_uvs(&flat).into_iter().map(|p| p.0).collect();
        if let Flat::Lens(l) = &flat {
            // Exactly on the axis, and a hair off it.
            uvs.push(lens_uv(l, 0.0, 0.0));
            uvs.push(lens_uv(l, 1e-9, 1.0));
            // The dual-number path must also handle the axis direction itself.
            let a = lens_axis(l);
            match check_uv_gradient(&name, flat.uv_gradient(a), |q| flat.uv_from_dir(q), a) {
                Err(e) => errors.push(e),
                Ok(false) => errors.push(format!("{name}: axis gradient not checked")),
                Ok(true) => {}
            }
        }
        let mut checked = 0;
        for uv in uvs {
            match check_flat_derivatives_at_uv(&name, &flat, &view, uv) {
                Err(e) => errors.push(e),
                Ok(true) => checked += 1,
                Ok(false) => {}
            }
        }
        if checked < 100 {
            errors.push(format!("{name}: only {checked} points could be checked"));
        }
    }
    assert!(
        errors.is_empty(),
        "{} failures:\n{}",
        errors.len(),
        errors.join("\n")
    );
}

fn check_cube_derivatives(d: DVec3) -> Result<(), String> {
    let p = face_uv_from_dir(d);
    let checked = check_dir_jacobian(
        &format!("cube {:?}", p.face),
        Some(dir_jacobian(p)),
        |uv| Some(dir_from_face_uv(FaceUv { face: p.face, uv })),
        p.uv,
    )?;
    if !checked {
        return Err(format!("cube Jacobian at {d:?} not checked"));
    }
    // The gradient on every face whose half-space holds d (EWA reaches over edges).
    for face in CubeFace::ALL {
        let (n, _, _) = table_of(face);
        let g = uv_gradient_on(face, d);
        if d.dot(n) <= 0.0 {
            if g.is_some() {
                return Err(format!("{face:?}: gradient behind the face at {d:?}"));
            }
            continue;
        }
        if d.normalize().dot(n) < 0.05 {
            continue; // nearly parallel to the plane: huge, ill-conditioned gradients
        }
        let checked = check_uv_gradient(
            &format!("cube gradient on {face:?}"),
            g,
            |q| (q.dot(n) > 0.0).then(|| table_uv(face, q)),
            d,
        )?;
        if !checked {
            return Err(format!("cube gradient on {face:?} at {d:?} not checked"));
        }
    }
    check_inverse_pair(
        &format!("cube {:?}", p.face),
        dir_jacobian(p),
        uv_gradient_on(p.face, d.normalize()).unwrap(),
    )
}

proptest! {
    #![proptest_config(proptest_config(384))]

    #[test]
    fn flat_jacobians_random_uv(u in 0.0f64..=1.0, v in 0.0f64..=1.0) {
        for (name, flat) in flats() {
            let view = test_view(flat);
            let r = check_flat_derivatives_at_uv(&name, &flat, &view, DVec2::new(u, v));
            prop_assert!(r.is_ok(), "{}", r.unwrap_err());
        }
    }

    #[test]
    fn flat_jacobians_random_dirs(d in unit_dir()) {
        for (name, flat) in flats() {
            if flat.uv_from_dir(d).is_none() || !derivative_safe_dir(&flat, d) {
                continue;
            }
            let uv = flat.uv_from_dir(d).unwrap();
            if !derivative_safe_uv(&flat, uv) {
                continue;
            }
            let view = test_view(flat);
            let r = check_flat_derivatives_at_uv(&name, &flat, &view, uv);
            prop_assert!(r.is_ok(), "{}", r.unwrap_err());
            prop_assert!(r.unwrap(), "{}: derivatives at {:?} not checked", name, d);
        }
    }

    #[test]
    fn cube_jacobians_random_dirs(d in unit_dir(), len in 0.1f64..10.0) {
        let r = check_cube_derivatives(d * len);
        prop_assert!(r.is_ok(), "{}", r.unwrap_err());
    }
}

#[test]
fn cube_jacobians_at_edges_and_corners() {
    for d in hard_dirs() {
        check_cube_derivatives(d).unwrap();
    }
    // And beyond a face's edge, where EWA footprints reach.
    for face in CubeFace::ALL {
        for uv in [(1.2, 0.5), (-0.3, 1.1), (0.5, -0.2)] {
            let d = table_dir(face, DVec2::from(uv));
            let checked = check_uv_gradient(
                "beyond the edge",
                uv_gradient_on(face, d),
                |q| Some(table_uv(face, q)),
                d,
            )
            .unwrap();
            assert!(checked);
            let j = dir_jacobian(FaceUv {
                face,
                uv: DVec2::from(uv),
            });
            check_inverse_pair("beyond the edge", j, uv_gradient_on(face, d).unwrap()).unwrap();
        }
    }
}
