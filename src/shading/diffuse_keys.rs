//! Diffuse maps at key frames, interpolated between (Greene 1986, section 7: diffuse
//! illumination maps change only subtly from frame to frame, so "it may suffice to create
//! these maps at intervals (say every tenth frame) and interpolate between them").
//!
//! The keys of a shot are the multiples of `every` within its frames, and its first and last
//! frame ([`key_frames`]). A frame reads the keys around it ([`key_reads`]): two, linearly,
//! or up to four, by a monotone cubic spline over the keys' frame numbers ([`interpolate`]:
//! it never overshoots, so radiance stays non-negative); at a key it reads that key alone.
//! A [`DiffuseBlend`] evaluates the interpolated maps at a normal, so an interpolated map is
//! never stored.

use glam::{DVec3, Vec3};

use super::diffuse::DiffuseMap;

/// How diffuse maps between keys are made (`interpolate:` in a shot).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum KeyInterp {
    /// From the two keys around the frame.
    #[default]
    Linear,
    /// A monotone cubic spline through the four keys around the frame (two at either end),
    /// which never leaves the range of the two keys around it ([`interpolate`]).
    Cubic,
}

crate::named!(KeyInterp {
    Linear => "linear": "from the two keys around the frame",
    Cubic => "cubic": "a monotone cubic spline through the four keys around the frame",
});

/// The key frames of frames `first..=last` every `every` frames: each multiple of `every`
/// in the range, and `first` and `last`, in order, each once. `every` is at least 1.
pub fn key_frames(first: i64, last: i64, every: usize) -> Vec<i64> {
    let n = every.max(1) as i64;
    let mut keys = vec![first];
    let mut k = (first.div_euclid(n) + 1) * n;
    while k < last {
        keys.push(k);
        k += n;
    }
    if last > first {
        keys.push(last);
    }
    keys
}

/// The keys (indices into `keys`, increasing) that frame time `t` reads: the key itself at a
/// key and beyond the ends; else the two around `t` (linear), or those and their neighbours,
/// up to four (cubic).
pub fn key_reads(keys: &[i64], t: f64, interp: KeyInterp) -> Vec<usize> {
    let Some(&last) = keys.last() else {
        return vec![];
    };
    if keys.len() == 1 || t <= keys[0] as f64 {
        return vec![0];
    }
    if t >= last as f64 {
        return vec![keys.len() - 1];
    }
    // The segment [keys[i], keys[i + 1]) holding t.
    let i = keys.partition_point(|&k| k as f64 <= t) - 1;
    if keys[i] as f64 == t {
        return vec![i];
    }
    match interp {
        KeyInterp::Linear => vec![i, i + 1],
        KeyInterp::Cubic => (i.saturating_sub(1)..=(i + 2).min(keys.len() - 1)).collect(),
    }
}

/// One quantity known at key frames, `points` (frame, value) in increasing frames as
/// [`key_reads`] picks them, at frame time `t`.
///
/// Linear: between the two. Cubic: a monotone cubic Hermite spline (Steffen 1990, "A simple
/// method for monotonic interpolation in one dimension", A&A 239), which never leaves the
/// range of the two keys around `t`: no overshoot, so radiance that is never negative at
/// the keys is never negative between them (a Catmull-Rom spline through 10, 10, 0, 0 dips
/// below zero after the step). A key reads its own value exactly, and a quantity that
/// changes linearly with the frame is reproduced exactly.
pub fn interpolate(points: &[(f64, f64)], t: f64, interp: KeyInterp) -> f64 {
    let Some(i) = points.windows(2).position(|w| w[0].0 <= t && t < w[1].0) else {
        // One point, or t at the last.
        return points.last().map_or(0.0, |p| p.1);
    };
    let ((x0, y0), (x1, y1)) = (points[i], points[i + 1]);
    let h = x1 - x0;
    let s = (t - x0) / h;
    if s == 0.0 {
        return y0;
    }
    if interp == KeyInterp::Linear {
        return y0 + (y1 - y0) * s;
    }
    let secant = (y1 - y0) / h;
    // Steffen's slope at an inner key from the secants on its two sides (h_a, d_a before it,
    // h_b, d_b after): zero at a local extremum, never more than twice either secant, which
    // keeps the Hermite cubic monotone between keys. At the shot's ends the slope is the
    // one-sided secant.
    let slope = |(ha, da): (f64, f64), (hb, db): (f64, f64)| {
        let p = (da * hb + db * ha) / (ha + hb);
        (da.signum_or_zero() + db.signum_or_zero()) * da.abs().min(db.abs()).min(0.5 * p.abs())
    };
    let m0 = match i.checked_sub(1).map(|j| points[j]) {
        Some((xb, yb)) => slope((x0 - xb, (y0 - yb) / (x0 - xb)), (h, secant)),
        None => secant,
    };
    let m1 = match points.get(i + 2) {
        Some(&(xa, ya)) => slope((h, secant), (xa - x1, (ya - y1) / (xa - x1))),
        None => secant,
    };
    let (s2, s3) = (s * s, s * s * s);
    let y = (2.0 * s3 - 3.0 * s2 + 1.0) * y0
        + (s3 - 2.0 * s2 + s) * h * m0
        + (-2.0 * s3 + 3.0 * s2) * y1
        + (s3 - s2) * h * m1;
    // Rounding aside, the cubic stays within [y0, y1]; keep it there exactly.
    y.clamp(y0.min(y1), y0.max(y1))
}

