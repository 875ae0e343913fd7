//! Glass: refraction through near objects (Greene 1986, section 1: a ray meeting a surface
//! is split into reflected and refracted parts, and "bending" the ray may convey the
//! impression of refraction).
//!
//! A glass pixel is a short list of world lookups ([`Lookup`]), each a weight and an EWA
//! footprint, which the material sums:
//! - the reflected part, `F` of the light, by the exact dielectric Fresnel reflectance at the
//!   view angle ([`super::fresnel`]), looked up like a mirror's;
//! - [`GlassMode::Bent`]: the rest refracted once at the surface hit and looked up in the
//!   refracted direction (the paper's approximation);
//! - [`GlassMode::Traced`]: the rest followed through the object: Snell's law at entry and
//!   at every inner hit, where the Fresnel split sends `1 - F` out to the world and `F` on
//!   inside (all of it past the critical angle), for up to [`MAX_INTERNAL_BOUNCES`]
//!   internal reflections (or until the light left inside is negligible).
//!
//! Every lookup's footprint comes from ray differentials (Igehy 1999) carried through each
//! refraction and reflection: the ray's origin and direction change per output pixel, moved
//! to each hit ([`SurfaceHit::transfer`]) and turned there with the normal's change. So the
//! world seen through a glass ball is filtered where the ball minifies it and sharp where it
//! magnifies it, as any background pixel.
//!
//! Radiance across a boundary scales by the squared ratio of indices; a ray that enters and
//! leaves the object gets the factor and its inverse, so the weights here leave both out.
//! `tint` colours the light that passes through, once a pass whatever the thickness.

use super::environment::{leave_offset, Invalid, Sample, Sight};
use super::fresnel::{MAX_IOR, MIN_IOR};
use super::Environment;
use crate::math::numeric::Finite;
use glam::{DVec3, Vec3};

use super::fresnel::fresnel_dielectric;
use super::paths::{Paths, Ray};
#[cfg(doc)]
use super::rays::reflected_ray;
use super::rays::{facing_normal, reflection, RayCone};
use crate::filter::Footprint;
use crate::scene::{Instance, SurfaceHit};

/// How a glass object refracts (`mode:` in a shot).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum GlassMode {
    /// One refraction at the surface hit, then the world (the paper's bent ray).
    Bent,
    /// Through the object: refraction at entry and exit, internal reflections (the default).
    #[default]
    Traced,
}

crate::named!(GlassMode {
    Bent => "bent": "one refraction at the surface, then the world (the paper's bent ray)",
    Traced => "traced": "through the object: Snell and Fresnel at every surface, internal reflections",
});

/// Internal reflections a traced ray follows before the light still inside is dropped. A
/// sphere keeps `F^k` of it after `k` (under 1e-9 after 8 at ior 1.5 away from grazing); a
/// box can hold light by total internal reflection a few times before it leaves.
pub const MAX_INTERNAL_BOUNCES: usize = 8;

/// A traced path ends when what it may still carry, the light left inside times a bound of
/// the world's radiance, is under this share of the world's mean radiance
/// ([`path_floor`]). A path ended by its weight alone misses the sun: a glass ball of ior 1.5
/// face on keeps (1 - R) R^2, about 0.0015 of the light, after two inner reflections, and
/// where that path looks at a sun of a thousand times the sky it is most of the pixel.
pub const MIN_CONTRIBUTION: f64 = 2e-3;

/// The light left inside under which a traced path ends, in a world of mean radiance `mean`
/// whose radiance is at most `max`: [`MIN_CONTRIBUTION`] `* mean / max`, or
/// [`MIN_CONTRIBUTION`] itself where the world gives no bound.
pub fn path_floor(range: Option<(f32, f32)>) -> f64 {
    match range {
        Some((mean, max)) if mean > 0.0 && max >= mean => {
            MIN_CONTRIBUTION * mean as f64 / max as f64
        }
        _ => MIN_CONTRIBUTION,
    }
}

/// One world lookup of a glass pixel: its weight and the ray that leaves the glass.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lookup {
    pub weight: Vec3,
    pub ray: Ray,
}

