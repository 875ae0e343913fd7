//! Scenes that judge worlds rendered from models (`pipeline::scene_bake`), shared by the
//! tests and the report: spheres centred on the cube's edges and corners with their analytic
//! silhouettes, and a small scene with a sky to see baked and unbaked.

use std::sync::Arc;

use glam::{DMat3, DVec2, DVec3, Vec3};

use crate::error::Result;
use crate::filter::{render_flat_with, BuildOptions, Filter, FilterOptions, Sampler};
use crate::math::geom::{CubeFace, FaceUv};
use crate::pipeline::objects::{
    composite, render_objects, FrameCamera, ObjectOptions, SceneObject,
};
use crate::pipeline::scene_bake::bake_scene;
use crate::projection::cube::dir_from_face_uv;
use crate::projection::{Flat, View};
use crate::scene::Shape;
use crate::shading::{Environment, GlassMode, LightPaths, Material};
use crate::world::cubemap::CubeMap;
use crate::world::{BelowHorizon, DirFn, World};

fn lambert(albedo: f32) -> Material {
    Material::Env {
        diffuse: Vec3::splat(albedo),
        specular: Vec3::ZERO,
        roughness: 0.0,
        ior: None,
    }
}

/// Seven Lambertian spheres (radius 0.5 at 4 m from the origin) centred on the directions of
/// three cube edges and four corners, each of its own albedo: under a constant sky of 1 each
/// shows its albedo exactly (D = 1).
pub struct EdgeSpheres {
    pub objects: Vec<SceneObject>,
    /// Unit directions of the spheres' centres.
    pub dirs: Vec<DVec3>,
    /// Their angular radius seen from the origin.
    pub alpha: f64,
}

impl EdgeSpheres {
    pub fn new() -> EdgeSpheres {
        let dirs: Vec<DVec3> = [
            DVec3::new(1.0, 1.0, 0.0),
            DVec3::new(0.0, -1.0, 1.0),
            DVec3::new(-1.0, 0.0, -1.0),
            DVec3::new(1.0, 1.0, 1.0),
            DVec3::new(-1.0, -1.0, 1.0),
            DVec3::new(1.0, -1.0, -1.0),
            DVec3::new(-1.0, 1.0, -1.0),
        ]
        .map(|d| d.normalize())
        .to_vec();
        let (dist, radius) = (4.0, 0.5);
        let objects = dirs
            .iter()
            .enumerate()
            .map(|(k, &d)| {
                SceneObject::still(
                    &format!("s{k}"),
                    Shape::Sphere { radius },
                    lambert(Self::albedo(k)),
                    d * dist,
                )
            })
            .collect();
        EdgeSpheres {
            objects,
            dirs,
            alpha: (radius / dist).asin(),
        }
    }

    /// Sphere `k`'s albedo.
    pub fn albedo(k: usize) -> f32 {
        0.1 + 0.12 * k as f32
    }

    /// `cube` (these spheres baked from the origin under a sky of 1) against the spheres'
    /// silhouettes, texel by texel: a texel is covered in the bake when its colour is nearer
    /// the sphere's than the sky's, and analytically when its centre's direction is within
    /// the angular radius.
    pub fn agreement(&self, cube: &CubeMap) -> Agreement {
        let size = cube.size;
        let mut a = Agreement::default();
        for face in CubeFace::ALL {
            let img = &cube.faces[face.index()];
            for j in 0..size {
                for i in 0..size {
                    let uv = DVec2::new(
                        (i as f64 + 0.5) / size as f64,
                        (j as f64 + 0.5) / size as f64,
                    );
                    let d = dir_from_face_uv(FaceUv { face, uv });
                    // The texel's angular size, to its neighbour along u.
                    let next = dir_from_face_uv(FaceUv {
                        face,
                        uv: uv + DVec2::new(1.0 / size as f64, 0.0),
                    });
                    let texel = d.angle_between(next);
                    let c = img.pixels[j * size + i];
                    for (k, &s) in self.dirs.iter().enumerate() {
                        let angle = d.angle_between(s);
                        let albedo = Self::albedo(k);
                        let want = angle < self.alpha;
                        let got =
                            (c.x - albedo).abs() < (c.x - 1.0).abs() && angle < self.alpha + 0.2;
                        a.inside += want as usize;
                        if want != got {
                            a.wrong += 1;
                            a.farthest = a.farthest.max((angle - self.alpha).abs() / texel);
                        }
                        // Well inside, the colour is the albedo.
                        if angle < self.alpha - 2.0 * texel {
                            let e = (c - Vec3::splat(albedo)).abs().max_element();
                            a.colour_error = a.colour_error.max(e);
                        }
                    }
                }
            }
        }
        a
    }
}