/// `x`'s sign, 0 for 0 (`f64::signum` gives 1 for +0).
trait SignumOrZero {
    fn signum_or_zero(self) -> f64;
}

impl SignumOrZero for f64 {
    fn signum_or_zero(self) -> f64 {
        if self > 0.0 {
            1.0
        } else if self < 0.0 {
            -1.0
        } else {
            0.0
        }
    }
}

/// Diffuse maps at key frames read at one frame time: what a frame between keys reads
/// (none: D is zero). Each channel is interpolated through the keys by [`interpolate`].
#[derive(Clone)]
pub struct DiffuseBlend<'a> {
    /// The maps and their key frames, in increasing frames.
    keys: Vec<(&'a DiffuseMap, f64)>,
    t: f64,
    interp: KeyInterp,
}

impl<'a> DiffuseBlend<'a> {
    /// No map: D reads zero (for materials that read none).
    pub fn none() -> DiffuseBlend<'a> {
        DiffuseBlend::single_opt(None)
    }

    /// One map, read as it is.
    pub fn single(map: &'a DiffuseMap) -> DiffuseBlend<'a> {
        DiffuseBlend::single_opt(Some(map))
    }

    fn single_opt(map: Option<&'a DiffuseMap>) -> DiffuseBlend<'a> {
        DiffuseBlend {
            keys: map.into_iter().map(|m| (m, 0.0)).collect(),
            t: 0.0,
            interp: KeyInterp::Linear,
        }
    }

    /// The maps of the keys that frame time `t` reads (`(map, key frame)` in increasing
    /// frames, as [`key_reads`] picks them), interpolated by `interp`.
    pub fn at(
        keys: impl IntoIterator<Item = (&'a DiffuseMap, i64)>,
        t: f64,
        interp: KeyInterp,
    ) -> DiffuseBlend<'a> {
        DiffuseBlend {
            keys: keys.into_iter().map(|(m, k)| (m, k as f64)).collect(),
            t,
            interp,
        }
    }

    /// The maps `maps[i]` of the keys `keys[i]` at frame time `t` (a shot's keys and maps
    /// side by side).
    pub fn of_keys(
        maps: &[&'a DiffuseMap],
        keys: &[i64],
        t: f64,
        interp: KeyInterp,
    ) -> DiffuseBlend<'a> {
        let reads = key_reads(keys, t, interp);
        DiffuseBlend::at(reads.into_iter().map(|i| (maps[i], keys[i])), t, interp)
    }

    /// D at unit normal `n` (a single map gives its own value exactly).
    pub fn eval(&self, n: DVec3) -> Vec3 {
        match &self.keys[..] {
            [] => Vec3::ZERO,
            [(m, _)] => m.eval(n),
            keys => {
                // At most four keys (cubic): no allocation per lookup.
                let mut values = [(0.0, DVec3::ZERO); 4];
                for (v, (m, k)) in values.iter_mut().zip(keys) {
                    *v = (*k, m.eval(n).as_dvec3());
                }
                let values = &values[..keys.len().min(4)];
                let channel = |c: usize| {
                    let mut points = [(0.0, 0.0); 4];
                    for (p, (k, v)) in points.iter_mut().zip(values) {
                        *p = (*k, v[c]);
                    }
                    interpolate(&points[..values.len()], self.t, self.interp)
                };
                DVec3::new(channel(0), channel(1), channel(2)).as_vec3()
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_are_the_multiples_and_the_ends() {
        assert_eq!(key_frames(1, 48, 10), vec![1, 10, 20, 30, 40, 48]);
        assert_eq!(key_frames(10, 30, 10), vec![10, 20, 30]);
        assert_eq!(key_frames(1, 4, 1), vec![1, 2, 3, 4]);
        assert_eq!(key_frames(5, 5, 10), vec![5]);
        assert_eq!(key_frames(-7, 3, 5), vec![-7, -5, 0, 3]);
    }

    #[test]
    fn a_key_reads_itself_alone_and_other_frames_the_keys_around() {
        let keys = key_frames(1, 48, 10);
        for interp in [KeyInterp::Linear, KeyInterp::Cubic] {
            for (i, &k) in keys.iter().enumerate() {
                assert_eq!(key_reads(&keys, k as f64, interp), vec![i]);
            }
            assert_eq!(key_reads(&keys, -3.0, interp), vec![0]);
            assert_eq!(key_reads(&keys, 50.0, interp), vec![keys.len() - 1]);
        }
        // A frame in 11..=19 reads keys 10 and 20, linearly; cubic reads 1 and 30 as well,
        // and only their one neighbour at the ends.
        let frames = |r: Vec<usize>| r.iter().map(|&i| keys[i]).collect::<Vec<_>>();
        assert_eq!(frames(key_reads(&keys, 13.0, KeyInterp::Linear)), [10, 20]);
        assert_eq!(
            frames(key_reads(&keys, 13.0, KeyInterp::Cubic)),
            [1, 10, 20, 30]
        );
        assert_eq!(frames(key_reads(&keys, 3.0, KeyInterp::Cubic)), [1, 10, 20]);
        assert_eq!(
            frames(key_reads(&keys, 47.5, KeyInterp::Cubic)),
            [30, 40, 48]
        );
    }

    /// `points` of `value` at the keys frame `t` reads.
    fn points(
        keys: &[i64],
        t: f64,
        interp: KeyInterp,
        value: impl Fn(i64) -> f64,
    ) -> Vec<(f64, f64)> {
        key_reads(keys, t, interp)
            .into_iter()
            .map(|i| (keys[i] as f64, value(keys[i])))
            .collect()
    }

    /// Both reproduce a quantity that changes linearly with the frame, exactly, whatever the
    /// keys' spacing (the last segment is shorter), and read a key's own value at a key.
    #[test]
    fn interpolation_reproduces_linear_change() {
        let keys = key_frames(1, 48, 10);
        let value = |k: i64| 3.0 + 0.25 * k as f64;
        for interp in [KeyInterp::Linear, KeyInterp::Cubic] {
            for t in 10..=480 {
                let t = t as f64 * 0.1;
                let got = interpolate(&points(&keys, t, interp, value), t, interp);
                assert!(
                    (got - (3.0 + 0.25 * t)).abs() < 1e-9,
                    "{interp:?} at {t}: {got}"
                );
            }
        }
    }

    /// The step of issue step 10 (a world of 10 for three frames, then 0, keys every 4):
    /// Catmull-Rom dipped to -0.6 after the step; the monotone cubic stays within the two
    /// keys around each frame, so it is never negative and never above 10, and it is
    /// monotone on every segment. Then the same on random non-negative keys.
    #[test]
    fn cubic_never_leaves_the_keys_around_it() {
        let check = |keys: &[i64], value: &dyn Fn(i64) -> f64| {
            for w in keys.windows(2) {
                let (lo, hi) = (value(w[0]).min(value(w[1])), value(w[0]).max(value(w[1])));
                let rising = value(w[1]) >= value(w[0]);
                let mut last = value(w[0]);
                for j in 0..=200 {
                    let t = w[0] as f64 + (w[1] - w[0]) as f64 * j as f64 / 200.0;
                    let v = interpolate(
                        &points(keys, t, KeyInterp::Cubic, value),
                        t,
                        KeyInterp::Cubic,
                    );
                    assert!((lo..=hi).contains(&v), "{t}: {v} outside [{lo}, {hi}]");
                    assert!(
                        if rising { v >= last } else { v <= last },
                        "{t}: not monotone"
                    );
                    last = v;
                }
            }
        };
        let step = |f: i64| if f <= 3 { 10.0 } else { 0.0 };
        let keys = key_frames(1, 9, 4);
        assert_eq!(keys, [1, 4, 8, 9]);
        check(&keys, &step);
        let mut rng = crate::math::rng::Rng(7);
        for _ in 0..200 {
            let every = 1 + (rng.next_f64() * 6.0) as usize;
            let keys = key_frames(1, 30, every);
            let values: Vec<f64> = keys
                .iter()
                .map(|_| {
                    if rng.next_f64() < 0.3 {
                        0.0
                    } else {
                        100.0 * rng.next_f64().powi(3)
                    }
                })
                .collect();
            let value = |f: i64| values[keys.iter().position(|&k| k == f).unwrap()];
            check(&keys, &value);
        }
    }
}
