//! Diffuse maps at key frames, interpolated between (Greene 1986, section 7: diffuse
//! illumination maps change only subtly from frame to frame, so "it may suffice to create
//! these maps at intervals (say every tenth frame) and interpolate between them").
//!
//! The keys of a shot are the multiples of `every` within its frames, and its first and last
//! frame ([`key_frames`]). A frame reads the keys around it with weights ([`key_weights`]):
//! two, linearly, or four, by a Catmull-Rom spline over the keys' frame numbers; at a key it
//! reads that key alone, with weight exactly 1. A [`DiffuseBlend`] evaluates the weighted sum
//! of the maps, so an interpolated map is never stored.

use glam::{DVec3, Vec3};

use super::diffuse::DiffuseMap;

/// How diffuse maps between keys are made (`interpolate:` in a shot).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum KeyInterp {
    /// From the two keys around the frame.
    #[default]
    Linear,
    /// A Catmull-Rom spline through the four keys around the frame (two at either end).
    Cubic,
}

crate::named!(KeyInterp {
    Linear => "linear": "from the two keys around the frame",
    Cubic => "cubic": "a Catmull-Rom spline through the four keys around the frame",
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

/// The keys (indices into `keys`, increasing frames) that frame time `t` reads, and their
/// weights, which sum to 1. Times before the first key or after the last read that key.
pub fn key_weights(keys: &[i64], t: f64, interp: KeyInterp) -> Vec<(usize, f64)> {
    let Some(&last) = keys.last() else {
        return vec![];
    };
    if keys.len() == 1 || t <= keys[0] as f64 {
        return vec![(0, 1.0)];
    }
    if t >= last as f64 {
        return vec![(keys.len() - 1, 1.0)];
    }
    // The segment [keys[i], keys[i + 1]) holding t.
    let i = keys.partition_point(|&k| k as f64 <= t) - 1;
    let (k0, k1) = (keys[i] as f64, keys[i + 1] as f64);
    let s = (t - k0) / (k1 - k0);
    if s == 0.0 {
        return vec![(i, 1.0)];
    }
    match interp {
        KeyInterp::Linear => vec![(i, 1.0 - s), (i + 1, s)],
        KeyInterp::Cubic => {
            // Catmull-Rom on the keys' frame numbers (non-uniform spacing: the tangents are
            // the slopes over the neighbouring keys), as Hermite weights of the four maps.
            let before = i.saturating_sub(1);
            let after = (i + 2).min(keys.len() - 1);
            let (kb, ka) = (keys[before] as f64, keys[after] as f64);
            let (h00, h10, h01, h11) = (
                2.0 * s * s * s - 3.0 * s * s + 1.0,
                s * s * s - 2.0 * s * s + s,
                -2.0 * s * s * s + 3.0 * s * s,
                s * s * s - s * s,
            );
            let len = k1 - k0;
            // m0 = (p1 - pb) / (k1 - kb) * len, m1 = (pa - p0) / (ka - k0) * len; at the ends
            // the neighbour is the key itself and the tangent one-sided.
            let c0 = if before == i { 0.0 } else { len / (k1 - kb) };
            let c1 = if after == i + 1 { 0.0 } else { len / (ka - k0) };
            let mut w = vec![(before, 0.0), (i, h00), (i + 1, h01), (after, 0.0)];
            // m0 = c0 (p1 - pb), or (p1 - p0) at the start.
            if before == i {
                w[1].1 -= h10;
                w[2].1 += h10;
            } else {
                w[0].1 -= h10 * c0;
                w[2].1 += h10 * c0;
            }
            // m1 = c1 (pa - p0), or (p1 - p0) at the end.
            if after == i + 1 {
                w[1].1 -= h11;
                w[2].1 += h11;
            } else {
                w[1].1 -= h11 * c1;
                w[3].1 += h11 * c1;
            }
            // Merge repeated indices.
            let mut out: Vec<(usize, f64)> = vec![];
            for (k, x) in w {
                match out.iter_mut().find(|(j, _)| *j == k) {
                    Some(e) => e.1 += x,
                    None => out.push((k, x)),
                }
            }
            out.retain(|&(_, x)| x != 0.0);
            out
        }
    }
}

/// Diffuse maps weighted together: what a frame between keys reads (none: D is zero).
#[derive(Clone)]
pub struct DiffuseBlend<'a> {
    parts: Vec<(&'a DiffuseMap, f64)>,
}

impl<'a> DiffuseBlend<'a> {
    /// No map: D reads zero (for materials that read none).
    pub fn none() -> DiffuseBlend<'a> {
        DiffuseBlend { parts: vec![] }
    }

    /// Maps with their weights.
    pub fn weighted(parts: impl IntoIterator<Item = (&'a DiffuseMap, f64)>) -> DiffuseBlend<'a> {
        DiffuseBlend {
            parts: parts.into_iter().collect(),
        }
    }

    /// One map, read as it is.
    pub fn single(map: &'a DiffuseMap) -> DiffuseBlend<'a> {
        DiffuseBlend {
            parts: vec![(map, 1.0)],
        }
    }

    /// The maps `maps[i]` weighted by `weights` ([`key_weights`]' answer).
    pub fn new(maps: &[&'a DiffuseMap], weights: &[(usize, f64)]) -> DiffuseBlend<'a> {
        DiffuseBlend {
            parts: weights.iter().map(|&(i, w)| (maps[i], w)).collect(),
        }
    }

    /// D at unit normal `n`: the weighted sum of the maps' values (a single map with weight
    /// 1 gives its own value exactly).
    pub fn eval(&self, n: DVec3) -> Vec3 {
        if let [(m, w)] = self.parts[..] {
            if w == 1.0 {
                return m.eval(n);
            }
        }
        let mut sum = DVec3::ZERO;
        for (m, w) in &self.parts {
            sum += m.eval(n).as_dvec3() * *w;
        }
        sum.as_vec3()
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
    fn weights_sum_to_one_and_a_key_reads_itself_alone() {
        let keys = key_frames(1, 48, 10);
        for interp in [KeyInterp::Linear, KeyInterp::Cubic] {
            for (i, &k) in keys.iter().enumerate() {
                assert_eq!(key_weights(&keys, k as f64, interp), vec![(i, 1.0)]);
            }
            for t in 0..=500 {
                let t = -2.0 + t as f64 * 0.1;
                let w = key_weights(&keys, t, interp);
                let sum: f64 = w.iter().map(|x| x.1).sum();
                assert!((sum - 1.0).abs() < 1e-12, "{interp:?} {t}: {w:?}");
            }
        }
        // A frame in 13..=17 reads keys 10 and 20, linearly; cubic reads 1 and 30 as well.
        let idx = |w: Vec<(usize, f64)>| w.iter().map(|x| keys[x.0]).collect::<Vec<_>>();
        assert_eq!(
            idx(key_weights(&keys, 13.0, KeyInterp::Linear)),
            vec![10, 20]
        );
        let mut c = idx(key_weights(&keys, 13.0, KeyInterp::Cubic));
        c.sort();
        assert_eq!(c, vec![1, 10, 20, 30]);
    }

    /// Both reproduce a quantity that changes linearly with the frame, exactly, whatever the
    /// keys' spacing (the last segment is shorter).
    #[test]
    fn interpolation_reproduces_linear_change() {
        let keys = key_frames(1, 48, 10);
        let value = |k: i64| 3.0 + 0.25 * k as f64;
        for interp in [KeyInterp::Linear, KeyInterp::Cubic] {
            for t in 10..=470 {
                let t = t as f64 * 0.1;
                let got: f64 = key_weights(&keys, t, interp)
                    .iter()
                    .map(|&(i, w)| w * value(keys[i]))
                    .sum();
                assert!(
                    (got - (3.0 + 0.25 * t)).abs() < 1e-9,
                    "{interp:?} at {t}: {got}"
                );
            }
        }
    }
}
