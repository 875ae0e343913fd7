//! Filtered lookups: what an output pixel sees, given its footprint on the sphere.
//!
//! [`Filter`] names the choices; [`Sampler`] holds a world prepared for one (a mip pyramid for
//! trilinear and EWA) and answers [`Sampler::sample`] for a [`Footprint`], and
//! [`Sampler::sample_swept`] for a footprint moving during the shutter. [`resample`] holds
//! the loops that fill a flat image or a cube, pixel by pixel, from a sampler.
//!
//! EWA follows Greene and Heckbert (1986), as pbrt does it: the output pixel's filter
//! ([`kernel`]: weight `exp(-2 r^2) - exp(-2)` over a disc of one pixel radius), mapped
//! through the Jacobian of the screen-to-texture mapping, is an ellipse in the texture; the
//! texels inside it are averaged with the kernel's weights from a table. Specifically here:
//! - the Jacobian is exact: the output projection's derivative (dual numbers) times the cube
//!   mapping's derivative, in the plane of the face that holds the footprint's centre;
//! - the ellipse may extend past the face's edges: texels beyond an edge are read through the
//!   neighbouring face (at the same mip level), so there is no seam;
//! - the minor axis is widened to at most `max_anisotropy` times shorter than the major axis,
//!   and the mip level is the one where the minor axis is about 1.4 to 2.8 texels at the
//!   default `lod_bias` of -0.5 (the next coarser level is blended in over the last tenth of
//!   each octave, `level_blend`), so the cost per pixel is bounded whatever the cube's
//!   resolution;
//! - a footprint wider than [`SPHERE_RADIUS`] radians (a pixel that sees much of the world)
//!   is not a plane ellipse at all: it is filtered over the whole sphere at a coarse level
//!   ([`sphere`]), each texel weighted by its solid angle and by the kernel of its angular
//!   offset.
//!
//! Module map: [`kernel`] the pixel filter; `axes` footprints as ellipses and the mip-level
//! rule; `ewa` the still kernel on one level; [`sphere`] whole-sphere filtering; [`swept`] the
//! motion-blur kernel; `sampler` the dispatch; [`resample`] the pixel loops.

mod axes;
mod ewa;
pub mod kernel;
pub mod resample;
mod sampler;
pub mod sphere;
pub mod swept;
pub mod texels;

use glam::DVec3;

pub use axes::footprint_lod;
pub use resample::{
    render_cube, render_cube_with, render_flat, render_flat_cached, render_flat_with,
    LensFootprints,
};
pub use sampler::{
    default_bake_edge, pyramid_edge, Sampler, FUNCTION_BAKE_EDGE, MAX_DEFAULT_BAKE_EDGE,
};
pub use sphere::SPHERE_RADIUS;

use crate::math::geom::FaceSet;
use crate::projection::DirJacobian;
use crate::world::Interp;

/// How a lookup reconstructs and filters a value.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Filter {
    /// The texel containing the footprint's centre.
    Nearest,
    /// Bilinear interpolation at the centre; ignores the footprint (aliases when minified).
    Bilinear,
    /// Bilinear on the two mip levels nearest the footprint's larger axis, blended.
    Trilinear,
    /// Elliptical weighted average over the footprint (the default).
    #[default]
    Ewa,
}

crate::named!(Filter {
    Nearest => "nearest": "the texel containing the footprint's centre",
    Bilinear => "bilinear": "bilinear interpolation at the centre (aliases when minified)",
    Trilinear => "trilinear": "bilinear on the two mip levels nearest the footprint's size",
    Ewa => "ewa": "elliptical weighted average over the footprint (the default)",
});

impl Filter {
    pub fn needs_pyramid(self) -> bool {
        matches!(self, Filter::Trilinear | Filter::Ewa)
    }

    /// The point lookup a filter that ignores footprints performs (`None` for the mip-mapped
    /// filters, which need a [`Sampler`]).
    pub fn point_interp(self) -> Option<Interp> {
        match self {
            Filter::Nearest => Some(Interp::Nearest),
            Filter::Bilinear => Some(Interp::Bilinear),
            Filter::Trilinear | Filter::Ewa => None,
        }
    }
}

/// Tuning of the filters' kernels; the defaults are the measured ones (the report's ablation
/// rows change one each).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct FilterOptions {
    /// Largest ratio of the EWA ellipse's axes; longer, thinner footprints are widened.
    pub max_anisotropy: f64,
    /// Added to the EWA mip level (in octaves): negative is sharper and slower, positive
    /// blurrier and faster.
    pub lod_bias: f64,
    /// The texel box (texels^2) taken off a kernel's squared semi-axes on a mip level
    /// ([`kernel::BOX_CORRECTION`]; -1 is pbrt's "+1 texel").
    pub box_correction: f64,
    /// The part of each octave of footprint size, at its coarse end, over which EWA blends
    /// the level the footprint falls in with the next coarser one (0 to 1): elsewhere it
    /// reads one level. 1 blends over the whole octave, as pbrt does; the narrow default keeps
    /// the answer continuous as a footprint grows into the next level, and sharp: a coarser
    /// level's texels blur more than the kernel asks (`worldproj report`'s ablation rows).
    pub level_blend: f64,
    /// Largest ratio of length to width of a swept (motion-blurred) region; longer ones are
    /// filtered on a coarser level.
    pub max_swept_anisotropy: f64,
}

impl Default for FilterOptions {
    fn default() -> Self {
        FilterOptions {
            max_anisotropy: 16.0,
            lod_bias: -0.5,
            box_correction: kernel::BOX_CORRECTION,
            level_blend: 0.1,
            max_swept_anisotropy: 32.0,
        }
    }
}

/// What a [`Sampler`] builds for the pyramid filters: planning's answer and the bake size.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct BuildOptions {
    /// Face edge of the cube a flat or function world is baked into; `None` takes
    /// [`default_bake_edge`].
    pub bake_size: Option<usize>,
    /// The faces a render can read (from planning, see [`crate::pipeline::plan`]); others are
    /// neither baked nor mip-mapped, and read as black.
    pub faces: FaceSet,
    /// The finest mip level a render can read (from planning): finer ones are not built.
    pub first_level: usize,
}

impl Default for BuildOptions {
    fn default() -> Self {
        BuildOptions {
            bake_size: None,
            faces: FaceSet::ALL,
            first_level: 0,
        }
    }
}

/// What one output pixel sees: the unit direction of its centre and how the direction changes
/// per output pixel along x and y.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Footprint {
    pub dir: DVec3,
    pub dx: DVec3,
    pub dy: DVec3,
}

impl Footprint {
    /// The footprint of a pixel that sees nothing (outside a fisheye's circle): it reads
    /// black.
    pub const NOWHERE: Footprint = Footprint {
        dir: DVec3::NAN,
        dx: DVec3::ZERO,
        dy: DVec3::ZERO,
    };

    /// The footprint of a pixel of `sx x sy` in image coordinates (1 / width, 1 / height),
    /// from the projection's Jacobian at its centre.
    #[inline]
    pub fn of_pixel(j: &DirJacobian, sx: f64, sy: f64) -> Footprint {
        Footprint {
            dir: j.dir,
            dx: j.d_du * sx,
            dy: j.d_dv * sy,
        }
    }
}
