//! Filtered lookups: what an output pixel sees, given its footprint on the sphere.
//!
//! [`Filter`] names the choices; [`Sampler`] holds a world prepared for one (a mip pyramid for
//! trilinear and EWA) and answers [`Sampler::sample`] for a [`Footprint`].
//!
//! EWA follows Greene and Heckbert (1986), as pbrt does it: the output pixel's Gaussian filter
//! (weight `exp(-2 r^2) - exp(-2)` over a disc of one pixel radius), mapped through the
//! Jacobian of the screen-to-texture mapping, is an ellipse in the texture; the texels inside
//! it are averaged with Gaussian weights from a table. Specifically here:
//! - the Jacobian is exact: the output projection's derivative (dual numbers) times the cube
//!   mapping's derivative, in the plane of the face that holds the footprint's centre;
//! - the ellipse may extend past the face's edges: texels beyond an edge are read through the
//!   neighbouring face (at the same mip level), so there is no seam;
//! - the minor axis is widened to at most `max_anisotropy` times shorter than the major axis,
//!   and the mip level is the one where the minor axis is about one texel (two levels are
//!   blended), so the cost per pixel is bounded whatever the cube's resolution;
//! - a footprint wider than `SPHERE_RADIUS` radians (a pixel that sees much of the world) is
//!   not a plane ellipse at all: it is filtered over the whole sphere at a coarse level, each
//!   texel weighted by its solid angle and by the Gaussian of its angular offset.

use std::sync::OnceLock;

use glam::{DVec2, DVec3, Vec3};

use crate::cubemap::{BelowHorizon, CubeMap};
use crate::geom::{CubeFace, FaceUv};
use crate::mip::{plane_solid_angle, MipCube};
use crate::projection::cube::dir_from_face_uv;
use crate::world::World;

/// How a lookup reconstructs and filters a value.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Deserialize, clap::ValueEnum)]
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

impl Filter {
    pub fn needs_pyramid(self) -> bool {
        matches!(self, Filter::Trilinear | Filter::Ewa)
    }
}

/// Tuning of the filters; the defaults are the measured ones (see the report).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FilterOptions {
    /// Largest ratio of the EWA ellipse's axes; longer, thinner footprints are widened.
    pub max_anisotropy: f64,
    /// Added to the EWA mip level (in octaves): negative is sharper and slower, positive
    /// blurrier and faster.
    pub lod_bias: f64,
    /// Face edge of the cube a non-cube world is baked into for trilinear / EWA; `None` picks
    /// the input's resolution (1024 for a function of direction).
    pub bake_size: Option<usize>,
    /// The faces a render can read (from planning, see [`crate::plan`]); others are neither
    /// baked nor mip-mapped, and read as black. All six by default.
    pub faces: [bool; 6],
    /// Largest ratio of length to width of a swept (motion-blurred) region; longer ones are
    /// filtered on a coarser level.
    pub max_swept_anisotropy: f64,
}

impl Default for FilterOptions {
    fn default() -> Self {
        FilterOptions {
            max_anisotropy: 16.0,
            lod_bias: -0.5,
            bake_size: None,
            faces: [true; 6],
            max_swept_anisotropy: 32.0,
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

/// Beyond this angular semi-axis (radians) a footprint is filtered over the whole sphere.
pub const SPHERE_RADIUS: f64 = 0.35;

/// Largest face edge of the level used for whole-sphere footprints.
const SPHERE_MAX_EDGE: usize = 16;

/// The variance along any axis of the EWA kernel `exp(-2 r^2) - exp(-2)` over the unit disc,
/// per unit squared semi-axis (`tests` checks it by quadrature). It converts between an
/// ellipse's semi-axes and the variance of the blur it applies.
pub const KERNEL_VARIANCE: f64 = 0.136_08;

/// `exp(-2)`: the EWA kernel's value at the disc's rim, which it subtracts.
const KERNEL_FLOOR: f64 = 0.135_335_283_236_612_7;

/// Gaussian weights `exp(-a r^2) - exp(-a)`, a = 2, tabulated over r^2 in [0, 1).
fn gaussian_table() -> &'static [f32; 256] {
    static T: OnceLock<[f32; 256]> = OnceLock::new();
    T.get_or_init(|| {
        std::array::from_fn(|i| {
            let r2 = (i as f64 + 0.5) / 256.0;
            ((-2.0 * r2).exp() - (-2.0f64).exp()) as f32
        })
    })
}

#[inline]
fn gaussian(r2: f64) -> f32 {
    gaussian_table()[((r2 * 256.0) as usize).min(255)]
}

/// An ellipse by its axes: `(c, s)` is the unit major axis, `major >= minor > 0` the semi-axes.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Axes {
    c: f64,
    s: f64,
    major: f64,
    minor: f64,
}

impl Axes {
    /// The image of the unit disc under the 2x2 matrix [[a, b], [c, d]] (columns: the images of
    /// the screen x and y steps), widened to at most `max_aniso`. `None` for NaN input.
    fn of_matrix(a: f64, b: f64, c: f64, d: f64, max_aniso: f64) -> Option<Axes> {
        if !(a.is_finite() && b.is_finite() && c.is_finite() && d.is_finite()) {
            return None;
        }
        // S = M M^T, symmetric: [[p, q], [q, r]].
        let (l1, l2, c, s) = sym2_eigen(a * a + b * b, a * c + b * d, c * c + d * d);
        let major = l1.sqrt();
        let minor = l2.sqrt().max(major / max_aniso);
        Some(Axes { c, s, major, minor })
    }

