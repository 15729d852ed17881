//! The scenario's `physics` list: every optional physics a scenario can name, one line each in
//! the `physics!` invocation below. An entry is a variant holding the plug-in's own settings
//! (a type that is its [`Plugin`] and [`PhysicsSettings`]), written as a struct variant:
//! `physics: [Cooling(lambda: 2.0, u_min: 0.01)]`.

use super::{PhysicsSettings, Plugin};
use crate::dim::Vector;
use serde::de::{self, DeserializeOwned, EnumAccess, VariantAccess, Visitor};
use serde::ser::{self, Impossible, SerializeStruct, SerializeStructVariant};
use serde::{Deserialize, Deserializer, Serialize, Serializer};

macro_rules! physics {
    ($($variant:ident => $settings:ty),* $(,)?) => {
        /// One entry of the scenario's `physics` list.
        #[derive(Clone, Debug, PartialEq)]
        pub enum Physics {
            $($variant($settings)),*
        }

        const VARIANTS: &[&str] = &[$(stringify!($variant)),*];

        impl Physics {
            /// The entry's name as the scenario writes it.
            pub fn name(&self) -> &'static str {
                match self {
                    $(Physics::$variant(_) => stringify!($variant)),*
                }
            }

            /// Whether the entry changes `u` (so needs an energy equation).
            pub fn needs_energy(&self) -> bool {
                match self {
                    $(Physics::$variant(s) => s.needs_energy()),*
                }
            }

            /// See [`PhysicsSettings::problems`].
            pub fn problems(&self) -> Vec<(&'static str, String)> {
                match self {
                    $(Physics::$variant(s) => s.problems()),*
                }
            }

            /// The plug-in for a run in dimension `V`.
            pub fn plugin<V: Vector>(&self) -> Box<dyn Plugin<V>> {
                match self {
                    $(Physics::$variant(s) => Box::new(s.clone())),*
                }
            }
        }

        impl Serialize for Physics {
            fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
                let index = VARIANTS.iter().position(|v| *v == self.name()).unwrap_or(0) as u32;
                match self {
                    $(Physics::$variant(v) => v.serialize(AsVariant {
                        inner: s,
                        index,
                        variant: stringify!($variant),
                    })),*
                }
            }
        }

        impl<'de> Deserialize<'de> for Physics {
            fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
                struct Entry;
                impl<'de> Visitor<'de> for Entry {
                    type Value = Physics;
                    fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                        write!(f, "one of {VARIANTS:?} with its settings")
                    }
                    fn visit_enum<A: EnumAccess<'de>>(self, data: A) -> Result<Physics, A::Error> {
                        let (Name(name), variant) = data.variant()?;
                        match name.as_str() {
                            $(stringify!($variant) => variant
                                .struct_variant(&[], Settings::<$settings>::default())
                                .map(Physics::$variant),)*
                            other => Err(de::Error::unknown_variant(other, VARIANTS)),
                        }
                    }
                }
                d.deserialize_enum("Physics", VARIANTS, Entry)
            }
        }
    };
}

physics! {
    Cooling => super::cooling::Cooling,
    PointMass => super::potentials::point_mass::PointMassPotential,
    IsothermalSphere => super::potentials::isothermal_sphere::IsothermalSphere,
    Nfw => super::potentials::nfw::Nfw,
    Hernquist => super::potentials::hernquist::Hernquist,
    DiskPatch => super::potentials::disk_patch::DiskPatch,
}

/// A variant's name, read as an identifier.
struct Name(String);

impl<'de> Deserialize<'de> for Name {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct Identifier;
        impl Visitor<'_> for Identifier {
            type Value = Name;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                write!(f, "a plug-in's name")
            }
            fn visit_str<E: de::Error>(self, v: &str) -> Result<Name, E> {
                Ok(Name(v.to_string()))
            }
        }
        d.deserialize_identifier(Identifier)
    }
}

/// Reads a settings struct from the fields of a struct variant.
struct Settings<T>(std::marker::PhantomData<T>);

impl<T> Default for Settings<T> {
    fn default() -> Self {
        Settings(std::marker::PhantomData)
    }
}

impl<'de, T: DeserializeOwned> Visitor<'de> for Settings<T> {
    type Value = T;

    fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        write!(f, "the plug-in's settings")
    }

    fn visit_map<M: de::MapAccess<'de>>(self, map: M) -> Result<T, M::Error> {
        T::deserialize(de::value::MapAccessDeserializer::new(map))
    }
}

/// Writes a settings struct as the fields of the struct variant `variant`: the serializer a
/// settings type sees, forwarding its one `serialize_struct` to `serialize_struct_variant`.
struct AsVariant<S> {
    inner: S,
    index: u32,
    variant: &'static str,
}

/// The fields of the variant being written.
struct Fields<F>(F);

impl<F: SerializeStructVariant> SerializeStruct for Fields<F> {
    type Ok = F::Ok;
    type Error = F::Error;

    fn serialize_field<T: ?Sized + Serialize>(
        &mut self,
        key: &'static str,
        value: &T,
    ) -> Result<(), F::Error> {
        self.0.serialize_field(key, value)
    }

