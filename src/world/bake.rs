//! Baking: a flat or function world resampled into a cube projection and its mip pyramid, so
//! that mip-mapped filters can read it.
//!
//! A cube texel should hold the world's mean over the texel's solid angle. Texels finer than
//! the source are baked by pulling: the mean of four bilinear lookups at the texel's quarter
//! points ([`bake`]). Texels coarser than the source (two of its pixels or more) are better
//! and far more cheaply made by pushing: every source pixel's quarters are added to the texel
//! holding them, weighted by their solid angle ([`splat`]). [`pyramid`] uses each where it
//! serves, and builds no level finer than a render reads.

use glam::{DMat3, DVec2, DVec3, Vec3, Vec4};
use rayon::prelude::*;

use super::image::{bilinear, Image};
use super::mip::{halvings, level_sizes, MipCube};
use super::{flat_lookup, CubeMap, Interp, World};
use crate::math::geom::{CubeFace, FaceSet, FaceUv};
use crate::math::numeric::fast_atan2;
use crate::projection::cube::{dir_from_face_uv, face_components};
use crate::projection::{equirect_dir, Flat};

/// Bakes `world` into a cube of face edge `n` (only the faces in `faces`; the others stay
/// black), each texel the mean of a 2x2 grid of lookups (bilinear for images, exact for
/// functions).
pub fn bake(world: &World, n: usize, faces: FaceSet) -> CubeMap {
    let mut cube = CubeMap::new(n, false);
    for face in faces.iter() {
        let img = &mut cube.faces[face.index()];
        img.pixels
            .par_chunks_mut(n)
            .enumerate()
            .for_each(|(y, row)| match world {
                World::Flat {
                    image,
                    view:
                        crate::projection::View {
                            flat: Flat::Equirect,
                            world_from_view,
                        },
                } => pulled_equirect_row(image, *world_from_view, face, y, row),
                _ => {
                    for (x, px) in row.iter_mut().enumerate() {
                        *px = pulled_texel(world, face, x, y, n);
                    }
                }
            });
    }
    cube
}

/// Texel (x, y) of `face` of a cube of edge `n`, by four bilinear lookups at its quarter points.
fn pulled_texel(world: &World, face: CubeFace, x: usize, y: usize, n: usize) -> Vec3 {
    let mut sum = Vec3::ZERO;
    for (sx, sy) in [(0.25, 0.25), (0.75, 0.25), (0.25, 0.75), (0.75, 0.75)] {
        let uv = DVec2::new((x as f64 + sx) / n as f64, (y as f64 + sy) / n as f64);
        let d = dir_from_face_uv(FaceUv { face, uv });
        sum += world.sample(d, Interp::Bilinear).unwrap_or(Vec3::ZERO);
    }
    sum * 0.25
}

/// Row `y` of `face` of a lat-long image's bake: [`pulled_texel`]'s four bilinear lookups a
/// texel, with the face's axes turned into the image's frame once a row and the image's
/// rows read directly (the lookups near a pole, whose rows reach over it, go through
/// [`flat_lookup`], as [`World::sample`] does), longitude and latitude by [`fast_atan2`].
/// The values are `pulled_texel`'s but for rounding.
fn pulled_equirect_row(
    image: &Image,
    world_from_view: DMat3,
    face: CubeFace,
    y: usize,
    row: &mut [Vec3],
) {
    let n = row.len() as f64;
    let m = world_from_view.transpose();
    let (normal, right, down) = (m * face.normal(), m * face.right(), m * face.down());
    let (w, h) = (image.width, image.height);
    let lookup = |d: DVec3| -> Vec3 {
        let lon = fast_atan2(d.x, -d.z);
        let lat = fast_atan2(d.y, (d.x * d.x + d.z * d.z).sqrt());
        let uv = DVec2::new(
            lon * (1.0 / std::f64::consts::TAU) + 0.5,
            0.5 - lat * (1.0 / std::f64::consts::PI),
        );
        // Rows iy and iy + 1 within the image: `bilinear` with the rows read directly and
        // columns wrapped by a step (a lookup reaches at most one column past either side).
        let (x, y) = (uv.x * w as f64, uv.y * h as f64);
        let (ix, iy) = ((x - 0.5).floor() as isize, (y - 0.5).floor() as isize);
        if iy < 0 || iy + 1 >= h as isize || !(-1..w as isize).contains(&ix) {
            return flat_lookup(image, &Flat::Equirect, uv, Interp::Bilinear);
        }
        bilinear(x, y, |tx, ty| {
            let tx = if tx < 0 {
                w - 1
            } else if tx >= w as isize {
                0
            } else {
                tx as usize
            };
            image.pixels[ty as usize * w + tx]
        })
    };
    for (x, px) in row.iter_mut().enumerate() {
        let mut sum = Vec3::ZERO;
        for (sx, sy) in [(0.25, 0.25), (0.75, 0.25), (0.25, 0.75), (0.75, 0.75)] {
            let a = (x as f64 + sx) / n * 2.0 - 1.0;
            let b = (y as f64 + sy) / n * 2.0 - 1.0;
            sum += lookup(normal + right * a + down * b);
        }
        *px = sum * 0.25;
    }
}

