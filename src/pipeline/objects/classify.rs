//! Pass 1's probes and what pass 2 makes of each pixel's neighbourhood of them.

use glam::Vec3;
use rayon::prelude::*;

/// How pass 2 treats a pixel ([`Neighbours::classify`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Kind {
    Empty,
    Simple(u32),
    /// Not simple, but every probe around sees this one object at every probe time: only
    /// the normal turns fast (a curved surface, or a crease within a mesh).
    Curved(u32),
    Complex {
        miss: bool,
    },
}

/// What the centre probe of a pixel saw: the object and its normal.
pub(super) type Probe = Option<(u32, Vec3)>;

/// Every pixel's centre probes, `np` probe times each.
pub(super) struct Probes {
    data: Vec<Probe>,
    width: usize,
    height: usize,
    np: usize,
}

// Each pair of neighbours is compared once: a pixel's byte holds whether it disagrees with
// its neighbours right, down-left, down and down-right (at any probe time), and whether its
// centre changes object between probe times.
const RIGHT: u8 = 1;
const DOWN_LEFT: u8 = 2;
const DOWN: u8 = 4;
const DOWN_RIGHT: u8 = 8;
const CHANGES: u8 = 16;

/// Which neighbours of each pixel disagree with it, a byte of the bits above per pixel.
pub(super) struct Neighbours {
    edges: Vec<u8>,
}

impl Probes {
    /// No probe hit yet, `np` times a pixel.
    pub(super) fn new(width: usize, height: usize, np: usize) -> Probes {
        Probes {
            data: vec![None; width * height * np],
            width,
            height,
            np,
        }
    }

    /// The rows of probes, in parallel: pixel x's probe at time slot s is `row[x * np + s]`.
    pub(super) fn rows_mut(&mut self) -> rayon::slice::ChunksMut<'_, Probe> {
        self.data.par_chunks_mut(self.width * self.np)
    }

    /// The probe times each pixel has.
    pub(super) fn times(&self) -> usize {
        self.np
    }

    pub(super) fn at(&self, x: usize, y: usize, slot: usize) -> Probe {
        self.data[(y * self.width + x) * self.np + slot]
    }

    /// Which neighbours disagree: another object (or none), or a normal turned further than
    /// `cos` apart, at any probe time.
    pub(super) fn neighbours(&self, cos: f32) -> Neighbours {
        let (width, height, np) = (self.width, self.height, self.np);
        let agrees = |a: Probe, b: Probe| match (a, b) {
            (None, None) => true,
            (Some((i, n)), Some((j, m))) => i == j && n.dot(m) >= cos,
            _ => false,
        };
        let mut edges = vec![0u8; width * height];
        edges
            .par_chunks_mut(width)
            .enumerate()
            .for_each(|(y, row)| {
                for (x, e) in row.iter_mut().enumerate() {
                    let c0 = self.at(x, y, 0);
                    let mut bits = 0;
                    for slot in 0..np {
                        let c = self.at(x, y, slot);
                        let mut differs = |nx: usize, ny: usize, bit: u8| {
                            if !agrees(c, self.at(nx, ny, slot)) {
                                bits |= bit;
                            }
                        };
                        if x + 1 < width {
                            differs(x + 1, y, RIGHT);
                        }
                        if y + 1 < height {
                            if x > 0 {
                                differs(x - 1, y + 1, DOWN_LEFT);
                            }
                            differs(x, y + 1, DOWN);
                            if x + 1 < width {
                                differs(x + 1, y + 1, DOWN_RIGHT);
                            }
                        }
                        let same = match (c0, c) {
                            (None, None) => true,
                            (Some((i, _)), Some((j, _))) => i == j,
                            _ => false,
                        };
                        if !same {
                            bits |= CHANGES;
                        }
                    }
                    *e = bits;
                }
            });
        Neighbours { edges }
    }
}

