//! Worlds rendered from models: a scene baked into a cube from its centre, then seen through
//! another projection, against the same scene rendered directly through that projection;
//! `Scene(...)` worlds in shot files, and `worldproj bake`.

mod common;

use std::sync::Arc;

use glam::{DVec3, Vec3};
use worldproj::filter::{BuildOptions, Filter, FilterOptions, Sampler};
use worldproj::pipeline::scene_bake::bake_scene;
use worldproj::shading::diffuse::{DiffuseMap, DiffuseMethod};
use worldproj::shading::{Environment, LightPaths};
use worldproj::validation::scenes::{baked_against_direct, ball_scene, EdgeSpheres};
use worldproj::world::World;

fn sampler_of(world: World, bake: usize) -> Sampler {
    let build = BuildOptions {
        bake_size: Some(bake),
        ..BuildOptions::default()
    };
    Sampler::with_build(world, Filter::Ewa, FilterOptions::default(), &build).unwrap()
}

#[test]
fn a_baked_scene_seen_as_lat_long_is_the_scene_rendered_lat_long() {
    // A sky with a gradient and a soft sun, a ground, a mirror ball, a matte ball and a glass
    // ball around the centre.
    let (sky, objects) = ball_scene();
    let sky = sampler_of(World::Function(sky), 256);
    let diffuse = DiffuseMap::compute(sky.pyramid().unwrap().base(), DiffuseMethod::default(), 32);
    let env_sky = Environment::new(&sky, &diffuse);
    let centre = DVec3::new(0.0, 0.3, 0.0);
    // The cube baked at the centre, and 20 cm off it, each seen through a lat-long view
    // against the scene rendered through a lat-long camera at the centre.
    let (covered, figures) = baked_against_direct(
        &objects,
        &env_sky,
        centre,
        (256, 128),
        &[(centre, 192), (centre + DVec3::new(0.2, 0.0, 0.0), 192)],
    )
    .unwrap();
    assert!(
        covered > 1.0 / 3.0,
        "the objects cover {covered} of the frame"
    );
    let [(psnr, worst), (off, _)] = figures[..] else {
        panic!("{figures:?}");
    };
    // Resampled twice (the cube's texels, then the lat-long pixels' EWA over them) where the
    // direct render filters once: the difference is at silhouettes and the sun's edge.
    assert!(psnr > 50.0 && worst < 0.15, "{psnr} dB, worst {worst}");
    // A cube baked 20 cm off the centre is plainly another view.
    assert!(off < psnr - 15.0, "off centre: {off} dB against {psnr} dB");
}

#[test]
fn a_baked_cube_of_spheres_matches_their_directions_at_every_edge_and_corner() {
    // Under a constant sky a Lambertian sphere shows exactly its albedo (D = L = 1), lit as
    // if alone (`light_paths: (bounces: 0, occlusion: false)`). Spheres sit on the cube's
    // edges and corners as seen from the centre, each of its own colour.
    let sky = sampler_of(World::Function(Arc::new(|_| Vec3::ONE)), 64);
    let diffuse = DiffuseMap::compute(sky.pyramid().unwrap().base(), DiffuseMethod::default(), 32);
    let env_sky = Environment::new(&sky, &diffuse);
    let spheres = EdgeSpheres::new();
    let cube = bake_scene(
        &spheres.objects,
        &env_sky,
        DVec3::ZERO,
        1.0,
        64,
        LightPaths::NONE,
    )
    .unwrap();
    let a = spheres.agreement(&cube);
    // Texels whose coverage differs from the silhouette are within a texel of it; well
    // inside, the colour is the albedo.
    assert!(
        a.farthest < 1.0,
        "a texel {} texels from its silhouette",
        a.farthest
    );
    assert!(a.colour_error < 2e-3, "{a:?}");
    assert!(a.inside > 7 * 100, "{} texels inside the spheres", a.inside);
    assert!(a.wrong < a.inside / 5, "{} of {}", a.wrong, a.inside);
}

