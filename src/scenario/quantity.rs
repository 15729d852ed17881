//! A number, or an expression of the position ([`super::profile`]): what a region's state
//! holds for its density, energy and velocity.

use serde::de::{self, Visitor};
use serde::{Deserialize, Deserializer, Serialize, Serializer};
use std::fmt;

/// A number, or an expression of the position.
#[derive(Clone, Debug, PartialEq)]
pub enum Quantity {
    Value(f64),
    Expression(String),
}

impl Quantity {
    /// The number, for a constant.
    pub fn value(&self) -> Option<f64> {
        match self {
            Quantity::Value(v) => Some(*v),
            Quantity::Expression(_) => None,
        }
    }
}

impl From<&str> for Quantity {
    fn from(e: &str) -> Self {
        Quantity::Expression(e.to_string())
    }
}

impl From<f64> for Quantity {
    fn from(v: f64) -> Self {
        Quantity::Value(v)
    }
}

impl Serialize for Quantity {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            Quantity::Value(v) => s.serialize_f64(*v),
            Quantity::Expression(e) => s.serialize_str(e),
        }
    }
}

impl<'de> Deserialize<'de> for Quantity {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct Either;
        impl Visitor<'_> for Either {
            type Value = Quantity;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str(
                    "a number or an expression string such as \"1 + 0.1 * sin(2 * pi * x)\"",
                )
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> Result<Quantity, E> {
                Ok(Quantity::Value(v))
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<Quantity, E> {
                Ok(Quantity::Value(v as f64))
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<Quantity, E> {
                Ok(Quantity::Value(v as f64))
            }
            fn visit_str<E: de::Error>(self, v: &str) -> Result<Quantity, E> {
                Ok(Quantity::Expression(v.to_string()))
            }
        }
        d.deserialize_any(Either)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantities_read_numbers_and_strings_from_ron_and_json() {
        let q: Vec<Quantity> = ron::from_str(r#"[1, 2.5, "x + 1"]"#).unwrap();
        assert_eq!(
            q,
            vec![
                Quantity::Value(1.0),
                Quantity::Value(2.5),
                Quantity::Expression("x + 1".into())
            ]
        );
        let j: Quantity = serde_json::from_str("-3").unwrap();
        assert_eq!(j, Quantity::Value(-3.0));
        assert_eq!(ron::to_string(&q).unwrap(), r#"[1.0,2.5,"x + 1"]"#);
        assert!(ron::from_str::<Quantity>("true").is_err());
    }
}