    /// Quadratic-form coefficients, for r^2 = A x^2 + B x y + C y^2, of the kernel to run on a
    /// mip level whose texels are `scale` level-0 texels wide.
    ///
    /// Variance-matched, not pbrt's "+1": a level's texels are already box averages (1/12
    /// texel^2 of variance per axis), so the squared semi-axis is reduced by a third of a
    /// texel^2 to keep the total blur close to the pixel filter's, and held at no less than 1
    /// texel so the discrete weights stay smooth. A third is the measured choice: the exact
    /// match for this kernel, 1 / (12 KERNEL_VARIANCE) = 0.61, is sharper and measured
    /// slightly worse on five of the report's eight views (2026-12-13).
    fn quadratic(&self, scale: f64) -> (f64, f64, f64) {
        let box_semi2 = 1.0 / 3.0;
        let m2 = ((self.major * scale).powi(2) - box_semi2).max(1.0);
        let n2 = ((self.minor * scale).powi(2) - box_semi2).max(1.0);
        let (c, s) = (self.c, self.s);
        let a = c * c / m2 + s * s / n2;
        let cc = s * s / m2 + c * c / n2;
        let b = 2.0 * c * s * (1.0 / m2 - 1.0 / n2);
        (a, b, cc)
    }
}

/// Eigen-decomposition of the symmetric 2x2 matrix [[p, q], [q, r]]: the eigenvalues
/// `l1 >= l2 >= 0` and the unit eigenvector `(c, s)` of `l1`, taken as (l1 - r, q) or
/// (q, l1 - p), whichever is the better conditioned (no trigonometry in per-pixel paths).
pub(crate) fn sym2_eigen(p: f64, q: f64, r: f64) -> (f64, f64, f64, f64) {
    let mean = 0.5 * (p + r);
    let disc = (0.25 * (p - r) * (p - r) + q * q).sqrt();
    let (l1, l2) = (mean + disc, (mean - disc).max(0.0));
    let (vx, vy) = if p >= r { (l1 - r, q) } else { (q, l1 - p) };
    let len = (vx * vx + vy * vy).sqrt();
    let (c, s) = if len > 1e-300 {
        (vx / len, vy / len)
    } else {
        (1.0, 0.0)
    };
    (l1, l2, c, s)
}

/// A texel of a coarse level, for whole-sphere filtering.
#[derive(Clone, Copy, Debug)]
struct SphereTexel {
    dir: DVec3,
    omega: f64,
    face: CubeFace,
    x: usize,
    y: usize,
}

/// A world prepared for one filter.
pub struct Sampler {
    /// The world; for trilinear and EWA always a [`World::Pyramid`].
    world: World,
    filter: Filter,
    opts: FilterOptions,
    /// Texel tables of the levels small enough for whole-sphere filtering.
    sphere: Vec<(usize, Vec<SphereTexel>)>,
    /// `2^lod_bias`.
    lod_scale: f64,
}

impl Sampler {
    /// Prepares `world` for `filter`: trilinear and EWA turn it into a mip pyramid (a cube
    /// moves into the pyramid's level 0; a flat or function world is baked into a cube first,
    /// at the input's resolution unless [`FilterOptions::bake_size`] says otherwise; a loaded
    /// pyramid is used as it is).
    pub fn new(world: World, filter: Filter, opts: FilterOptions) -> crate::error::Result<Sampler> {
        if !filter.needs_pyramid() {
            return Ok(Sampler {
                world,
                filter,
                opts,
                sphere: vec![],
                lod_scale: opts.lod_bias.exp2(),
            });
        }
        let (mip, below) = match world {
            World::Pyramid { mip, below } => (*mip, below),
            World::Cube { cube, below } => (MipCube::build_faces(cube, opts.faces), below),
            World::Flat { ref image, .. } => {
                let n = opts
                    .bake_size
                    .unwrap_or((image.width.max(2 * image.height) / 4).max(2));
                (
                    MipCube::build_faces(bake(&world, n, opts.faces)?, opts.faces),
                    BelowHorizon::Error,
                )
            }
            World::Function(_) => {
                let cube = bake(&world, opts.bake_size.unwrap_or(1024), opts.faces)?;
                (MipCube::build_faces(cube, opts.faces), BelowHorizon::Error)
            }
        };
        let sphere = mip
            .levels
            .iter()
            .enumerate()
            .filter(|(_, l)| l.size <= SPHERE_MAX_EDGE)
            .map(|(k, l)| (k, sphere_texels(l)))
            .collect();
        Ok(Sampler {
            world: World::Pyramid {
                mip: Box::new(mip),
                below,
            },
            filter,
            opts,
            sphere,
            lod_scale: opts.lod_bias.exp2(),
        })
    }

    pub fn world(&self) -> &World {
        &self.world
    }

    pub fn filter(&self) -> Filter {
        self.filter
    }

    /// The mip pyramid, when the filter uses one.
    pub fn pyramid(&self) -> Option<&MipCube> {
        match &self.world {
            World::Pyramid { mip, .. } if self.filter.needs_pyramid() => Some(mip),
            _ => None,
        }
    }

    /// The filtered value seen by a pixel with footprint `fp`; `None` only where a half-cube's
    /// policy refuses a look below its horizon.
    pub fn sample(&self, fp: &Footprint) -> Option<Vec3> {
        let (World::Pyramid { mip, below }, true) = (&self.world, self.filter.needs_pyramid())
        else {
            return self.world.sample(fp.dir, self.filter);
        };
        let base = mip.base();
        let p = match base.locate(fp.dir, *below)? {
            Err(c) => return Some(c),
            Ok(p) => p,
        };
        Some(match self.filter {
            Filter::Trilinear => self.trilinear(mip, p, fp),
            _ => self.ewa(mip, p, fp),
        })
    }

    /// The footprint's ellipse in level-0 texels of the face holding `p`.
    fn texel_axes(&self, mip: &MipCube, p: FaceUv, fp: &Footprint) -> Option<Axes> {
        texel_axes(p, fp, mip.base().size, self.opts.max_anisotropy)
    }

    fn trilinear(&self, mip: &MipCube, p: FaceUv, fp: &Footprint) -> Vec3 {
        let Some(ax) = self.texel_axes(mip, p, fp) else {
            return mip.base().bilinear(p);
        };
        let lod = ax.major.max(1e-12).log2().max(0.0);
        blend_levels(mip, lod, |l| l.bilinear(p))
    }

    fn ewa(&self, mip: &MipCube, p: FaceUv, fp: &Footprint) -> Vec3 {
        // The major semi-axis is at most the Frobenius norm: most footprints skip the test.
        let bound = (fp.dx.length_squared() + fp.dy.length_squared()).sqrt();
        if bound.is_nan() || fp.dir.is_nan() {
            return mip.base().bilinear(p);
        }
        if bound > SPHERE_RADIUS {
            match angular_axes(fp, self.opts.max_anisotropy) {
                Some(a) if a.major > SPHERE_RADIUS => return self.ewa_sphere(mip, fp, a),
                Some(_) => {}
                // An infinite footprint sees everything: the world's mean.
                None => {
                    let all = Axes {
                        c: 1.0,
                        s: 0.0,
                        major: f64::INFINITY,
                        minor: f64::INFINITY,
                    };
                    return self.ewa_sphere(mip, fp, all);
                }
            }
        }
        let Some(ax) = self.texel_axes(mip, p, fp) else {
            return mip.base().bilinear(p);
        };
        let lod = (ax.minor.max(1e-12).log2() + self.opts.lod_bias).max(0.0);
        let n0 = mip.base().size as f64;
        let ewa = || blend_levels(mip, lod, |l| ewa_on_level(l, p, &ax, l.size as f64 / n0));
        // Magnified (the whole footprint within a texel): reconstruction, not the pixel filter,
        // decides the value, and a one-texel Gaussian is no interpolator; hand over to
        // bilinear smoothly as the footprint shrinks below a texel.
        let t = (ax.major * ax.major) as f32;
        if t >= 1.0 {
            ewa()
        } else if t <= 1e-4 {
            mip.base().bilinear(p)
        } else {
            mip.base().bilinear(p) * (1.0 - t) + ewa() * t
        }
    }