fn scene_shot(scene: &str, objects: &str) -> String {
    format!(
        r#"Shot(
    name: "t",
    world: Scene(
        objects: [
{scene}
        ],
        sky: Sky(()),
        centre: (0.0, 0.0, 0.0),
        size: 32,
    ),
    camera: (lens: Perspective(fov: 60), keys: [(frame: 1)]),
    resolution: (32, 16),
    frames: (1, 1),
    output: "out.exr",
    objects: [
{objects}
    ],
)"#
    )
}

const BALL: &str = r#"            (name: "ball", shape: Sphere(radius: 1.0), material: Env(diffuse: (0.5, 0.5, 0.5)), keys: [(frame: 1, position: (0.0, 0.0, -5.0))]),"#;

#[test]
fn scene_worlds_parse_and_bad_ones_are_placed() {
    use worldproj::io::shot::{Shot, WorldSpec};
    let path = common::repo().join("shots/t.ron");
    let shot = Shot::parse(&path, &scene_shot(BALL, BALL)).unwrap();
    let WorldSpec::Scene(scene) = &shot.world else {
        panic!("not a scene: {:?}", shot.world);
    };
    assert_eq!((scene.size, scene.every, scene.objects.len()), (32, 1, 1));
    assert_eq!(shot.objects.len(), 1);
    let text_of = |scene_objects: &str, objects: &str, edit: &dyn Fn(String) -> String| {
        edit(scene_shot(scene_objects, objects))
    };
    let same = |t: String| t;
    let cases: Vec<(String, &str, usize)> = vec![
        // An object of the scene: placed in the scene's list (line 5).
        (
            text_of(&BALL.replace("radius: 1.0", "radius: -1.0"), BALL, &same),
            "radius must be positive",
            5,
        ),
        // One of the shot's own: placed in its list (line 16), not the scene's.
        (
            text_of(BALL, &BALL.replace("radius: 1.0", "radius: -1.0"), &same),
            "radius must be positive",
            16,
        ),
        (
            text_of(BALL, "", &|t| t.replace("centre: (0.0, 0.0, 0.0),", "")),
            "needs centre",
            3,
        ),
        (
            text_of(BALL, "", &|t| {
                t.replace("centre: (0.0, 0.0, 0.0),", "follow: \"ball\",")
            }),
            "follow: \"ball\" names no object of the shot",
            8,
        ),
        (
            text_of(BALL, "", &|t| {
                t.replace(
                    "centre: (0.0, 0.0, 0.0),",
                    "centre: (0.0, 0.0, 0.0), follow: \"ball\",",
                )
            }),
            "not both",
            8,
        ),
        (
            text_of(BALL, "", &|t| t.replace("size: 32", "size: 0")),
            "size 0",
            9,
        ),
        (
            text_of(BALL, "", &|t| {
                t.replace(
                    "sky: Sky(())",
                    "sky: Scene(objects: [], sky: Sky(()), size: 8, centre: (0.0, 0.0, 0.0))",
                )
            }),
            "not a Scene",
            7,
        ),
        (
            text_of(BALL, "", &|t| {
                t.replace(
                    "material: Env(diffuse: (0.5, 0.5, 0.5))",
                    "material: Catcher",
                )
            }),
            "a Catcher belongs among the shot's objects",
            5,
        ),
    ];
    for (text, want, line) in cases {
        let msg = match Shot::parse(&path, &text) {
            Ok(_) => panic!("accepted:\n{text}"),
            Err(e) => e.to_string(),
        };
        assert!(msg.contains(want), "{msg}\n(wanted {want:?})\n{text}");
        let at: usize = msg.split(':').nth(1).unwrap().trim().parse().unwrap_or(0);
        assert_eq!(at, line, "{msg}\n{text}");
    }
}

