//! The raw shot resolved into a validated [`Shot`](super::Shot), part by part, with every
//! error at its place in the text.

use std::path::{Path, PathBuf};

use glam::{DVec2, DVec3};

use super::patterns::{check_pattern, check_sequence_pattern, expand_pattern};
use super::place::{
    field_offsets, line_col, nth_key_place, nth_light_start, object_start, place_after, place_of,
    scene_objects_field,
};
use super::ranges::Finite;
use super::raw;
use super::{ObjectSpec, SceneCentre, SceneSpec, ShapeSpec, ShotLens, WorldSpec, MAX_RADIANCE};
use crate::error::{Error, Result};
use crate::io::image_file::Display;
use crate::io::layout::{looks_like_six, six_paths, CubeLayout};
use crate::io::spec::WorldSource;
use crate::math::geom::{world_from_camera_ypr, yaw_pitch_towards};
use crate::named::Named;
use crate::pipeline::camera::Keyframe;
use crate::pipeline::frames::{frame_number_error, MAX_FRAMES};
use crate::pipeline::motion::Shutter;
use crate::pipeline::objects::ObjectKey;
use crate::projection::{LensOption, LensOptions};
use crate::shading::{Light, Material};
use crate::world::image::check_size;
use crate::world::BelowHorizon;

/// Resolves the raw parts of one shot file, with errors at their place in its text.
pub(super) struct Resolver<'a> {
    pub(super) path: &'a Path,
    pub(super) text: &'a str,
    /// The shot's first and last frame (a world sequence must have a file for each).
    pub(super) frames: (i64, i64),
}

