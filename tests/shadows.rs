//! The world's light that near objects hide (`shading::occlusion`), against the brute force
//! over every texel with a visibility ray per texel (`validation::shadows`).

mod common;

use std::sync::Arc;

use glam::{DQuat, DVec3};
use worldproj::io::model::load_model;
use worldproj::io::spec::{load_world, WorldSource};
use worldproj::math::geom::FaceSet;
use worldproj::scene::{Instance, MeshShape, Placement, Shape};
use worldproj::shading::occlusion::{ratio, WorldLight};
use worldproj::validation::shadows::unhidden_irradiance;
use worldproj::world::bake::bake;
use worldproj::world::CubeMap;

/// The courtyard HDRI as a cube of face edge `n`.
fn courtyard(n: usize) -> CubeMap {
    let world = load_world(&WorldSource::new(common::courtyard()), &|_, _| Ok(())).unwrap();
    bake(&world, n, FaceSet::ALL)
}

/// A ball resting on the ground (y = 0) and Suzanne beside it, turned and raised a little.
fn scene() -> Vec<Instance> {
    let ball = Instance::new(
        Shape::Sphere { radius: 0.5 },
        0,
        &Placement {
            position: DVec3::new(0.0, 0.5, 0.0),
            ..Placement::IDENTITY
        },
    );
    let suzanne = load_model(&common::repo().join("assets/models/suzanne.glb")).unwrap();
    let head = Instance::new(
        Shape::Mesh(Arc::new(MeshShape::new(suzanne))),
        1,
        &Placement {
            position: DVec3::new(1.3, 0.9, 0.4),
            rotation: DQuat::from_rotation_y(-0.6),
            scale: DVec3::splat(0.6),
        },
    );
    vec![ball, head]
}

/// Irradiance with nothing in the way, by the tree and by the brute force, on normals in
/// every direction (the tree's sums are exact: only rounding differs).
#[test]
fn the_trees_irradiance_is_the_sum_over_every_texel() {
    let world = courtyard(24);
    let light = WorldLight::new(&world);
    let mut rng = worldproj::math::Rng(3);
    for _ in 0..40 {
        let n = rng.unit_dir();
        let ours = light.irradiance(n);
        let truth = unhidden_irradiance(&world, DVec3::ZERO, n, &[]);
        assert!(
            (ours - truth).abs().max_element() <= 1e-9 * truth.max_element().max(1e-12),
            "n {n}: {ours} against {truth}"
        );
    }
}

/// The share of the ground's irradiance reaching points around a ball and Suzanne: the
/// step's goal is a mean absolute error of at most 0.01 and a 99th percentile of at most
/// 0.05; the tree visits the same texels the brute force does, so it is far inside.
#[test]
fn the_ground_shadow_matches_the_brute_force() {
    let world = courtyard(32);
    let light = WorldLight::new(&world);
    let objects = scene();
    let n = DVec3::Y;
    let total = unhidden_irradiance(&world, DVec3::ZERO, n, &[]);
    let mut errors = vec![];
    let (mut dark, mut penumbra) = (0, 0);
    for i in 0..21 {
        for j in 0..21 {
            let p = DVec3::new(-2.0 + 0.2 * i as f64, 0.0, -2.0 + 0.2 * j as f64);
            let ours = light.unhidden_ratio(p, n, &objects);
            let truth = ratio(total, total - unhidden_irradiance(&world, p, n, &objects));
            for c in 0..3 {
                errors.push((ours[c] - truth[c]).abs() as f64);
            }
            dark += usize::from(truth.x < 0.5);
            penumbra += usize::from(truth.x > 0.05 && truth.x < 0.95);
        }
    }
    errors.sort_by(f64::total_cmp);
    let mean = errors.iter().sum::<f64>() / errors.len() as f64;
    let p99 = errors[errors.len() * 99 / 100];
    let max = errors[errors.len() - 1];
    eprintln!("ground shadow: mean {mean:.2e}, p99 {p99:.2e}, max {max:.2e}; {dark} dark, {penumbra} in penumbra");
    assert!(
        mean <= 1e-4 && p99 <= 1e-3 && max <= 0.01,
        "mean {mean}, p99 {p99}, max {max}"
    );
    // The points see deep shadow and penumbra, so the comparison judges both.
    assert!(
        dark >= 3 && penumbra >= 40,
        "{dark} dark, {penumbra} in penumbra"
    );
}

