//! Worlds rendered from models: a scene baked into a cube from its centre, then seen through
//! another projection, against the same scene rendered directly through that projection;
//! `Scene(...)` worlds in shot files, and `worldproj bake`.

mod common;

use std::sync::Arc;

use glam::{DMat3, DQuat, DVec2, DVec3, Vec3};
use worldproj::filter::{render_flat_with, BuildOptions, Filter, FilterOptions, Sampler};
use worldproj::pipeline::objects::{
    composite, render_objects, FrameCamera, ObjectKey, ObjectOptions, ObjectPath, SceneObject,
};
use worldproj::pipeline::scene_bake::bake_scene;
use worldproj::projection::{Flat, View};
use worldproj::scene::Shape;
use worldproj::shading::diffuse::{DiffuseMap, DiffuseMethod};
use worldproj::shading::{Environment, Material};
use worldproj::world::{BelowHorizon, World};

fn sampler_of(world: World, bake: usize) -> Sampler {
    let build = BuildOptions {
        bake_size: Some(bake),
        ..BuildOptions::default()
    };
    Sampler::with_build(world, Filter::Ewa, FilterOptions::default(), &build).unwrap()
}

fn object(name: &str, shape: Shape, material: Material, position: DVec3) -> SceneObject {
    SceneObject {
        name: name.into(),
        shape,
        material,
        path: ObjectPath::new(&[ObjectKey {
            frame: 1.0,
            position,
            rotation: DQuat::IDENTITY,
            scale: DVec3::ONE,
        }]),
    }
}

fn env(diffuse: f32, specular: f32) -> Material {
    Material::Env {
        diffuse: Vec3::splat(diffuse),
        specular: Vec3::splat(specular),
        roughness: 0.0,
        ior: None,
    }
}

#[test]
fn a_baked_scene_seen_as_lat_long_is_the_scene_rendered_lat_long() {
    // A sky with a gradient and a soft sun, a ground, a mirror ball, a matte ball and a glass
    // ball around the centre.
    let sky = World::Function(Arc::new(|d: DVec3| {
        let sun = (d.dot(DVec3::new(0.4, 0.6, -0.7).normalize()) - 0.9).max(0.0) * 40.0;
        Vec3::new(
            (0.4 + 0.3 * d.y + sun) as f32,
            (0.5 + 0.3 * d.y + sun) as f32,
            (0.8 + 0.2 * d.y + sun) as f32,
        )
    }));
    let sky = sampler_of(sky, 256);
    let diffuse = DiffuseMap::compute(sky.pyramid().unwrap().base(), DiffuseMethod::default(), 32);
    let env_sky = Environment::new(&sky, &diffuse);
    let objects = vec![
        object(
            "ground",
            Shape::Plane {
                size: DVec2::new(12.0, 12.0),
            },
            env(0.6, 0.0),
            DVec3::new(0.0, -1.0, 0.0),
        ),
        object(
            "mirror",
            Shape::Sphere { radius: 0.7 },
            env(0.0, 0.9),
            DVec3::new(2.5, 0.0, -0.5),
        ),
        object(
            "matte",
            Shape::Sphere { radius: 0.6 },
            env(0.8, 0.0),
            DVec3::new(-1.5, 0.4, -2.0),
        ),
        object(
            "glass",
            Shape::Sphere { radius: 0.5 },
            Material::Glass {
                ior: 1.5,
                tint: Vec3::ONE,
                mode: worldproj::shading::GlassMode::Traced,
            },
            DVec3::new(0.0, 0.2, 2.5),
        ),
    ];
    let centre = DVec3::new(0.0, 0.3, 0.0);
    let (w, h) = (256, 128);
    let lat_long = View::new(Flat::Equirect, DMat3::IDENTITY);
    // The scene through a lat-long camera at the centre: the sky level and the objects'.
    let bg = render_flat_with(&sky, &lat_long, w, h).unwrap();
    let camera_at = move |_t: f64| {
        Ok(FrameCamera {
            view: lat_long,
            eye: centre,
        })
    };
    let near = render_objects(
        &objects,
        &env_sky,
        &camera_at,
        1.0,
        None,
        w,
        h,
        None,
        &ObjectOptions::default(),
    )
    .unwrap();
    let covered = near.alpha.iter().filter(|&&a| a > 0.0).count();
    assert!(covered > w * h / 3, "the objects cover {covered} pixels");
    let direct = composite(&bg, &near);
    // The cube baked from `from`, seen through the lat-long view: PSNR after Reinhard and
    // the largest difference of a channel.
    let through_cube = |from: DVec3| {
        let size = 192;
        let cube = bake_scene(&objects, &env_sky, from, 1.0, size).unwrap();
        let baked = sampler_of(
            World::Cube {
                cube,
                below: BelowHorizon::Error,
            },
            size,
        );
        let img = render_flat_with(&baked, &lat_long, w, h).unwrap();
        let tone = |c: Vec3| c / (Vec3::ONE + c);
        let (mut se, mut worst) = (0.0f64, 0.0f32);
        for (a, b) in img.pixels.iter().zip(&direct.pixels) {
            let d = (tone(*a) - tone(*b)).abs();
            se += d.length_squared() as f64 / 3.0;
            worst = worst.max(d.max_element());
        }
        (10.0 * ((w * h) as f64 / se).log10(), worst)
    };
    let (psnr, worst) = through_cube(centre);
    // Resampled twice (the cube's texels, then the lat-long pixels' EWA over them) where the
    // direct render filters once: the difference is at silhouettes and the sun's edge.
    assert!(psnr > 50.0 && worst < 0.15, "{psnr} dB, worst {worst}");
    // A cube baked 20 cm off the centre is plainly another view.
    let (off, _) = through_cube(centre + DVec3::new(0.2, 0.0, 0.0));
    assert!(off < psnr - 15.0, "off centre: {off} dB against {psnr} dB");
}