    /// What a pixel sees while its footprint `fp` moves along the path through `from`, `fp.dir`
    /// and `to` (directions at the start, middle and end of a stretch of the shutter, open
    /// as a box over it): the still EWA kernel integrated along the path, modelled in the
    /// plane of the face holding `fp.dir` as the chord from `from` to `to` plus the middle's
    /// offset from the chord's middle times `4 t (1 - t)` at time `t` (a parabolic arc
    /// across, uneven speed along). The integral along the path is closed-form (see
    /// [`capsule_on_level`]), and exact for a pixel moving at constant speed along a line in
    /// the face, the case of a pan, where great circles are straight. Chains of such paths
    /// meet without seams, since their sum is the integral along the chain.
    ///
    /// Only EWA has a swept kernel: the other filters answer the still lookup of `fp` (the
    /// motion renderer gives them sub-frames instead). Wide footprints (the whole-sphere path)
    /// and motion that leaves the face's side of the sphere fall back to one Gaussian with
    /// the segment's variance, [`crate::motion::swept`]; a footprint and motion within a
    /// texel, to the still lookup.
    pub fn sample_swept(&self, fp: &Footprint, from: DVec3, to: DVec3) -> Option<Vec3> {
        let (World::Pyramid { mip, below }, Filter::Ewa) = (&self.world, self.filter) else {
            return self.sample(fp);
        };
        let gaussian = || self.sample(&crate::motion::swept(fp, to - from));
        let bound = (fp.dx.length_squared() + fp.dy.length_squared()).sqrt();
        if bound.is_nan() || bound > SPHERE_RADIUS || !(from - to).is_finite() {
            return gaussian();
        }
        let base = mip.base();
        let p = match base.locate(fp.dir, *below)? {
            Err(c) => return Some(c),
            Ok(p) => p,
        };
        let (face, n0) = (p.face, base.size as f64);
        // The three points in the face's plane, in level-0 texels.
        let plane = |d: DVec3| -> Option<DVec2> {
            let m = d.dot(face.normal());
            (m > 0.3).then(|| {
                DVec2::new(
                    (d.dot(face.right()) / m + 1.0) * 0.5 * n0,
                    (d.dot(face.down()) / m + 1.0) * 0.5 * n0,
                )
            })
        };
        let (Some(a), Some(b), Some(c)) = (plane(from), plane(to), plane(fp.dir)) else {
            return gaussian();
        };
        let Some(still) = self.texel_axes(mip, p, fp) else {
            return self.sample(fp);
        };
        let motion = b - a;
        let centre = (a + b) * 0.5;
        let bow = c - centre;
        // The level: where the still ellipse's minor axis is about a texel, or coarser, so that
        // the swept region is at most `max_swept_anisotropy` times longer than wide and the
        // cost stays bounded however far the pixel moves.
        let length = 0.5 * motion.length() + bow.length() + still.major;
        if !length.is_finite() || length < 1.0 || motion.length() < 0.01 {
            // Within a texel, motion included, or hardly moving: the still lookup is as good.
            return self.sample(fp);
        }
        let lod =
            floor_log2(still.minor.max(length / self.opts.max_swept_anisotropy) * self.lod_scale)
                .max(0) as usize;
        let centre_uv = FaceUv {
            face,
            uv: centre / n0,
        };
        // One level, the finer of the two around `lod`, where the kernel is at least as wide as
        // wanted and not clamped to a texel: its discrete weights change smoothly with the
        // footprint, and the variance match keeps the change at the switch to the next level
        // small. Blending two levels, as the still lookup does, measured 1.4x slower for
        // errors within 5% on the report's motion cases (2026-12-13).
        // A level where the region would take more than `MAX_TAPS` (a long path across a
        // wide ellipse) passes to the next coarser one.
        let last = mip.levels.len() - 1;
        Some(
            (lod.min(last)..=last)
                .find_map(|k| {
                    let l = &mip.levels[k];
                    capsule_on_level(l, centre_uv, &still, motion, bow, l.size as f64 / n0)
                })
                .unwrap_or_else(|| mip.levels[last].bilinear(centre_uv)),
        )
    }

