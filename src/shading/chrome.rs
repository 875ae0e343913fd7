//! Cheap chrome (Greene 1986, section 8): a reflection map that is a smooth gradation of
//! colour by the elevation of the reflected direction, earth colours low and sky colours high,
//! as in "Sexy Robot". It is a 1-D table, so a pixel's reflection cone filters it in 1-D: the
//! pixel filter's weight over the range of elevations the cone covers, from running integrals
//! of the table (exact for its piecewise-linear colour), in O(1) whatever the cone's size.

use super::environment::{leave_offset, Invalid, Sample, Sight};
use super::light::MAX_RADIANCE;
use super::light::{self, Light};
use super::paths::Paths;
use super::rays::{facing_normal, reflected_ray, reflection_footprint, RayCone};
use super::Environment;
use crate::filter::Footprint;
use crate::math::numeric::Finite;
use crate::scene::SurfaceHit;
use glam::{DVec3, Vec3};

use crate::filter::kernel::edge_coverage;

/// A colour by elevation (degrees, -90 to 90): linear between entries, held beyond the first
/// and the last.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct ChromeTable {
    elevation: Vec<f64>,
    colour: Vec<DVec3>,
    /// The running integral of the colour from the first entry, and its own running integral,
    /// at each entry (made from the entries, so not part of what the table is).
    #[serde(skip)]
    once: Vec<DVec3>,
    #[serde(skip)]
    twice: Vec<DVec3>,
}

/// Bins of the pixel filter's weight along the elevation: the filter's marginal is taken as
/// constant within each, the table integrated exactly within each.
const BINS: usize = 32;

/// Below these spreads (degrees) a lookup or a stretch of motion is a point.
const POINT: f64 = 1e-4;

impl ChromeTable {
    /// A table from `(elevation in degrees, colour)` entries; `Err` says what is wrong: none,
    /// elevations out of -90..=90 or not increasing, colours negative or not finite.
    pub fn new(entries: &[(f64, Vec3)]) -> Result<ChromeTable, String> {
        if entries.is_empty() {
            return Err("a chrome table needs at least one (elevation, colour) entry".into());
        }
        for (k, &(e, c)) in entries.iter().enumerate() {
            if !(-90.0..=90.0).contains(&e) {
                return Err(format!(
                    "entry {k}: elevation {e} is not from -90 to 90 degrees"
                ));
            }
            if k > 0 && e <= entries[k - 1].0 {
                return Err(format!(
                    "entry {k}: elevation {e} does not increase from {}",
                    entries[k - 1].0
                ));
            }
            if !c.is_finite() || c.min_element() < 0.0 {
                return Err(format!(
                    "entry {k}: colour {c} must be finite and not negative"
                ));
            }
        }
        let elevation: Vec<f64> = entries.iter().map(|e| e.0).collect();
        let colour: Vec<DVec3> = entries.iter().map(|e| e.1.as_dvec3()).collect();
        let (mut once, mut twice) = (vec![DVec3::ZERO], vec![DVec3::ZERO]);
        for i in 1..entries.len() {
            let h = elevation[i] - elevation[i - 1];
            let (a, b) = (colour[i - 1], colour[i]);
            let (i1, j1) = (once[i - 1], twice[i - 1]);
            once.push(i1 + (a + b) * (0.5 * h));
            twice.push(j1 + i1 * h + (a * 2.0 + b) * (h * h / 6.0));
        }
        Ok(ChromeTable {
            elevation,
            colour,
            once,
            twice,
        })
    }

    /// The preset gradation: dark earth below the horizon, a bright haze at it, deepening
    /// sky blue above.
    pub fn preset() -> ChromeTable {
        let c = |r, g, b| Vec3::new(r, g, b);
        ChromeTable::new(&[
            (-90.0, c(0.05, 0.04, 0.03)),
            (-30.0, c(0.20, 0.15, 0.10)),
            (-2.0, c(0.45, 0.38, 0.30)),
            (0.0, c(1.60, 1.55, 1.45)),
            (4.0, c(1.10, 1.20, 1.35)),
            (35.0, c(0.45, 0.65, 1.05)),
            (90.0, c(0.20, 0.35, 0.80)),
        ])
        .expect("a valid table")
    }