/// The pyramid of `world` for the filters, level 0 of face edge `n`, holding levels `first`
/// and coarser (finer ones are not built), of the faces in `faces`.
///
/// For a lat-long image: level 0 is [`bake`]d and each level below is halved from the one
/// above, down to the first level whose texels span two source pixels at a face's centre,
/// which is [`splat`]ted from the source instead, and the rest are halved from it. The levels
/// are the same whatever `first` is, so planning changes no value; a minified view that reads
/// only the splatted level and coarser ones never bakes level 0. Other worlds bake level 0 and
/// halve.
pub fn pyramid(world: &World, n: usize, faces: FaceSet, first: usize) -> MipCube {
    let sizes = level_sizes(n);
    let first = first.min(sizes.len() - 1);
    let built = |levels: Vec<CubeMap>, at: usize| MipCube {
        levels,
        faces,
        first: at,
        n0: n,
    };
    let Some(k) = splat_level(world, &sizes) else {
        return built(halvings(bake(world, n, faces), faces, usize::MAX), 0).keep_from(first);
    };
    let coarse = halvings(splat(world, sizes[k], faces), faces, usize::MAX);
    if first >= k {
        return built(coarse, k).keep_from(first);
    }
    let mut levels = halvings(bake(world, n, faces), faces, k);
    levels.extend(coarse);
    built(levels, 0).keep_from(first)
}

/// The first level of `sizes` that [`splat`] can make from `world`: a lat-long image's, whose
/// texels at a face's centre (where a cube is least dense) span two source pixels or more.
fn splat_level(world: &World, sizes: &[usize]) -> Option<usize> {
    let World::Flat {
        image,
        view: crate::projection::View {
            flat: Flat::Equirect,
            ..
        },
    } = world
    else {
        return None;
    };
    // A face of edge m spans 90 degrees at its centre with m / 2 texels per unit of tan, so a
    // texel there is 2 / m radians; a source pixel is 2 pi / W.
    let pixel = std::f64::consts::TAU / image.width as f64;
    sizes.iter().position(|&m| 2.0 / m as f64 >= 2.0 * pixel)
}

/// Bytes the partial sums of one [`splat`] may take together (each band of source rows keeps
/// a set of sums for every texel).
pub const SPLAT_SUM_BYTES: usize = 256 << 20;