    fn ewa_sphere(&self, mip: &MipCube, fp: &Footprint, ax: Axes) -> Vec3 {
        // The level whose texels are about as wide as the minor semi-axis, among the small ones.
        let want = (std::f64::consts::FRAC_PI_2 / ax.minor.max(1e-9)).ceil() as usize;
        let (k, texels) = self
            .sphere
            .iter()
            .find(|(k, _)| mip.levels[*k].size <= want.max(1))
            .or(self.sphere.last())
            .expect("a pyramid always reaches 1x1 faces");
        let level = &mip.levels[*k];
        let texel_angle = std::f64::consts::FRAC_PI_2 / level.size as f64;
        if !ax.major.is_finite() {
            let (mut sum, mut wsum) = (Vec3::ZERO, 0.0);
            for t in texels {
                sum += level.face(t.face).get(t.x, t.y) * t.omega as f32;
                wsum += t.omega;
            }
            return sum / wsum as f32;
        }
        let (ea, eb) = fp.dir.any_orthonormal_pair();
        let e1 = ea * ax.c + eb * ax.s;
        let e2 = eb * ax.c - ea * ax.s;
        let m2 = ax.major * ax.major + texel_angle * texel_angle;
        let n2 = ax.minor * ax.minor + texel_angle * texel_angle;
        let (mut sum, mut wsum) = (Vec3::ZERO, 0.0f64);
        for t in texels {
            // Azimuthal-equidistant offset of the texel from the footprint's centre.
            let cosang = fp.dir.dot(t.dir).clamp(-1.0, 1.0);
            let tangent = t.dir - fp.dir * cosang;
            let sinang = tangent.length();
            let off = if sinang > 1e-12 {
                tangent * (cosang.acos() / sinang)
            } else {
                DVec3::ZERO
            };
            let r2 = off.dot(e1).powi(2) / m2 + off.dot(e2).powi(2) / n2;
            if r2 < 1.0 {
                let w = gaussian(r2) as f64 * t.omega;
                sum += level.face(t.face).get(t.x, t.y) * w as f32;
                wsum += w;
            }
        }
        if wsum > 0.0 {
            sum / wsum as f32
        } else {
            // No stored texel under the footprint: it lies below a half-cube's horizon (the
            // policy is `Extend`, or `sample` would have answered), where the -Y face has no
            // rows; read at the horizon point the policy maps the centre to.
            match level.locate(fp.dir, BelowHorizon::Extend) {
                Some(Ok(p)) => level.nearest(p),
                Some(Err(c)) => c,
                None => Vec3::ZERO,
            }
        }
    }
}

/// The footprint's ellipse in texels of a cube of face edge `n`, on the face holding `p`.
fn texel_axes(p: FaceUv, fp: &Footprint, n: usize, max_aniso: f64) -> Option<Axes> {
    let n = n as f64;
    let (gu, gv) = face_uv_gradient(p, fp.dir)?;
    let (ux, uy) = (gu.dot(fp.dx) * n, gu.dot(fp.dy) * n);
    let (vx, vy) = (gv.dot(fp.dx) * n, gv.dot(fp.dy) * n);
    Axes::of_matrix(ux, uy, vx, vy, max_aniso)
}

/// The finest mip level (fractional) that `filter` reads for footprint `fp` on a cube of face
/// edge `n`: what planning needs to know which levels to load. `None` when it cannot say
/// (a degenerate footprint), which planning must treat as level 0.
pub fn footprint_lod(
    fp: &Footprint,
    n: usize,
    filter: Filter,
    opts: &FilterOptions,
) -> Option<f64> {
    let p = crate::projection::cube::face_uv_from_dir(fp.dir);
    let ax = texel_axes(p, fp, n, opts.max_anisotropy)?;
    match filter {
        Filter::Nearest | Filter::Bilinear => Some(0.0),
        Filter::Trilinear => Some(ax.major.max(1e-12).log2().max(0.0)),
        // Magnified footprints hand over to the base level's bilinear lookup.
        Filter::Ewa if ax.major < 1.0 => Some(0.0),
        Filter::Ewa => Some((ax.minor.max(1e-12).log2() + opts.lod_bias).max(0.0)),
    }
}

/// Gradients of face coordinates (u, v) with respect to the direction `d` (any length, in the
/// face's half-space): u = (a + 1) / 2 with a = (d . right) / (d . normal), so
/// grad u = (right - a normal) / (2 d . normal); likewise v with `down`. The same derivative
/// as [`crate::projection::cube::uv_gradient_on`] (which the tests compare), written out for the per-pixel path.
fn face_uv_gradient(p: FaceUv, d: DVec3) -> Option<(DVec3, DVec3)> {
    let (n, r, dn) = (p.face.normal(), p.face.right(), p.face.down());
    let m = d.dot(n);
    if m <= 0.0 || !m.is_finite() {
        return None;
    }
    let (a, b) = (d.dot(r) / m, d.dot(dn) / m);
    let k = 0.5 / m;
    Some(((r - n * a) * k, (dn - n * b) * k))
}

/// The footprint's ellipse in radians, in the tangent plane at its centre (basis from
/// `any_orthonormal_pair`). `None` for non-finite input.
fn angular_axes(fp: &Footprint, max_aniso: f64) -> Option<Axes> {
    let (ea, eb) = fp.dir.any_orthonormal_pair();
    Axes::of_matrix(
        ea.dot(fp.dx),
        ea.dot(fp.dy),
        eb.dot(fp.dx),
        eb.dot(fp.dy),
        max_aniso,
    )
}

/// Evaluates `f` on the two levels around `lod` and blends them.
fn blend_levels(mip: &MipCube, lod: f64, f: impl Fn(&CubeMap) -> Vec3) -> Vec3 {
    let last = mip.levels.len() - 1;
    let l0 = (lod.floor() as usize).min(last);
    if l0 >= last {
        return f(&mip.levels[last]);
    }
    let t = (lod - l0 as f64) as f32;
    let a = f(&mip.levels[l0]);
    if t <= 0.0 {
        return a;
    }
    a * (1.0 - t) + f(&mip.levels[l0 + 1]) * t
}

/// Largest number of texels one elliptical lookup may visit.
const MAX_TAPS: i64 = 1 << 12;

/// `log2(x).floor()` for a positive finite `x`, from its exponent bits (subnormals give
/// -1023, which no caller gets near).
#[inline]
fn floor_log2(x: f64) -> i64 {
    ((x.to_bits() >> 52) & 0x7ff) as i64 - 1023
}

/// `x.floor() as i64` without a libm call (x86-64 before SSE4.1 has no rounding
/// instruction); `x` finite and well within the i64 range, as texel coordinates are.
#[inline]
fn floor_i(x: f64) -> i64 {
    let t = x as i64;
    t - ((t as f64) > x) as i64
}

#[inline]
fn ceil_i(x: f64) -> i64 {
    let t = x as i64;
    t + ((t as f64) < x) as i64
}

/// EWA on one level. `ax` is in level-0 texels; `scale` converts to this level's texels.
fn ewa_on_level(level: &CubeMap, p: FaceUv, ax: &Axes, scale: f64) -> Vec3 {
    let n = level.size as f64;
    let (xc, yc) = (p.uv.x * n, p.uv.y * n);
    let (a, b, c) = ax.quadratic(scale);
    let det = a * c - 0.25 * b * b;
    let (hx, hy) = ((c / det).sqrt(), (a / det).sqrt());
    let (x0, x1) = (ceil_i(xc - 0.5 - hx), floor_i(xc - 0.5 + hx));
    let (y0, y1) = (ceil_i(yc - 0.5 - hy), floor_i(yc - 0.5 + hy));
    if (x1 - x0 + 1).saturating_mul(y1 - y0 + 1) > MAX_TAPS || !det.is_finite() || det <= 0.0 {
        return level.bilinear(p);
    }
    // Inside the face the texels are read directly; near an edge, through `texel`.
    let img = level.face(p.face);
    let inside = x0 >= 0 && y0 >= 0 && x1 < img.width as i64 && y1 < img.height as i64;
    // Sums in f64: thousands of taps of an HDR texture would drift in f32.
    let (mut sum, mut wsum) = (DVec3::ZERO, 0.0f64);
    for y in y0..=y1 {
        let py = y as f64 + 0.5 - yc;
        // The row's span inside the ellipse: a px^2 + (b py) px + (c py^2 - 1) < 0.
        let (bb, cc) = (b * py, c * py * py - 1.0);
        let disc = bb * bb - 4.0 * a * cc;
        if disc <= 0.0 {
            continue;
        }
        let root = disc.sqrt();
        let lo = (ceil_i(xc - 0.5 + (-bb - root) / (2.0 * a))).max(x0);
        let hi = (floor_i(xc - 0.5 + (-bb + root) / (2.0 * a))).min(x1);
        for x in lo..=hi {
            let px = x as f64 + 0.5 - xc;
            let r2 = a * px * px + bb * px + c * py * py;
            if r2 < 1.0 {
                let w = gaussian(r2) as f64;
                let t = if inside {
                    img.get(x as usize, y as usize)
                } else {
                    level.texel(p.face, x as isize, y as isize)
                };
                sum += t.as_dvec3() * w;
                wsum += w;
            }
        }
    }
    if wsum > 0.0 {
        (sum / wsum).as_vec3()
    } else {
        level.bilinear(p)
    }
}

/// The swept kernel's tables, built once.
struct SweptTables {
    /// `G(u) = integral of exp(-2 t^2) over [0, u]` on [-1, 1] at 513 points, for linear
    /// interpolation.
    gauss: [f32; 513],
    /// `exp(-2 x)` over x in [0, 1) at 1024 points.
    exp: [f32; 1024],
    /// The kernel where the path covers the whole chord across the disc at squared distance
    /// `e2` from its line, `2 exp(-2 e2) G(h) - 2 exp(-2) h` with `h = sqrt(1 - e2)`, over e2
    /// in [0, 1) at 1024 points.
    interior: [f32; 1024],
}

impl SweptTables {
    fn get() -> &'static SweptTables {
        static T: OnceLock<SweptTables> = OnceLock::new();
        T.get_or_init(|| {
            let g = |t: f64| (-2.0 * t * t).exp();
            // Simpson's rule on `k` intervals of [0, x].
            let integral = |x: f64, k: usize| -> f64 {
                let dt = x / k as f64;
                (0..k)
                    .map(|j| {
                        let t0 = j as f64 * dt;
                        dt / 6.0 * (g(t0) + 4.0 * g(t0 + 0.5 * dt) + g(t0 + dt))
                    })
                    .sum()
            };
            SweptTables {
                gauss: std::array::from_fn(|i| integral(i as f64 / 256.0 - 1.0, 256) as f32),
                exp: std::array::from_fn(|i| (-2.0 * (i as f64 + 0.5) / 1024.0).exp() as f32),
                interior: std::array::from_fn(|i| {
                    let e2 = (i as f64 + 0.5) / 1024.0;
                    let h = (1.0 - e2).sqrt();
                    (2.0 * (-2.0 * e2).exp() * integral(h, 64) - 2.0 * (-2.0f64).exp() * h) as f32
                }),
            }
        })
    }