    /// The table's entries as given: elevation (degrees, increasing) and colour.
    pub fn entries(&self) -> impl Iterator<Item = (f64, DVec3)> + '_ {
        self.elevation
            .iter()
            .copied()
            .zip(self.colour.iter().copied())
    }

    /// The colour at elevation `e` (degrees).
    pub fn at(&self, e: f64) -> Vec3 {
        self.parts(e).0.as_vec3()
    }

    /// At elevation `e`: the colour, its running integral and that integral's own.
    fn parts(&self, e: f64) -> (DVec3, DVec3, DVec3) {
        let (el, c) = (&self.elevation, &self.colour);
        let last = el.len() - 1;
        if e <= el[0] || last == 0 {
            let u = e - el[0];
            let (base_i, base_j) = if e <= el[0] {
                (DVec3::ZERO, DVec3::ZERO)
            } else {
                (self.once[0], self.twice[0])
            };
            return (
                c[0],
                base_i + c[0] * u,
                base_j + base_i * u + c[0] * (0.5 * u * u),
            );
        }
        if e >= el[last] {
            let u = e - el[last];
            let (i, j) = (self.once[last], self.twice[last]);
            return (
                c[last],
                i + c[last] * u,
                j + i * u + c[last] * (0.5 * u * u),
            );
        }
        let k = el.partition_point(|&x| x <= e) - 1;
        let u = e - el[k];
        let slope = (c[k + 1] - c[k]) / (el[k + 1] - el[k]);
        let (i, j) = (self.once[k], self.twice[k]);
        (
            c[k] + slope * u,
            i + c[k] * u + slope * (0.5 * u * u),
            j + i * u + c[k] * (0.5 * u * u) + slope * (u * u * u / 6.0),
        )
    }

    /// The table seen by a pixel whose reflected elevation is `e` at its centre and changes by
    /// `spread` degrees per pixel-filter radius (the filter's weight along the elevation is its
    /// marginal), moving from `e` at the start of a stretch by `sweep` degrees over it (0 when
    /// still): the filter's weight integrated against the table, over the stretch.
    pub fn filtered(&self, e: f64, spread: f64, sweep: f64) -> Vec3 {
        let spread = if spread.is_finite() {
            spread.abs().min(360.0)
        } else {
            360.0
        };
        let sweep = if sweep.is_finite() { sweep } else { 0.0 };
        let still = sweep.abs() < POINT;
        if spread < POINT {
            return if still {
                self.at(e + 0.5 * sweep)
            } else {
                ((self.parts(e + sweep).1 - self.parts(e).1) / sweep).as_vec3()
            };
        }
        // The filter's weight in bins of its radius; within each, the mean of the table over
        // the bin's elevations (the mean of the running integral over the stretch, moving).
        let mut sum = DVec3::ZERO;
        let step = 2.0 / BINS as f64;
        let mut below = 0.0;
        for k in 0..BINS {
            let (c0, c1) = (-1.0 + step * k as f64, -1.0 + step * (k + 1) as f64);
            let above = edge_coverage(c1);
            let w = above - below;
            below = above;
            let (lo, hi) = (e + spread * c0, e + spread * c1);
            let mean = if still {
                (self.parts(hi).1 - self.parts(lo).1) / (hi - lo)
            } else {
                let j = |x: f64| self.parts(x).2;
                (j(hi + sweep) - j(hi) - j(lo + sweep) + j(lo)) / ((hi - lo) * sweep)
            };
            sum += mean * w;
        }
        sum.as_vec3()
    }
}

/// `Chrome(table: [(elevation, (r, g, b)), ...], highlights: true)` as written.
#[derive(Debug, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ChromeSchema {
    #[serde(default)]
    pub table: Option<Vec<ChromeEntry>>,
    #[serde(default = "yes")]
    pub highlights: bool,
}

/// A chrome table's entry as written: elevation in degrees, colour.
pub type ChromeEntry = (Finite, (Finite, Finite, Finite));

fn yes() -> bool {
    true
}

impl ChromeSchema {
    /// The material: the preset table unless one is given, each colour within
    /// [`MAX_RADIANCE`] and the elevations in order.
    pub fn check(self) -> Result<super::Material, Invalid> {
        use super::Material;
        let ChromeSchema { table, highlights } = self;
        let table =
            match table {
                None => ChromeTable::preset(),
                Some(t) => {
                    if let Some((i, (_, c))) = t.iter().enumerate().find(|(_, (_, c))| {
                        [c.0 .0, c.1 .0, c.2 .0].iter().any(|&x| x > MAX_RADIANCE)
                    }) {
                        return Err((
                            "table",
                            format!(
                                "chrome table: entry {i}: colour ({}, {}, {}) is over \
                                 {MAX_RADIANCE:e}, the brightest radiance a shot may give",
                                c.0 .0, c.1 .0, c.2 .0
                            ),
                        ));
                    }
                    let entries: Vec<(f64, glam::Vec3)> = t
                        .iter()
                        .map(|(e, c)| (e.0, glam::DVec3::new(c.0 .0, c.1 .0, c.2 .0).as_vec3()))
                        .collect();
                    ChromeTable::new(&entries)
                        .map_err(|why| ("table", format!("chrome table: {why}")))?
                }
            };
        Ok(Material::Chrome {
            table: std::sync::Arc::new(table),
            highlights,
        })
    }
}

