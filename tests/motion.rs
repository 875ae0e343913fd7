//! Motion blur by filtering each pixel's swept region: zero motion is the still frame, a
//! constant world stays constant, a uniform pan blurs a stripe to the profile a brute-force
//! integration gives and keeps its energy, the blurred frame's mean matches temporal
//! supersampling's, and hard motions (a half turn or a full roll in a frame, the half-world's
//! horizon, a cube corner, a shutter of zero length) stay finite and close to 256 sub-frames.

mod common;

use std::f64::consts::PI;
use std::sync::Arc;

use glam::{DMat3, DVec2, DVec3, Vec3};
use worldproj::filter::render_flat_with;
use worldproj::filter::{Filter, FilterOptions, Sampler};
use worldproj::math::geom::FaceSet;
use worldproj::math::geom::{mat, world_from_camera_ypr};
use worldproj::pipeline::motion::{render_motion, MotionOptions, Shutter, ShutterCurve};
use worldproj::projection::{Flat, Lens, View};
use worldproj::world::bake::bake;
use worldproj::world::cubemap::BelowHorizon;
use worldproj::world::image::Image;
use worldproj::world::World;

/// A camera rotation as a function of frame time.
type Motion = Box<dyn Fn(f64) -> DMat3 + Sync>;

fn cube_sampler(
    f: impl Fn(DVec3) -> Vec3 + Send + Sync + 'static,
    n: usize,
    filter: Filter,
) -> Sampler {
    let cube = bake(&World::Function(Arc::new(f)), n, FaceSet::ALL);
    Sampler::new(
        World::Cube {
            cube,
            below: BelowHorizon::Extend,
        },
        filter,
        FilterOptions::default(),
    )
    .unwrap()
}

fn persp(fov_deg: f64, w: usize, h: usize) -> Flat {
    Flat::Lens(Lens::perspective(
        fov_deg.to_radians(),
        w as f64 / h as f64,
        DVec2::ZERO,
    ))
}

fn busy(d: DVec3) -> Vec3 {
    Vec3::new(
        (1.0 + (13.0 * d.x).sin() * (7.0 * d.y).cos()) as f32,
        (d.z * d.z) as f32 + 0.1,
        0.5,
    )
}

fn max_rel(a: &Image, b: &Image) -> f64 {
    a.pixels
        .iter()
        .zip(&b.pixels)
        .map(|(p, q)| ((*p - *q).abs() / (q.abs() + Vec3::splat(1e-3))).max_element() as f64)
        .fold(0.0, f64::max)
}

#[test]
fn zero_motion_gives_the_still_frame() {
    let s = cube_sampler(busy, 128, Filter::Ewa);
    let (w, h) = (64, 36);
    let view = View::new(persp(70.0, w, h), mat(world_from_camera_ypr(0.4, 0.2, 0.1)));
    let still = render_flat_with(&s, &view, w, h).unwrap();
    for shutter in [
        Shutter::centred(180.0, ShutterCurve::Box),
        Shutter::centred(360.0, ShutterCurve::Triangle),
        Shutter::centred(0.0, ShutterCurve::Box),
    ] {
        let blurred = render_motion(
            &s,
            &|_| Ok(view),
            5.0,
            &shutter,
            w,
            h,
            &MotionOptions::default(),
        )
        .unwrap();
        let e = max_rel(&blurred, &still);
        assert!(e < 1e-6, "{shutter:?}: {e}");
    }
}

#[test]
fn constant_world_stays_constant_under_any_motion() {
    let c = Vec3::new(0.7, 1.3, 2.9);
    let s = cube_sampler(move |_| c, 64, Filter::Ewa);
    let (w, h) = (40, 24);
    let motions: Vec<(&str, Motion)> = vec![
        (
            "whip 180 deg per frame",
            Box::new(|t| mat(world_from_camera_ypr(PI * t, 0.1, 0.0))),
        ),
        (
            "roll 360 deg per frame",
            Box::new(|t| mat(world_from_camera_ypr(0.3, 0.2, 2.0 * PI * t))),
        ),
        (
            "tilt through the zenith",
            Box::new(|t| mat(world_from_camera_ypr(0.0, 1.2 + 1.5 * t, 0.0))),
        ),
    ];
    for (name, rot) in &motions {
        let view_at = |t: f64| Ok(View::new(persp(90.0, w, h), rot(t)));
        let img = render_motion(
            &s,
            &view_at,
            0.0,
            &Shutter::centred(360.0, ShutterCurve::Box),
            w,
            h,
            &MotionOptions::default(),
        )
        .unwrap();
        for p in &img.pixels {
            assert!(((*p - c).abs() / c).max_element() < 1e-5, "{name}: {p}");
        }
    }
}