    /// `G(u)`, interpolated; `u` clamped to [-1, 1].
    #[inline]
    fn gauss(&self, u: f64) -> f64 {
        let x = (u.clamp(-1.0, 1.0) + 1.0) * 256.0;
        let i = (x as usize).min(511);
        let t = x - i as f64;
        self.gauss[i] as f64 * (1.0 - t) + self.gauss[i + 1] as f64 * t
    }

    /// `exp(-2 x)` for x in [0, 1).
    #[inline]
    fn exp(&self, x: f64) -> f64 {
        self.exp[((x * 1024.0) as usize).min(1023)] as f64
    }
}

/// The interior of one row of a swept kernel: the chord coordinates `e` (across) and `a`
/// (along) at the first texel and their steps, and the path's shape.
struct Run {
    e: f32,
    de: f32,
    a: f32,
    da: f32,
    sag: f32,
    sag_k: f32,
    gamma: f32,
    /// The arc's slope reaches `STEEP_SLOPE` somewhere.
    steep: bool,
}

impl Run {
    /// [`Run::sum`] of a straight path over texels in memory.
    #[inline]
    fn sum_straight(&self, interior: &[f32; 1024], texels: &[Vec3]) -> (Vec3, f32) {
        let (mut e, mut a) = (self.e, self.a);
        let (mut sum, mut wsum) = (Vec3::ZERO, 0.0f32);
        for t in texels {
            let w = interior[((e * e * 1024.0) as u32).min(1023) as usize] * (1.0 + self.gamma * a);
            sum += *t * w;
            wsum += w;
            e += self.de;
            a += self.da;
        }
        (sum, wsum)
    }

    /// The weighted sum and the weight of texels `lo..=hi`, read through `fetch`.
    #[inline]
    fn sum(
        &self,
        interior: &[f32; 1024],
        curved: bool,
        lo: i64,
        hi: i64,
        fetch: impl Fn(i64) -> Vec3,
    ) -> (Vec3, f32) {
        match (curved, self.steep) {
            (false, _) => self.sum_along::<false, false>(interior, lo, hi, fetch),
            (true, false) => self.sum_along::<true, false>(interior, lo, hi, fetch),
            (true, true) => self.sum_along::<true, true>(interior, lo, hi, fetch),
        }
    }

    /// [`Run::sum`] for a path that is straight or bowed (`CURVED`), and, when bowed, steep
    /// enough somewhere (`STEEP`) for the slope to matter.
    #[inline]
    fn sum_along<const CURVED: bool, const STEEP: bool>(
        &self,
        interior: &[f32; 1024],
        lo: i64,
        hi: i64,
        fetch: impl Fn(i64) -> Vec3,
    ) -> (Vec3, f32) {
        let (mut e, mut a) = (self.e, self.a);
        let (mut sum, mut wsum) = (Vec3::ZERO, 0.0f32);
        for x in lo..=hi {
            let (d, stretch) = if CURVED {
                // The offset from the arc, over sqrt(1 + slope^2): the distance normal to it.
                // Where the arc is steep the pixel moves faster along it (time is even along
                // the chord), so it spends 1 / sqrt(1 + slope^2) as long near each texel.
                let stretch = if STEEP {
                    let slope = 2.0 * self.sag_k * a;
                    1.0 / (1.0 + slope * slope).sqrt()
                } else {
                    1.0
                };
                ((e - self.sag + self.sag_k * a * a) * stretch, stretch)
            } else {
                (e, 1.0)
            };
            let d2 = d * d;
            // A straight run lies within the band; a bowed one spans the band the arc sweeps,
            // wider than the kernel, so some of its texels have no weight.
            if !CURVED || d2 < 1.0 {
                let w = interior[((d2 * 1024.0) as u32).min(1023) as usize]
                    * (1.0 + self.gamma * a)
                    * stretch;
                sum += fetch(x) * w;
                wsum += w;
            }
            e += self.de;
            a += self.da;
        }
        (sum, wsum)
    }
}

/// The swept kernel's weight (see [`capsule_on_level`]) at a texel near one end of a path at
/// least as long as the disc is wide (`half >= 1`): squared distance `e2 < 1` across,
/// `a` along from the middle, time density `1 + gamma a`. Only the near end cuts the
/// integral over the disc's chord, at `u = a - half` (or `-(a + half)` at the start), so with
/// `h = sqrt(1 - e2)`, the integral over `[u, h]` of the kernel is
/// `W0 = interior(e2) / 2 - (exp(-2 e2) G(u) - exp(-2) u)` and of `u` times it
/// `W1 = (exp(-2 e2) exp(-2 u^2) - exp(-2)) / 4 - exp(-2) (h^2 - u^2) / 2`
/// (as `exp(-2 e2) exp(-2 h^2) = exp(-2)`); no square root is taken.
#[inline]
fn end_weight(t: &SweptTables, e2: f64, a: f64, half: f64, gamma: f64) -> f32 {
    let h2 = 1.0 - e2;
    // Mirrored at the start, so that the cut is always at the lower limit.
    let (u, sign) = if a > 0.0 {
        (a - half, 1.0)
    } else {
        (-(a + half), -1.0)
    };
    if u >= 0.0 && u * u >= h2 {
        return 0.0;
    }
    let k = ((e2 * 1024.0) as usize).min(1023);
    let full = t.interior[k] as f64;
    if u < 0.0 && u * u >= h2 {
        return (full * (1.0 + gamma * a)) as f32;
    }
    let ex = t.exp[k] as f64;
    let w0 = 0.5 * full - (ex * t.gauss(u) - KERNEL_FLOOR * u);
    let w1 = 0.25 * (ex * t.exp(u * u) - KERNEL_FLOOR) - 0.5 * KERNEL_FLOOR * (h2 - u * u);
    ((1.0 + gamma * a) * w0 - gamma * sign * w1) as f32
}

