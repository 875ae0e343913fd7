//! Renders still frames as a shot does, for counting what a frame costs under a profiler:
//! the frames bench's views (a 60-degree 320x180 view of a 1024^2 noise cube, looking ahead
//! or into a cube corner), the sampler and the lens's Jacobians made once, then FRAMES frames.
//!
//! `cargo run --release --example still_frames -- FILTER FRAMES [forward|corner]`
//!
//! `tools/instructions.py` runs it under valgrind's cachegrind with 0 and with N frames and
//! reports the difference per pixel: instructions are counted exactly where times on a shared
//! machine wander by a third from run to run.

use glam::{DVec2, Vec3};
use worldproj::filter::{
    pyramid_edge, render_flat_cached, BuildOptions, Filter, FilterOptions, LensFootprints, Sampler,
};
use worldproj::math::geom::{mat, world_from_camera_ypr};
use worldproj::math::Rng;
use worldproj::pipeline::plan::{faces_read, finest_level, Probe};
use worldproj::projection::{Flat, Lens, View};
use worldproj::world::cubemap::{BelowHorizon, CubeMap};
use worldproj::world::image::Image;
use worldproj::world::World;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let usage = "usage: still_frames nearest|bilinear|trilinear|ewa FRAMES [forward|corner]";
    let filter = match args.first().map(String::as_str) {
        Some("nearest") => Filter::Nearest,
        Some("bilinear") => Filter::Bilinear,
        Some("trilinear") => Filter::Trilinear,
        Some("ewa") => Filter::Ewa,
        _ => return eprintln!("{usage}"),
    };
    let Some(frames) = args.get(1).and_then(|s| s.parse::<usize>().ok()) else {
        return eprintln!("{usage}");
    };
    let (yaw, pitch) = match args.get(2).map(String::as_str) {
        None | Some("forward") => (10f64, 5f64),
        Some("corner") => (135.0, (1.0f64 / 3.0f64.sqrt()).asin().to_degrees()),
        Some(_) => return eprintln!("{usage}"),
    };
    // The frames bench's cube: seeded noise, HDR in blue.
    let n = 1024;
    let mut cube = CubeMap::new(n, false);
    for (i, f) in cube.faces.iter_mut().enumerate() {
        let mut rng = Rng(300 + i as u64);
        *f = Image::from_fn(n, n, |_, _| {
            Vec3::new(
                rng.next_f64() as f32,
                rng.next_f64() as f32,
                rng.next_f64() as f32 * 4.0,
            )
        });
    }
    let world = World::Cube {
        cube,
        below: BelowHorizon::Error,
    };
    let (w, h) = (320, 180);
    let lens = Flat::Lens(Lens::perspective(
        60f64.to_radians(),
        16.0 / 9.0,
        DVec2::ZERO,
    ));
    let view = View::new(
        lens,
        mat(world_from_camera_ypr(
            yaw.to_radians(),
            pitch.to_radians(),
            0.0,
        )),
    );
    let Some(table) = LensFootprints::new(lens, w, h) else {
        return eprintln!("a 320x180 table fits");
    };
    let opts = FilterOptions::default();
    let probe = Probe {
        views: std::slice::from_ref(&view),
        width: w,
        height: h,
        stride: 1,
    };
    let first_level = match pyramid_edge(&world, None) {
        Some(n) if filter.needs_pyramid() => finest_level(probe, n, filter, &opts),
        _ => 0,
    };
    let build = BuildOptions {
        faces: faces_read(&[view], w, h),
        bake_size: None,
        first_level,
    };
    let sampler = match Sampler::with_build(world, filter, opts, &build) {
        Ok(s) => s,
        Err(e) => return eprintln!("{e}"),
    };
    let mut check = 0.0f32;
    for _ in 0..frames {
        match render_flat_cached(&sampler, &table, view.world_from_view) {
            Ok(img) => check += img.pixels[w * h / 2].x,
            Err(e) => return eprintln!("{e}"),
        }
    }
    println!("{} pixels x {frames} frames ({check})", w * h);
}