/// A vertical stripe of radiance 1, `width` radians wide, centred on -Z; 0 elsewhere.
fn stripe_world(width: f64) -> impl Fn(DVec3) -> Vec3 + Copy + Send + Sync + 'static {
    move |d: DVec3| {
        Vec3::splat(if d.x.atan2(-d.z).abs() < width / 2.0 {
            1.0
        } else {
            0.0
        })
    }
}

/// A camera yawing at a constant rate over a vertical stripe: the stripe's profile across the
/// frame is the stripe convolved with a box as long as the motion during the shutter. Its
/// area (energy) is the stripe's width, and its edges ramp over about the motion's length.
#[test]
fn uniform_pan_blurs_a_stripe_by_the_motion() {
    let stripe = 4.0f64.to_radians(); // full width
    let s = cube_sampler(stripe_world(stripe), 1024, Filter::Ewa);
    let (w, h) = (240, 8);
    let fov = 24.0f64;
    let px_per_rad = (w as f64 / 2.0) / (fov.to_radians() / 2.0).tan();
    let rate = 2.5f64.to_radians(); // yaw per frame; a 360-degree shutter sweeps 2.5 degrees
    let view_at = |t: f64| {
        Ok(View::new(
            persp(fov, w, h),
            mat(world_from_camera_ypr(rate * t, 0.0, 0.0)),
        ))
    };
    let img = render_motion(
        &s,
        &view_at,
        0.0,
        &Shutter::centred(360.0, ShutterCurve::Box),
        w,
        h,
        &MotionOptions::default(),
    )
    .unwrap();
    let row: Vec<f64> = (0..w).map(|x| img.get(x, h / 2).x as f64).collect();
    let energy: f64 = row.iter().sum();
    let want_energy = stripe * px_per_rad; // near the centre, pixels are ~uniform in angle
    assert!(
        (energy / want_energy - 1.0).abs() < 0.03,
        "energy {energy:.2} px vs {want_energy:.2}"
    );
    // The whole profile: the stripe convolved with the box of the motion and the pixel
    // filter, integrated by brute force (256 shutter times x 4x4 samples of the exact pixel
    // filter per pixel, on the analytic stripe).
    let truth = worldproj::validation::reference::render_motion_reference(
        &view_at,
        -0.5,
        0.5,
        w,
        h,
        256,
        4,
        &|d: DVec3| Some(stripe_world(stripe)(d)),
    )
    .unwrap();
    let trow: Vec<f64> = (0..w).map(|x| truth.get(x, h / 2).x as f64).collect();
    let worst = row
        .iter()
        .zip(&trow)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    let rms = (row
        .iter()
        .zip(&trow)
        .map(|(a, b)| (a - b).powi(2))
        .sum::<f64>()
        / w as f64)
        .sqrt();
    eprintln!("profile against brute force: max {worst:.4}, rms {rms:.4}");
    assert!(worst < 0.03 && rms < 0.01, "max {worst}, rms {rms}");
    // 10%-90% ramp on the left edge, in pixels: a box of M pixels ramps over 0.8 M, plus the
    // pixel filter.
    let motion_px = rate * px_per_rad;
    let first = |level: f64| row.iter().position(|&v| v >= level).unwrap() as f64;
    let ramp = first(0.9 * row.iter().cloned().fold(0.0, f64::max))
        - first(0.1 * row.iter().cloned().fold(0.0, f64::max));
    eprintln!(
        "motion {motion_px:.1} px, ramp {ramp:.1} px, energy {energy:.2} vs {want_energy:.2}"
    );
    assert!(
        ramp > 0.7 * motion_px && ramp < 0.9 * motion_px + 2.0,
        "ramp {ramp} for motion {motion_px}"
    );
    // Still, the ramp is a pixel or two.
    let still = render_flat_with(&s, &view_at(0.0).unwrap(), w, h).unwrap();
    let srow: Vec<f64> = (0..w).map(|x| still.get(x, h / 2).x as f64).collect();
    let sfirst = |level: f64| srow.iter().position(|&v| v >= level).unwrap() as f64;
    assert!(sfirst(0.9) - sfirst(0.1) < 3.0);
}