/// [`end_weight`] for a path shorter than the disc is wide, where both ends may cut the
/// integral: over `[max(a - half, -h), min(a + half, h)]`.
fn short_weight(t: &SweptTables, e2: f64, a: f64, half: f64, gamma: f64) -> f32 {
    let h = (1.0 - e2).sqrt();
    let (u0, u1) = ((a - half).max(-h), (a + half).min(h));
    if u1 <= u0 {
        return 0.0;
    }
    let ex = t.exp(e2);
    let w0 = ex * (t.gauss(u1) - t.gauss(u0)) - KERNEL_FLOOR * (u1 - u0);
    let w1 =
        ex * 0.25 * (t.exp(u0 * u0) - t.exp(u1 * u1)) - KERNEL_FLOOR * 0.5 * (u1 * u1 - u0 * u0);
    ((1.0 + gamma * a) * w0 - gamma * w1) as f32
}

/// Below this slope of a bowed path, `1 / sqrt(1 + slope^2)` is taken as 1 (within 0.13%).
const STEEP_SLOPE: f64 = 0.05;

/// Below this sag (across the chord, in units of the kernel's radius), a swept path is
/// filtered as straight.
const SLIGHT_SAG: f64 = 0.2;

/// The still kernel swept along a path, on one level: the EWA kernel of `ax` (level-0
/// texels; `scale` converts) integrated along a parabolic arc from `p - motion / 2` to
/// `p + motion / 2` that passes `bow` off `p` at its middle (all in level-0 texels).
///
/// In coordinates where the still ellipse is the unit disc (after the variance match of
/// [`Axes::quadratic`]), a texel at distance `e` across the path and `a` along it from its
/// middle, the path of length `L` with time density `1 + gamma p` at path point `p`, gets
/// `integral over u in [a - L/2, a + L/2], |u| < h of (1 + gamma (a - u)) k(e, u) du`, with
/// `k = exp(-2 (e^2 + u^2)) - exp(-2)` and `h = sqrt(1 - e^2)`; without the density that is
/// `exp(-2 e^2) (G(u1) - G(u0)) - exp(-2) (u1 - u0)` (see [`end_weight`] for the rest). That
/// is exact for a straight path at constant speed; for a bowed one `e` is the distance normal
/// to the arc, which holds while the arc turns little over the kernel's width (the split in
/// [`crate::motion`] bounds its turn in the face's plane; an ellipse much thinner across the
/// motion than along it makes the turn larger here, and the model rougher).
fn capsule_on_level(
    level: &CubeMap,
    p: FaceUv,
    ax: &Axes,
    motion: DVec2,
    bow: DVec2,
    scale: f64,
) -> Option<Vec3> {
    let n = level.size as f64;
    // The still ellipse on this level, variance-matched as in `Axes::quadratic`.
    let box_semi2 = 1.0 / 3.0;
    let semi_major = ((ax.major * scale).powi(2) - box_semi2).max(1.0).sqrt();
    let semi_minor = ((ax.minor * scale).powi(2) - box_semi2).max(1.0).sqrt();
    let (u_major, u_minor) = (DVec2::new(ax.c, ax.s), DVec2::new(-ax.s, ax.c));
    // Whitening W: texel offsets to coordinates where the ellipse is the unit disc.
    let white = |d: DVec2| DVec2::new(u_major.dot(d) / semi_major, u_minor.dot(d) / semi_minor);
    let (mt, bt) = (motion * scale, bow * scale);
    let mw = white(mt);
    let len = mw.length();
    if !len.is_finite() || len <= 1e-6 || !bt.is_finite() {
        return Some(ewa_on_level(level, p, ax, scale));
    }
    let along = mw / len;
    let across = DVec2::new(-along.y, along.x);
    // Row vectors: W^T v, so that g . d is the whitened coordinate along v.
    let wt = |v: DVec2| u_major * (v.x / semi_major) + u_minor * (v.y / semi_minor);
    let (g_along, g_across) = (wt(along), wt(across));
    let half = 0.5 * len;
    // The path: at time t in [0, 1], the chord's point plus the bow times 4 t (1 - t). Across
    // the chord that is an arc, offset sag (1 - a^2 / half^2) at `a`; along it, uneven speed,
    // which to first order is a time density along the path of 1 + gamma a (the middle
    // `beta` ahead of the chord's middle: gamma = 8 beta / len^2).
    let mut sag = white(bt).dot(across);
    let mut centre = DVec2::new(p.uv.x * n, p.uv.y * n);
    if sag.abs() < SLIGHT_SAG {
        // Slightly bowed: the straight kernel on the chord moved two thirds of the way to the
        // arc (the least-squares line through a parabola), within 0.13 of the disc's radius
        // of it everywhere; cheaper than following the arc. The shift is the bow's part
        // across the chord in the whitened metric (its part along is `gamma`'s).
        let shift = bt - mt * (white(bt).dot(mw) / (len * len));
        centre += shift * (2.0 / 3.0);
        sag = 0.0;
    }
    let (xc, yc) = (centre.x, centre.y);
    let curved = sag != 0.0;
    let sag_k = sag / (half * half);
    // The arc's largest slope is at its ends, 2 sag / half.
    let steep = 2.0 * sag.abs() > STEEP_SLOPE * half;
    let gamma = (8.0 * white(bt).dot(along) / (len * len)).clamp(-0.9 / half, 0.9 / half);
    // Bounding box: the ellipse's box grown by half the motion each way, and by the bow.
    let (a2, b2) = (semi_major * semi_major, semi_minor * semi_minor);
    let hx = (a2 * ax.c * ax.c + b2 * ax.s * ax.s).sqrt() + 0.5 * mt.x.abs() + bt.x.abs();
    let hy = (a2 * ax.s * ax.s + b2 * ax.c * ax.c).sqrt() + 0.5 * mt.y.abs() + bt.y.abs();
    let (x0, x1) = (ceil_i(xc - 0.5 - hx), floor_i(xc - 0.5 + hx));
    let (y0, y1) = (ceil_i(yc - 0.5 - hy), floor_i(yc - 0.5 + hy));
    // Area: the ellipse plus the band it sweeps (half-width (1 + |sag| / 2) / |g_across|).
    let area = std::f64::consts::PI * semi_major * semi_minor
        + mt.length() * (2.0 + sag.abs()) / g_across.length();
    if area.is_nan() || area > MAX_TAPS as f64 {
        return None;
    }
    let img = level.face(p.face);
    let inside = x0 >= 0 && y0 >= 0 && x1 < img.width as i64 && y1 < img.height as i64;
    // The x-range of a row where |g . d - c| < r: an interval (or all, or none).
    let span = |g: DVec2, py: f64, c: f64, r: f64| -> Option<(f64, f64)> {
        let k = g.y * py - c;
        if g.x.abs() < 1e-12 {
            return (k.abs() < r).then_some((f64::NEG_INFINITY, f64::INFINITY));
        }
        let (u, v) = ((-r - k) / g.x, (r - k) / g.x);
        Some((u.min(v), u.max(v)))
    };
    // The band the arc sweeps, across the chord: centred half the sag off it.
    let (band_c, band_r) = (0.5 * sag, 1.0 + 0.5 * sag.abs());
    // Scan lines along the motion's main axis (rows, or columns when it is mostly vertical),
    // so that each line crosses the band lengthwise: few lines, long runs.
    let cols = mt.y.abs() > mt.x.abs();
    let sw = |v: DVec2| if cols { DVec2::new(v.y, v.x) } else { v };
    let (g_along, g_across) = (sw(g_along), sw(g_across));
    let (ic, oc) = if cols { (yc, xc) } else { (xc, yc) };
    let (i0, i1, o0, o1) = if cols {
        (y0, y1, x0, x1)
    } else {
        (x0, x1, y0, y1)
    };
    let tables = SweptTables::get();
    // Lines are summed in f32 (a few dozen taps), lines into f64.
    let (mut sum, mut wsum) = (DVec3::ZERO, 0.0f64);
    for o in o0..=o1 {
        let po = o as f64 + 0.5 - oc;
        let (Some(s1), Some(s2)) = (
            span(g_across, po, band_c, band_r),
            span(g_along, po, 0.0, half + 1.0),
        ) else {
            continue;
        };
        let lo = ceil_i(ic - 0.5 + s1.0.max(s2.0)).max(i0);
        let hi = floor_i(ic - 0.5 + s1.1.min(s2.1)).min(i1);
        if hi < lo {
            continue;
        }
        let row = (inside && !cols).then(|| &img.pixels[o as usize * img.width..][..img.width]);
        let fetch = |i: i64| match (row, cols, inside) {
            (Some(row), _, _) => row[i as usize],
            (None, true, true) => img.get(o as usize, i as usize),
            (None, true, false) => level.texel(p.face, o as isize, i as isize),
            (None, false, _) => level.texel(p.face, i as isize, o as isize),
        };
        // Both chord coordinates are linear along the line.
        let (e_line, a_line) = (g_across.y * po, g_along.y * po);
        let (mut rsum, mut rw) = (Vec3::ZERO, 0.0f32);
        // The interior: where the whole chord across the disc lies within the path, the
        // weight depends on the distance across alone (most of a long path's taps).
        let (i_lo, i_hi) = match span(g_along, po, 0.0, half - 1.0) {
            Some(s3) if half > 1.0 => (
                ceil_i(ic - 0.5 + s1.0.max(s3.0)).max(lo),
                floor_i(ic - 0.5 + s1.1.min(s3.1)).min(hi),
            ),
            _ => (hi + 1, hi),
        };
        if i_lo <= i_hi {
            // f32 from here, stepping along the line.
            let q = i_lo as f64 + 0.5 - ic;
            // There the density's odd part integrates to zero: the weight is the density at
            // the texel times the straight kernel's.
            let run = Run {
                e: (g_across.x * q + e_line) as f32,
                de: g_across.x as f32,
                a: (g_along.x * q + a_line) as f32,
                da: g_along.x as f32,
                sag: sag as f32,
                sag_k: sag_k as f32,
                gamma: gamma as f32,
                steep,
            };
            let (s, w) = match row {
                Some(row) if !curved => {
                    run.sum_straight(&tables.interior, &row[i_lo as usize..=i_hi as usize])
                }
                Some(row) => run.sum(&tables.interior, curved, i_lo, i_hi, |i| row[i as usize]),
                None => run.sum(&tables.interior, curved, i_lo, i_hi, fetch),
            };
            rsum += s;
            rw += w;
        }
        // The ends, where the path starts or stops within the disc.
        let mut end = |i: i64| {
            let q = i as f64 + 0.5 - ic;
            let a = g_along.x * q + a_line;
            let mut e = g_across.x * q + e_line;
            // As in `Run::sum`: the distance normal to the arc, and the time spent near it.
            let mut stretch = 1.0;
            if curved && a.abs() < half {
                if steep {
                    let slope = 2.0 * sag_k * a;
                    stretch = 1.0 / (1.0 + slope * slope).sqrt();
                }
                e = (e - sag + sag_k * a * a) * stretch;
            }
            let e2 = e * e;
            if e2 >= 1.0 {
                return;
            }
            let w = stretch as f32
                * if half >= 1.0 {
                    end_weight(tables, e2, a, half, gamma)
                } else {
                    short_weight(tables, e2, a, half, gamma)
                };
            if w > 0.0 {
                rsum += fetch(i) * w;
                rw += w;
            }
        };
        for i in lo..i_lo.min(hi + 1) {
            end(i);
        }
        for i in (i_hi + 1).max(lo)..=hi {
            end(i);
        }
        sum += rsum.as_dvec3();
        wsum += rw as f64;
    }
    Some(if wsum > 0.0 {
        (sum / wsum).as_vec3()
    } else {
        level.bilinear(p)
    })
}

