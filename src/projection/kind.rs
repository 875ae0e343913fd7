//! Every projection users name, described once.
//!
//! [`PROJECTIONS`] holds one [`Projection`] per [`ProjectionKind`]: its name and help, the
//! options it reads, its name as a shot camera's lens, the shape of its images and how its
//! [`Flat`] is made (and checked) from the options. The command line (`convert --to`, its
//! flags' checks, default sizes), the shot parser (`camera: (lens: Perspective(fov: 60))`) and
//! `io::spec` (worlds read from files) all read this table; none keeps a list of its own.
//!
//! Adding a projection is a row here and, where it is not a lens of [`LensModel`]'s kind, its
//! pair of functions in [`Flat`].

use glam::DVec2;

use super::{Flat, Lens, LensModel, Mercator, OmnimaxParams};
use crate::error::{Error, Result};
use crate::named::{Choice, Named};

/// The projections users name (`convert --to`, a world's `projection:`), in the order help
/// lists them.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum ProjectionKind {
    Equirect,
    Mercator,
    Cube,
    HalfCube,
    Perspective,
    Fisheye,
    Dome,
    Omnimax,
}

/// An option a projection may read: one field of [`LensOptions`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LensOption {
    Model,
    Fov,
    MaxLat,
    Shift,
    Tilt,
}

impl LensOption {
    /// Its field in a shot camera's lens (`Fisheye(model: equisolid, fov: 180)`).
    pub fn field(self) -> &'static str {
        match self {
            LensOption::Model => "model",
            LensOption::Fov => "fov",
            LensOption::MaxLat => "max_lat",
            LensOption::Shift => "shift",
            LensOption::Tilt => "tilt",
        }
    }
}

/// Lens and map options, in degrees; each projection reads those its [`Projection::options`]
/// names and ignores the rest.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct LensOptions {
    /// Fisheye model; only used by `fisheye`.
    pub model: LensModel,
    /// Full field of view in degrees: horizontal for perspective, across the image circle for
    /// fisheye. `None` takes 90 (perspective) or 180 (fisheye).
    pub fov: Option<f64>,
    /// Mercator cut-off latitude in degrees.
    pub max_lat: f64,
    /// Perspective lens shift in fractions of the frame (x right, y up).
    pub shift: DVec2,
    /// Omnimax dome tilt in degrees.
    pub tilt: f64,
}

impl Default for LensOptions {
    fn default() -> Self {
        LensOptions {
            model: LensModel::Equidistant,
            fov: None,
            max_lat: Mercator::square().max_lat.to_degrees(),
            shift: DVec2::ZERO,
            tilt: OmnimaxParams::default().tilt.to_degrees(),
        }
    }
}

/// The shape of a projection's images.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Shape {
    /// Cube faces, sized by a face edge (`--size`); `half` keeps only the upper half.
    Cube { half: bool },
    /// A map of the whole sphere, by default as wide as the world's own lat-long.
    Map,
    /// A lens's frame, 1024 pixels wide by default. Given one side, the other follows the
    /// projection made at `aspect` (width / height); `fixed`: the lens draws its own frame
    /// (a dome master, the Omnimax film frame) and refuses any other shape.
    Frame { aspect: f64, fixed: bool },
}

/// A projection as a shot camera's lens: `Perspective(fov: 60, shift: (0, 0.1))`.
#[derive(Clone, Copy, Debug)]
pub struct CameraLens {
    /// The variant's name in the shot file.
    pub name: &'static str,
    /// Its fields: the [`Projection::options`]' [`LensOption::field`]s, in the same order
    /// (a test holds them equal); empty for a unit variant (`Dome`).
    pub fields: &'static [&'static str],
    /// The options a shot must give.
    pub required: &'static [LensOption],
}

/// Why options do not make a projection: the option at fault (if one is) and the reason.
#[derive(Clone, Debug, PartialEq)]
pub struct Refusal {
    pub option: Option<LensOption>,
    pub message: String,
}

/// How a projection's [`Flat`] is made from options at an aspect (width / height), checked.
type Make = fn(&LensOptions, f64) -> std::result::Result<Flat, Refusal>;

/// One projection, described once.
#[derive(Clone, Copy, Debug)]
pub struct Projection {
    pub kind: ProjectionKind,
    /// The name users write (`convert --to`, a world's `projection:`).
    pub name: &'static str,
    pub help: &'static str,
    /// The options it reads.
    pub options: &'static [LensOption],
    /// Its form as a shot camera's lens; `None`: a shot camera cannot use it.
    pub camera: Option<CameraLens>,
    pub shape: Shape,
    /// The flat projection for these options at this aspect, checked; `None` for cubes.
    make: Option<Make>,
}

