//! In-memory images: linear, scene-referred `f32` RGB, row-major, top row first.

use glam::Vec3;

use crate::error::{Error, Result};

/// Largest width or height accepted for any image, read or made.
pub const MAX_SIDE: u64 = 1 << 16;
/// Largest pixel count accepted for any one image (about 3 GiB of RGB f32).
pub const MAX_PIXELS: u64 = 1 << 28;

/// Refuses a size before anything is allocated for it.
pub fn check_size(what: &str, width: u64, height: u64) -> Result<()> {
    if width == 0 || height == 0 {
        return Err(Error::invalid(format!(
            "{what} of {width}x{height} has no pixels"
        )));
    }
    let limit = if width > MAX_SIDE || height > MAX_SIDE {
        format!("at most {MAX_SIDE} pixels a side")
    } else if width.saturating_mul(height) > MAX_PIXELS {
        format!("at most {MAX_PIXELS} pixels in all")
    } else {
        return Ok(());
    };
    Err(Error::TooLarge {
        what: what.to_string(),
        width,
        height,
        limit,
    })
}

/// A linear RGB image.
#[derive(Clone, Debug, PartialEq)]
pub struct Image {
    pub width: usize,
    pub height: usize,
    pub pixels: Vec<Vec3>,
}

impl Image {
    /// A black image. Callers check the size with [`check_size`] first when it comes from a
    /// user.
    pub fn new(width: usize, height: usize) -> Image {
        Image {
            width,
            height,
            pixels: vec![Vec3::ZERO; width * height],
        }
    }

    pub fn from_fn(width: usize, height: usize, mut f: impl FnMut(usize, usize) -> Vec3) -> Image {
        let mut pixels = Vec::with_capacity(width * height);
        for y in 0..height {
            for x in 0..width {
                pixels.push(f(x, y));
            }
        }
        Image {
            width,
            height,
            pixels,
        }
    }

    /// Bytes of texel memory.
    pub fn bytes(&self) -> usize {
        std::mem::size_of_val(self.pixels.as_slice())
    }

    #[inline]
    pub fn get(&self, x: usize, y: usize) -> Vec3 {
        self.pixels[y * self.width + x]
    }

    #[inline]
    pub fn set(&mut self, x: usize, y: usize, c: Vec3) {
        self.pixels[y * self.width + x] = c;
    }

    /// Copies a `w x h` block whose top-left corner is at (x0, y0).
    pub fn crop(&self, x0: usize, y0: usize, w: usize, h: usize) -> Image {
        Image::from_fn(w, h, |x, y| self.get(x0 + x, y0 + y))
    }

    /// Pastes `src` with its top-left corner at (x0, y0).
    pub fn paste(&mut self, src: &Image, x0: usize, y0: usize) {
        for y in 0..src.height {
            for x in 0..src.width {
                self.set(x0 + x, y0 + y, src.get(x, y));
            }
        }
    }

    /// The image turned by 180 degrees.
    pub fn rotated_180(&self) -> Image {
        Image::from_fn(self.width, self.height, |x, y| {
            self.get(self.width - 1 - x, self.height - 1 - y)
        })
    }

    pub fn flipped_h(&self) -> Image {
        Image::from_fn(self.width, self.height, |x, y| {
            self.get(self.width - 1 - x, y)
        })
    }

    pub fn flipped_v(&self) -> Image {
        Image::from_fn(self.width, self.height, |x, y| {
            self.get(x, self.height - 1 - y)
        })
    }

    pub fn stats(&self) -> Stats {
        Stats::of(&self.pixels)
    }

    /// Replaces NaN by 0 and +-Inf by +-65504 (the largest half float); returns how many
    /// values changed.
    pub fn sanitise(&mut self) -> usize {
        let mut n = 0;
        for p in &mut self.pixels {
            for c in p.as_mut() {
                if c.is_nan() {
                    *c = 0.0;
                    n += 1;
                } else if c.is_infinite() {
                    *c = 65504f32.copysign(*c);
                    n += 1;
                }
            }
        }
        n
    }
}

/// Bilinear interpolation at continuous texel coordinates `(x, y)` (texel (i, j) has its
/// centre at (i + 0.5, j + 0.5)); `fetch` returns any texel, including ones beyond the image,
/// so each caller decides how edges wrap, clamp or cross to a neighbour.
#[inline]
pub fn bilinear(x: f64, y: f64, fetch: impl Fn(isize, isize) -> Vec3) -> Vec3 {
    let (x, y) = (x - 0.5, y - 0.5);
    let (x0, y0) = (x.floor(), y.floor());
    let (fx, fy) = ((x - x0) as f32, (y - y0) as f32);
    let (ix, iy) = (x0 as isize, y0 as isize);
    let top = fetch(ix, iy) * (1.0 - fx) + fetch(ix + 1, iy) * fx;
    let bottom = fetch(ix, iy + 1) * (1.0 - fx) + fetch(ix + 1, iy + 1) * fx;
    top * (1.0 - fy) + bottom * fy
}

/// Summary statistics over all channels of an image.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Stats {
    pub min: f32,
    pub max: f32,
    /// Mean over finite values.
    pub mean: f64,
    pub nan: usize,
    pub inf: usize,
    pub negative: usize,
}

impl Stats {
    pub fn of(pixels: &[Vec3]) -> Stats {
        let mut s = Stats {
            min: f32::INFINITY,
            max: f32::NEG_INFINITY,
            mean: 0.0,
            nan: 0,
            inf: 0,
            negative: 0,
        };
        let mut sum = 0.0f64;
        let mut count = 0usize;
        for p in pixels {
            for &c in p.as_ref() {
                if c.is_nan() {
                    s.nan += 1;
                    continue;
                }
                if c.is_infinite() {
                    s.inf += 1;
                } else {
                    sum += c as f64;
                    count += 1;
                }
                if c < 0.0 {
                    s.negative += 1;
                }
                s.min = s.min.min(c);
                s.max = s.max.max(c);
            }
        }
        s.mean = if count > 0 { sum / count as f64 } else { 0.0 };
        s
    }

    pub fn non_finite(&self) -> usize {
        self.nan + self.inf
    }
}

/// A tone curve applied before 8-bit sRGB output (after the exposure scale).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Tonemap {
    /// Values above 1 clip.
    #[default]
    Clamp,
    /// x / (1 + x) per channel.
    Reinhard,
    /// The ACES filmic curve as fitted by Narkowicz (2015).
    Aces,
}

crate::named!(Tonemap {
    Clamp => "clamp": "values above 1 clip",
    Reinhard => "reinhard": "x / (1 + x) per channel",
    Aces => "aces": "the ACES filmic curve (Narkowicz 2015)",
});

impl Tonemap {
    pub fn apply(self, x: f32) -> f32 {
        let x = if x.is_nan() { 0.0 } else { x.max(0.0) };
        match self {
            Tonemap::Clamp => x.min(1.0),
            Tonemap::Reinhard => x / (1.0 + x),
            Tonemap::Aces => {
                let (a, b, c, d, e) = (2.51, 0.03, 2.43, 0.59, 0.14);
                ((x * (a * x + b)) / (x * (c * x + d) + e)).clamp(0.0, 1.0)
            }
        }
    }
}