impl Lookup {
    /// The world footprint the lookup reads.
    pub fn fp(&self) -> Footprint {
        self.ray.footprint()
    }
}

/// The lookups of one glass pixel, held without allocating: at most the outer reflection and
/// one exit per inner hit.
#[derive(Clone, Copy, Debug)]
pub struct Lookups {
    items: [Lookup; MAX_INTERNAL_BOUNCES + 2],
    len: usize,
}

impl Default for Lookups {
    fn default() -> Self {
        Lookups {
            items: [Lookup {
                weight: Vec3::ZERO,
                ray: Ray {
                    o: DVec3::ZERO,
                    d: Footprint::NOWHERE.dir,
                    d_o: [DVec3::ZERO; 2],
                    d_d: [Footprint::NOWHERE.dx, Footprint::NOWHERE.dy],
                },
            }; MAX_INTERNAL_BOUNCES + 2],
            len: 0,
        }
    }
}

impl Lookups {
    fn clear(&mut self) {
        self.len = 0;
    }

    fn push(&mut self, l: Lookup) {
        if self.len < self.items.len() {
            self.items[self.len] = l;
            self.len += 1;
        }
    }
}

impl std::ops::Deref for Lookups {
    type Target = [Lookup];

    fn deref(&self) -> &[Lookup] {
        &self.items[..self.len]
    }
}

/// The refracted direction of unit `d` at unit normal `n` (on `d`'s side: `d.n < 0`) into a
/// medium `eta` times as dense, and its change for each pair of changes (of `d`, of `n`) in
/// `changes`; `None` past the critical angle.
pub fn refraction(
    d: DVec3,
    n: DVec3,
    eta: f64,
    changes: [(DVec3, DVec3); 2],
) -> Option<(DVec3, [DVec3; 2])> {
    let k = 1.0 / eta;
    let cos_i = (-d.dot(n)).clamp(0.0, 1.0);
    let sin2_t = k * k * (1.0 - cos_i * cos_i);
    if sin2_t.is_nan() || sin2_t >= 1.0 {
        return None;
    }
    let cos_t = (1.0 - sin2_t).sqrt();
    let mu = k * cos_i - cos_t;
    let t = d * k + n * mu;
    // d(cos_t) = k^2 cos_i d(cos_i) / cos_t, held finite at the critical angle.
    let change = |(dd, dn): (DVec3, DVec3)| {
        let dcos_i = -(dd.dot(n) + d.dot(dn));
        let dcos_t = k * k * cos_i * dcos_i / cos_t.max(1e-6);
        dd * k + dn * mu + n * (k * dcos_i - dcos_t)
    };
    Some((t.normalize(), [change(changes[0]), change(changes[1])]))
}

