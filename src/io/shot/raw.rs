//! The raw shot-file structures, exactly as written in RON (serde; unknown fields refused).

use serde::Deserialize;

use super::ranges::{Finite, FovDeg, ShutterDeg};
use crate::filter::Filter;
use crate::io::image_file::{ExrCompression, Tonemap};
use crate::io::layout::{CubeLayout, FaceConvention};
use crate::named::Ident;
use crate::pipeline::camera::RotationInterp;
use crate::pipeline::motion::ShutterCurve;
use crate::projection::kind::{self, Projection};
use crate::projection::{LensModel, LensOption, ProjectionKind};
use crate::shading::diffuse_keys::KeyInterp;
use crate::world::sky::Sky;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Shot {
    pub name: String,
    pub world: World,
    pub camera: Camera,
    /// Output width and height in pixels.
    pub resolution: (u32, u32),
    /// First and last frame, inclusive.
    pub frames: (i64, i64),
    /// Output file pattern with `{shot}` and `{frame}` / `{frame:04}`.
    pub output: String,
    #[serde(default)]
    pub preview: Option<Preview>,
    #[serde(default)]
    pub filter: Filter,
    /// Face edge of the cube a flat world is baked into for trilinear and EWA.
    #[serde(default)]
    pub bake_size: Option<u32>,
    /// Motion blur: frames are filtered over the shutter.
    #[serde(default)]
    pub shutter: Option<Shutter>,
    /// How EXR frames are stored.
    #[serde(default)]
    pub exr: Option<Exr>,
    /// Near objects, rendered each frame and composited over the world.
    #[serde(default)]
    pub objects: Vec<Object>,
    /// Lights, for the highlights of the materials that show them.
    #[serde(default)]
    pub lights: Vec<Light>,
    /// Diffuse maps at key frames every N frames, interpolated between.
    #[serde(default)]
    pub diffuse: Option<Diffuse>,
    /// How far light paths go between near objects.
    #[serde(default)]
    pub light_paths: Option<LightPaths>,
}

