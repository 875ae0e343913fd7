//! Pass 2's supersampling of a complex pixel over the pixel filter's disc, and the exact
//! coverage of a large sphere's silhouette crossing it alone.

use glam::{DVec2, DVec3};

use super::frame::ObjectFrame;
use super::rays::PixelRays;
use super::tiles::{closest_of, cone_meets_sphere};
use super::{jittered, Px, EMPTY};
use crate::filter::kernel::edge_coverage;
use crate::math::Rng;

/// The smallest radius (pixels) of a sphere's silhouette whose coverage of a pixel is taken
/// from the edge as a straight line: it bows over the filter's disc by 1 / (2 R) pixel at
/// most, which moves the coverage by under 0.01 here.
const MIN_EDGE_RADIUS: f64 = 32.0;

impl ObjectFrame<'_, '_> {
    /// The supersampling grids (shaded samples, coverage probes) and a shaded sample's
    /// footprint in pixels: its share of the pixel's disc; with motion, the whole disc (a
    /// sample stands for a share of the exposure as well, whose motion blurs it anyway, and
    /// a wider footprint is a steadier estimate).
    fn grids(&self) -> (usize, usize, f64) {
        let (grid, cover_grid) = match self.states.len() {
            1 => (self.opts.grid.max(1), self.opts.cover_grid.max(1)),
            _ => (
                self.opts.moving_grid.max(1),
                self.opts.moving_cover_grid.max(1),
            ),
        };
        let spacing = if self.moving() {
            2.0
        } else {
            2.0 / grid as f64
        };
        (grid, cover_grid, spacing)
    }

    /// The pixel's rays at time k; `linear` is the mid-shutter answer of `PixelRays::new`,
    /// which holds at every time with the same lens.
    fn pixel_rays(&self, k: usize, x: usize, y: usize, linear: Option<bool>) -> Option<PixelRays> {
        let (st, uv) = (&self.states[k], self.centre_uv(x, y));
        let j = st.centre_jacobian(x, y, uv)?;
        Some(match linear {
            Some(l) if st.cam.view.flat == self.states[self.k_mid].cam.view.flat => {
                PixelRays::unchecked(j, uv, self.sx, self.sy, l)
            }
            _ => PixelRays::new(&st.rays, j, uv, self.sx, self.sy),
        })
    }

    /// The pixel filter's coverage by a sphere whose silhouette crosses the pixel's disc
    /// with no other object near it, at every time of the frame, averaged over them: the
    /// edge taken straight across the disc ([`edge_coverage`]), so only for a silhouette of
    /// at least `MIN_EDGE_RADIUS` pixels; `None` elsewhere.
    pub(super) fn sphere_edge(&self, x: usize, y: usize) -> Option<f64> {
        let mut sum = 0.0;
        for st in &self.states {
            let j = st.centre_jacobian(x, y, self.centre_uv(x, y))?;
            let (du, dv) = (j.d_du * self.sx, j.d_dv * self.sy);
            // The disc's directions lie within this cone (the margin covers the turn of the
            // directions over the disc).
            let half = 1.1 * (du.length() + dv.length());
            let mut near = st
                .tiles
                .of(x, y)
                .iter()
                .map(|&i| &st.inst[i as usize])
                .filter(|i| cone_meets_sphere(j.dir, half, st.cam.eye, i));
            let (Some(inst), None) = (near.next(), near.next()) else {
                return None;
            };
            let (c, r) = inst.round_sphere()?;
            let to = c - st.cam.eye;
            let dist = to.length();
            if dist <= r {
                return None;
            }
            let (axis, alpha) = (to / dist, (r / dist).asin());
            let cos = j.dir.dot(axis).clamp(-1.0, 1.0);
            let sin = (1.0 - cos * cos).sqrt();
            if sin < 1e-9 {
                return None;
            }
            // The angle from the sphere's centre, and its change per pixel.
            let theta = cos.acos();
            let grad = DVec2::new(-axis.dot(du), -axis.dot(dv)) / sin;
            let g = grad.length();
            if g.is_nan() || g <= 0.0 || alpha < MIN_EDGE_RADIUS * g {
                return None;
            }
            sum += edge_coverage((alpha - theta) / g);
        }
        Some(sum / self.states.len() as f64)
    }