/// Directions and solid angles of every stored texel of a level.
fn sphere_texels(level: &CubeMap) -> Vec<SphereTexel> {
    let n = level.size;
    let corner = |i: usize| 2.0 * i as f64 / n as f64 - 1.0;
    let mut out = vec![];
    for face in CubeFace::ALL {
        let img = level.face(face);
        for y in 0..img.height {
            for x in 0..img.width {
                // A half-cube's straddling row only counts above the horizon.
                let y1 = if level.half && face != CubeFace::PosY {
                    (corner(y + 1)).min(0.0)
                } else {
                    corner(y + 1)
                };
                let omega =
                    plane_solid_angle(corner(x), corner(y), corner(x + 1), y1.max(corner(y)));
                let uv = DVec2::new((x as f64 + 0.5) / n as f64, (y as f64 + 0.5) / n as f64);
                out.push(SphereTexel {
                    dir: dir_from_face_uv(FaceUv { face, uv }),
                    omega,
                    face,
                    x,
                    y,
                });
            }
        }
    }
    out
}

/// Bakes a flat or function world into a cube of face edge `n` (only the faces in `faces`),
/// each texel the mean of a 2x2 grid of lookups (bilinear for images, exact for functions).
pub fn bake(world: &World, n: usize, faces: [bool; 6]) -> crate::error::Result<CubeMap> {
    use rayon::prelude::*;
    let mut cube = CubeMap::new(n, false);
    for face in CubeFace::ALL.into_iter().filter(|f| faces[f.index()]) {
        let img = &mut cube.faces[face.index()];
        img.pixels
            .par_chunks_mut(n)
            .enumerate()
            .for_each(|(y, row)| {
                for (x, px) in row.iter_mut().enumerate() {
                    let mut sum = Vec3::ZERO;
                    for (sx, sy) in [(0.25, 0.25), (0.75, 0.25), (0.25, 0.75), (0.75, 0.75)] {
                        let uv = DVec2::new((x as f64 + sx) / n as f64, (y as f64 + sy) / n as f64);
                        let d = dir_from_face_uv(FaceUv { face, uv });
                        sum += world.sample(d, Filter::Bilinear).unwrap_or(Vec3::ZERO);
                    }
                    *px = sum * 0.25;
                }
            });
    }
    Ok(cube)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The whole swept kernel on one level against the mean of still kernels (the same
    /// ellipse, the same level) at 1024 points of the modelled path: straight, slightly and
    /// strongly bowed paths, in every direction (row and column scans), across round and
    /// 4:1 ellipses, near a face's edge (reads through the neighbour) and inside.
    #[test]
    fn swept_kernel_is_the_mean_of_still_kernels_along_the_path() {
        let n = 96;
        let mut rng = crate::reference::Rng(11);
        let mut cube = CubeMap::new(n, false);
        for f in cube.faces.iter_mut() {
            // Smooth-ish noise: texels of 0..1, then a 3x3 box, so no texel dominates.
            let raw: Vec<f32> = (0..n * n).map(|_| rng.next_f64() as f32).collect();
            for y in 0..n {
                for x in 0..n {
                    let mut acc = 0.0;
                    for (dx, dy) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                        acc += raw[((y + dy) % n) * n + (x + dx) % n];
                    }
                    f.set(x, y, Vec3::new(acc / 4.0, 1.0 - acc / 4.0, 0.5));
                }
            }
        }
        let mip = MipCube::build(cube);
        let mut worst: f64 = 0.0;
        for case in 0..240 {
            let level = &mip.levels[case % 2];
            let scale = level.size as f64 / n as f64;
            let theta = rng.next_f64() * std::f64::consts::TAU;
            let aniso = if case % 3 == 0 { 4.0 } else { 1.0 };
            let size = 1.0 + 3.0 * rng.next_f64();
            let ax = Axes {
                c: theta.cos(),
                s: theta.sin(),
                major: size * aniso,
                minor: size,
            };
            let phi = rng.next_f64() * std::f64::consts::TAU;
            let dir = DVec2::new(phi.cos(), phi.sin());
            let motion = dir * (4.0 + 40.0 * rng.next_f64());
            // Bows the split accepts: a turn (4 bow / chord) under 0.3, uneven speed under 1/16.
            let chord = motion.length();
            let bow_across = [0.0, 0.3, 0.07 * chord][(case / 3) % 3].min(0.07 * chord);
            let bow =
                DVec2::new(-dir.y, dir.x) * bow_across + dir * (0.06 * chord * rng.next_f64());
            // Inside the face, or a few texels from its edge.
            let centre = if case % 4 == 0 {
                DVec2::new(n as f64 - 6.0, 40.0 + 10.0 * rng.next_f64())
            } else {
                DVec2::new(30.0, 30.0) + DVec2::new(rng.next_f64(), rng.next_f64()) * 30.0
            };
            let face = CubeFace::ALL[case % 6];
            let p = FaceUv {
                face,
                uv: centre / n as f64,
            };
            let Some(got) = capsule_on_level(level, p, &ax, motion, bow, scale) else {
                panic!("case {case}: too many taps");
            };
            let k = 1024;
            let mut want = DVec3::ZERO;
            for i in 0..k {
                let t = (i as f64 + 0.5) / k as f64;
                let at = centre + motion * (t - 0.5) + bow * (4.0 * t * (1.0 - t));
                let q = FaceUv {
                    face,
                    uv: at / n as f64,
                };
                want += ewa_on_level(level, q, &ax, scale).as_dvec3() / k as f64;
            }
            let err = (got.as_dvec3() - want).abs().max_element();
            worst = worst.max(err);
        }
        eprintln!("swept kernel vs mean of still kernels: worst {worst:.4}");
        assert!(worst < 0.008, "worst {worst}");
    }

    /// The swept kernel's closed forms (interior, ends, short paths) against quadrature of the
    /// still kernel along the path, with the time density `1 + gamma p` at path point `p`.
    #[test]
    fn swept_weights_match_quadrature() {
        let brute = |e2: f64, a: f64, half: f64, gamma: f64| {
            let n = 20000;
            let mut sum = 0.0;
            for i in 0..n {
                let p = -half + 2.0 * half * (i as f64 + 0.5) / n as f64;
                let u = a - p;
                if e2 + u * u < 1.0 {
                    let k = (-2.0 * (e2 + u * u)).exp() - (-2.0f64).exp();
                    sum += (1.0 + gamma * p) * k;
                }
            }
            sum * 2.0 * half / n as f64
        };
        let mut rng = crate::reference::Rng(7);
        let mut worst = 0.0f64;
        for _ in 0..400 {
            let e2 = rng.next_f64() * 0.999;
            let half = 0.05 + 6.0 * rng.next_f64();
            let gamma = (rng.next_f64() - 0.5) * 1.8 / half;
            let a = (rng.next_f64() * 2.0 - 1.0) * (half + 1.2);
            let t = SweptTables::get();
            let got = if a.abs() <= half - 1.0 {
                t.interior[((e2 * 1024.0) as usize).min(1023)] as f64 * (1.0 + gamma * a)
            } else if half >= 1.0 {
                end_weight(t, e2, a, half, gamma) as f64
            } else {
                short_weight(t, e2, a, half, gamma) as f64
            };
            let want = brute(e2, a, half, gamma);
            // Relative to the kernel's peak integral across the disc (about 0.9).
            worst = worst.max((got - want).abs());
        }
        eprintln!("swept weights: worst {worst:.5}");
        assert!(worst < 0.01, "worst {worst}");
    }

    /// KERNEL_VARIANCE is the kernel's marginal variance over the unit disc, by quadrature;
    /// and the table reproduces the kernel.
    #[test]
    fn kernel_variance_by_quadrature() {
        let n = 1500;
        let (mut num, mut den) = (0.0, 0.0);
        for i in 0..n {
            for j in 0..n {
                let x = -1.0 + 2.0 * (i as f64 + 0.5) / n as f64;
                let y = -1.0 + 2.0 * (j as f64 + 0.5) / n as f64;
                let r2 = x * x + y * y;
                if r2 < 1.0 {
                    let w = (-2.0 * r2).exp() - (-2.0f64).exp();
                    num += x * x * w;
                    den += w;
                }
            }
        }
        assert!((num / den - KERNEL_VARIANCE).abs() < 2e-4, "{}", num / den);
        assert_eq!(KERNEL_FLOOR, (-2.0f64).exp());
        for r2 in [0.0f64, 0.3, 0.77, 0.999] {
            let exact = (-2.0 * r2).exp() - (-2.0f64).exp();
            assert!((gaussian(r2) as f64 - exact).abs() < 0.01, "{r2}");
        }
    }
}
