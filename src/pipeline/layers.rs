//! The output layers (AOVs) of a frame with near objects, declared once: each layer's name,
//! its channels, how each is stored and what fills it. The renderer fills the levels a
//! frame is made of ([`FrameLevels`]); the writer writes every channel of [`LAYERS`], named
//! `layer.C` (the unnamed layer's channels are the file's own `R, G, B, A, Z`). A new layer
//! is one entry here and the field of [`ObjectLayers`] its fill reads.

use super::objects::ObjectLayers;
use crate::world::Image;

/// How a channel's samples are stored.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Samples {
    /// Colour: half float when the frame's encoding says so (values beyond 65504 clamp),
    /// quantized perceptually (as OpenEXR's own R, G, B are).
    Colour,
    /// Coverage: stored as colour is, but quantized linearly (a hint to lossy compressions
    /// such as DWAA).
    Coverage,
    /// Always 32-bit float, quantized linearly (depth, normals).
    Float,
}

/// The levels a frame with objects is made of: the composite (the frame's RGB), the
/// background level and the objects level.
pub struct FrameLevels<'a> {
    pub composite: &'a Image,
    pub background: &'a Image,
    pub objects: &'a ObjectLayers,
}

/// One output layer.
pub struct Layer {
    /// The layer's name: its channels are `name.C` (no prefix when empty).
    pub name: &'static str,
    /// Its channels and how each is stored.
    pub channels: &'static [(&'static str, Samples)],
    /// Channel `i`'s samples, row by row.
    pub fill: fn(&FrameLevels, usize) -> Vec<f32>,
    /// What the layer holds, for the documentation.
    pub about: &'static str,
    /// Whether a frame has the layer (most always do).
    pub present: fn(&FrameLevels) -> bool,
}

fn always(_: &FrameLevels) -> bool {
    true
}

impl Layer {
    /// The file's name of channel `c`.
    pub fn channel_name(&self, c: &str) -> String {
        match self.name {
            "" => c.to_string(),
            name => format!("{name}.{c}"),
        }
    }
}

/// Channel `i` of every pixel.
fn lane(px: &[glam::Vec3], i: usize) -> Vec<f32> {
    px.iter().map(|p| p[i]).collect()
}

const RGB: &[(&str, Samples)] = &[
    ("R", Samples::Colour),
    ("G", Samples::Colour),
    ("B", Samples::Colour),
];

/// Every layer of a frame with objects, in the order they are listed (the file holds its
/// channels in order of their names).
pub const LAYERS: &[Layer] = &[
    Layer {
        name: "",
        channels: RGB,
        fill: |f, i| lane(&f.composite.pixels, i),
        present: always,
        about: "the composite: the objects over the background",
    },
    Layer {
        name: "",
        channels: &[("A", Samples::Coverage)],
        fill: |f, _| f.objects.alpha.clone(),
        present: always,
        about: "the objects' coverage",
    },
    Layer {
        name: "background",
        channels: RGB,
        fill: |f, i| lane(&f.background.pixels, i),
        present: always,
        about: "the background level: the world through the camera",
    },
    Layer {
        name: "shadow",
        channels: RGB,
        fill: |f, i| lane(f.objects.shadow.as_deref().unwrap_or(&[]), i),
        present: |f| f.objects.shadow.is_some(),
        about: "with catchers, the share of the world's light the catcher seen at each pixel keeps past the near objects (1 where none is seen); the composite is the background times it, then the objects over",
    },
    Layer {
        name: "objects",
        channels: &[
            ("R", Samples::Colour),
            ("G", Samples::Colour),
            ("B", Samples::Colour),
            ("A", Samples::Coverage),
        ],
        fill: |f, i| match i {
            3 => f.objects.alpha.clone(),
            i => lane(&f.objects.colour, i),
        },
        present: always,
        about: "the objects level, premultiplied",
    },
    Layer {
        name: "",
        channels: &[("Z", Samples::Float)],
        fill: |f, _| f.objects.depth.clone(),
        present: always,
        about: "distance from the camera along each pixel's ray to the nearest object (+inf where there is none)",
    },
    Layer {
        name: "N",
        channels: &[
            ("X", Samples::Float),
            ("Y", Samples::Float),
            ("Z", Samples::Float),
        ],
        fill: |f, i| lane(&f.objects.normal, i),
        present: always,
        about: "the unit world-space normal there (0 where there is none)",
    },
];

#[cfg(test)]
mod tests {
    use super::*;

    /// No two channels share a name, and every channel is named as OpenEXR's conventions
    /// have it (`R`, `objects.R`, `N.X`).
    #[test]
    fn channel_names_are_distinct() {
        let mut names: Vec<String> = LAYERS
            .iter()
            .flat_map(|l| l.channels.iter().map(|(c, _)| l.channel_name(c)))
            .collect();
        let n = names.len();
        names.sort();
        names.dedup();
        assert_eq!(names.len(), n, "{names:?}");
        assert!(names.iter().any(|c| c == "objects.A") && names.iter().any(|c| c == "N.Z"));
    }
}