/// A lat-long `world` pushed into a cube of face edge `n` (the faces in `faces`): each texel
/// the solid-angle-weighted mean of the source pixels' quarters whose directions fall in it,
/// each quarter carrying its pixel's value. For texels of two source pixels or more; a texel
/// that no quarter reaches (only possible where texels are smaller) is pulled.
pub fn splat(world: &World, n: usize, faces: FaceSet) -> CubeMap {
    let World::Flat { image, view } = world else {
        return bake(world, n, faces);
    };
    let (w, h) = (image.width, image.height);
    // Sub-sample rows and columns: latitude and longitude of each quarter, its trigonometry,
    // and the solid angle of a quarter pixel in each row (the band between its edges).
    let sub_rows: Vec<(f64, f64, f64)> = (0..2 * h)
        .map(|j| {
            let v = (j as f64 + 0.5) / (2 * h) as f64;
            let d = equirect_dir(0.5, v);
            let edge = |k: f64| {
                (std::f64::consts::FRAC_PI_2 - std::f64::consts::PI * k / (2 * h) as f64).sin()
            };
            let band = (edge(j as f64) - edge(j as f64 + 1.0)).abs();
            ((d.x * d.x + d.z * d.z).sqrt(), d.y, band)
        })
        .collect();
    let sub_cols: Vec<(f64, f64)> = (0..2 * w)
        .map(|i| {
            let lon = ((i as f64 + 0.5) / (2 * w) as f64 - 0.5) * std::f64::consts::TAU;
            (lon.sin(), lon.cos())
        })
        .collect();
    let dlon = std::f64::consts::TAU / (2 * w) as f64;
    let m: DMat3 = view.world_from_view;
    let half_n = 0.5 * n as f64;
    // Sums of (r, g, b, weight) per texel of the faces built (f32: a texel holds at most a few
    // thousand quarters, near the poles), one set per band of source rows, added up band by
    // band. The bands are set by the sizes alone, not by the machine's threads, so that every
    // machine adds in the same order and makes the same texels: up to four, fewer where their
    // sets would pass [`SPLAT_SUM_BYTES`].
    let texels = 6 * n * n;
    let set_bytes = texels * std::mem::size_of::<Vec4>();
    let bands = (SPLAT_SUM_BYTES / set_bytes.max(1)).clamp(1, 4);
    let band_rows = (2 * h).div_ceil(bands);
    let sums = (0..bands)
        .into_par_iter()
        .map(|t| {
            let mut acc = vec![Vec4::ZERO; texels];
            let rows = sub_rows
                .iter()
                .enumerate()
                .skip(t * band_rows)
                .take(band_rows);
            for (j, &(cl, sl, band)) in rows {
                let weight = (band * dlon) as f32;
                let row = &image.pixels[(j / 2) * w..][..w];
                // The row's directions are m (cl sin, sl, -cl cos) of each column's longitude.
                let (along, up, across) = (m.x_axis * cl, m.y_axis * sl, m.z_axis * -cl);
                for (i, &(so, co)) in sub_cols.iter().enumerate() {
                    let d: DVec3 = along * so + up + across * co;
                    let (face, m, r, dn) = face_components(d);
                    if !faces.contains(face) {
                        continue;
                    }
                    // Texel (x, y) holds face coordinates ((x, y) + [0, 1)) * 2 / n - 1.
                    let s = half_n / m;
                    let x = ((r * s + half_n) as usize).min(n - 1);
                    let y = ((dn * s + half_n) as usize).min(n - 1);
                    acc[(face.index() * n + y) * n + x] += row[i / 2].extend(1.0) * weight;
                }
            }
            acc
        })
        .reduce_with(|mut a, b| {
            for (x, y) in a.iter_mut().zip(&b) {
                *x += *y;
            }
            a
        })
        .unwrap_or_default();
    let mut cube = CubeMap::new(n, false);
    for face in faces.iter() {
        let img: &mut Image = &mut cube.faces[face.index()];
        img.pixels
            .par_chunks_mut(n)
            .enumerate()
            .for_each(|(y, row)| {
                for (x, px) in row.iter_mut().enumerate() {
                    let a = sums[(face.index() * n + y) * n + x];
                    *px = if a.w > 0.0 {
                        a.truncate() / a.w
                    } else {
                        pulled_texel(world, face, x, y, n)
                    };
                }
            });
    }
    cube
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::projection::View;

    /// The lat-long rows read their lookups directly; `pulled_texel` goes through the world's
    /// generic lookup. On a noisy image (every texel its own value, so any misplaced lookup
    /// shows), turned, and odd-sized so that no lookup lands on a texel centre, and at a
    /// texel size that puts lookups over both poles and the wrap, they agree.
    #[test]
    fn lat_long_rows_are_the_generic_lookups() {
        let (w, h) = (37, 19);
        let mut rng = crate::math::Rng(7);
        let image = Image::from_fn(w, h, |_, _| {
            Vec3::new(rng.next_f64() as f32, rng.next_f64() as f32 * 4.0, 0.5)
        });
        let world_from_view = DMat3::from_rotation_y(0.3) * DMat3::from_rotation_x(0.2);
        let world = World::Flat {
            image: image.clone(),
            view: View::new(Flat::Equirect, world_from_view),
        };
        let n = 24;
        for face in CubeFace::ALL {
            for y in 0..n {
                let mut row = vec![Vec3::ZERO; n];
                pulled_equirect_row(&image, world_from_view, face, y, &mut row);
                for (x, got) in row.iter().enumerate() {
                    let want = pulled_texel(&world, face, x, y, n);
                    assert!(
                        (*got - want).abs().max_element() <= 1e-5,
                        "{face:?} ({x}, {y}): {got} vs {want}"
                    );
                }
            }
        }
    }

    /// A lat-long map of a smooth function, splatted, against the function's mean over each
    /// texel (by 8x8 quadrature weighted by solid angle): the splat is the area average.
    #[test]
    fn splatted_texels_are_the_area_mean_of_the_source() {
        let f = |d: DVec3| Vec3::new((1.0 + d.x) as f32, (2.0 + d.y * d.z) as f32, 0.5);
        let (w, h) = (512, 256);
        let image = Image::from_fn(w, h, |x, y| {
            let u = (x as f64 + 0.5) / w as f64;
            let v = (y as f64 + 0.5) / h as f64;
            f(equirect_dir(u, v).val())
        });
        let world = World::Flat {
            image,
            view: View::new(Flat::Equirect, DMat3::from_rotation_y(0.3)),
        };
        let n = 32; // texels of about 2.8 degrees; source pixels of 0.7 degrees
        let cube = splat(&world, n, FaceSet::ALL);
        let mut worst = 0.0f64;
        for face in CubeFace::ALL {
            for y in 0..n {
                for x in 0..n {
                    let (mut sum, mut wsum) = (DVec3::ZERO, 0.0);
                    for j in 0..8 {
                        for i in 0..8 {
                            let uv = DVec2::new(
                                (x as f64 + (i as f64 + 0.5) / 8.0) / n as f64,
                                (y as f64 + (j as f64 + 0.5) / 8.0) / n as f64,
                            );
                            let d = dir_from_face_uv(FaceUv { face, uv });
                            // The face plane's area element, (1 + a^2 + b^2)^(-3/2).
                            let (a, b) = (2.0 * uv.x - 1.0, 2.0 * uv.y - 1.0);
                            let wt = (1.0 + a * a + b * b).powf(-1.5);
                            sum += f(DMat3::from_rotation_y(0.3).transpose() * d).as_dvec3() * wt;
                            wsum += wt;
                        }
                    }
                    let want = sum / wsum;
                    let got = cube.face(face).get(x, y).as_dvec3();
                    worst = worst.max((got - want).abs().max_element());
                }
            }
        }
        // The function changes by about 0.05 across a texel: a source pixel's worth of
        // boundary error is a fraction of that.
        assert!(worst < 4e-3, "worst {worst}");
    }

    /// The splat adds its quarters in an order set by the sizes alone: one thread and three
    /// make the same texels, to the bit (the sums of each band of rows, added band by band).
    #[test]
    fn splat_is_the_same_on_any_number_of_threads() {
        let (w, h) = (256, 128);
        let image = Image::from_fn(w, h, |x, y| {
            Vec3::new(
                (x * 7 % 13) as f32 * 0.3,
                (y % 5) as f32,
                1e3 * ((x + y) % 2) as f32,
            )
        });
        let world = World::Flat {
            image,
            view: View::new(Flat::Equirect, DMat3::IDENTITY),
        };
        let on = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .expect("a thread pool");
            pool.install(|| splat(&world, 16, FaceSet::ALL))
        };
        let (one, three) = (on(1), on(3));
        for face in CubeFace::ALL {
            assert_eq!(one.face(face).pixels, three.face(face).pixels, "{face:?}");
        }
    }
}