#[test]
fn a_baked_cube_of_spheres_matches_their_directions_at_every_edge_and_corner() {
    use worldproj::math::geom::{CubeFace, FaceUv};
    use worldproj::projection::cube::dir_from_face_uv;
    // Under a constant sky a Lambertian sphere shows exactly its albedo (D = L = 1). Spheres
    // sit on the cube's edges and corners as seen from the centre, each of its own colour.
    let sky = sampler_of(World::Function(Arc::new(|_| Vec3::ONE)), 64);
    let diffuse = DiffuseMap::compute(sky.pyramid().unwrap().base(), DiffuseMethod::default(), 32);
    let env_sky = Environment::new(&sky, &diffuse);
    let dirs = [
        DVec3::new(1.0, 1.0, 0.0),
        DVec3::new(0.0, -1.0, 1.0),
        DVec3::new(-1.0, 0.0, -1.0),
        DVec3::new(1.0, 1.0, 1.0),
        DVec3::new(-1.0, -1.0, 1.0),
        DVec3::new(1.0, -1.0, -1.0),
        DVec3::new(-1.0, 1.0, -1.0),
    ];
    let (dist, radius) = (4.0, 0.5);
    let albedo = |k: usize| 0.1 + 0.12 * k as f32;
    let objects: Vec<SceneObject> = dirs
        .iter()
        .enumerate()
        .map(|(k, d)| {
            object(
                &format!("s{k}"),
                Shape::Sphere { radius },
                env(albedo(k), 0.0),
                d.normalize() * dist,
            )
        })
        .collect();
    let size = 64;
    let cube = bake_scene(&objects, &env_sky, DVec3::ZERO, 1.0, size).unwrap();
    let alpha = (radius / dist).asin();
    let (mut inside, mut mismatched) = (0, 0);
    for face in CubeFace::ALL {
        let img = &cube.faces[face.index()];
        for j in 0..size {
            for i in 0..size {
                let uv = DVec2::new(
                    (i as f64 + 0.5) / size as f64,
                    (j as f64 + 0.5) / size as f64,
                );
                let d = dir_from_face_uv(FaceUv { face, uv });
                // This texel's angular size, to its neighbour along u.
                let next = dir_from_face_uv(FaceUv {
                    face,
                    uv: uv + DVec2::new(1.0 / size as f64, 0.0),
                });
                let texel = d.angle_between(next);
                let c = img.pixels[j * size + i];
                for (k, s) in dirs.iter().enumerate() {
                    let angle = d.angle_between(s.normalize());
                    let want = angle < alpha;
                    // Covered where the texel is nearer the sphere's colour than the sky's.
                    let got = (c.x - albedo(k)).abs() < (c.x - 1.0).abs() && angle < alpha + 0.2;
                    if want {
                        inside += 1;
                    }
                    if want != got {
                        mismatched += 1;
                        assert!(
                            (angle - alpha).abs() < texel,
                            "{face:?} ({i}, {j}): sphere {k} {} texels from its silhouette",
                            (angle - alpha).abs() / texel
                        );
                    }
                    // Well inside, the colour is the albedo.
                    if angle < alpha - 2.0 * texel {
                        assert!(
                            (c - Vec3::splat(albedo(k))).abs().max_element() < 2e-3,
                            "{c}"
                        );
                    }
                }
            }
        }
    }
    assert!(inside > 7 * 100, "{inside} texels inside the spheres");
    assert!(mismatched < inside / 5, "{mismatched} of {inside}");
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
            "follow: (a centre that moves with an object) is not supported yet",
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
            text_of(
                &BALL.replace(
                    "keys: [(frame: 1, position: (0.0, 0.0, -5.0))]",
                    "keys: [(frame: 1), (frame: 2, position: (1.0, 0.0, 0.0))]",
                ),
                "",
                &same,
            ),
            "scene object \"ball\" moves",
            4,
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
