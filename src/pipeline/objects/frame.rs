//! One frame of the object renderer: the camera and the objects placed at each shutter time,
//! and its two passes as methods (probes, then the pixels the probes find hard).

use glam::{DVec2, DVec3};
use rayon::prelude::*;

use super::classify::{Kind, Probes};
use super::occlusion::{MeshOcclusion, Occlusion, SphereOcclusion};
use super::rays::Pose;
use super::tiles::{closest_of, TileCones, Tiles};
use super::{FrameCamera, ObjectLayers, ObjectOptions, SceneObject, Shading};
use crate::error::Result;
use crate::filter::LensFootprints;
use crate::pipeline::motion::Shutter;
use crate::scene::{Instance, Shape};
use crate::shading::paths::SPLITS;
use crate::shading::{Environment, RayCone};

/// Steps of the exposure the swept shading of a moving pixel can split its path into.
pub(super) const PATH_STEPS: usize = 16;

/// The frame at one shutter time: its pose, with the objects each tile of pixels can see.
pub(super) struct State<'a> {
    pub(super) pose: Pose<'a>,
    pub(super) tiles: Tiles,
}

impl<'a> std::ops::Deref for State<'a> {
    type Target = Pose<'a>;

    fn deref(&self) -> &Pose<'a> {
        &self.pose
    }
}

/// One frame's objects, as the passes see them.
pub(super) struct ObjectFrame<'a, 'e> {
    pub(super) objects: &'a [SceneObject],
    pub(super) shading: &'a Shading<'a, 'e>,
    pub(super) opts: &'a ObjectOptions,
    pub(super) frame: f64,
    pub(super) width: usize,
    pub(super) height: usize,
    /// A pixel's size in uv.
    pub(super) sx: f64,
    pub(super) sy: f64,
    /// The frame at each shutter time it is sampled at (one when nothing moves).
    pub(super) states: Vec<State<'a>>,
    /// With motion, the poses the swept shading follows a pixel through: evenly spread
    /// shares of the exposure, open to close.
    pub(super) poses: Vec<Pose<'a>>,
    /// The state at mid-shutter.
    pub(super) k_mid: usize,
    /// The states pass 1 probes at: open, middle and close (one in a still frame).
    pub(super) probe_times: Vec<usize>,
    /// Every object's id, for paths that follow whichever object is nearest.
    pub(super) all_ids: Vec<u32>,
    /// Per object, with occlusion: a diffuse sphere's or mesh's hidden light, kept for the
    /// frame ([`Occlusion`]); `None` for the others (asked point by point).
    pub(super) occlusion: Vec<Option<Occlusion>>,
}