    /// A complex pixel: (whether the lens shows its centre, its values).
    pub(super) fn supersample(&self, x: usize, y: usize, miss: bool) -> (bool, Px) {
        let (grid, cover_grid, spacing) = self.grids();
        // A sample's footprint is `spacing` pixels wide and the samples lie 2 / grid apart:
        // its first bounce is split no finer than that ([`Paths::splitting`]): once in a
        // moving pixel (a 2-pixel footprint, 3 x 3 samples), not at all in a still one.
        let splits = (spacing * grid as f64 / 2.0).log2().floor().max(0.0) as u32;
        let states = &self.states;
        let Some(mid) = self.pixel_rays(self.k_mid, x, y, None) else {
            // A pixel the lens does not show at its centre stays empty, like the background's.
            return (false, EMPTY);
        };
        let mut rays: Vec<Option<Option<PixelRays>>> = vec![None; states.len()];
        rays[self.k_mid] = Some(Some(mid));
        let mut rays_at =
            |k: usize| *rays[k].get_or_insert_with(|| self.pixel_rays(k, x, y, Some(mid.linear)));
        let mut rng = Rng(self.opts.seed
            ^ (self.frame.to_bits()).wrapping_mul(0x9e37_79b9_7f4a_7c15)
            ^ ((y * self.width + x) as u64).wrapping_mul(0x2545_f491_4f6c_dd1d));
        // Sample s's time: a golden-ratio sequence from a random start, so that the times of
        // any run of samples (and so of any part of the pixel) spread over the exposure.
        let start = rng.next_f64();
        let time_of = |s: usize| {
            let u = (start + s as f64 * 0.618_033_988_749_895).fract();
            ((u * states.len() as f64) as usize).min(states.len() - 1)
        };
        // Colour from the shaded samples, each with a footprint of their spacing; they give
        // the normal, and the coverage and depth too where nothing misses.
        let (mut c, mut shaded, mut wsum) = (DVec3::ZERO, 0.0f64, 0.0f64);
        let (mut nsum, mut dmin) = (DVec3::ZERO, f64::INFINITY);
        let mut landed = 0;
        jittered(&mut rng, grid, |o, w, s| {
            let k = time_of(s);
            let Some(ray) = rays_at(k).and_then(|r| r.ray(&states[k].rays, o, spacing)) else {
                return;
            };
            wsum += w;
            let st = &states[k];
            if let Some(h) = closest_of(&st.inst, st.tiles.of(x, y), st.cam.eye, ray.dir) {
                c += self.shade(&h, &ray, &st.inst, splits).as_dvec3() * w;
                shaded += w;
                nsum += h.normal * w;
                dmin = dmin.min(h.t);
                landed += 1;
            }
        });
        let mut cover = if wsum > 0.0 { shaded / wsum } else { 0.0 };
        let edge = miss || shaded < wsum;
        // One large sphere's silhouette crossing the disc, alone: its coverage exactly (a
        // shaded sample landed, for the colour and depth).
        if let Some(c) = (edge && landed > 0)
            .then(|| self.sphere_edge(x, y))
            .flatten()
        {
            cover = c;
        } else if edge {
            // An edge may cross the pixel: coverage and depth from many cheap probes (a
            // distance each, no shading).
            let (mut psum, mut hit) = (0.0f64, 0.0f64);
            let mut hits: Vec<(usize, DVec2, f64)> = Vec::with_capacity(cover_grid * cover_grid);
            jittered(&mut rng, cover_grid, |o, w, s| {
                let k = time_of(s);
                let st = &states[k];
                let Some(d) = rays_at(k).and_then(|r| r.dir(&st.rays, o)) else {
                    return;
                };
                psum += w;
                let t = st.tiles.of(x, y).iter().fold(f64::INFINITY, |t, &i| {
                    st.inst[i as usize].distance(st.cam.eye, d, t).unwrap_or(t)
                });
                if t < f64::INFINITY {
                    hit += w;
                    dmin = dmin.min(t);
                    hits.push((k, o, w));
                }
            });
            cover = if psum > 0.0 { hit / psum } else { 0.0 };
            // Covered for part of the shutter: few shaded samples landed, and their mean
            // would be noise. Shade probes that hit, spread evenly over them, up to a grid's
            // worth in all. (In a still frame the stratified samples serve; one probe's hit
            // is shaded when none landed.)
            let want = if self.moving() { grid * grid } else { 1 };
            if cover > 0.0 && 2 * landed < want.max(2) && hits.len() > landed {
                let extra = (want - landed).min(hits.len());
                for e in 0..extra {
                    let (k, o, w) = hits[e * hits.len() / extra];
                    let st = &states[k];
                    let Some(ray) = rays_at(k).and_then(|r| r.ray(&st.rays, o, spacing)) else {
                        continue;
                    };
                    let ids = st.tiles.of(x, y);
                    if let Some(h) = closest_of(&st.inst, ids, st.cam.eye, ray.dir) {
                        c += self.shade(&h, &ray, &st.inst, splits).as_dvec3() * w;
                        shaded += w;
                        nsum += h.normal * w;
                    }
                }
            }
        }
        if !(cover > 0.0 && shaded > 0.0) {
            return (true, EMPTY);
        }
        (
            true,
            Px {
                colour: (c * (cover / shaded)).as_vec3(),
                alpha: cover as f32,
                depth: dmin as f32,
                normal: nsum.normalize_or_zero().as_vec3(),
            },
        )
    }
}