/// The shadow layer of a frame looking down at the ground past the ball and Suzanne, pixel
/// by pixel against the brute force at each pixel centre's ground point: the layer reads a
/// lattice that interpolates only smooth cells, so it must stay within the step's goal (mean
/// absolute error 0.01, 99th percentile 0.05) and far inside it.
#[test]
fn the_shadow_layer_matches_the_brute_force_at_every_pixel() {
    use worldproj::pipeline::shadows::shadow_layer;
    use worldproj::projection::{Flat, Lens, View};
    let world = courtyard(24);
    let light = WorldLight::new(&world);
    let objects = scene();
    let ground = Instance::new(
        Shape::Plane {
            size: glam::DVec2::new(40.0, 40.0),
        },
        0,
        &Placement::IDENTITY,
    );
    let (w, h) = (96, 64);
    let view = View::new(
        Flat::Lens(Lens::perspective(
            70f64.to_radians(),
            w as f64 / h as f64,
            glam::DVec2::ZERO,
        )),
        glam::DMat3::from_rotation_y(0.3) * glam::DMat3::from_rotation_x(-0.6),
    );
    let eye = DVec3::new(0.8, 2.5, 4.0);
    let layer = shadow_layer(
        std::slice::from_ref(&ground),
        &objects,
        &light,
        &view,
        eye,
        w,
        h,
    );
    assert_eq!(layer.len(), w * h);
    let total = unhidden_irradiance(&world, DVec3::ZERO, DVec3::Y, &[]);
    let mut errors = vec![];
    let mut shadowed = 0;
    for y in 0..h {
        for x in 0..w {
            let uv = glam::DVec2::new((x as f64 + 0.5) / w as f64, (y as f64 + 0.5) / h as f64);
            let d = view.dir_from_uv(uv).unwrap();
            // The ground y = 0 by the ray's own arithmetic.
            let truth = if d.y < 0.0 {
                let p = eye + d * (-eye.y / d.y);
                ratio(
                    total,
                    total - unhidden_irradiance(&world, p, DVec3::Y, &objects),
                )
            } else {
                glam::Vec3::ONE
            };
            shadowed += usize::from(truth.x < 0.9);
            let got = layer[y * w + x];
            for c in 0..3 {
                errors.push((got[c] - truth[c]).abs() as f64);
            }
        }
    }
    errors.sort_by(f64::total_cmp);
    let mean = errors.iter().sum::<f64>() / errors.len() as f64;
    let p99 = errors[errors.len() * 99 / 100];
    eprintln!("shadow layer: mean {mean:.2e}, p99 {p99:.2e}; {shadowed} pixels below 0.9");
    assert!(mean <= 2e-3 && p99 <= 2e-2, "mean {mean}, p99 {p99}");
    assert!(shadowed > 100, "{shadowed} shadowed pixels");
}

/// A shot with a matte ball over a `Catcher` ground, from the command line: the frame has
/// `shadow.R/G/B`, the ball's shadow is in it, the composite is the background times the
/// shadow with the objects over it, and the catcher is seen by no ray: every other layer is
/// the same frame's without the catcher, bit for bit, and that frame has no shadow layer.
#[test]
fn a_catcher_takes_shadows_and_is_seen_by_no_ray() {
    let dir = tempfile::tempdir().unwrap();
    let shot = |catcher: bool, name: &str| {
        let ground = if catcher {
            "(name: \"ground\", shape: Plane(size: (40.0, 40.0)), material: Catcher, \
             keys: [(frame: 1, position: (0.0, -0.5, 0.0))]),"
        } else {
            ""
        };
        let text = format!(
            "Shot(name: \"{name}\", world: File(path: {:?}, projection: equirect),
              camera: (lens: Perspective(fov: 60), keys: [(frame: 1, position: (0.0, 1.0, 2.5), pitch: -25)]),
              resolution: (64, 36), frames: (1, 1), output: {:?},
              exr: (half: false),
              objects: [{ground}
                (name: \"ball\", shape: Sphere(radius: 0.5), material: Env(diffuse: (0.7, 0.7, 0.7)),
                 keys: [(frame: 1, position: (0.0, 0.0, 0.0))]),
              ])",
            common::courtyard(),
            dir.path().join(format!("{name}.{{frame}}.exr")),
        );
        let path = dir.path().join(format!("{name}.ron"));
        std::fs::write(&path, text).unwrap();
        common::worldproj_ok(&["render", path.to_str().unwrap()]);
        common::exr_channels(&dir.path().join(format!("{name}.1.exr")))
    };
    let with = shot(true, "with");
    let without = shot(false, "without");
    for name in without.keys() {
        if name != "R" && name != "G" && name != "B" {
            assert_eq!(with[name], without[name], "{name} changes with the catcher");
        }
    }
    assert!(!without.contains_key("shadow.R"));
    let (shadow, a) = (&with["shadow.R"], &with["A"]);
    assert!(shadow.iter().all(|s| (0.0..=1.0).contains(s)));
    // Under the ball (the frame's centre column, below it) the ground is darker.
    let dark = shadow.iter().filter(|&&s| s < 0.8).count();
    let open = shadow.iter().filter(|&&s| s > 0.99).count();
    assert!(
        dark > 10 && open > 200,
        "{dark} shadowed and {open} open pixels"
    );
    for c in ["R", "G", "B"] {
        let (comp, bg, obj, sh) = (
            &with[c],
            &with[&format!("background.{c}")],
            &with[&format!("objects.{c}")],
            &with[&format!("shadow.{c}")],
        );
        for i in 0..comp.len() {
            let want = obj[i] + (1.0 - a[i]) * bg[i] * sh[i];
            assert!(
                (comp[i] - want).abs() <= 1e-5 * want.abs().max(1e-3),
                "{c} pixel {i}: {} against {want}",
                comp[i]
            );
        }
    }
}

