//! Closed choices that users name: filters, lens models, tone curves, projections, cube
//! layouts. Each lists its values once, with the name users write (in shot files and on the
//! command line) and a line of help; shot files read the same names through serde, and a test
//! checks that the two agree.

/// One value of a [`Named`] choice.
#[derive(Clone, Copy, Debug)]
pub struct Choice<T: 'static> {
    pub name: &'static str,
    pub value: T,
    pub help: &'static str,
}

/// A closed choice with user-facing names.
pub trait Named: Copy + PartialEq + Sized + 'static {
    /// Every value, in the order help lists them.
    const CHOICES: &'static [Choice<Self>];

    /// The name users write for this value.
    fn name(self) -> &'static str {
        Self::CHOICES
            .iter()
            .find(|c| c.value == self)
            .map_or("?", |c| c.name)
    }

    /// The value of a name, if it is one.
    fn from_name(name: &str) -> Option<Self> {
        Self::CHOICES
            .iter()
            .find(|c| c.name == name)
            .map(|c| c.value)
    }
}

/// Implements [`Named`]: `named!(Filter { Nearest => "nearest": "help", ... })`.
#[macro_export]
macro_rules! named {
    ($ty:ty { $($variant:ident => $name:literal : $help:literal),+ $(,)? }) => {
        impl $crate::named::Named for $ty {
            const CHOICES: &'static [$crate::named::Choice<Self>] = &[
                $($crate::named::Choice { name: $name, value: <$ty>::$variant, help: $help }),+
            ];
        }
    };
}

/// A name read as an identifier (a variant's, a field's) by hand-written serde readers that
/// take their list of names from a table: the shot file's materials and lenses.
pub struct Ident(pub String);

impl<'de> serde::Deserialize<'de> for Ident {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct Id;
        impl serde::de::Visitor<'_> for Id {
            type Value = Ident;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a name")
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<Ident, E> {
                Ok(Ident(v.to_string()))
            }
        }
        d.deserialize_identifier(Id)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde::de::{value::StrDeserializer, Deserialize, IntoDeserializer};

    /// Every name a choice lists is the name serde (shot files) reads for the same value, and
    /// every value is listed once.
    fn agrees_with_serde<T: Named + std::fmt::Debug + for<'de> Deserialize<'de>>() {
        for c in T::CHOICES {
            let de: StrDeserializer<serde::de::value::Error> = c.name.into_deserializer();
            let v = T::deserialize(de).unwrap_or_else(|e| panic!("{}: {e}", c.name));
            assert_eq!(v, c.value, "{}", c.name);
            assert_eq!(T::CHOICES.iter().filter(|d| d.value == c.value).count(), 1);
            assert_eq!(T::from_name(c.name), Some(c.value));
            assert_eq!(c.value.name(), c.name);
        }
        assert_eq!(T::from_name("no such name"), None);
    }

    #[test]
    fn choice_names_agree_with_shot_files() {
        agrees_with_serde::<crate::filter::Filter>();
        agrees_with_serde::<crate::projection::LensModel>();
        agrees_with_serde::<crate::io::image_file::Tonemap>();
        agrees_with_serde::<crate::io::layout::CubeLayout>();
        agrees_with_serde::<crate::io::layout::FaceConvention>();
        agrees_with_serde::<crate::projection::ProjectionKind>();
        agrees_with_serde::<crate::io::spec::NanPolicy>();
        agrees_with_serde::<crate::shading::GlassMode>();
        agrees_with_serde::<crate::shading::diffuse_keys::KeyInterp>();
    }
}
