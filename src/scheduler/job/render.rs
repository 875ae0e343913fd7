//! Rendering a job's frame from the world it reads: the background, and the objects shaded
//! by the world at the frame's key and composited over it.

use super::scene_baker::Level;
use super::{Frame, FrameLayers, FrameWorld, Job};
use crate::error::Result;
use crate::filter::{render_flat_cached, render_flat_with, Sampler};
use crate::pipeline::motion::Shutter;
use crate::pipeline::motion::{render_motion_cached, MotionOptions};
use crate::pipeline::objects::SceneObject;
use crate::pipeline::objects::{composite, render_objects_in, FrameCamera, ObjectOptions, Shading};
use crate::pipeline::shadows::{filter_over_pixels, over_shutter, shadow_layer, AtTime};
use crate::scene::Instance;
use crate::shading::diffuse_keys::DiffuseBlend;
use crate::shading::occlusion::WorldLight;
use crate::shading::Environment;
use crate::world::Image;

/// Shutter times the shadow layer is averaged over: each a ray to the catcher and a lookup
/// a pixel, far cheaper than the layer itself.
pub const SHADOW_TIMES: usize = 8;

impl Job {
    /// What the shot's objects are shaded from, for a world that never changes: the
    /// world's sampler, its diffuse map and the shot's lights (`None` without objects).
    pub fn environment(&self) -> Option<Environment<'_>> {
        let fixed = self.fixed()?;
        (!self.objects.is_empty())
            .then(|| self.environment_in(&fixed.sampler, &fixed.diffuse_blend()))
    }

    pub(super) fn environment_in<'a>(
        &'a self,
        sampler: &'a Sampler,
        diffuse: &DiffuseBlend<'a>,
    ) -> Environment<'a> {
        Environment::without_diffuse(sampler)
            .with_diffuse(diffuse.clone())
            .with_lights(&self.shot.lights)
    }

    /// What a frame of a world that never changes reads.
    pub fn fixed_frame_world(&self) -> Option<FrameWorld<'_>> {
        let fixed = self.fixed()?;
        Some(FrameWorld {
            env: &fixed.sampler,
            diffuse: fixed.diffuse_blend(),
            far: self.far.as_ref(),
        })
    }

    /// Renders one frame of a world that never changes (see [`Job::render_frame_in`]); a
    /// changing world's keys are made for it.
    pub fn render_frame(&self, frame: i64, motion_blur: bool) -> Result<Frame> {
        if let Some(world) = self.fixed_frame_world() {
            return self.render_frame_in(frame, motion_blur, &world);
        }
        let k = self.keys.world_of(frame);
        if self.is_sequence() {
            let world = self.load_key(k, false)?;
            let maps = self
                .keys
                .diffuse_of(frame)
                .into_iter()
                .map(|k| Ok((self.load_key(k, true)?.diffuse, k)))
                .collect::<Result<Vec<_>>>()?;
            let frame_world = FrameWorld {
                env: &world.sampler,
                diffuse: DiffuseBlend::at(
                    maps.iter().filter_map(|(m, k)| m.as_ref().map(|m| (m, *k))),
                    frame as f64,
                    self.keys.interp,
                ),
                far: None,
            };
            return self.render_frame_in(frame, motion_blur, &frame_world);
        }
        let world = self.prepare(self.make_world(k, Level::Whole)?, false)?;
        let far = match self.far_per_key() {
            true => {
                Some(self.far_level(self.make_world(k, Level::Far)?, self.near_reads_diffuse())?)
            }
            false => None,
        };
        let maps = self
            .keys
            .diffuse_of(frame)
            .into_iter()
            .map(|k| Ok((Self::diffuse_of(&self.make_world(k, Level::Whole)?), k)))
            .collect::<Result<Vec<_>>>()?;
        let frame_world = FrameWorld {
            env: &world.sampler,
            diffuse: DiffuseBlend::at(
                maps.iter().map(|(m, k)| (m, *k)),
                frame as f64,
                self.keys.interp,
            ),
            far: far.as_ref().or(self.far.as_ref()),
        };
        self.render_frame_in(frame, motion_blur, &frame_world)
    }

    /// Renders one frame from `world`: the background (the far level, or the whole world
    /// without a near/far split), and, when the shot has objects, the objects (the shot's
    /// and a split scene's near ones) shaded by the world at the frame's key and the diffuse
    /// keys weighted for the frame, composited over it (both motion-blurred over the shutter
    /// when the shot has one and `motion_blur` is on).
    pub fn render_frame_in(
        &self,
        frame: i64,
        motion_blur: bool,
        world: &FrameWorld<'_>,
    ) -> Result<Frame> {
        let background = self.render_background_in(world.background(), frame, motion_blur)?;
        if self.objects.is_empty() {
            return Ok(Frame {
                image: background,
                layers: None,
            });
        }
        let env = self.environment_in(world.env, &world.diffuse);
        // A split scene's near objects are shaded by the far level (they are not in it).
        let far_env = world.far.map(|f| {
            let d = match &f.diffuse {
                Some(d) => DiffuseBlend::single(d),
                None => DiffuseBlend::none(),
            };
            self.environment_in(&f.sampler, &d)
        });
        let envs: Vec<&Environment> = std::iter::once(&env).chain(far_env.as_ref()).collect();
        let env_of: Vec<usize> = (0..self.objects.len())
            .map(|i| usize::from(i >= self.near_from && envs.len() > 1))
            .collect();
        let camera_at = |t: f64| self.frame_camera(t);
        let shutter = self.shot.shutter.as_ref().filter(|_| motion_blur);
        let paths = self.shot.light_paths;
        // The world's light, for the catchers' shadows and the objects' occlusion of each
        // other (only where a diffuse object has another beside it).
        let occludes = paths.needs_light(self.objects.iter().map(|o| &o.material));
        let light = (occludes || !self.catchers.is_empty()).then(|| WorldLight::of(world.env));
        let objects = render_objects_in(
            &self.objects,
            &Shading {
                envs: &envs,
                env_of: &env_of,
                light: light.as_ref().filter(|_| occludes),
            },
            &camera_at,
            frame as f64,
            shutter,
            self.shot.width,
            self.shot.height,
            self.lens.as_ref(),
            &ObjectOptions {
                light_paths: paths,
                ..ObjectOptions::default()
            },
        )?;
        let mut objects = objects;
        if let (false, Some(light)) = (self.catchers.is_empty(), &light) {
            objects.shadow = Some(self.shadow_layer(light, frame as f64, shutter)?);
        }
        Ok(Frame {
            image: composite(&background, &objects),
            layers: Some(FrameLayers {
                background,
                objects,
            }),
        })
    }

    /// The shadow layer of frame time `t`: the catchers as the camera sees them, every near
    /// object hiding `light` (the world's) from them, at `t`; over `shutter`, each pixel the
    /// mean over [`SHADOW_TIMES`] times of the shadow on the catcher point it sees then
    /// ([`over_shutter`]); then filtered over each pixel ([`filter_over_pixels`]).
    fn shadow_layer(
        &self,
        light: &WorldLight,
        t: f64,
        shutter: Option<&Shutter>,
    ) -> Result<Vec<glam::Vec3>> {
        let place = |objects: &[SceneObject], t: f64| -> Vec<Instance> {
            objects
                .iter()
                .enumerate()
                .map(|(i, o)| Instance::new(o.shape.clone(), i, &o.path.at(t)))
                .collect()
        };
        let (w, h) = (self.shot.width, self.shot.height);
        let camera = self.frame_camera(t)?;
        let catchers = place(&self.catchers, t);
        let layer = shadow_layer(
            &catchers,
            &place(&self.objects, t),
            light,
            &camera.view,
            camera.eye,
            w,
            h,
        );
        let layer = match shutter.filter(|s| s.length() > 0.0) {
            Some(s) => {
                let at = (0..SHADOW_TIMES)
                    .map(|k| {
                        let tk = t + s.time_at((k as f64 + 0.5) / SHADOW_TIMES as f64);
                        Ok((self.frame_camera(tk)?, place(&self.catchers, tk)))
                    })
                    .collect::<Result<Vec<_>>>()?;
                let times: Vec<AtTime> = at
                    .iter()
                    .map(|(cam, inst)| AtTime {
                        view: &cam.view,
                        eye: cam.eye,
                        catchers: inst,
                    })
                    .collect();
                let mid = AtTime {
                    view: &camera.view,
                    eye: camera.eye,
                    catchers: &catchers,
                };
                over_shutter(&layer, &mid, &times, w, h)
            }
            None => layer,
        };
        Ok(filter_over_pixels(&layer, w, h))
    }

    /// The camera at frame time `t`: its view and its position, as the objects see it.
    pub fn frame_camera(&self, t: f64) -> Result<FrameCamera> {
        Ok(FrameCamera {
            view: self.view_at(t)?,
            eye: self.camera.pose(t).position,
        })
    }

    /// The background level of a frame of a world that never changes: the world through the
    /// camera.
    pub fn render_background(&self, frame: i64, motion_blur: bool) -> Result<Image> {
        if let Some(world) = self.fixed_frame_world() {
            return self.render_background_in(world.background(), frame, motion_blur);
        }
        if let Some(far) = self.far.as_ref() {
            return self.render_background_in(&far.sampler, frame, motion_blur);
        }
        if self.is_sequence() {
            let world = self.load_key(frame, false)?;
            return self.render_background_in(&world.sampler, frame, motion_blur);
        }
        let level = if self.far_per_key() {
            Level::Far
        } else {
            Level::Whole
        };
        let world = self.prepare(self.make_world(self.keys.world_of(frame), level)?, false)?;
        self.render_background_in(&world.sampler, frame, motion_blur)
    }

    /// The background level of a frame: the world of `sampler` through the camera.
    pub fn render_background_in(
        &self,
        sampler: &Sampler,
        frame: i64,
        motion_blur: bool,
    ) -> Result<Image> {
        match (&self.shot.shutter, motion_blur) {
            (Some(shutter), true) => render_motion_cached(
                sampler,
                self.lens.as_ref(),
                &|t| self.view_at(t),
                frame as f64,
                shutter,
                self.shot.width,
                self.shot.height,
                &MotionOptions::default(),
            ),
            _ => {
                let view = self.view_at(frame as f64)?;
                let (w, h) = (self.shot.width, self.shot.height);
                match &self.lens {
                    Some(lens) if lens.serves(&view.flat, w, h) => {
                        render_flat_cached(sampler, lens, view.world_from_view)
                    }
                    _ => render_flat_with(sampler, &view, w, h),
                }
            }
        }
    }
}