/// The world lookups of a glass surface of index `ior` and `tint` that `ray` hits at `hit`
/// on `inst` (the object hit), written into `out` (cleared first). A traced path ends where
/// the light left inside falls under `floor` ([`path_floor`]).
#[allow(clippy::too_many_arguments)]
pub fn glass_lookups(
    hit: &SurfaceHit,
    ray: &RayCone,
    inst: &Instance,
    ior: f64,
    tint: Vec3,
    mode: GlassMode,
    floor: f64,
    out: &mut Lookups,
) {
    out.clear();
    let d = ray.dir;
    let n = facing_normal(hit.normal, -d);
    let f = fresnel_dielectric(-n.dot(d), ior);
    let d_p = ray.point_changes(hit);
    let d_n = [hit.normal_change(d_p[0]), hit.normal_change(d_p[1])];
    let changes = [(ray.dx, d_n[0]), (ray.dy, d_n[1])];
    let hair = leave_offset(inst);
    if f.reflected > 0.0 {
        // The mirror's ray ([`reflected_ray`]), from the changes made once.
        let (m, d_m) = reflection(d, n, changes);
        out.push(Lookup {
            weight: Vec3::splat(f.reflected as f32),
            ray: Ray {
                o: hit.point + hit.geometric * hair,
                d: m,
                d_o: d_p,
                d_d: d_m,
            },
        });
    }
    let mut w = 1.0 - f.reflected;
    if w <= 0.0 {
        return;
    }
    let Some((t, d_t)) = refraction(d, n, ior, changes) else {
        return;
    };
    let mut r = Ray {
        o: hit.point,
        d: t,
        d_o: d_p,
        d_d: d_t,
    };
    if mode == GlassMode::Bent {
        // Bent: the ray goes on from the surface (into it) to the world, meeting nothing of
        // its own object.
        r.o = hit.point - hit.geometric * hair;
        out.push(Lookup {
            weight: tint * w as f32,
            ray: r,
        });
        return;
    }
    // Inside: start just under the entry surface (a sphere's chords need no offset).
    let round = inst.round_sphere();
    let mut side = -hit.geometric;
    for _ in 0..=MAX_INTERNAL_BOUNCES {
        let inner = match round {
            Some((c, radius)) => Inner::on_sphere(c, radius, r.o, r.d),
            None => inst
                .intersect(r.o + side * hair, r.d, f64::INFINITY)
                .map(Inner::Hit),
        };
        let Some(h) = inner else {
            // The ray meets no more surface (rounding at a grazing entry): it goes on to the
            // world as it is.
            out.push(Lookup {
                weight: tint * w as f32,
                ray: Ray {
                    o: r.o + side * hair,
                    ..r
                },
            });
            return;
        };
        let n = facing_normal(h.normal(), -r.d);
        let d_p = [
            h.transfer(r.d, r.d_o[0], r.d_d[0]),
            h.transfer(r.d, r.d_o[1], r.d_d[1]),
        ];
        let d_n = [h.normal_change(d_p[0]), h.normal_change(d_p[1])];
        let changes = [(r.d_d[0], d_n[0]), (r.d_d[1], d_n[1])];
        let f = fresnel_dielectric(-n.dot(r.d), 1.0 / ior);
        if let Some((e, d_e)) = refraction(r.d, n, 1.0 / ior, changes) {
            out.push(Lookup {
                weight: tint * (w * (1.0 - f.reflected)) as f32,
                ray: Ray {
                    // Out of the object: the inner hit's geometric normal faces inside.
                    o: h.point() - h.geometric() * hair,
                    d: e,
                    d_o: d_p,
                    d_d: d_e,
                },
            });
        }
        w *= f.reflected;
        if w < floor {
            return;
        }
        let (m, d_m) = reflection(r.d, n, changes);
        r = Ray {
            o: h.point(),
            d: m,
            d_o: d_p,
            d_d: d_m,
        };
        // The inner hit's geometric normal faces the inside, where the reflection goes.
        side = h.geometric();
    }
}

/// A hit from inside an object: on a sphere (under a uniform scale) by its chord, in closed
/// form; on anything else, the object's own hit. (One lives on the stack per inner hit; the
/// sizes' difference costs nothing there.)
#[allow(clippy::large_enum_variant)]
enum Inner {
    Sphere {
        /// The chord's length, from the ray's origin to the point.
        t: f64,
        point: DVec3,
        /// Unit, towards the centre (the inside, where the ray comes from).
        normal: DVec3,
        radius: f64,
    },
    Hit(SurfaceHit),
}

impl Inner {
    /// Where a ray from `o` on the sphere along unit `d` (into it) meets it again: at the
    /// chord's length `-2 (o - c).d`; `None` for a ray that does not go in (rounding at a
    /// grazing entry).
    fn on_sphere(c: DVec3, radius: f64, o: DVec3, d: DVec3) -> Option<Inner> {
        let t = -2.0 * (o - c).dot(d);
        if t.is_nan() || t <= 0.0 {
            return None;
        }
        let out = (o + d * t - c).normalize();
        Some(Inner::Sphere {
            t,
            point: c + out * radius,
            normal: -out,
            radius,
        })
    }

    fn point(&self) -> DVec3 {
        match self {
            Inner::Sphere { point, .. } => *point,
            Inner::Hit(h) => h.point,
        }
    }

    fn normal(&self) -> DVec3 {
        match self {
            Inner::Sphere { normal, .. } => *normal,
            Inner::Hit(h) => h.normal,
        }
    }

