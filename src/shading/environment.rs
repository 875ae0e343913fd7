//! What materials read ([`Environment`]): the world prepared for filtered lookups, its
//! diffuse map D, the reflections' filter bounds and the shot's lights; and what every
//! material's module shares: a surface at one time of the shutter ([`Sample`]), an invalid
//! value's report ([`Invalid`]), Fresnel's weight and roughness's widening of a footprint.

use glam::{DVec3, Vec3};

use super::diffuse::DiffuseMap;
use super::diffuse_keys::DiffuseBlend;
use super::fresnel::fresnel_dielectric;
use super::light::Light;
use super::rays::RayCone;
use crate::filter::{FilterOptions, Footprint, Sampler};
use crate::scene::{Instance, SurfaceHit};

/// A surface at one time of a stretch of the shutter: the hit, the ray that saw it, and the
/// object hit.
pub type Sample<'a> = (&'a SurfaceHit, &'a RayCone, &'a Instance);

/// What a pixel's shading sees of a surface: one instant (a still pixel, a pixel's sample),
/// or a stretch of the shutter followed from its start through its middle to its end. A
/// material's `shade` is written once over it: means are Simpson's rule over a stretch and
/// the value itself at an instant, world lookups are swept over a stretch's path and still
/// at an instant.
#[derive(Clone, Copy)]
pub enum Sight<'a> {
    Instant(Sample<'a>),
    Stretch([Sample<'a>; 3]),
}

impl<'a> Sight<'a> {
    /// The instant, or the stretch's middle.
    pub fn middle(&self) -> Sample<'a> {
        match *self {
            Sight::Instant(s) => s,
            Sight::Stretch([_, m, _]) => m,
        }
    }

    /// `f` at the instant, or at the stretch's start, middle and end.
    pub fn ends<T: Copy>(&self, f: impl Fn(Sample<'a>) -> T) -> (T, T, T) {
        match *self {
            Sight::Instant(s) => {
                let v = f(s);
                (v, v, v)
            }
            Sight::Stretch([a, m, b]) => (f(a), f(m), f(b)),
        }
    }

    /// Simpson's rule's weighted sum of `f`, to be divided by [`Sight::weight`]: `f` at
    /// an instant, `f(a) + 4 f(m) + f(b)` over a stretch.
    pub fn sum<T>(&self, f: impl Fn(Sample<'a>) -> T) -> T
    where
        T: std::ops::Add<Output = T> + std::ops::Mul<f32, Output = T>,
    {
        match *self {
            Sight::Instant(s) => f(s),
            Sight::Stretch([a, m, b]) => f(a) + f(m) * 4.0 + f(b),
        }
    }

    /// What [`Sight::sum`]'s weights add up to: 1 at an instant, 6 over a stretch.
    pub fn weight(&self) -> f32 {
        match self {
            Sight::Instant(_) => 1.0,
            Sight::Stretch(_) => 6.0,
        }
    }

    /// The mean of `f` (Simpson's rule over a stretch).
    pub fn mean<T>(&self, f: impl Fn(Sample<'a>) -> T) -> T
    where
        T: std::ops::Add<Output = T>
            + std::ops::Mul<f32, Output = T>
            + std::ops::Div<f32, Output = T>,
    {
        self.sum(f) / self.weight()
    }

    /// The world over footprint `fp` (the middle's) for a reflection or refraction: still
    /// at an instant ([`Environment::lookup`]); over a stretch, swept along the path from
    /// `dir`'s direction at the start to that at the end
    /// ([`Sampler::sample_swept_with`]), which models a stretch that turns little.
    pub fn world(
        &self,
        env: &Environment,
        fp: &Footprint,
        dir: impl Fn(Sample<'a>) -> DVec3,
    ) -> Vec3 {
        match *self {
            Sight::Instant(_) => env.lookup(fp),
            Sight::Stretch([a, _, b]) => env
                .sampler
                .sample_swept_with(fp, dir(a), dir(b), &env.reflection)
                .unwrap_or(Vec3::ZERO),
        }
    }
}

/// What is wrong with a material as a shot gives it: the field (the shot's reader places it
/// in the text) and why.
pub type Invalid = (&'static str, String);

/// What materials read: the world prepared for filtered lookups, its diffuse map, and the
/// kernels' tuning for reflections ([`Environment::new`]).
pub struct Environment<'a> {
    pub sampler: &'a Sampler,
    /// D: one map, or the key frames' maps weighted for the frame.
    pub diffuse: DiffuseBlend<'a>,
    pub reflection: FilterOptions,
    /// The shot's lights, for the materials that show highlights.
    pub lights: &'a [Light],
}

/// The largest ratio of a reflection's EWA ellipse, and of its swept region, before it is
/// widened (the background's are 16 and 32). A curved mirror's footprints are minified and
/// stretch towards its rim (by 1 / cos^2 of the angle of incidence on a sphere), and a
/// motion-blurred reflection sweeps far across the world in a small sphere, so the
/// background's bounds make its lookups long and costly. 8 is pbrt's default; the mirror
/// sphere stays more accurate than the background against its reference (the report's mirror
/// row, `worldproj report --only objects`), and the report's speed table has the cost.
pub const REFLECTION_MAX_ANISOTROPY: f64 = 8.0;

impl<'a> Environment<'a> {
    /// The environment of `sampler` and `diffuse`, reflections filtered with the sampler's
    /// options and anisotropy bounded by [`REFLECTION_MAX_ANISOTROPY`].
    pub fn new(sampler: &'a Sampler, diffuse: &'a DiffuseMap) -> Environment<'a> {
        Environment {
            diffuse: DiffuseBlend::single(diffuse),
            ..Environment::new_with(sampler)
        }
    }

    fn new_with(sampler: &'a Sampler) -> Environment<'a> {
        let own = sampler.options();
        let reflection = FilterOptions {
            max_anisotropy: own.max_anisotropy.min(REFLECTION_MAX_ANISOTROPY),
            max_swept_anisotropy: own.max_swept_anisotropy.min(REFLECTION_MAX_ANISOTROPY),
            ..*own
        };
        Environment {
            sampler,
            diffuse: DiffuseBlend::none(),
            reflection,
            lights: &[],
        }
    }

    /// The environment of `sampler` alone, for materials that read no diffuse map (D reads
    /// zero).
    pub fn without_diffuse(sampler: &'a Sampler) -> Environment<'a> {
        Environment {
            diffuse: DiffuseBlend::none(),
            ..Environment::new_with(sampler)
        }
    }

    /// This environment with D blended from key frames' maps.
    pub fn with_diffuse(self, diffuse: DiffuseBlend<'a>) -> Environment<'a> {
        Environment { diffuse, ..self }
    }

    /// This environment with `lights`.
    pub fn with_lights(self, lights: &'a [Light]) -> Environment<'a> {
        Environment { lights, ..self }
    }

    /// The world filtered over `fp` for a reflection or refraction (black below a half-cube's
    /// horizon under the `error` policy: the policy guards the camera's view, not what
    /// surfaces reflect).
    pub(super) fn lookup(&self, fp: &Footprint) -> Vec3 {
        self.sampler
            .sample_with(fp, &self.reflection)
            .unwrap_or(Vec3::ZERO)
    }
}

/// How far off a surface of object `inst` a ray leaving it starts, towards the side it goes
/// to: above the rounding of the mesh's f32 intersection test, far below anything seen.
pub(super) fn leave_offset(inst: &Instance) -> f64 {
    1e-5 * inst.radius
}

/// The Fresnel weight of a surface of refractive index `ior` (1 without one) seen along unit
/// `dir` with unit normal `n` facing the viewer.
pub(super) fn fresnel_weight(ior: Option<f64>, n: DVec3, dir: DVec3) -> f32 {
    match ior {
        Some(eta) => fresnel_dielectric(-n.dot(dir), eta).reflected as f32,
        None => 1.0,
    }
}

/// `fp` widened by a lobe of radius `roughness * pi / 2` radians: the quadratic form of the
/// footprint's ellipse plus that of the lobe's circle, factored back into two axes.
pub fn widen(fp: Footprint, roughness: f64) -> Footprint {
    if roughness.is_nan() || roughness <= 0.0 {
        return fp;
    }
    let theta = roughness * std::f64::consts::FRAC_PI_2;
    // A tangent basis at the direction.
    let d = fp.dir;
    let helper = if d.x.abs() < 0.9 { DVec3::X } else { DVec3::Y };
    let t1 = d.cross(helper).normalize();
    let t2 = d.cross(t1);
    // The footprint's 2x2 matrix in that basis, and its second moments A A^T + theta^2 I.
    let (a, b) = (t1.dot(fp.dx), t1.dot(fp.dy));
    let (c, e) = (t2.dot(fp.dx), t2.dot(fp.dy));
    let sxx = a * a + b * b + theta * theta;
    let syy = c * c + e * e + theta * theta;
    let sxy = a * c + b * e;
    // Eigen-decomposition of the symmetric 2x2 [[sxx, sxy], [sxy, syy]].
    let mean = 0.5 * (sxx + syy);
    let diff = 0.5 * (sxx - syy);
    let root = (diff * diff + sxy * sxy).sqrt();
    let (l1, l2) = (mean + root, (mean - root).max(0.0));
    let angle = 0.5 * (2.0 * sxy).atan2(sxx - syy);
    let (s, co) = angle.sin_cos();
    let e1 = t1 * co + t2 * s;
    let e2 = t2 * co - t1 * s;
    Footprint {
        dir: d,
        dx: e1 * l1.sqrt(),
        dy: e2 * l2.sqrt(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn quad_form(fp: &Footprint, v: DVec3) -> f64 {
        // v^T (dx dx^T + dy dy^T) v
        fp.dx.dot(v).powi(2) + fp.dy.dot(v).powi(2)
    }

    #[test]
    fn widening_adds_the_lobe_to_the_second_moments() {
        let fp = Footprint {
            dir: DVec3::new(0.3, 0.4, -0.866).normalize(),
            dx: DVec3::new(0.01, 0.002, 0.0),
            dy: DVec3::new(0.0, 0.004, 0.003),
        };
        let r = 0.2;
        let w = widen(fp, r);
        let th2 = (r * std::f64::consts::FRAC_PI_2).powi(2);
        let d = fp.dir;
        for v in [DVec3::X, DVec3::Y, DVec3::new(1.0, -2.0, 0.5)] {
            let v = (v - d * d.dot(v)).normalize();
            let want = quad_form(&fp, v) + th2;
            assert!(
                (quad_form(&w, v) - want).abs() < 1e-12 * want.max(1.0),
                "{v}"
            );
        }
        assert_eq!(widen(fp, 0.0), fp);
    }
}