impl Resolver<'_> {
    /// An error at the first `needle` after the field `field`.
    pub(super) fn err(&self, field: &str, needle: &str, msg: String) -> Error {
        let (line, col) = place_of(self.text, field, needle);
        self.at(line, col, msg)
    }

    pub(super) fn at(&self, line: usize, col: usize, msg: String) -> Error {
        Error::Shot {
            path: self.path.to_path_buf(),
            line,
            col,
            msg,
        }
    }

    /// The name, the resolution and the frame range, checked.
    pub(super) fn resolution(&self, raw: &raw::Shot) -> Result<(usize, usize)> {
        // The name becomes a folder (a sequence's OUTPUT/NAME) and part of file names.
        if raw.name.is_empty()
            || raw.name.contains(['/', '\\'])
            || matches!(raw.name.as_str(), "." | "..")
        {
            return Err(self.err(
                "name",
                "\"",
                "name must be non-empty, contain no slashes and not be . or .. (it names the \
                 shot's folder in a sequence's output and its files)"
                    .into(),
            ));
        }
        let (w, h) = raw.resolution;
        check_size("resolution", w as u64, h as u64)
            .map_err(|e| self.err("resolution", "(", e.to_string()))?;
        if raw.frames.0 > raw.frames.1 {
            return Err(self.err(
                "frames",
                "(",
                format!(
                    "first frame {} is after last frame {}",
                    raw.frames.0, raw.frames.1
                ),
            ));
        }
        if let Some(why) = [raw.frames.0, raw.frames.1]
            .into_iter()
            .find_map(frame_number_error)
        {
            return Err(self.err("frames", "(", why));
        }
        let count = raw.frames.1 as i128 - raw.frames.0 as i128 + 1;
        if count > MAX_FRAMES as i128 {
            return Err(self.err(
                "frames",
                "(",
                format!("{count} frames is too many (at most {MAX_FRAMES})"),
            ));
        }
        Ok((w as usize, h as usize))
    }

    /// Where the world comes from; a file must exist (relative to the shot file).
    pub(super) fn world(&self, world: raw::World) -> Result<WorldSpec> {
        let (p, projection, layout, faces, below_horizon) = match world {
            raw::World::Sky(sky) => {
                let radiances = [sky.zenith, sky.horizon, sky.ground, [sky.sun_radiance; 3]];
                let angles = [sky.sun_azimuth, sky.sun_elevation, sky.sun_radius];
                if radiances
                    .iter()
                    .flatten()
                    .any(|&x| !(0.0..=MAX_RADIANCE).contains(&(x as f64)))
                    || angles.iter().any(|x| !x.is_finite())
                {
                    return Err(self.err(
                        "world",
                        "Sky",
                        format!(
                            "Sky: zenith, horizon, ground and sun_radiance must be from 0 to \
                             {MAX_RADIANCE:e} and the sun's angles finite"
                        ),
                    ));
                }
                return Ok(WorldSpec::Sky(sky));
            }
            raw::World::Scene {
                objects,
                sky,
                centre,
                follow,
                size,
                every,
                far_beyond,
            } => return self.scene(objects, *sky, (centre, follow), size, every, far_beyond),
            raw::World::File {
                path,
                projection,
                layout,
                faces,
                below_horizon,
            } => (path, projection, layout, faces, below_horizon),
        };
        let full = self.path.parent().unwrap_or(Path::new(".")).join(&p);
        let below = match below_horizon {
            None | Some(raw::BelowHorizonRaw::Error) => BelowHorizon::Error,
            Some(raw::BelowHorizonRaw::Extend) => BelowHorizon::Extend,
            Some(raw::BelowHorizonRaw::Constant(r, g, b)) => {
                BelowHorizon::Constant(glam::Vec3::new(r, g, b))
            }
        };
        let source = |path: PathBuf| WorldSource {
            projection,
            layout,
            faces,
            below,
            ..WorldSource::new(path)
        };
        // A world per frame: `{frame}` or `{frame:04}` in the name, a file for every frame.
        if p.contains('{') {
            check_sequence_pattern(&p).map_err(|m| self.err("world", &format!("\"{p}\""), m))?;
            if layout == Some(CubeLayout::Six) || looks_like_six(&full) {
                return Err(self.err(
                    "world",
                    &format!("\"{p}\""),
                    "a world sequence is one image file per frame, not six".into(),
                ));
            }
            let pattern = full.to_string_lossy().into_owned();
            for f in self.frames.0..=self.frames.1 {
                let file = PathBuf::from(expand_pattern(&pattern, "", f));
                if !file.is_file() {
                    return Err(self.err(
                        "world",
                        &format!("\"{p}\""),
                        format!(
                            "world sequence: frame {f}'s file {} does not exist (the sequence \
                             needs a file for every frame of the shot, {} to {})",
                            file.display(),
                            self.frames.0,
                            self.frames.1
                        ),
                    ));
                }
            }
            return Ok(WorldSpec::Sequence(source(full)));
        }
        if looks_like_six(&full) {
            // Every face a cube reads: all six, or five for a half-cube (no -Y).
            let missing: Vec<PathBuf> = six_paths(&full)
                .into_iter()
                .filter(|(face, p)| *face != crate::math::geom::CubeFace::NegY && !p.is_file())
                .map(|(_, p)| p)
                .collect();
            if let Some(first) = missing.first() {
                return Err(self.err(
                    "world",
                    &format!("\"{p}\""),
                    format!(
                        "six-file cube: {} does not exist{} (a cube needs the files _px, _nx, \
                         _py, _pz and _nz, and _ny unless it is a half-cube)",
                        first.display(),
                        match missing.len() {
                            1 => String::new(),
                            n => format!(", nor {} other face file(s)", n - 1),
                        }
                    ),
                ));
            }
        } else if !full.exists() {
            return Err(self.err(
                "world",
                &format!("\"{p}\""),
                format!("world file {} does not exist", full.display()),
            ));
        }
        Ok(WorldSpec::File(source(full)))
    }
    /// The camera's lens: the options given over the defaults, checked by the projection.
    pub(super) fn lens(&self, lens: raw::Lens) -> Result<ShotLens> {
        let g = lens.given;
        let defaults = LensOptions::default();
        let options = LensOptions {
            model: g.model.unwrap_or(defaults.model),
            fov: g.fov.map(|f| f.0),
            max_lat: g.max_lat.map_or(defaults.max_lat, |m| m.0),
            shift: g.shift.map_or(defaults.shift, |(x, y)| DVec2::new(x, y)),
            tilt: g.tilt.map_or(defaults.tilt, |t| t.0),
        };
        if let Err(r) = lens.kind.try_flat(&options, 1.0) {
            let camera = lens.kind.projection().camera.map_or("lens", |c| c.name);
            return Err(match r.option {
                Some(o) => self.err(camera, o.field(), r.message),
                None => self.err("lens", camera, r.message),
            });
        }
        Ok(ShotLens {
            kind: lens.kind,
            options,
        })
    }

    /// The camera keys: at least one, frames increasing, a field of view the lens takes.
    pub(super) fn keys(&self, raw_keys: &[raw::Key], lens: &ShotLens) -> Result<Vec<Keyframe>> {
        if raw_keys.is_empty() {
            return Err(self.err("keys", "[", "a camera needs at least one key".into()));
        }
        let mut keys: Vec<Keyframe> = Vec::with_capacity(raw_keys.len());
        // The previous key's written angles (yaw and pitch only without look_at).
        let mut written: Option<[Option<f64>; 3]> = None;
        for (i, k) in raw_keys.iter().enumerate() {
            let key_err = |msg: String| {
                let (line, col) = nth_key_place(self.text, i);
                self.at(line, col, format!("key {}: {msg}", i + 1))
            };
            let position = k
                .position
                .map_or(DVec3::ZERO, |(x, y, z)| DVec3::new(x.0, y.0, z.0));
            let roll = k.roll.map_or(0.0, |r| r.0).to_radians();
            let world_from_camera = if let Some((x, y, z)) = k.look_at {
                if k.yaw.is_some() || k.pitch.is_some() {
                    return Err(key_err("give look_at or yaw/pitch, not both".into()));
                }
                let (yaw, pitch) = yaw_pitch_towards(position, DVec3::new(x.0, y.0, z.0))
                    .ok_or_else(|| key_err("look_at equals the position".into()))?;
                world_from_camera_ypr(yaw, pitch, roll)
            } else {
                world_from_camera_ypr(
                    k.yaw.map_or(0.0, |v| v.0).to_radians(),
                    k.pitch.map_or(0.0, |v| v.0).to_radians(),
                    roll,
                )
            };
            if let Some(f) = k.fov {
                let with_fov = LensOptions {
                    fov: Some(f.0),
                    ..lens.options
                };
                let ok =
                    lens.kind.reads(LensOption::Fov) && lens.kind.try_flat(&with_fov, 1.0).is_ok();
                if !ok {
                    return Err(key_err(format!(
                        "fov {} does not suit the {} lens",
                        f.0,
                        lens.kind.name()
                    )));
                }
            }
            let angles = [
                k.look_at.is_none().then(|| k.yaw.map_or(0.0, |v| v.0)),
                k.look_at.is_none().then(|| k.pitch.map_or(0.0, |v| v.0)),
                Some(k.roll.map_or(0.0, |v| v.0)),
            ];
            let prev = written.zip(keys.last().map(|p| p.frame));
            if let Some(msg) = cannot_follow(prev, angles, k.frame.0) {
                return Err(key_err(msg));
            }
            written = Some(angles);
            keys.push(Keyframe {
                frame: k.frame.0,
                position,
                world_from_camera,
                fov: k.fov.map(|f| f.0),
            });
        }
        Ok(keys)
    }

    /// The shutter and its swept-region anisotropy, when the shot has one.
    pub(super) fn shutter(
        &self,
        raw: Option<raw::Shutter>,
    ) -> Result<(Option<Shutter>, Option<f64>)> {
        let Some(sh) = raw else {
            return Ok((None, None));
        };
        let anisotropy = match sh.max_anisotropy {
            Some(a) if !(1.0..=1e6).contains(&a.0) => {
                return Err(self.err(
                    "max_anisotropy",
                    ":",
                    format!(
                        "shutter max_anisotropy {}: expected a number from 1 to 1e6",
                        a.0
                    ),
                ));
            }
            a => a.map(|a| a.0),
        };
        let shutter = match sh.interval {
            None => Shutter::centred(sh.angle.0, sh.curve),
            Some((o, c)) => {
                if !(c.0 >= o.0 && c.0 - o.0 <= 1.0) {
                    return Err(self.err(
                        "interval",
                        "(",
                        format!(
                            "shutter interval ({}, {}) must open before it closes and last at most one frame",
                            o.0, c.0
                        ),
                    ));
                }
                Shutter {
                    open: o.0,
                    close: c.0,
                    curve: sh.curve,
                }
            }
        };
        Ok((Some(shutter), anisotropy))
    }

    /// The near objects: unique names, shapes of positive size, materials in range, keys
    /// like the camera's (at least one, frames increasing, turns under 180 degrees), positive
    /// scales, model files that exist.
    /// A `Scene` world.
    pub(super) fn scene(
        &self,
        objects: Vec<raw::Object>,
        sky: raw::World,
        (centre, follow): (Option<(Finite, Finite, Finite)>, Option<String>),
        size: u32,
        every: Option<u32>,
        far_beyond: Option<Finite>,
    ) -> Result<WorldSpec> {
        let at = |field: &str, msg: String| self.err("world", &format!("{field}:"), msg);
        let sky =
            match sky {
                raw::World::Scene { .. } => {
                    return Err(at(
                        "sky",
                        "a scene's sky is a File or a Sky, not a Scene".into(),
                    ))
                }
                raw::World::File { path, .. } if path.contains('{') => {
                    return Err(at(
                        "sky",
                        "a scene's sky is one file, not a sequence (a scene is rendered at its \
                         key frames, not every frame)"
                            .into(),
                    ))
                }
                other => match self.world(other)? {
                    WorldSpec::Sequence(_) => return Err(at(
                        "sky",
                        "a scene's sky is one file, not a sequence (a scene is rendered at its \
                         key frames, not every frame)"
                            .into(),
                    )),
                    sky => sky,
                },
            };
        let centre = match (centre, follow) {
            (Some(c), None) => SceneCentre::Fixed(DVec3::new(c.0 .0, c.1 .0, c.2 .0)),
            (None, Some(name)) => SceneCentre::Follow(name),
            (Some(_), Some(_)) => {
                return Err(at(
                    "follow",
                    "give centre: (x, y, z) or follow: \"object\", not both".into(),
                ))
            }
            (None, None) => {
                return Err(at(
                    "Scene",
                    "a Scene world needs centre: (x, y, z) or follow: \"object\"".into(),
                ))
            }
        };
        crate::io::layout::check_face_size(size as usize, false)
            .map_err(|e| at("size", format!("size {size}: {e}")))?;
        let every = every.unwrap_or(1);
        if every == 0 {
            return Err(at("every", "every must be at least 1".into()));
        }
        let far_beyond = match far_beyond {
            Some(Finite(d)) if d <= 0.0 => {
                return Err(at(
                    "far_beyond",
                    format!("far_beyond must be a positive distance, got {d}"),
                ))
            }
            other => other.map(|d| d.0),
        };
        let start = scene_objects_field(self.text).unwrap_or(0);
        let objects = self.objects_from(objects, start, false)?;
        Ok(WorldSpec::Scene(Box::new(SceneSpec {
            objects,
            sky,
            sky_place: place_of(self.text, "sky", ":"),
            centre,
            size: size as usize,
            every: every as usize,
            far_beyond,
        })))
    }

    /// The shot's near objects (`objects:` at the top level; `scene` is the byte offset of a
    /// Scene world's own `objects` field).
    pub(super) fn objects(
        &self,
        raw: Vec<raw::Object>,
        scene: Option<usize>,
    ) -> Result<Vec<ObjectSpec>> {
        let start = field_offsets(self.text, "objects")
            .find(|&at| Some(at) != scene)
            .unwrap_or(0);
        self.objects_from(raw, start, true)
    }

    /// Objects listed after the `objects` field at byte `field`; `catchers`: whether a
    /// `Catcher` may be among them (the shot's own objects, not a Scene world's).
    pub(super) fn objects_from(
        &self,
        raw: Vec<raw::Object>,
        field: usize,
        catchers: bool,
    ) -> Result<Vec<ObjectSpec>> {
        let mut out: Vec<ObjectSpec> = Vec::with_capacity(raw.len());
        for (i, o) in raw.into_iter().enumerate() {
            let start = object_start(self.text, field, i);
            let here = |field: &str, msg: String| {
                let (line, col) = place_after(self.text, start, field);
                self.at(line, col, format!("object {:?}: {msg}", o.name))
            };
            if o.name.is_empty() {
                return Err(here("name", "an object needs a non-empty name".into()));
            }
            if out.iter().any(|p| p.name == o.name) {
                return Err(here("name", "another object has this name".into()));
            }
            let shape = self.shape(o.shape, &o.name, start, &here)?;
            let material = o
                .material
                .check()
                .map_err(|(field, msg)| here(field, msg))?;
            if material == Material::Catcher && !catchers {
                return Err(here(
                    "material",
                    "a Catcher belongs among the shot's objects, not a Scene world's (a scene's \
                     objects are baked into its world, and no ray sees a catcher)"
                        .into(),
                ));
            }
            let keys = self.object_keys(&o.name, start, &o.keys)?;
            out.push(ObjectSpec {
                name: o.name,
                shape,
                material,
                keys,
            });
        }
        Ok(out)
    }

    /// The validated shape of object `name`, whose entry starts at byte `start`.
    fn shape(
        &self,
        shape: raw::Shape,
        name: &str,
        start: usize,
        here: &dyn Fn(&str, String) -> Error,
    ) -> Result<ShapeSpec> {
        Ok(match shape {
            raw::Shape::Sphere { radius } => {
                if radius.0 <= 0.0 {
                    return Err(here(
                        "radius",
                        format!("a sphere's radius must be positive, got {}", radius.0),
                    ));
                }
                ShapeSpec::Sphere { radius: radius.0 }
            }
            raw::Shape::Plane { size } => {
                if !(size.0 .0 > 0.0 && size.1 .0 > 0.0) {
                    return Err(here(
                        "size",
                        format!(
                            "a plane's size must be positive, got ({}, {})",
                            size.0 .0, size.1 .0
                        ),
                    ));
                }
                ShapeSpec::Plane {
                    size: DVec2::new(size.0 .0, size.1 .0),
                }
            }
            raw::Shape::Mesh { path } => {
                let full = self.path.parent().unwrap_or(Path::new(".")).join(&path);
                let place = place_after(self.text, start, "path");
                if !full.is_file() {
                    let (line, col) = place;
                    return Err(self.at(
                        line,
                        col,
                        format!(
                            "object {:?}: model file {} does not exist",
                            name,
                            full.display()
                        ),
                    ));
                }
                ShapeSpec::Mesh { path: full, place }
            }
        })
    }

    pub(super) fn lights(&self, raw: Vec<raw::Light>) -> Result<Vec<Light>> {
        let mut out = Vec::with_capacity(raw.len());
        for (i, l) in raw.into_iter().enumerate() {
            let start = nth_light_start(self.text, i);
            let here = |field: &str, msg: String| {
                let (line, col) = place_after(self.text, start, field);
                self.at(line, col, format!("light {}: {msg}", i + 1))
            };
            let colour = |c: Option<(Finite, Finite, Finite)>| match c {
                None => Ok(glam::Vec3::ONE),
                Some((r, g, b)) => {
                    let v = [r.0, g.0, b.0];
                    if v.iter().any(|&x| !(0.0..=MAX_RADIANCE).contains(&x)) {
                        return Err(here(
                            "colour",
                            format!(
                                "colour ({}, {}, {}) must be from 0 to {MAX_RADIANCE:e} per channel",
                                v[0], v[1], v[2]
                            ),
                        ));
                    }
                    Ok(glam::DVec3::from_array(v).as_vec3())
                }
            };
            let intensity = |w: Finite| {
                if !(0.0..=MAX_RADIANCE).contains(&w.0) {
                    return Err(here(
                        "intensity",
                        format!("intensity must be from 0 to {MAX_RADIANCE:e}, got {}", w.0),
                    ));
                }
                Ok(w.0)
            };
            out.push(match l {
                raw::Light::Point {
                    position,
                    colour: c,
                    intensity: w,
                } => Light::Point {
                    position: DVec3::new(position.0 .0, position.1 .0, position.2 .0),
                    colour: colour(c)?,
                    intensity: intensity(w)?,
                },
                raw::Light::Directional {
                    direction,
                    colour: c,
                    intensity: w,
                } => {
                    let d = DVec3::new(direction.0 .0, direction.1 .0, direction.2 .0);
                    let unit = d.normalize_or_zero();
                    if unit == DVec3::ZERO || !unit.is_finite() {
                        return Err(here(
                            "direction",
                            "a directional light's direction must not be zero".into(),
                        ));
                    }
                    Light::Directional {
                        direction: unit,
                        colour: colour(c)?,
                        intensity: intensity(w)?,
                    }
                }
            });
        }
        Ok(out)
    }

    pub(super) fn object_keys(
        &self,
        name: &str,
        start: usize,
        raw: &[raw::ObjectKey],
    ) -> Result<Vec<ObjectKey>> {
        let keys_at = field_offsets(self.text, "keys")
            .find(|&k| k > start)
            .unwrap_or(start);
        if raw.is_empty() {
            let (line, col) = line_col(self.text, keys_at);
            return Err(self.at(line, col, format!("object {name:?} needs at least one key")));
        }
        let mut keys: Vec<ObjectKey> = Vec::with_capacity(raw.len());
        let mut written: Option<[Option<f64>; 3]> = None;
        for (i, k) in raw.iter().enumerate() {
            let key_err = |msg: String| {
                let at = field_offsets(self.text, "frame")
                    .filter(|&f| f > keys_at)
                    .nth(i)
                    .unwrap_or(keys_at);
                let (line, col) = line_col(self.text, at);
                self.at(line, col, format!("object {name:?}, key {}: {msg}", i + 1))
            };
            let deg = |v: Option<Finite>| v.map_or(0.0, |v| v.0);
            let angles = [Some(deg(k.yaw)), Some(deg(k.pitch)), Some(deg(k.roll))];
            let prev = written.zip(keys.last().map(|p| p.frame));
            if let Some(msg) = cannot_follow(prev, angles, k.frame.0) {
                return Err(key_err(msg));
            }
            written = Some(angles);
            let scale = match &k.scale {
                None => DVec3::ONE,
                Some(raw::Scale::Uniform(s)) => DVec3::splat(s.0),
                Some(raw::Scale::Axes((x, y, z))) => DVec3::new(x.0, y.0, z.0),
            };
            if scale.min_element() <= 0.0 {
                return Err(key_err(format!(
                    "scale must be positive on every axis, got ({}, {}, {})",
                    scale.x, scale.y, scale.z
                )));
            }
            keys.push(ObjectKey {
                frame: k.frame.0,
                position: k
                    .position
                    .map_or(DVec3::ZERO, |(x, y, z)| DVec3::new(x.0, y.0, z.0)),
                rotation: world_from_camera_ypr(
                    deg(k.yaw).to_radians(),
                    deg(k.pitch).to_radians(),
                    deg(k.roll).to_radians(),
                ),
                scale,
            });
        }
        Ok(keys)
    }

    pub(super) fn preview(
        &self,
        raw: Option<raw::Preview>,
        many: bool,
    ) -> Result<Option<(String, Display)>> {
        let Some(p) = raw else {
            return Ok(None);
        };
        check_pattern(&p.output, many, true).map_err(|m| self.err("preview", "\"", m))?;
        Ok(Some((
            p.output,
            Display {
                tonemap: p.tonemap,
                exposure: p.exposure.0 as f32,
            },
        )))
    }
}