    fn geometric(&self) -> DVec3 {
        match self {
            Inner::Sphere { normal, .. } => *normal,
            Inner::Hit(h) => h.geometric,
        }
    }

    /// [`SurfaceHit::transfer`].
    fn transfer(&self, dir: DVec3, d_origin: DVec3, dd: DVec3) -> DVec3 {
        match self {
            Inner::Sphere { t, normal, .. } => {
                let dn = dir.dot(*normal);
                let dn = if dn.abs() < 1e-6 { -1e-6 } else { dn };
                let q = d_origin + dd * *t;
                q - dir * (q.dot(*normal) / dn)
            }
            Inner::Hit(h) => h.transfer(dir, d_origin, dd),
        }
    }

    /// [`SurfaceHit::normal_change`]: the inward normal of a sphere turns by `-dp / radius`.
    fn normal_change(&self, dp: DVec3) -> DVec3 {
        match self {
            Inner::Sphere { normal, radius, .. } => {
                let dp = dp - *normal * normal.dot(dp);
                -dp / *radius
            }
            Inner::Hit(h) => h.normal_change(dp),
        }
    }
}

/// `Glass(ior: n, tint: (r, g, b), mode: bent)` as written.
#[derive(Debug, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GlassSchema {
    #[serde(default = "glass_ior")]
    pub ior: Finite,
    #[serde(default)]
    pub tint: Option<(Finite, Finite, Finite)>,
    #[serde(default)]
    pub mode: GlassMode,
}

fn glass_ior() -> Finite {
    Finite(1.5)
}

impl GlassSchema {
    /// The material: its index within [`MIN_IOR`, `MAX_IOR`], its tint a share of light.
    pub fn check(self) -> Result<super::Material, Invalid> {
        use super::Material;
        let GlassSchema { ior, tint, mode } = self;
        if !(MIN_IOR..=MAX_IOR).contains(&ior.0) {
            return Err((
                "ior",
                format!(
                    "ior (a refractive index) must be from {MIN_IOR} to {MAX_IOR}, got {}",
                    ior.0
                ),
            ));
        }
        let tint = match tint {
            None => glam::Vec3::ONE,
            Some((r, g, b)) => {
                let v = [r.0, g.0, b.0];
                if v.iter().any(|&x| !(0.0..=1.0).contains(&x)) {
                    return Err((
                            "tint",
                            format!(
                                "tint ({}, {}, {}) must be from 0 to 1 per channel (the share of light glass lets through)",
                                v[0], v[1], v[2]
                            ),
                        ));
                }
                glam::DVec3::from_array(v).as_vec3()
            }
        };
        Ok(Material::Glass {
            ior: ior.0,
            tint,
            mode,
        })
    }
}

/// The colour of the surface `seen`: what each of its lookups sees (the Fresnel split, bent
/// once or traced through the object, [`glass_lookups`]): a near object within `paths`'
/// bounces, else the world. Over a stretch of the shutter each lookup is swept from the
/// start's direction to the end's, with the middle's footprint and weight by Simpson's rule,
/// where the three see the same sequence of surfaces; else (a ray crossing the critical
/// angle) the stretch is Simpson's rule over the three instants.
pub(super) fn shade(
    env: &Environment,
    seen: &Sight,
    paths: &Paths,
    ior: f64,
    tint: Vec3,
    mode: GlassMode,
) -> Vec3 {
    let floor = path_floor(env.sampler.radiance_range());
    let of = |(h, r, i): Sample| {
        let mut out = Lookups::default();
        glass_lookups(h, r, i, ior, tint, mode, floor, &mut out);
        out
    };
    match *seen {
        Sight::Instant(s) => lookups(env, paths, &of(s)),
        Sight::Stretch(_) => {
            let (l0, lm, l1) = seen.ends(of);
            if l0.len() == lm.len() && lm.len() == l1.len() {
                lm.iter()
                    .zip(l0.iter().zip(l1.iter()))
                    .map(|(m, (a, b))| {
                        let w = (a.weight + m.weight * 4.0 + b.weight) / 6.0;
                        let fp = m.fp();
                        w * paths.seen(&m.ray, |part| match part {
                            None => env
                                .sampler
                                .sample_swept_with(&fp, a.ray.d, b.ray.d, &env.reflection)
                                .unwrap_or(Vec3::ZERO),
                            Some(q) => env.lookup(q),
                        })
                    })
                    .sum()
            } else {
                (lookups(env, paths, &l0)
                    + lookups(env, paths, &lm) * 4.0
                    + lookups(env, paths, &l1))
                    / 6.0
            }
        }
    }
}