    fn skip_field(&mut self, key: &'static str) -> Result<(), F::Error> {
        self.0.skip_field(key)
    }

    fn end(self) -> Result<F::Ok, F::Error> {
        self.0.end()
    }
}

fn not_a_struct<E: ser::Error>() -> E {
    E::custom("a plug-in's settings must be a struct")
}

macro_rules! refuse {
    ($($name:ident($($arg:ty),*)),* $(,)?) => {
        $(fn $name(self, $(_: $arg),*) -> Result<S::Ok, S::Error> {
            Err(not_a_struct())
        })*
    };
}

impl<S: Serializer> Serializer for AsVariant<S> {
    type Ok = S::Ok;
    type Error = S::Error;
    type SerializeSeq = Impossible<S::Ok, S::Error>;
    type SerializeTuple = Impossible<S::Ok, S::Error>;
    type SerializeTupleStruct = Impossible<S::Ok, S::Error>;
    type SerializeTupleVariant = Impossible<S::Ok, S::Error>;
    type SerializeMap = Impossible<S::Ok, S::Error>;
    type SerializeStruct = Fields<S::SerializeStructVariant>;
    type SerializeStructVariant = Impossible<S::Ok, S::Error>;

    fn serialize_struct(
        self,
        _name: &'static str,
        len: usize,
    ) -> Result<Self::SerializeStruct, S::Error> {
        self.inner
            .serialize_struct_variant("Physics", self.index, self.variant, len)
            .map(Fields)
    }

    refuse! {
        serialize_bool(bool), serialize_i8(i8), serialize_i16(i16), serialize_i32(i32),
        serialize_i64(i64), serialize_u8(u8), serialize_u16(u16), serialize_u32(u32),
        serialize_u64(u64), serialize_f32(f32), serialize_f64(f64), serialize_char(char),
        serialize_str(&str), serialize_bytes(&[u8]), serialize_none(), serialize_unit(),
        serialize_unit_struct(&'static str),
        serialize_unit_variant(&'static str, u32, &'static str),
    }

    fn serialize_some<T: ?Sized + Serialize>(self, _: &T) -> Result<S::Ok, S::Error> {
        Err(not_a_struct())
    }

    fn serialize_newtype_struct<T: ?Sized + Serialize>(
        self,
        _: &'static str,
        _: &T,
    ) -> Result<S::Ok, S::Error> {
        Err(not_a_struct())
    }

    fn serialize_newtype_variant<T: ?Sized + Serialize>(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: &T,
    ) -> Result<S::Ok, S::Error> {
        Err(not_a_struct())
    }

    fn serialize_seq(self, _: Option<usize>) -> Result<Self::SerializeSeq, S::Error> {
        Err(not_a_struct())
    }

    fn serialize_tuple(self, _: usize) -> Result<Self::SerializeTuple, S::Error> {
        Err(not_a_struct())
    }

    fn serialize_tuple_struct(
        self,
        _: &'static str,
        _: usize,
    ) -> Result<Self::SerializeTupleStruct, S::Error> {
        Err(not_a_struct())
    }

    fn serialize_tuple_variant(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: usize,
    ) -> Result<Self::SerializeTupleVariant, S::Error> {
        Err(not_a_struct())
    }

    fn serialize_map(self, _: Option<usize>) -> Result<Self::SerializeMap, S::Error> {
        Err(not_a_struct())
    }

    fn serialize_struct_variant(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: usize,
    ) -> Result<Self::SerializeStructVariant, S::Error> {
        Err(not_a_struct())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plugins::cooling::Cooling;

    fn cooling() -> Physics {
        Physics::Cooling(Cooling {
            lambda: 2.0,
            density_exponent: 0.5,
            energy_exponent: 1.0,
            u_min: 0.1,
            timestep: Some(0.2),
        })
    }

    #[test]
    fn entries_are_struct_variants_in_ron_and_json() {
        let list = vec![cooling()];
        let ron_text = ron::to_string(&list).unwrap();
        assert!(ron_text.starts_with("[Cooling(lambda:2.0,"), "{ron_text}");
        assert_eq!(ron::from_str::<Vec<Physics>>(&ron_text).unwrap(), list);
        let json = serde_json::to_value(&list).unwrap();
        assert_eq!(json[0]["Cooling"]["u_min"], 0.1);
        assert_eq!(serde_json::from_value::<Vec<Physics>>(json).unwrap(), list);
        let short: Vec<Physics> = ron::from_str("[Cooling(lambda: 3.0)]").unwrap();
        assert_eq!(short[0].name(), "Cooling");
        assert!(short[0].problems().is_empty());
    }

    #[test]
    fn unknown_entries_and_fields_are_refused() {
        let e = ron::from_str::<Vec<Physics>>("[Heating(rate: 1.0)]").unwrap_err();
        assert!(e.to_string().contains("Heating"), "{e}");
        let e = ron::from_str::<Vec<Physics>>("[Cooling(lambda: 1.0, tau: 2.0)]").unwrap_err();
        assert!(e.to_string().contains("tau"), "{e}");
        let e = ron::from_str::<Vec<Physics>>("[Cooling(u_min: 1.0)]").unwrap_err();
        assert!(e.to_string().contains("lambda"), "{e}");
    }
}