/// The blurred frame's mean equals the mean of many still frames across the shutter.
#[test]
fn energy_matches_temporal_supersampling() {
    let s = cube_sampler(busy, 256, Filter::Ewa);
    let (w, h) = (64, 36);
    let rot = |t: f64| mat(world_from_camera_ypr(0.8 * t, 0.3 * t, 0.6 * t));
    let view_at = |t: f64| Ok(View::new(persp(80.0, w, h), rot(t)));
    let shutter = Shutter::centred(180.0, ShutterCurve::Box);
    let blurred =
        render_motion(&s, &view_at, 0.0, &shutter, w, h, &MotionOptions::default()).unwrap();
    let k = 64;
    let mut mean_ref = 0.0;
    for i in 0..k {
        let t = shutter.open + (shutter.close - shutter.open) * (i as f64 + 0.5) / k as f64;
        mean_ref += render_flat_with(&s, &view_at(t).unwrap(), w, h)
            .unwrap()
            .stats()
            .mean
            / k as f64;
    }
    let mean = blurred.stats().mean;
    assert!(
        (mean / mean_ref - 1.0).abs() < 0.005,
        "{mean} vs {mean_ref}"
    );
}

#[test]
fn hard_motions_stay_finite() {
    let s = cube_sampler(busy, 64, Filter::Ewa);
    let half = {
        let h = bake(&World::Function(Arc::new(busy)), 64, FaceSet::ALL).upper_half();
        Sampler::new(
            World::Cube {
                cube: h,
                below: BelowHorizon::Extend,
            },
            Filter::Ewa,
            FilterOptions::default(),
        )
        .unwrap()
    };
    let (w, h) = (32, 20);
    let corner_yaw = 135.0f64.to_radians();
    let corner_pitch = (1.0f64 / 3.0f64.sqrt()).asin();
    let cases: Vec<(&str, &Sampler, Motion)> = vec![
        (
            "180 deg turn in a frame",
            &s,
            Box::new(|t| mat(world_from_camera_ypr(PI * t, 0.0, 0.0))),
        ),
        (
            "360 deg roll per frame",
            &s,
            Box::new(|t| mat(world_from_camera_ypr(0.0, 0.0, 2.0 * PI * t))),
        ),
        (
            "across the half-world horizon",
            &half,
            Box::new(|t| mat(world_from_camera_ypr(0.2, 0.6 * t, 0.0))),
        ),
        (
            "through a cube corner",
            &s,
            Box::new(move |t| {
                mat(world_from_camera_ypr(
                    corner_yaw + 0.5 * t,
                    corner_pitch - 0.3 * t,
                    0.0,
                ))
            }),
        ),
    ];
    for (name, sampler, rot) in &cases {
        let view_at = |t: f64| Ok(View::new(persp(100.0, w, h), rot(t)));
        for shutter in [
            Shutter::centred(360.0, ShutterCurve::Box),
            Shutter::centred(180.0, ShutterCurve::Triangle),
            Shutter::centred(0.0, ShutterCurve::Box),
        ] {
            let img = render_motion(
                sampler,
                &view_at,
                0.0,
                &shutter,
                w,
                h,
                &MotionOptions::default(),
            )
            .unwrap();
            let st = img.stats();
            assert_eq!(st.non_finite(), 0, "{name}");
            assert!(st.min >= 0.0 && st.max <= 2.1, "{name}: {st:?}");
            // And close to temporal supersampling: 256 still EWA sub-frames, weighted by the
            // shutter curve.
            let k = 256;
            let mut acc = vec![Vec3::ZERO; w * h];
            let mut wsum = 0.0;
            for i in 0..k {
                let s01 = (i as f64 + 0.5) / k as f64;
                let wt = match shutter.curve {
                    ShutterCurve::Box => 1.0,
                    ShutterCurve::Triangle => 1.0 - (2.0 * s01 - 1.0).abs(),
                };
                let t = shutter.open + (shutter.close - shutter.open) * s01;
                let frame = render_flat_with(sampler, &view_at(t).unwrap(), w, h).unwrap();
                for (a, p) in acc.iter_mut().zip(&frame.pixels) {
                    *a += *p * wt as f32;
                }
                wsum += wt;
            }
            let (mut num, mut den) = (0.0f64, 0.0f64);
            for (p, a) in img.pixels.iter().zip(&acc) {
                let r = *a / wsum as f32;
                num += (*p - r).length_squared() as f64;
                den += r.length_squared() as f64;
            }
            let rel = (num / den).sqrt();
            eprintln!("{name}, {shutter:?}: rel. RMS vs 256 sub-frames {rel:.4}");
            assert!(rel < 0.012, "{name}, {shutter:?}: {rel}");
        }
    }
}