/// Every projection, in [`ProjectionKind`]'s order (a test holds it).
pub const PROJECTIONS: &[Projection] = &[
    Projection {
        kind: ProjectionKind::Equirect,
        name: "equirect",
        help: "latitude-longitude (the paper's \"Mercator\")",
        options: &[],
        camera: None,
        shape: Shape::Map,
        make: Some(|_, _| Ok(Flat::Equirect)),
    },
    Projection {
        kind: ProjectionKind::Mercator,
        name: "mercator",
        help: "true conformal Mercator with a latitude cut-off",
        options: &[LensOption::MaxLat],
        camera: None,
        shape: Shape::Map,
        make: Some(mercator),
    },
    Projection {
        kind: ProjectionKind::Cube,
        name: "cube",
        help: "cube projection (six faces)",
        options: &[],
        camera: None,
        shape: Shape::Cube { half: false },
        make: None,
    },
    Projection {
        kind: ProjectionKind::HalfCube,
        name: "half-cube",
        help: "the upper half of a cube, for skies",
        options: &[],
        camera: None,
        shape: Shape::Cube { half: true },
        make: None,
    },
    Projection {
        kind: ProjectionKind::Perspective,
        name: "perspective",
        help: "pinhole camera",
        options: &[LensOption::Fov, LensOption::Shift],
        camera: Some(CameraLens {
            name: "Perspective",
            fields: &["fov", "shift"],
            required: &[LensOption::Fov],
        }),
        shape: Shape::Frame {
            aspect: 16.0 / 9.0,
            fixed: false,
        },
        make: Some(perspective),
    },
    Projection {
        kind: ProjectionKind::Fisheye,
        name: "fisheye",
        help: "circular fisheye (see --lens)",
        options: &[LensOption::Model, LensOption::Fov],
        camera: Some(CameraLens {
            name: "Fisheye",
            fields: &["model", "fov"],
            required: &[LensOption::Fov],
        }),
        shape: Shape::Frame {
            aspect: 1.0,
            fixed: false,
        },
        make: Some(fisheye),
    },
    Projection {
        kind: ProjectionKind::Dome,
        name: "dome",
        help: "180-degree dome master, zenith at the centre, forward at the bottom",
        options: &[],
        camera: Some(CameraLens {
            name: "Dome",
            fields: &[],
            required: &[],
        }),
        shape: Shape::Frame {
            aspect: 1.0,
            fixed: true,
        },
        make: Some(|_, _| Ok(Flat::Lens(Lens::dome()))),
    },
    Projection {
        kind: ProjectionKind::Omnimax,
        name: "omnimax",
        help: "Omnimax film frame",
        options: &[LensOption::Tilt],
        camera: Some(CameraLens {
            name: "Omnimax",
            fields: &["tilt"],
            required: &[],
        }),
        shape: Shape::Frame {
            aspect: 1.0,
            fixed: true,
        },
        make: Some(omnimax),
    },
];

fn mercator(o: &LensOptions, _aspect: f64) -> std::result::Result<Flat, Refusal> {
    if !(o.max_lat > 0.0 && o.max_lat < 90.0) {
        return Err(refusal(
            LensOption::MaxLat,
            format!(
                "Mercator cut-off latitude must be in (0, 90) degrees, got {}",
                o.max_lat
            ),
        ));
    }
    Ok(Flat::Mercator(Mercator {
        max_lat: o.max_lat.to_radians(),
    }))
}

fn perspective(o: &LensOptions, aspect: f64) -> std::result::Result<Flat, Refusal> {
    let f = o.fov.unwrap_or(90.0);
    if !(f > 0.0 && f < 180.0) {
        return Err(refusal(
            LensOption::Fov,
            format!("a perspective fov must be in (0, 180) degrees, got {f}"),
        ));
    }
    Ok(Flat::Lens(Lens::perspective(
        f.to_radians(),
        aspect,
        o.shift,
    )))
}

fn fisheye(o: &LensOptions, aspect: f64) -> std::result::Result<Flat, Refusal> {
    let f = o.fov.unwrap_or(180.0);
    if !o.model.accepts_fov(f.to_radians()) {
        let max = o.model.max_fov().to_degrees();
        let close = if o.model.accepts_fov(o.model.max_fov()) {
            ']'
        } else {
            ')'
        };
        return Err(refusal(
            LensOption::Fov,
            format!(
                "a fisheye fov must be in (0, {max}{close} degrees with the {} model, got {f}",
                o.model.name()
            ),
        ));
    }
    Ok(Flat::Lens(Lens::fisheye(o.model, f.to_radians(), aspect)))
}

fn omnimax(o: &LensOptions, _aspect: f64) -> std::result::Result<Flat, Refusal> {
    Ok(Flat::Lens(Lens::omnimax(OmnimaxParams {
        tilt: o.tilt.to_radians(),
        ..OmnimaxParams::default()
    })))
}

fn refusal(option: LensOption, message: String) -> Refusal {
    Refusal {
        option: Some(option),
        message,
    }
}