/// A glass lookup that carries less than this share of the pixel's light (a weak outer
/// reflection face on, the light leaving after an inner reflection) is filtered trilinearly
/// ([`Sampler::sample_cheap`]): isotropic, so blurrier where the footprint is long, by an
/// amount the weight makes small; it keeps a glass frame within twice a mirror frame (the
/// report's "cost of glass" table).
pub const MINOR_WEIGHT: f32 = 0.1;

/// The sum of what glass lookups see: a near object within `paths`' bounces, else the world,
/// by EWA for those of [`MINOR_WEIGHT`] or more and by the cheap trilinear lookup for the
/// rest.
pub(super) fn lookups(env: &Environment, paths: &Paths, lookups: &[Lookup]) -> Vec3 {
    lookups
        .iter()
        .map(|l| {
            let world = |fp: &Footprint| {
                if l.weight.max_element() < MINOR_WEIGHT {
                    env.sampler.sample_cheap(fp, &env.reflection)
                } else {
                    env.sampler.sample_with(fp, &env.reflection)
                }
                .unwrap_or(Vec3::ZERO)
            };
            l.weight * paths.seen(&l.ray, |part| world(part.unwrap_or(&l.fp())))
        })
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Snell's law, sin_t = sin_i / eta, and the plane of incidence kept.
    #[test]
    fn refraction_obeys_snell() {
        let n = DVec3::Y;
        for eta in [1.0, 1.33, 1.5, 1.0 / 1.5] {
            for deg in [0.0f64, 10.0, 30.0, 41.0, 60.0, 89.0] {
                let th = deg.to_radians();
                let d = DVec3::new(th.sin(), -th.cos(), 0.0);
                let z = [(DVec3::ZERO, DVec3::ZERO); 2];
                match refraction(d, n, eta, z) {
                    Some((t, _)) => {
                        let sin_t = t.x.hypot(t.z);
                        assert!((sin_t - th.sin() / eta).abs() < 1e-12, "{eta} {deg}");
                        assert!(t.z.abs() < 1e-15 && t.y < 0.0);
                        assert!((t.length() - 1.0).abs() < 1e-12);
                    }
                    None => assert!(th.sin() / eta >= 1.0, "{eta} {deg}"),
                }
            }
        }
    }

    /// The differential of the refracted direction against central differences of the
    /// refraction itself, into and out of the dense medium.
    #[test]
    fn refraction_change_is_the_derivative() {
        let d0 = DVec3::new(0.3, -0.8, 0.2).normalize();
        let n0 = DVec3::new(0.1, 1.0, -0.2).normalize();
        let (dd, dn) = (DVec3::new(0.2, 0.1, -0.4), DVec3::new(-0.3, 0.05, 0.1));
        // The changes of the unit vectors d0 + s dd and n0 + s dn at s = 0.
        let dd_u = dd - d0 * d0.dot(dd);
        let dn_u = dn - n0 * n0.dot(dn);
        for eta in [1.5, 1.0 / 1.2] {
            let (_, [ch, _]) = refraction(d0, n0, eta, [(dd_u, dn_u); 2]).unwrap();
            let at = |s: f64| {
                let (d, n) = ((d0 + dd * s).normalize(), (n0 + dn * s).normalize());
                refraction(d, n, eta, [(DVec3::ZERO, DVec3::ZERO); 2])
                    .unwrap()
                    .0
            };
            let h = 1e-6;
            let fd = (at(h) - at(-h)) / (2.0 * h);
            assert!(
                (ch - fd).length() < 1e-6 * fd.length(),
                "{eta}: {ch} vs {fd}"
            );
        }
    }
}