impl Default for EdgeSpheres {
    fn default() -> Self {
        Self::new()
    }
}

/// [`EdgeSpheres::agreement`]'s answer.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Agreement {
    /// Texels inside a silhouette, analytically (counted per sphere).
    pub inside: usize,
    /// Texels whose coverage disagrees with the silhouette.
    pub wrong: usize,
    /// The farthest of those from the silhouette, in texels.
    pub farthest: f64,
    /// The largest channel difference from the albedo two texels or more inside.
    pub colour_error: f32,
}

/// A sky with a gradient and a soft sun, and around the origin a ground, a mirror ball, a
/// matte ball and a glass ball: a scene to bake and to render directly.
pub fn ball_scene() -> (DirFn, Vec<SceneObject>) {
    let sky: DirFn = Arc::new(|d: DVec3| {
        let sun = (d.dot(DVec3::new(0.4, 0.6, -0.7).normalize()) - 0.9).max(0.0) * 40.0;
        Vec3::new(
            (0.4 + 0.3 * d.y + sun) as f32,
            (0.5 + 0.3 * d.y + sun) as f32,
            (0.8 + 0.2 * d.y + sun) as f32,
        )
    });
    let objects = vec![
        SceneObject::still(
            "ground",
            Shape::Plane {
                size: DVec2::new(12.0, 12.0),
            },
            lambert(0.6),
            DVec3::new(0.0, -1.0, 0.0),
        ),
        SceneObject::still(
            "mirror",
            Shape::Sphere { radius: 0.7 },
            Material::Env {
                diffuse: Vec3::ZERO,
                specular: Vec3::splat(0.9),
                roughness: 0.0,
                ior: None,
            },
            DVec3::new(2.5, 0.0, -0.5),
        ),
        SceneObject::still(
            "matte",
            Shape::Sphere { radius: 0.6 },
            lambert(0.8),
            DVec3::new(-1.5, 0.4, -2.0),
        ),
        SceneObject::still(
            "glass",
            Shape::Sphere { radius: 0.5 },
            Material::Glass {
                ior: 1.5,
                tint: Vec3::ONE,
                mode: GlassMode::Traced,
            },
            DVec3::new(0.0, 0.2, 2.5),
        ),
    ];
    (sky, objects)
}

/// What a lat-long view of `w x h` at `centre` sees of `objects` under `env`'s sky, rendered
/// directly (the reference: the sky level and the objects' composited), against the same
/// view reading cubes baked from `bakes` (each a centre and a face edge) by EWA: per bake,
/// PSNR after Reinhard over the frame and the largest channel difference. Also the share of
/// the frame the objects cover.
pub fn baked_against_direct(
    objects: &[SceneObject],
    env: &Environment,
    centre: DVec3,
    (w, h): (usize, usize),
    bakes: &[(DVec3, usize)],
) -> Result<(f64, Vec<(f64, f32)>)> {
    let lat_long = View::new(Flat::Equirect, DMat3::IDENTITY);
    let bg = render_flat_with(env.sampler, &lat_long, w, h)?;
    let camera_at = move |_t: f64| {
        Ok(FrameCamera {
            view: lat_long,
            eye: centre,
        })
    };
    // Both renders light each object as if alone: the case judges the bake's geometry and
    // resampling, not the light between objects.
    let o = ObjectOptions {
        light_paths: LightPaths::NONE,
        ..ObjectOptions::default()
    };
    let near = render_objects(objects, env, &camera_at, 1.0, None, w, h, None, &o)?;
    let covered = near.alpha.iter().filter(|&&a| a > 0.0).count() as f64 / (w * h) as f64;
    let direct = composite(&bg, &near);
    let tone = |c: Vec3| c / (Vec3::ONE + c);
    let mut out = Vec::with_capacity(bakes.len());
    for &(from, size) in bakes {
        let cube = bake_scene(objects, env, from, 1.0, size, LightPaths::NONE)?;
        let build = BuildOptions {
            bake_size: Some(size),
            ..BuildOptions::default()
        };
        let world = World::Cube {
            cube,
            below: BelowHorizon::Error,
        };
        let baked = Sampler::with_build(world, Filter::Ewa, FilterOptions::default(), &build)?;
        let img = render_flat_with(&baked, &lat_long, w, h)?;
        let (mut se, mut worst) = (0.0f64, 0.0f32);
        for (a, b) in img.pixels.iter().zip(&direct.pixels) {
            let d = (tone(*a) - tone(*b)).abs();
            se += d.length_squared() as f64 / 3.0;
            worst = worst.max(d.max_element());
        }
        out.push((10.0 * ((w * h) as f64 / se).log10(), worst));
    }
    Ok((covered, out))
}