/// Flicker: a ball standing still on a catcher while the camera walks past it (no shutter),
/// frame by frame. At fixed points of the ground, found in each frame where the camera sees
/// them and read there from the frame's `shadow.R/G/B` (bilinearly), the shadow changes from
/// one frame to the next only as the pixel grid's place on the ground moves: the layer has
/// no noise. Points where the shadow changes fast across the ground (more than 0.02 a pixel:
/// its edge) are left out. The step's goal, and the bound here, is under 0.002: the shadow on
/// a flat catcher is kept on a lattice fixed to the ground (`pipeline::shadows::lattice`),
/// so only the pixels' sampling of it moves; the test prints what it sees (0.00084 on this
/// code; 0.0076 when the layer was computed in the frame's own pixels).
#[test]
fn the_shadow_does_not_flicker_as_the_camera_moves() {
    const SLOPE: f32 = 0.02;
    use worldproj::projection::{LensOptions, ProjectionKind, View};
    let dir = tempfile::tempdir().unwrap();
    let (w, h) = (192, 108);
    let text = format!(
        "Shot(name: \"walk\", world: File(path: {:?}, projection: equirect),
          camera: (lens: Perspective(fov: 60), keys: [
            (frame: 1, position: (-0.3, 1.2, 3.0), pitch: -20),
            (frame: 2, position: (-0.15, 1.2, 3.0), pitch: -20),
            (frame: 3, position: (0.0, 1.2, 3.0), pitch: -20),
            (frame: 4, position: (0.15, 1.2, 3.0), pitch: -20),
            (frame: 5, position: (0.3, 1.2, 3.0), pitch: -20)]),
          resolution: ({w}, {h}), frames: (1, 5), output: {:?},
          exr: (half: false),
          objects: [
            (name: \"ground\", shape: Plane(size: (40.0, 40.0)), material: Catcher,
             keys: [(frame: 1, position: (0.0, -0.5, 0.0))]),
            (name: \"ball\", shape: Sphere(radius: 0.5), material: Env(diffuse: (0.7, 0.7, 0.7)),
             keys: [(frame: 1, position: (0.0, 0.0, 0.0))]),
          ])",
        common::courtyard(),
        dir.path().join("walk.{frame}.exr"),
    );
    let path = dir.path().join("walk.ron");
    std::fs::write(&path, text).unwrap();
    common::worldproj_ok(&["render", path.to_str().unwrap()]);
    let lens = LensOptions {
        fov: Some(60.0),
        ..LensOptions::default()
    };
    let flat = ProjectionKind::Perspective
        .flat(&lens, w as f64 / h as f64)
        .unwrap();
    // Frame f's camera: at its key, pitched down 20 degrees.
    let camera = |f: usize| {
        let x = -0.3 + 0.15 * (f as f64 - 1.0);
        let turn = glam::DMat3::from_quat(worldproj::math::geom::world_from_camera_ypr(
            0.0,
            -20f64.to_radians(),
            0.0,
        ));
        (View::new(flat, turn), DVec3::new(x, 1.2, 3.0))
    };
    let layers: Vec<Vec<f32>> = (1..=5)
        .map(|f| {
            common::exr_channels(&dir.path().join(format!("walk.{f}.exr")))["shadow.R"].clone()
        })
        .collect();
    let cameras: Vec<(View, DVec3)> = (1..=5).map(camera).collect();
    let frames: Vec<(&View, DVec3, &[f32])> = cameras
        .iter()
        .zip(&layers)
        .map(|((view, eye), layer)| (view, *eye, layer.as_slice()))
        .collect();
    let worldproj::validation::shadows::Flicker {
        worst,
        points,
        shaded,
    } = worldproj::validation::shadows::frame_to_frame(&frames, w, h, -0.5, SLOPE);
    assert!(
        points > 300 && shaded > 20,
        "{points} points, {shaded} in shadow"
    );
    eprintln!("the shadow changes by at most {worst} from frame to frame at {points} points");
    assert!(
        worst < 0.002,
        "the shadow changes by {worst} from frame to frame"
    );
}