impl<'a, 'e> ObjectFrame<'a, 'e> {
    /// The frame at time `frame`: camera and objects placed at each time of the shutter
    /// sampled, or once when nothing moves during it, and the objects culled per tile.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn new(
        objects: &'a [SceneObject],
        shading: &'a Shading<'a, 'e>,
        camera_at: &(dyn Fn(f64) -> Result<FrameCamera> + Sync),
        frame: f64,
        shutter: Option<&Shutter>,
        width: usize,
        height: usize,
        centres: Option<&'a LensFootprints>,
        opts: &'a ObjectOptions,
    ) -> Result<ObjectFrame<'a, 'e>> {
        // The times the frame is sampled at, each with its camera and placed objects.
        let times: Vec<f64> = match shutter {
            Some(s) if s.length() > 0.0 => (0..opts.times.max(1))
                .map(|k| frame + s.time_at((k as f64 + 0.5) / opts.times.max(1) as f64))
                .collect(),
            _ => vec![frame],
        };
        let place = |t: f64| -> Result<(FrameCamera, Vec<Instance>)> {
            let cam = camera_at(t)?;
            let inst = objects
                .iter()
                .enumerate()
                .map(|(i, o)| Instance::new(o.shape.clone(), i, &o.path.at(t)))
                .collect();
            Ok((cam, inst))
        };
        let mut placed = times
            .iter()
            .map(|&t| place(t))
            .collect::<Result<Vec<_>>>()?;
        // Nothing moves during the shutter: one time is enough.
        let still = placed.windows(2).all(|w| {
            w[0].0 == w[1].0
                && w[0]
                    .1
                    .iter()
                    .zip(&w[1].1)
                    .all(|(a, b)| a.centre == b.centre && a.same_placement(b))
        });
        if still && placed.len() > 1 {
            let mid = placed.len() / 2;
            placed = vec![placed.swap_remove(mid)];
        }
        let mut cones: Vec<TileCones> = vec![];
        let mut states: Vec<State> = Vec::with_capacity(placed.len());
        for (cam, inst) in placed {
            if !cones.iter().any(|c| c.flat == cam.view.flat) {
                cones.push(TileCones::new(cam.view.flat, width, height));
            }
            let cone = cones
                .iter()
                .find(|c| c.flat == cam.view.flat)
                .expect("made above");
            states.push(State {
                tiles: Tiles::new(cone, cam.view.world_from_view, cam.eye, &inst),
                pose: Pose::new(cam, inst, centres, width, height),
            });
        }
        let poses: Vec<Pose> = match shutter {
            Some(s) if states.len() > 1 => (0..=PATH_STEPS)
                .map(|i| {
                    let (cam, inst) = place(frame + s.time_at(i as f64 / PATH_STEPS as f64))?;
                    Ok(Pose::new(cam, inst, centres, width, height))
                })
                .collect::<Result<_>>()?,
            _ => vec![],
        };
        let k_mid = states.len() / 2;
        let occlusion = objects
            .iter()
            .enumerate()
            .map(|(id, o)| {
                let inst = &states[k_mid].inst[id];
                if shading.light.is_none() || !o.material.reads_diffuse() {
                    return None;
                }
                match (&inst.shape, inst.round_sphere()) {
                    (_, Some((c, r))) => Some(Occlusion::Sphere(SphereOcclusion::new(id, c, r))),
                    (Shape::Mesh(m), None) => Some(Occlusion::Mesh(MeshOcclusion::new(
                        id,
                        m.mesh.positions.len(),
                    ))),
                    _ => None,
                }
            })
            .collect();
        let probe_times: Vec<usize> = {
            let mut v = vec![0, k_mid, states.len() - 1];
            v.dedup();
            v
        };
        Ok(ObjectFrame {
            objects,
            shading,
            opts,
            frame,
            width,
            height,
            sx: 1.0 / width as f64,
            sy: 1.0 / height as f64,
            states,
            poses,
            k_mid,
            probe_times,
            all_ids: (0..objects.len() as u32).collect(),
            occlusion,
        })
    }

    /// Whether something moves during the shutter (the frame has several states).
    pub(super) fn moving(&self) -> bool {
        self.states.len() > 1
    }

    /// The uv of pixel (x, y)'s centre.
    pub(super) fn centre_uv(&self, x: usize, y: usize) -> DVec2 {
        DVec2::new((x as f64 + 0.5) * self.sx, (y as f64 + 0.5) * self.sy)
    }

    /// The ray through pixel (x, y)'s centre at time k, with its change per pixel.
    fn centre_ray(&self, k: usize, x: usize, y: usize) -> Option<RayCone> {
        let j = self.states[k].centre_jacobian(x, y, self.centre_uv(x, y))?;
        Some(RayCone::pinhole(j.dir, j.d_du * self.sx, j.d_dv * self.sy))
    }

    fn centre_dir(&self, k: usize, x: usize, y: usize) -> Option<DVec3> {
        self.states[k].centre_dir(x, y, self.centre_uv(x, y))
    }

    /// The environment object `id` is shaded from.
    pub(super) fn env_of(&self, id: usize) -> &Environment<'e> {
        self.shading.envs[self.shading.env_of[id]]
    }

    /// Pass 1: the centre probes, against the objects each pixel's tile can see. In a still
    /// frame the probe is shaded with the whole pixel's footprint, which is the pixel's value
    /// unless pass 2 finds it complex; with motion pass 2 shades every pixel.
    pub(super) fn probe_pass(&self) -> (ObjectLayers, Probes) {
        let (width, height) = (self.width, self.height);
        let n = width * height;
        let np = self.probe_times.len();
        let mut probes = Probes::new(width, height, np);
        let mut layers = ObjectLayers::empty(width, height);
        let l = &mut layers;
        probes
            .rows_mut()
            .zip(l.colour.par_chunks_mut(width))
            .zip(l.alpha.par_chunks_mut(width))
            .zip(l.depth.par_chunks_mut(width))
            .zip(l.normal.par_chunks_mut(width))
            .enumerate()
            .for_each(|(y, ((((row, colour), alpha), depth), normal))| {
                for x in 0..width {
                    for (slot, &k) in self.probe_times.iter().enumerate() {
                        let st = &self.states[k];
                        let ids = st.tiles.of(x, y);
                        if ids.is_empty() {
                            continue;
                        }
                        let (eye, inst) = (st.cam.eye, &st.inst);
                        let hit = if np == 1 {
                            let Some(ray) = self.centre_ray(k, x, y) else {
                                continue;
                            };
                            let hit = closest_of(inst, ids, eye, ray.dir);
                            if let Some(h) = &hit {
                                colour[x] = self.shade(h, &ray, inst, SPLITS);
                                alpha[x] = 1.0;
                                depth[x] = h.t as f32;
                                normal[x] = h.normal.as_vec3();
                            }
                            hit
                        } else {
                            self.centre_dir(k, x, y)
                                .and_then(|d| closest_of(inst, ids, eye, d))
                        };
                        row[x * np + slot] = hit.map(|h| (h.id as u32, h.normal.as_vec3()));
                    }
                }
            });
        debug_assert_eq!(layers.colour.len(), n);
        (layers, probes)
    }

    /// Pass 2: each pixel as its neighbourhood of probes classifies it ([`Kind`]): simple
    /// pixels keep pass 1's value (still) or are followed over the shutter (moving), the
    /// others are supersampled. Returns how many pixels were supersampled.
    pub(super) fn refine_pass(&self, probes: &Probes, layers: &mut ObjectLayers) -> usize {
        let width = self.width;
        let kinds = probes.neighbours(self.opts.normal_cos as f32);
        let np = probes.times();
        let l = layers;
        l.colour
            .par_chunks_mut(width)
            .zip(l.alpha.par_chunks_mut(width))
            .zip(l.depth.par_chunks_mut(width))
            .zip(l.normal.par_chunks_mut(width))
            .enumerate()
            .map(|(y, (((colour, alpha), depth), normal))| {
                let mut count = 0;
                for x in 0..width {
                    let miss = match kinds.classify(probes, x, y) {
                        Kind::Empty => continue,
                        Kind::Simple(_) if np == 1 => continue,
                        // In a still frame a curved pixel is supersampled: its samples'
                        // footprints follow the turning normal better than one footprint of
                        // the whole pixel.
                        Kind::Curved(_) if np == 1 => false,
                        // With motion, one path from the pixel's centre, its footprint the
                        // whole pixel's: against `objects_reference` on the default shot it is
                        // both faster and closer than following four points of the disc.
                        Kind::Simple(id) | Kind::Curved(id) => {
                            if let Some(px) = self.swept(x, y, id as usize) {
                                (colour[x], alpha[x], depth[x], normal[x]) =
                                    (px.colour, px.alpha, px.depth, px.normal);
                                continue;
                            }
                            false
                        }
                        Kind::Complex { miss: false } if np > 1 => {
                            if let Some(px) = self.swept_quad(x, y) {
                                (colour[x], alpha[x], depth[x], normal[x]) =
                                    (px.colour, px.alpha, px.depth, px.normal);
                                continue;
                            }
                            false
                        }
                        Kind::Complex { miss } => miss,
                    };
                    let (shown, px) = self.supersample(x, y, miss);
                    count += shown as usize;
                    (colour[x], alpha[x], depth[x], normal[x]) =
                        (px.colour, px.alpha, px.depth, px.normal);
                }
                count
            })
            .sum()
    }
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use glam::{DMat3, DVec2, Vec3};

    use super::*;
    use crate::filter::{Filter, FilterOptions, Sampler};
    use crate::projection::{Flat, Lens, View};
    use crate::scene::Shape;
    use crate::shading::Material;
    use crate::world::World;

    const N: usize = 96;
    const FOV: f64 = 60.0;
    /// A unit sphere 5 ahead of the camera, on its axis: its silhouette subtends asin(1/5).
    const DIST: f64 = 5.0;

    fn scene() -> (Vec<SceneObject>, Sampler, FrameCamera) {
        let white = Material::Env {
            diffuse: Vec3::ONE,
            specular: Vec3::ZERO,
            roughness: 0.0,
            ior: None,
        };
        let ball = SceneObject::still(
            "ball",
            Shape::Sphere { radius: 1.0 },
            white,
            DVec3::new(0.0, 0.0, -DIST),
        );
        let world = World::Function(Arc::new(|_| Vec3::ONE));
        let sampler = Sampler::new(world, Filter::Bilinear, FilterOptions::default()).unwrap();
        let lens = Lens::perspective(FOV.to_radians(), 1.0, DVec2::ZERO);
        let cam = FrameCamera {
            view: View::new(Flat::Lens(lens), DMat3::IDENTITY),
            eye: DVec3::ZERO,
        };
        (vec![ball], sampler, cam)
    }

    /// The angle between pixel (x, y)'s centre ray and the view axis, and the ray's distance
    /// to the sphere when it hits (by the pinhole's own geometry, not the lens code).
    fn analytic(x: usize, y: usize) -> (f64, Option<f64>) {
        let half = (FOV.to_radians() / 2.0).tan();
        let u = ((x as f64 + 0.5) / N as f64 * 2.0 - 1.0) * half;
        let v = ((y as f64 + 0.5) / N as f64 * 2.0 - 1.0) * half;
        let d = DVec3::new(u, -v, -1.0).normalize();
        let angle = d.dot(-DVec3::Z).acos();
        // |t d - c|^2 = 1 with c = (0, 0, -DIST): t^2 - 2 t (d . c) + DIST^2 - 1 = 0.
        let b = d.dot(DVec3::new(0.0, 0.0, -DIST));
        let disc = b * b - (DIST * DIST - 1.0);
        (angle, (disc >= 0.0).then(|| b - disc.sqrt()))
    }

    fn with_frame(f: impl FnOnce(&ObjectFrame)) {
        let (objects, sampler, cam) = scene();
        let env = Environment::without_diffuse(&sampler);
        let shading = Shading {
            envs: &[&env],
            env_of: &[0],
            light: None,
        };
        let opts = ObjectOptions::default();
        let camera_at = move |_t: f64| -> Result<FrameCamera> { Ok(cam) };
        let frame =
            ObjectFrame::new(&objects, &shading, &camera_at, 1.0, None, N, N, None, &opts).unwrap();
        f(&frame)
    }

    /// Pass 1 alone: a still frame has one state and one probe time; each pixel's centre
    /// probe hits the sphere exactly where its ray meets it, at the ray's distance, and away
    /// from the silhouette (a tenth of a pixel's angle) the analytic answer is the probe's.
    #[test]
    fn the_probe_pass_sees_the_sphere_where_its_rays_meet_it() {
        with_frame(|f| {
            assert!(!f.moving());
            assert_eq!(f.probe_times, vec![0]);
            let (layers, probes) = f.probe_pass();
            let rim = (1.0 / DIST).asin();
            let pixel = FOV.to_radians() / N as f64;
            for y in 0..N {
                for x in 0..N {
                    let (angle, t) = analytic(x, y);
                    if (angle - rim).abs() < 0.1 * pixel {
                        continue;
                    }
                    let i = y * N + x;
                    assert_eq!(probes.at(x, y, 0).is_some(), t.is_some(), "({x}, {y})");
                    match t {
                        Some(t) => {
                            assert_eq!(layers.alpha[i], 1.0);
                            assert!((layers.depth[i] as f64 - t).abs() < 1e-4 * t, "({x}, {y})");
                        }
                        None => {
                            assert_eq!((layers.alpha[i], layers.depth[i]), (0.0, f32::INFINITY))
                        }
                    }
                }
            }
        });
    }

    /// Pass 2 alone, after pass 1: the pixels the probes found simple keep pass 1's values,
    /// and the coverage summed over the frame is the sphere's image, a disc of radius
    /// tan(asin(1/5)) / tan(30 degrees) half-frames: its area in pixels within 0.3%.
    #[test]
    fn the_refine_pass_covers_the_spheres_image_and_keeps_simple_pixels() {
        with_frame(|f| {
            let (mut layers, probes) = f.probe_pass();
            let before = layers.clone();
            let supersampled = f.refine_pass(&probes, &mut layers);
            assert!(supersampled > 0);
            let kinds = probes.neighbours(f.opts.normal_cos as f32);
            for y in 0..N {
                for x in 0..N {
                    if let Kind::Simple(_) | Kind::Empty = kinds.classify(&probes, x, y) {
                        let i = y * N + x;
                        assert_eq!(layers.colour[i], before.colour[i], "({x}, {y})");
                        assert_eq!(layers.alpha[i], before.alpha[i], "({x}, {y})");
                    }
                }
            }
            let r = (1.0 / DIST).asin().tan() / (FOV.to_radians() / 2.0).tan() * N as f64 / 2.0;
            let area = std::f64::consts::PI * r * r;
            let covered: f64 = layers.alpha.iter().map(|&a| a as f64).sum();
            assert!(
                (covered / area - 1.0).abs() < 0.003,
                "{covered} against {area}"
            );
        });
    }
}
