//! Planning is conservative: rendering with only the planned faces built gives frames
//! identical to rendering with the whole cube.

mod common;

use std::f64::consts::PI;

use glam::{DMat3, DVec2, DVec3, Vec3};
use worldproj::filter::render_flat_with;
use worldproj::filter::{BuildOptions, Filter, FilterOptions, Sampler};
use worldproj::math::geom::{mat, world_from_camera_ypr, FaceSet};
use worldproj::pipeline::plan::faces_read;
use worldproj::projection::{Flat, Lens, LensModel, OmnimaxParams, View};
use worldproj::world::bake::bake;
use worldproj::world::cubemap::BelowHorizon;
use worldproj::world::World;

fn busy(d: DVec3) -> Vec3 {
    let v = (7.0 * d.x).sin() * (5.0 * d.y).cos() + (11.0 * d.z).sin();
    Vec3::new(1.0 + v as f32, (d.x * d.x) as f32, (0.5 + 0.5 * d.y) as f32)
}

#[test]
fn planned_faces_render_the_same_frames() {
    let world = World::Function(std::sync::Arc::new(busy));
    let n = 64;
    let ypr = |y: f64, p: f64, r: f64| {
        mat(world_from_camera_ypr(
            y.to_radians(),
            p.to_radians(),
            r.to_radians(),
        ))
    };
    let views = [
        (
            "forward",
            View::new(
                Flat::Lens(Lens::perspective(1.0, 16.0 / 9.0, DVec2::ZERO)),
                ypr(0.0, 0.0, 0.0),
            ),
        ),
        (
            "corner",
            View::new(
                Flat::Lens(Lens::perspective(1.2, 1.5, DVec2::ZERO)),
                ypr(135.0, 35.26, 10.0),
            ),
        ),
        (
            "edge",
            View::new(
                Flat::Lens(Lens::perspective(0.6, 1.0, DVec2::ZERO)),
                ypr(45.0, 0.0, 0.0),
            ),
        ),
        (
            "up",
            View::new(
                Flat::Lens(Lens::perspective(1.5, 1.0, DVec2::ZERO)),
                ypr(20.0, 80.0, 0.0),
            ),
        ),
        (
            "fisheye",
            View::new(
                Flat::Lens(Lens::fisheye(LensModel::Equisolid, PI, 1.0)),
                ypr(30.0, 0.0, 0.0),
            ),
        ),
        (
            "omnimax",
            View::new(
                Flat::Lens(Lens::omnimax(OmnimaxParams::default())),
                ypr(-60.0, 0.0, 0.0),
            ),
        ),
    ];
    let full_cube = bake(&world, n, FaceSet::ALL);
    let full = World::Cube {
        cube: full_cube,
        below: BelowHorizon::Error,
    };
    for (name, view) in views {
        let (w, h) = (48, 32);
        let faces = faces_read(&[view], w, h);
        let planned = World::Cube {
            cube: bake(&world, n, faces),
            below: BelowHorizon::Error,
        };
        for filter in [Filter::Bilinear, Filter::Trilinear, Filter::Ewa] {
            let a = render_flat_with(
                &Sampler::new(full.clone(), filter, FilterOptions::default()).unwrap(),
                &view,
                w,
                h,
            )
            .unwrap();
            let build = BuildOptions {
                faces,
                ..BuildOptions::default()
            };
            let b = render_flat_with(
                &Sampler::with_build(planned.clone(), filter, FilterOptions::default(), &build)
                    .unwrap(),
                &view,
                w,
                h,
            )
            .unwrap();
            assert_eq!(a, b, "{name} {filter:?}: planned faces {faces:?}");
        }
        eprintln!("{name}: faces {faces:?}");
        if name == "forward" {
            // The test has teeth: a forward view really leaves faces out.
            assert!(faces.len() < 6, "{faces:?}");
        }
    }
    let _ = DMat3::IDENTITY;
}

/// The same through the whole scheduler: a shot rendered with planning (the default) and with
/// `--no-plan` writes identical frames, and the strided planner keeps what the exact one keeps.
/// Renders a three-frame shot of the procedural sky with and without planning.
fn planned_equals_unplanned(keys: &str, shutter: &str) {
    let dir = tempfile::tempdir().unwrap();
    let shot = dir.path().join("shot.ron");
    std::fs::write(
        &shot,
        format!(
            r#"Shot(
    name: "p",
    world: Sky((sun_azimuth: 50, sun_elevation: 10)),
    camera: (lens: Perspective(fov: 70), keys: [{keys}]),
    resolution: (64, 36),
    frames: (1, 3),
    output: "{}/{{frame}}.exr",
    filter: ewa,
    {shutter}
)"#,
            dir.path().join("OUT").display()
        ),
    )
    .unwrap();
    let s = |p: &std::path::Path| p.to_str().unwrap().to_string();
    let a = dir.path().join("a");
    let b = dir.path().join("b");
    let planned = common::worldproj_ok(&["render", &s(&shot), "--out", &s(&a)]);
    let unplanned = common::worldproj_ok(&["render", &s(&shot), "--out", &s(&b), "--no-plan"]);
    for f in 1..=3 {
        let x = worldproj::io::image_file::read_image(&a.join(format!("{f}.exr"))).unwrap();
        let y = worldproj::io::image_file::read_image(&b.join(format!("{f}.exr"))).unwrap();
        assert_eq!(x, y, "frame {f}");
    }
    // The test has teeth: planning really left faces out (the summary's world memory is
    // that of the faces built), so a planner that kept all six would fail here.
    let mib = |o: &std::process::Output| -> f64 {
        let err = String::from_utf8_lossy(&o.stderr);
        let at = err
            .find("world ")
            .expect("summary names the world's memory")
            + 6;
        err[at..]
            .split_whitespace()
            .next()
            .unwrap()
            .parse()
            .unwrap()
    };
    let (p, u) = (mib(&planned), mib(&unplanned));
    assert!(
        p < u * 5.0 / 6.0 + 1e-9,
        "planned {p} MiB, unplanned {u} MiB"
    );
}

#[test]
fn planned_shot_frames_equal_unplanned() {
    planned_equals_unplanned(
        "(frame: 1, yaw: 30, pitch: 5), (frame: 3, yaw: 55, pitch: 20, roll: 10)",
        "",
    );
}

/// With motion blur, the swept kernels read along each pixel's path over the shutter: a
/// whip across two face edges and a roll still read only planned faces.
#[test]
fn planned_motion_blurred_frames_equal_unplanned() {
    planned_equals_unplanned(
        "(frame: 1, yaw: 20, pitch: 10), (frame: 3, yaw: 150, pitch: 30, roll: 40)",
        "shutter: (angle: 300),",
    );
}

#[test]
fn strided_planning_is_a_superset_of_exact_planning() {
    let ypr = |y: f64, p: f64| mat(world_from_camera_ypr(y.to_radians(), p.to_radians(), 0.0));
    for (yaw, pitch) in [
        (0.0, 0.0),
        (44.0, 0.0),
        (46.0, 30.0),
        (135.0, 35.26),
        (-10.0, -80.0),
    ] {
        let view = View::new(
            Flat::Lens(Lens::perspective(1.1, 16.0 / 9.0, DVec2::ZERO)),
            ypr(yaw, pitch),
        );
        let exact = faces_read(&[view], 160, 90);
        let strided = worldproj::pipeline::plan::faces_read_strided(&[view], 160, 90, 8);
        for face in exact.iter() {
            assert!(
                strided.contains(face),
                "yaw {yaw} pitch {pitch}: {exact:?} vs {strided:?}"
            );
        }
    }
}