/// Why a key (its written angles, its frame) cannot follow the previous one (`prev`: its
/// written angles and frame), camera's or object's alike: a turn the shorter way would not
/// render as written ([`short_way_turn`]), or a frame not after the previous key's.
fn cannot_follow(
    prev: Option<([Option<f64>; 3], f64)>,
    angles: [Option<f64>; 3],
    frame: f64,
) -> Option<String> {
    let (prev_angles, prev_frame) = prev?;
    short_way_turn(prev_angles, angles).or_else(|| {
        (frame <= prev_frame)
            .then(|| format!("frame {frame} is not after the previous key's frame {prev_frame}"))
    })
}

/// Why a turn between two keys' written angles (yaw, pitch, roll in degrees; `None` where a
/// key looks at a point) cannot be rendered as written: rotations between keys take the
/// shorter way, so a change of 180 degrees or more in one angle would turn the other way
/// (yaw 0 to -200 would pan +160). `None` when every change is less than 180 degrees.
pub(super) fn short_way_turn(prev: [Option<f64>; 3], next: [Option<f64>; 3]) -> Option<String> {
    for (name, (a, b)) in ["yaw", "pitch", "roll"]
        .iter()
        .zip(prev.into_iter().zip(next))
    {
        let (Some(a), Some(b)) = (a, b) else {
            continue;
        };
        let change = b - a;
        if change.abs() >= 180.0 {
            let short = (change + 180.0).rem_euclid(360.0) - 180.0;
            return Some(format!(
                "{name} goes from {a} to {b} degrees since the previous key, a turn of {} \
                 degrees; a rotation between two keys takes the shorter way ({short:+} \
                 degrees), so keys must be less than 180 degrees apart: add a key between \
                 them (at {name} {})",
                change.abs(),
                a + change / 2.0
            ));
        }
    }
    None
}
