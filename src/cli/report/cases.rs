//! The still cases of the report: views that stress the filters (a cube corner, grazing
//! footprints near a pole, a lat-long output, strong minification, a fisheye, an Omnimax
//! frame with an HDR sun, a real HDRI minified and at 1:1), each over a world whose truth the
//! reference knows.

use glam::{DMat3, DVec3};

use super::{look, persp, ReportOptions};
use worldproj::error::Result;
use worldproj::io::image_file::read_image;
use worldproj::projection::{Flat, Lens, LensModel, OmnimaxParams, View};
use worldproj::validation::worlds;
use worldproj::world::{DirFn, World};

/// What a case's reference integrates.
pub(super) enum Truth {
    /// An analytic world, exact at every direction.
    Analytic(DirFn),
    /// A world from a file (a real HDRI): the reference integrates its full-resolution cube.
    FullResolution(Box<World>),
    /// A lat-long image as it is given: every method reads it through the sampler's defaults
    /// (its own bake and planning), and the reference integrates the image itself.
    LatLong(Box<World>),
}

/// One view to render.
pub(super) struct Case {
    pub name: &'static str,
    pub truth: Truth,
    /// Face edge of the cube the world is baked into (not used by [`Truth::LatLong`], which
    /// the sampler bakes).
    pub cube: usize,
    pub view: View,
    pub width: usize,
    pub height: usize,
    /// Minified (many texels per pixel): judged against the step-2 minification goal.
    pub minified: bool,
}

/// The still cases, at full or quick sizes.
pub(super) fn cases(o: &ReportOptions) -> Result<Vec<Case>> {
    let q = o.quick;
    let s = |full: usize, quick: usize| if q { quick } else { full };
    let hdri = World::Flat {
        image: read_image(&o.hdri)?,
        view: View::new(Flat::Equirect, DMat3::IDENTITY),
    };
    // The corner (1, 1, 1) / sqrt 3 seen head on: yaw 135 degrees turns -Z towards +X +Z.
    let corner_yaw = 135.0f64;
    let corner_pitch = (1.0f64 / 3.0f64.sqrt()).asin().to_degrees();
    Ok(vec![
        Case {
            name: "forward",
            truth: Truth::Analytic(worlds::checker(s(512, 256))),
            cube: s(1024, 512),
            view: View::new(persp(60.0, 320, 180), look(10.0, 5.0)),
            width: s(320, 160),
            height: s(180, 90),
            minified: false,
        },
        Case {
            name: "cube corner",
            truth: Truth::Analytic(worlds::checker(s(512, 256))),
            cube: s(1024, 512),
            view: View::new(persp(60.0, 320, 180), look(corner_yaw, corner_pitch)),
            width: s(320, 160),
            height: s(180, 90),
            minified: false,
        },
        Case {
            name: "grazing, near the pole",
            truth: Truth::Analytic(worlds::checker(s(512, 256))),
            cube: s(1024, 512),
            // Wide angle, so footprints at the frame's sides are long and thin (eccentricity
            // over 10), with the pole and the checker's converging cells in view.
            view: View::new(persp(140.0, 320, 180), look(20.0, 60.0)),
            width: s(320, 160),
            height: s(180, 90),
            minified: false,
        },
        Case {
            // Every row of a lat-long frame spans 360 degrees: near the poles its pixels are
            // long and thin (eccentricity up to 1 / cos(latitude)), the anisotropic case.
            name: "lat-long output, poles",
            truth: Truth::Analytic(worlds::checker(s(512, 256))),
            cube: s(1024, 512),
            view: View::new(Flat::Equirect, look(0.0, 0.0)),
            width: s(320, 160),
            height: s(160, 80),
            minified: false,
        },
        Case {
            name: "minified 4096^2 -> 320x180",
            truth: Truth::Analytic(worlds::star_field(720, 0.0015, 11)),
            cube: s(4096, 1024),
            view: View::new(persp(60.0, 320, 180), look(-8.0, 3.0)),
            width: s(320, 160),
            height: s(180, 90),
            minified: true,
        },
        Case {
            name: "fisheye 180",
            truth: Truth::Analytic(worlds::sharp_horizon(0.3)),
            cube: s(1024, 512),
            view: View::new(
                Flat::Lens(Lens::fisheye(
                    LensModel::Equidistant,
                    std::f64::consts::PI,
                    1.0,
                )),
                look(0.0, 10.0),
            ),
            width: s(256, 128),
            height: s(256, 128),
            minified: false,
        },
        Case {
            name: "Omnimax frame",
            truth: Truth::Analytic(worlds::sun_over_dim_sky(DVec3::new(0.3, 0.5, -1.0))),
            cube: s(1024, 512),
            view: View::new(
                Flat::Lens(Lens::omnimax(OmnimaxParams::default())),
                look(0.0, 0.0),
            ),
            width: s(334, 167),
            height: s(250, 125),
            minified: false,
        },
        Case {
            // About one source pixel per output pixel (0.31 against 0.35 degrees): the view of
            // a shot over a lat-long HDRI, which the default bake must keep sharp.
            name: "real HDRI 1:1, lat-long world",
            truth: Truth::LatLong(Box::new(hdri.clone())),
            cube: 0,
            view: View::new(persp(60.0, 192, 108), look(50.0, 0.0)),
            width: 192,
            height: 108,
            minified: false,
        },
        Case {
            name: "real HDRI, minified",
            truth: Truth::FullResolution(Box::new(hdri)),
            cube: 256,
            view: View::new(persp(120.0, 192, 108), look(-30.0, -10.0)),
            width: s(192, 96),
            height: s(108, 54),
            minified: true,
        },
    ])
}