impl ProjectionKind {
    /// Its description.
    pub fn projection(self) -> &'static Projection {
        &PROJECTIONS[self as usize]
    }

    pub fn is_cube(self) -> bool {
        matches!(self.projection().shape, Shape::Cube { .. })
    }

    /// Whether it reads `option`.
    pub fn reads(self, option: LensOption) -> bool {
        self.projection().options.contains(&option)
    }

    /// The flat projection for `kind` with options `o`, drawn at `aspect` (width / height)
    /// where the projection lets the frame shape vary; refused (with the option at fault)
    /// where the options do not make one.
    pub fn try_flat(self, o: &LensOptions, aspect: f64) -> std::result::Result<Flat, Refusal> {
        if !aspect.is_finite() || aspect <= 0.0 {
            return Err(Refusal {
                option: None,
                message: format!("aspect ratio {aspect} is not positive"),
            });
        }
        match self.projection().make {
            Some(make) => make(o, aspect),
            None => Err(Refusal {
                option: None,
                message: "a cube is not a flat projection".into(),
            }),
        }
    }

    /// [`ProjectionKind::try_flat`], its refusal an [`Error`].
    pub fn flat(self, o: &LensOptions, aspect: f64) -> Result<Flat> {
        self.try_flat(o, aspect)
            .map_err(|r| Error::invalid(r.message))
    }
}

/// The projection a shot camera's lens names (`Perspective`), if one does.
pub fn camera_lens(name: &str) -> Option<&'static Projection> {
    PROJECTIONS
        .iter()
        .find(|p| p.camera.is_some_and(|c| c.name == name))
}

const CAMERA_COUNT: usize = {
    let mut n = 0;
    let mut i = 0;
    while i < PROJECTIONS.len() {
        if PROJECTIONS[i].camera.is_some() {
            n += 1;
        }
        i += 1;
    }
    n
};

/// The lenses' names in shot files, in [`PROJECTIONS`]' order.
pub const CAMERA_LENSES: &[&str] = &{
    let mut names = [""; CAMERA_COUNT];
    let (mut i, mut n) = (0, 0);
    while i < PROJECTIONS.len() {
        if let Some(c) = PROJECTIONS[i].camera {
            names[n] = c.name;
            n += 1;
        }
        i += 1;
    }
    names
};

impl Named for ProjectionKind {
    const CHOICES: &'static [Choice<Self>] = &{
        let mut out = [Choice {
            name: "",
            value: ProjectionKind::Equirect,
            help: "",
        }; PROJECTIONS.len()];
        let mut i = 0;
        while i < PROJECTIONS.len() {
            let p = &PROJECTIONS[i];
            out[i] = Choice {
                name: p.name,
                value: p.kind,
                help: p.help,
            };
            i += 1;
        }
        out
    };
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_table_is_in_kind_order_and_each_kind_once() {
        for (i, p) in PROJECTIONS.iter().enumerate() {
            assert_eq!(p.kind as usize, i, "{}", p.name);
            assert!(std::ptr::eq(p.kind.projection(), p));
        }
        assert_eq!(PROJECTIONS.len(), ProjectionKind::Omnimax as usize + 1);
    }

    #[test]
    fn camera_fields_are_the_options_in_order() {
        for p in PROJECTIONS {
            if let Some(c) = p.camera {
                let fields: Vec<&str> = p.options.iter().map(|o| o.field()).collect();
                assert_eq!(c.fields, &fields[..], "{}", p.name);
                assert!(
                    c.required.iter().all(|r| p.options.contains(r)),
                    "{}",
                    p.name
                );
                assert_eq!(camera_lens(c.name).map(|q| q.kind), Some(p.kind));
            }
        }
        assert_eq!(CAMERA_LENSES, ["Perspective", "Fisheye", "Dome", "Omnimax"]);
    }

    #[test]
    fn cubes_have_no_flat_and_the_rest_do_with_default_options() {
        for p in PROJECTIONS {
            let flat = p.kind.try_flat(&LensOptions::default(), 1.5);
            assert_eq!(flat.is_err(), p.kind.is_cube(), "{}", p.name);
        }
    }

    /// The fov bounds of each lens model, at and just inside the bounds, from the models'
    /// own formulas: r(theta) defined, finite and increasing up to fov / 2.
    #[test]
    fn fisheye_fov_bounds_follow_the_model() {
        for &(model, max, inclusive) in &[
            (LensModel::Rectilinear, 180.0, false),
            (LensModel::Equidistant, 360.0, true),
            (LensModel::Equisolid, 360.0, true),
            (LensModel::Stereographic, 360.0, false),
            (LensModel::Orthographic, 180.0, true),
        ] {
            let o = |fov: f64| LensOptions {
                model,
                fov: Some(fov),
                ..LensOptions::default()
            };
            let kind = ProjectionKind::Fisheye;
            assert!(kind.try_flat(&o(max - 1e-9), 1.0).is_ok(), "{model:?}");
            assert_eq!(kind.try_flat(&o(max), 1.0).is_ok(), inclusive, "{model:?}");
            let r = kind.try_flat(&o(max + 1.0), 1.0).unwrap_err();
            assert_eq!(r.option, Some(LensOption::Fov));
            let close = if inclusive { ']' } else { ')' };
            assert!(
                r.message.contains(&format!("(0, {max}{close}")),
                "{model:?}: {}",
                r.message
            );
            assert!(kind.try_flat(&o(0.0), 1.0).is_err());
        }
    }
}