/// The colour of the surface `seen`: the table filtered over the reflection's cone in
/// elevation (over a stretch of the shutter, the middle's cone swept from the start's
/// elevation to the end's: a stretch turns little), and the lights' highlights, at the
/// instant or along the stretch's path.
pub(super) fn shade(
    env: &Environment,
    seen: &Sight,
    paths: &Paths,
    table: &ChromeTable,
    highlights: bool,
) -> Vec3 {
    let n = |(h, r, _): Sample| facing_normal(h.normal, -r.dir);
    let elevation = |s: Sample| elevation_spread(&reflection_footprint(s.0, n(s), s.1));
    let m = seen.middle();
    let ray = reflected_ray(m.0, n(m), m.1, leave_offset(m.2));
    let mut c = paths.leaving(m.0, &ray).seen(&ray, |part| match part {
        None => {
            let ((e0, _), (_, spread), (e1, _)) = seen.ends(elevation);
            table.filtered(e0, spread, e1 - e0)
        }
        Some(q) => {
            let (e, spread) = elevation_spread(q);
            table.filtered(e, spread, 0.0)
        }
    });
    if highlights && !env.lights.is_empty() {
        c += match *seen {
            Sight::Instant(s) => highlight(env.lights, s.0, n(s), s.1),
            Sight::Stretch([(h0, r0, _), (hm, rm, _), (h1, r1, _)]) => {
                swept_highlights(env.lights, (h0, r0), (hm, rm), (h1, r1))
            }
        };
    }
    c
}

/// The lights' highlights on `hit` (unit normal `n` facing the viewer) seen along `ray`.
fn highlight(lights: &[Light], hit: &SurfaceHit, n: DVec3, ray: &RayCone) -> Vec3 {
    let dd = [ray.dx, ray.dy];
    let dn = ray.normal_changes(hit);
    light::highlights(lights, hit.point, n, ray.dir, dn, dd)
}

/// Highlights over a stretch of the shutter: the lights' lobes averaged along the path the
/// normal and the view take from the stretch's start through its middle to its end (a
/// quadratic through the three), in steps of a fraction of the lobe's width, each filtered
/// over the middle's footprint.
fn swept_highlights(
    lights: &[Light],
    a: (&SurfaceHit, &RayCone),
    m: (&SurfaceHit, &RayCone),
    b: (&SurfaceHit, &RayCone),
) -> Vec3 {
    let n = |(h, r): (&SurfaceHit, &RayCone)| facing_normal(h.normal, -r.dir);
    let (n0, nm, n1) = (n(a), n(m), n(b));
    let (v0, vm, v1) = (a.1.dir, m.1.dir, b.1.dir);
    let path = (nm - n0).length() + (n1 - nm).length() + (vm - v0).length() + (v1 - vm).length();
    let steps = ((8.0 * path / light::HIGHLIGHT_WIDTH).ceil() as usize).clamp(1, 64);
    let dd = [m.1.dx, m.1.dy];
    let dn = m.1.normal_changes(m.0);
    let quad = |x0: DVec3, xm: DVec3, x1: DVec3, s: f64| {
        (x0 * (2.0 * (1.0 - s) * (0.5 - s))
            + xm * (4.0 * s * (1.0 - s))
            + x1 * (2.0 * s * (s - 0.5)))
            .normalize()
    };
    let mut sum = Vec3::ZERO;
    for i in 0..steps {
        let s = (i as f64 + 0.5) / steps as f64;
        let p = a.0.point.lerp(b.0.point, s);
        sum += light::highlights(lights, p, quad(n0, nm, n1, s), quad(v0, vm, v1, s), dn, dd);
    }
    sum / steps as f32
}