/// Options at their limits terminate and stay correct: a triangle shutter with a grid too
/// coarse for its eight segments, more segments asked for than the grid has, and a depth
/// beyond what is used.
#[test]
fn odd_motion_options_terminate() {
    let c = Vec3::new(0.4, 0.9, 1.7);
    let s = cube_sampler(move |_| c, 32, Filter::Ewa);
    let (w, h) = (16, 10);
    let view_at = |t: f64| {
        Ok(View::new(
            persp(80.0, w, h),
            mat(world_from_camera_ypr(0.9 * t, 0.2, 0.5 * t)),
        ))
    };
    for (shutter, opts) in [
        (
            Shutter::centred(180.0, ShutterCurve::Triangle),
            MotionOptions {
                max_depth: 1,
                ..MotionOptions::default()
            },
        ),
        (
            Shutter::centred(180.0, ShutterCurve::Box),
            MotionOptions {
                max_depth: 3,
                min_segments: 1000,
                ..MotionOptions::default()
            },
        ),
        (
            Shutter::centred(90.0, ShutterCurve::Box),
            MotionOptions {
                max_depth: 200,
                ..MotionOptions::default()
            },
        ),
    ] {
        let img = render_motion(&s, &view_at, 0.0, &shutter, w, h, &opts).unwrap();
        for p in &img.pixels {
            assert!(((*p - c).abs() / c).max_element() < 1e-5, "{opts:?}: {p}");
        }
    }
}

/// Trilinear has no swept kernel: it is blurred by sub-frames less than a pixel apart, and
/// keeps the stripe's energy like EWA.
#[test]
fn trilinear_and_bilinear_are_blurred_by_sub_frames() {
    let stripe = 4.0f64.to_radians();
    let f = stripe_world(stripe);
    let (w, h) = (240, 4);
    let fov = 24.0f64;
    let px_per_rad = (w as f64 / 2.0) / (fov.to_radians() / 2.0).tan();
    let view_at = |t: f64| {
        Ok(View::new(
            persp(fov, w, h),
            mat(world_from_camera_ypr(2.5f64.to_radians() * t, 0.0, 0.0)),
        ))
    };
    for filter in [Filter::Trilinear, Filter::Bilinear] {
        let s = cube_sampler(f, 512, filter);
        let img = render_motion(
            &s,
            &view_at,
            0.0,
            &Shutter::centred(360.0, ShutterCurve::Box),
            w,
            h,
            &MotionOptions::default(),
        )
        .unwrap();
        let row: Vec<f64> = (0..w).map(|x| img.get(x, h / 2).x as f64).collect();
        let energy: f64 = row.iter().sum();
        let want = stripe * px_per_rad;
        assert!(
            (energy / want - 1.0).abs() < 0.03,
            "{filter:?}: {energy} vs {want}"
        );
        // Blurred: the peak is the stripe's full value only over the flat top (4 - 2.5
        // degrees), and the edges ramp over about the motion, not over a pixel.
        let first = |v: f64| row.iter().position(|&x| x >= v).unwrap() as f64;
        let ramp = first(0.9) - first(0.1);
        let motion_px = 2.5f64.to_radians() * px_per_rad;
        assert!(
            ramp > 0.7 * motion_px,
            "{filter:?}: ramp {ramp} for {motion_px}"
        );
    }
}