impl Neighbours {
    /// What pass 2 does with pixel (x, y): at every probe time its 3x3 neighbourhood agrees
    /// with its centre then, and the centre sees the same object (or nothing) at every
    /// probe time, with the same normal in a still frame: `Simple`. Anything else (an edge,
    /// a crease, something crossing the pixel during the shutter) is supersampled, with
    /// `miss` when a probe around missed (an edge may cross the pixel's disc).
    pub(super) fn classify(&self, probes: &Probes, x: usize, y: usize) -> Kind {
        let (width, height) = (probes.width, probes.height);
        let at = |x: usize, y: usize| self.edges[y * width + x];
        let mut simple = at(x, y) == 0;
        if simple && x > 0 {
            simple = at(x - 1, y) & RIGHT == 0;
        }
        if simple && y > 0 {
            simple = at(x, y - 1) & DOWN == 0
                && (x + 1 >= width || at(x + 1, y - 1) & DOWN_LEFT == 0)
                && (x == 0 || at(x - 1, y - 1) & DOWN_RIGHT == 0);
        }
        match (simple, probes.at(x, y, 0)) {
            (true, None) => Kind::Empty,
            (true, Some((id, _))) => Kind::Simple(id),
            (false, centre) => {
                let (mut miss, mut one) = (false, centre.map(|(id, _)| id));
                for ny in y.saturating_sub(1)..(y + 2).min(height) {
                    for nx in x.saturating_sub(1)..(x + 2).min(width) {
                        for slot in 0..probes.np {
                            match probes.at(nx, ny, slot) {
                                None => miss = true,
                                Some((id, _)) if Some(id) != one => one = None,
                                Some(_) => {}
                            }
                        }
                    }
                }
                match one {
                    Some(id) if !miss => Kind::Curved(id),
                    _ => Kind::Complex { miss },
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 4x3 frame, one probe time: object 7 on the left two columns, nothing on the right.
    fn split() -> Probes {
        let mut p = Probes::new(4, 3, 1);
        for y in 0..3 {
            for x in 0..2 {
                p.data[y * 4 + x] = Some((7, Vec3::Z));
            }
        }
        p
    }

    /// Pixels whose 3x3 neighbourhood is all one object (or all empty) are simple (or
    /// empty); those beside the boundary are complex, with a miss where a neighbour sees
    /// nothing; the classification is the same whichever side of a pair is asked.
    #[test]
    fn a_boundary_makes_both_sides_complex_and_nothing_else() {
        let p = split();
        let n = p.neighbours(0.95);
        for y in 0..3 {
            assert_eq!(n.classify(&p, 0, y), Kind::Simple(7), "row {y}");
            assert_eq!(
                n.classify(&p, 1, y),
                Kind::Complex { miss: true },
                "row {y}"
            );
            assert_eq!(
                n.classify(&p, 2, y),
                Kind::Complex { miss: true },
                "row {y}"
            );
            assert_eq!(n.classify(&p, 3, y), Kind::Empty, "row {y}");
        }
    }

    /// A normal that turns further than the threshold between neighbours makes a curved
    /// pixel (one object all around, no miss); within it, the pixel stays simple.
    #[test]
    fn a_fast_turning_normal_makes_a_curved_pixel() {
        let mut p = Probes::new(3, 3, 1);
        for i in 0..9 {
            p.data[i] = Some((2, Vec3::Z));
        }
        let turned = Vec3::new(0.5, 0.0, 0.75f32.sqrt());
        p.data[5] = Some((2, turned)); // (2, 1)
        let strict = p.neighbours(0.95);
        assert_eq!(strict.classify(&p, 1, 1), Kind::Curved(2));
        assert_eq!(strict.classify(&p, 0, 0), Kind::Simple(2));
        // cos(30 degrees) = 0.866: within a threshold of 0.8, nothing is curved.
        let loose = p.neighbours(0.8);
        assert_eq!(loose.classify(&p, 1, 1), Kind::Simple(2));
    }

    /// With several probe times, a centre that sees another object at another time is never
    /// simple, even when every neighbour agrees with it at each time.
    #[test]
    fn a_centre_that_changes_object_over_the_shutter_is_complex() {
        let mut p = Probes::new(3, 3, 2);
        for i in 0..9 {
            p.data[i * 2] = Some((1, Vec3::Z));
            p.data[i * 2 + 1] = Some((2, Vec3::Z));
        }
        let n = p.neighbours(0.95);
        assert_eq!(n.classify(&p, 1, 1), Kind::Complex { miss: false });
    }
}