/// The elevation (degrees) of a footprint's direction and its change per pixel-filter radius:
/// the length of the elevation's gradient over the pixel, from the footprint's two axes. At
/// the poles, where elevation turns a corner, the footprint's angular size.
fn elevation_spread(fp: &Footprint) -> (f64, f64) {
    let r = fp.dir;
    let e = r.y.clamp(-1.0, 1.0).asin();
    let cos = (1.0 - r.y * r.y).max(0.0).sqrt();
    let size = fp.dx.length() + fp.dy.length();
    // d(asin y) = dy / cos, of the unit direction's change (its part across r).
    let along = |d: DVec3| (d.y - r.y * r.dot(d)) / cos.max(1e-12);
    let spread = if cos > size {
        along(fp.dx).hypot(along(fp.dy))
    } else {
        size
    };
    (e.to_degrees(), spread.to_degrees())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table() -> ChromeTable {
        ChromeTable::new(&[
            (-60.0, Vec3::new(0.1, 0.2, 0.3)),
            (-5.0, Vec3::new(2.0, 0.5, 0.0)),
            (10.0, Vec3::new(0.3, 1.5, 4.0)),
            (70.0, Vec3::new(1.0, 1.0, 1.0)),
        ])
        .unwrap()
    }

    /// The running integrals against the midpoint rule on the piecewise-linear colour, over
    /// the table's span and past both ends (where the colour is held).
    #[test]
    fn running_integrals_are_the_colours() {
        let t = table();
        let n = 200_000;
        let (a, b) = (-90.0, 90.0);
        let h = (b - a) / n as f64;
        let (mut i, mut j) = (t.parts(a).1, t.parts(a).2);
        for k in 0..n {
            let x = a + h * (k as f64 + 0.5);
            j += i * h + t.parts(x).0 * (0.5 * h * h);
            i += t.parts(x).0 * h;
            if k % 20_000 == 19_999 {
                let (_, gi, gj) = t.parts(a + h * (k + 1) as f64);
                assert!((gi - i).abs().max_element() < 1e-6, "{gi} vs {i}");
                assert!((gj - j).abs().max_element() < 1e-3, "{gj} vs {j}");
            }
        }
    }

    /// Filtered lookups against the pixel filter's marginal applied by brute force: many
    /// elevations across the filter's radius, each weighted by the filter's weight there, and,
    /// moving, many times over the stretch.
    #[test]
    fn filtered_lookups_weigh_the_table_by_the_pixel_filter() {
        let t = table();
        let brute = |e: f64, spread: f64, sweep: f64| {
            let (mut sum, mut wsum) = (DVec3::ZERO, 0.0);
            let (n, m) = (4000, 64);
            for q in 0..m {
                let s0 = e + sweep * (q as f64 + 0.5) / m as f64;
                for k in 0..n {
                    let x = -1.0 + 2.0 * (k as f64 + 0.5) / n as f64;
                    // The marginal: the kernel integrated over the chord at x.
                    let half = (1.0 - x * x).sqrt();
                    let w: f64 = (0..64)
                        .map(|i| {
                            let y = half * (2.0 * (i as f64 + 0.5) / 64.0 - 1.0);
                            crate::filter::kernel::pixel_weight(x * x + y * y)
                        })
                        .sum::<f64>()
                        * half;
                    sum += t.parts(s0 + spread * x).0 * w;
                    wsum += w;
                }
            }
            (sum / wsum).as_vec3()
        };
        for (e, spread, sweep) in [
            (0.0, 3.0, 0.0),
            (-5.0, 20.0, 0.0),
            (-58.0, 8.0, 0.0),
            (80.0, 30.0, 0.0),
            (5.0, 0.5, 0.0),
            (-10.0, 4.0, 25.0),
            (20.0, 10.0, -40.0),
            (0.0, 0.0, 12.0),
        ] {
            let (got, want) = (t.filtered(e, spread, sweep), brute(e, spread, sweep));
            assert!(
                (got - want).abs().max_element() < 4e-3,
                "e {e} spread {spread} sweep {sweep}: {got} vs {want}"
            );
        }
        // A point lookup is the table's colour.
        assert!((t.filtered(3.0, 0.0, 0.0) - t.at(3.0)).abs().max_element() < 1e-6);
    }

    #[test]
    fn a_constant_table_is_constant_however_filtered() {
        let c = Vec3::new(0.7, 0.2, 1.3);
        let t = ChromeTable::new(&[(12.0, c)]).unwrap();
        for (e, spread, sweep) in [(0.0, 0.0, 0.0), (-89.0, 50.0, 0.0), (40.0, 360.0, -100.0)] {
            let got = t.filtered(e, spread, sweep);
            assert!((got - c).abs().max_element() < 1e-5, "{got}");
        }
    }

    #[test]
    fn bad_tables_are_refused() {
        let c = Vec3::ONE;
        assert!(ChromeTable::new(&[]).is_err());
        assert!(ChromeTable::new(&[(0.0, c), (0.0, c)])
            .unwrap_err()
            .contains("increase"));
        assert!(ChromeTable::new(&[(95.0, c)])
            .unwrap_err()
            .contains("-90 to 90"));
        assert!(ChromeTable::new(&[(0.0, -c)])
            .unwrap_err()
            .contains("negative"));
        assert!(ChromeTable::new(&[(0.0, Vec3::NAN)]).is_err());
    }
}