#[test]
fn bake_writes_the_scene_world_in_a_cube_layout_and_refuses_what_it_cannot() {
    use common::{worldproj, worldproj_ok};
    let dir = tempfile::tempdir().unwrap();
    let shot = common::repo().join("shots/scene_world.ron");
    let out = dir.path().join("baked.exr");
    worldproj_ok(&[
        "bake",
        shot.to_str().unwrap(),
        out.to_str().unwrap(),
        "--layout",
        "c6x1",
    ]);
    let img = worldproj::io::image_file::read_image(&out).unwrap();
    assert_eq!((img.width, img.height), (6 * 512, 512));
    assert_eq!(img.stats().non_finite(), 0);
    // Its +Y face is the sky above the scene (nothing there), its -Y the ground.
    let face_mean = |k: usize| {
        let mut s = Vec3::ZERO;
        for y in 0..512 {
            for x in 0..512 {
                s += img.pixels[y * img.width + k * 512 + x];
            }
        }
        s / (512.0 * 512.0)
    };
    let (up, down) = (face_mean(2), face_mean(3));
    assert!(up.length() > 2.0 * down.length(), "up {up} down {down}");
    // Not a scene; a half-cube layout: refused, nothing written.
    for (args, want) in [
        (
            vec![
                "bake".to_string(),
                common::repo()
                    .join("shots/plate4_spheres.ron")
                    .display()
                    .to_string(),
                dir.path().join("a.exr").display().to_string(),
            ],
            "not a Scene",
        ),
        (
            vec![
                "bake".to_string(),
                shot.display().to_string(),
                dir.path().join("b.exr").display().to_string(),
                "--layout".to_string(),
                "half-hcross".to_string(),
            ],
            "full cube",
        ),
    ] {
        let args: Vec<&str> = args.iter().map(|s| s.as_str()).collect();
        let o = worldproj(&args);
        assert!(!o.status.success());
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(want), "{err}");
    }
    assert!(!dir.path().join("a.exr").exists() && !dir.path().join("b.exr").exists());
}

/// The paper's Plate 6: a 180-degree fisheye photograph of the sky as the upper half of a
/// world, here the sky of a scene. A scene is baked into a whole cube, so a half-cube sky
/// must say what lies below its horizon; under `error` the shot is refused at the sky.
#[test]
fn a_fisheye_sky_as_a_half_cube_lights_a_scene_when_it_says_what_lies_below() {
    use common::{worldproj, worldproj_ok};
    let dir = tempfile::tempdir().unwrap();
    let s = |p: &std::path::Path| p.display().to_string();
    let (fish, half) = (dir.path().join("fish.exr"), dir.path().join("half.exr"));
    let hdri = common::repo().join("assets/hdri/sunset.exr");
    worldproj_ok(&[
        "convert",
        &s(&hdri),
        &s(&fish),
        "--to",
        "fisheye",
        "--pitch",
        "90",
        "--fov",
        "180",
        "--width",
        "256",
    ]);
    worldproj_ok(&[
        "convert",
        &s(&fish),
        &s(&half),
        "--from",
        "fisheye",
        "--from-fov",
        "180",
        "--to",
        "half-cube",
        "--size",
        "64",
    ]);
    let shot = |below: &str| {
        format!(
            r#"Shot(
    name: "plate6",
    world: Scene(
        objects: [
            (name: "ground", shape: Plane(size: (20.0, 20.0)), material: Env(diffuse: (0.5, 0.5, 0.5)), keys: [(frame: 1, position: (0.0, -1.0, 0.0))]),
            (name: "ball", shape: Sphere(radius: 0.5), material: Env(specular: (0.9, 0.9, 0.9)), keys: [(frame: 1, position: (0.0, 0.0, -3.0))]),
        ],
        sky: File(path: "{}"{below}),
        centre: (0.0, 0.0, 0.0),
        size: 64,
    ),
    camera: (lens: Perspective(fov: 60), keys: [(frame: 1, pitch: -10)]),
    resolution: (64, 36),
    frames: (1, 1),
    output: "{}/{{shot}}.{{frame:04}}.exr",
)"#,
            half.display(),
            dir.path().display()
        )
    };
    let path = dir.path().join("plate6.ron");
    std::fs::write(&path, shot("")).unwrap();
    let o = worldproj(&["render", &s(&path)]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains(&format!("{}:8:", path.display())) && err.contains("below_horizon"),
        "{err}"
    );
    assert!(!dir.path().join("plate6.0001.exr").exists());
    std::fs::write(&path, shot(", below_horizon: extend")).unwrap();
    worldproj_ok(&["render", &s(&path)]);
    let img = worldproj::io::image_file::read_image(&dir.path().join("plate6.0001.exr")).unwrap();
    assert_eq!(img.stats().non_finite(), 0);
}