/// `light_paths: (bounces: 2, occlusion: true)`, either field left out for its default.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LightPaths {
    #[serde(default)]
    pub bounces: Option<u32>,
    #[serde(default)]
    pub occlusion: Option<bool>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Diffuse {
    pub every: u32,
    #[serde(default)]
    pub interpolate: KeyInterp,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Object {
    pub name: String,
    pub shape: Shape,
    pub material: Material,
    pub keys: Vec<ObjectKey>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum Shape {
    Sphere {
        radius: Finite,
    },
    /// A model file (OBJ, glTF, GLB), relative to the shot file.
    Mesh {
        path: String,
    },
    /// Extent along the object's X and Z.
    Plane {
        size: (Finite, Finite),
    },
}

/// A material, as its own module reads it ([`crate::shading::MaterialSchema`]).
pub use crate::shading::MaterialSchema as Material;

/// A light for highlights.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum Light {
    Point {
        position: (Finite, Finite, Finite),
        #[serde(default)]
        colour: Option<(Finite, Finite, Finite)>,
        intensity: Finite,
    },
    Directional {
        direction: (Finite, Finite, Finite),
        #[serde(default)]
        colour: Option<(Finite, Finite, Finite)>,
        intensity: Finite,
    },
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObjectKey {
    pub frame: Finite,
    #[serde(default)]
    pub position: Option<(Finite, Finite, Finite)>,
    #[serde(default)]
    pub yaw: Option<Finite>,
    #[serde(default)]
    pub pitch: Option<Finite>,
    #[serde(default)]
    pub roll: Option<Finite>,
    #[serde(default)]
    pub scale: Option<Scale>,
}

/// A uniform scale or one per axis.
#[derive(Debug, Deserialize)]
#[serde(untagged)]
pub enum Scale {
    Uniform(Finite),
    Axes((Finite, Finite, Finite)),
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum World {
    /// A world-projection file; the path is relative to the shot file.
    File {
        path: String,
        #[serde(default)]
        projection: Option<ProjectionKind>,
        #[serde(default)]
        layout: Option<CubeLayout>,
        #[serde(default)]
        faces: FaceConvention,
        #[serde(default)]
        below_horizon: Option<BelowHorizonRaw>,
    },
    /// The built-in procedural sky.
    Sky(#[serde(default)] Sky),
    /// A world rendered from models into a cube from a centre point.
    Scene {
        objects: Vec<Object>,
        /// What the scene's rays see past its objects: a `File` or a `Sky`.
        sky: Box<World>,
        #[serde(default)]
        centre: Option<(Finite, Finite, Finite)>,
        #[serde(default)]
        follow: Option<String>,
        /// Face edge of the cube.
        size: u32,
        /// Re-render the world every N frames when it changes.
        #[serde(default)]
        every: Option<u32>,
        /// Objects nearer the centre than this are rendered each frame from their models
        /// instead of being seen in the world behind the frame.
        #[serde(default)]
        far_beyond: Option<Finite>,
    },
}

#[derive(Debug, Deserialize)]
pub enum BelowHorizonRaw {
    #[serde(rename = "error")]
    Error,
    #[serde(rename = "extend")]
    Extend,
    Constant(f32, f32, f32),
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Camera {
    pub lens: Lens,
    pub keys: Vec<Key>,
    #[serde(default)]
    pub rotation: RotationInterp,
}

/// A camera's lens as written, `Perspective(fov: 60)`: a projection's camera form and the
/// options given, read through the projection's description ([`crate::projection::kind`])
/// with the errors a derived enum of struct variants has.
#[derive(Debug)]
pub struct Lens {
    pub kind: ProjectionKind,
    pub given: GivenOptions,
}

/// The lens options a shot gives (the rest take their defaults when resolved).
#[derive(Debug, Default)]
pub struct GivenOptions {
    pub model: Option<LensModel>,
    /// Degrees.
    pub fov: Option<FovDeg>,
    /// Degrees.
    pub max_lat: Option<Finite>,
    pub shift: Option<(f64, f64)>,
    /// Degrees.
    pub tilt: Option<Finite>,
}

impl<'de> Deserialize<'de> for Lens {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        use serde::de::{self, EnumAccess, VariantAccess, Visitor};
        struct Lenses;
        impl<'de> Visitor<'de> for Lenses {
            type Value = Lens;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a lens")
            }
            fn visit_enum<A: EnumAccess<'de>>(self, data: A) -> Result<Lens, A::Error> {
                let (Ident(name), fields) = data.variant::<Ident>()?;
                let p = kind::camera_lens(&name)
                    .ok_or_else(|| de::Error::unknown_variant(&name, kind::CAMERA_LENSES))?;
                let camera = p.camera.expect("camera_lens finds camera lenses");
                let given = if camera.fields.is_empty() {
                    fields.unit_variant()?;
                    GivenOptions::default()
                } else {
                    fields.struct_variant(camera.fields, Options(p))?
                };
                Ok(Lens {
                    kind: p.kind,
                    given,
                })
            }
        }
        d.deserialize_enum("Lens", kind::CAMERA_LENSES, Lenses)
    }
}

/// A lens's `(field: value, ...)`: the fields its projection reads, each once, the required
/// ones present.
struct Options(&'static Projection);

impl<'de> serde::de::Visitor<'de> for Options {
    type Value = GivenOptions;

    fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        write!(f, "the options of a {} lens", self.0.name)
    }

    fn visit_map<M: serde::de::MapAccess<'de>>(self, mut map: M) -> Result<GivenOptions, M::Error> {
        use serde::de::Error;
        let camera = self.0.camera.expect("only camera lenses are read");
        let mut given = GivenOptions::default();
        let mut seen: Vec<LensOption> = vec![];
        while let Some(Ident(key)) = map.next_key::<Ident>()? {
            let Some(&option) = self.0.options.iter().find(|o| o.field() == key) else {
                return Err(M::Error::unknown_field(&key, camera.fields));
            };
            if seen.contains(&option) {
                return Err(M::Error::duplicate_field(option.field()));
            }
            seen.push(option);
            match option {
                LensOption::Model => given.model = Some(map.next_value()?),
                LensOption::Fov => given.fov = Some(map.next_value()?),
                LensOption::MaxLat => given.max_lat = Some(map.next_value()?),
                LensOption::Shift => given.shift = Some(map.next_value()?),
                LensOption::Tilt => given.tilt = Some(map.next_value()?),
            }
        }
        if let Some(missing) = camera.required.iter().find(|r| !seen.contains(r)) {
            return Err(M::Error::missing_field(missing.field()));
        }
        Ok(given)
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Key {
    pub frame: Finite,
    #[serde(default)]
    pub position: Option<(Finite, Finite, Finite)>,
    #[serde(default)]
    pub yaw: Option<Finite>,
    #[serde(default)]
    pub pitch: Option<Finite>,
    #[serde(default)]
    pub roll: Option<Finite>,
    /// A point to look at (overrides yaw and pitch; roll still applies).
    #[serde(default)]
    pub look_at: Option<(Finite, Finite, Finite)>,
    #[serde(default)]
    pub fov: Option<FovDeg>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Exr {
    #[serde(default)]
    pub compression: Option<ExrCompression>,
    #[serde(default)]
    pub half: Option<bool>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Preview {
    /// PNG pattern, like `output`.
    pub output: String,
    #[serde(default)]
    pub tonemap: Tonemap,
    #[serde(default)]
    pub exposure: Finite,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Shutter {
    /// Shutter angle in degrees (180 = open for half the frame interval), centred on the
    /// frame's time.
    #[serde(default = "half_open")]
    pub angle: ShutterDeg,
    /// Or the open and close times, in frames relative to the frame (e.g. (0, 0.5)).
    #[serde(default)]
    pub interval: Option<(Finite, Finite)>,
    #[serde(default)]
    pub curve: ShutterCurve,
    /// Largest ratio of length to width of a pixel's swept region (EWA); longer ones are
    /// filtered on a coarser level: lower is faster and blurrier across the motion.
    #[serde(default)]
    pub max_anisotropy: Option<Finite>,
}

fn half_open() -> ShutterDeg {
    ShutterDeg(180.0)
}
