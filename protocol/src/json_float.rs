//! Floats in JSON, including the values JSON has no number for.
//!
//! Finite values are JSON numbers; NaN, +∞ and −∞ are the strings `"NaN"`, `"Infinity"` and
//! `"-Infinity"` (the spellings Python's `float()` accepts). Used with `#[serde(with = ...)]`
//! on every float field of a message that may carry them.

use serde::de::{self, Deserializer};
use serde::ser::{SerializeSeq, Serializer};
use serde::{Deserialize, Serialize};

#[derive(Deserialize)]
#[serde(untagged)]
enum JsonFloat {
    Number(f64),
    Text(String),
}

/// Serialises a finite value as the shortest decimal that reads back as the same `f32`.
struct Json32(f32);

impl Serialize for Json32 {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let v = self.0;
        if v.is_nan() {
            s.serialize_str("NaN")
        } else if v == f32::INFINITY {
            s.serialize_str("Infinity")
        } else if v == f32::NEG_INFINITY {
            s.serialize_str("-Infinity")
        } else {
            s.serialize_f32(v)
        }
    }
}

impl JsonFloat {
    fn to_f32<E: de::Error>(&self) -> Result<f32, E> {
        match self {
            JsonFloat::Number(n) => Ok(*n as f32),
            JsonFloat::Text(t) => match t.as_str() {
                "NaN" => Ok(f32::NAN),
                "Infinity" => Ok(f32::INFINITY),
                "-Infinity" => Ok(f32::NEG_INFINITY),
                other => Err(E::custom(format!(
                    "expected a number, \"NaN\", \"Infinity\" or \"-Infinity\", found \"{other}\""
                ))),
            },
        }
    }
}

/// One `f32`.
pub mod scalar {
    /// The JSON Schema: a number, or one of the three strings.
    pub fn schema(_: &mut schemars::SchemaGenerator) -> schemars::Schema {
        schemars::json_schema!({
            "anyOf": [{"type": "number"}, {"enum": ["NaN", "Infinity", "-Infinity"]}]
        })
    }

    use super::*;

    /// Serialises one float.
    pub fn serialize<S: Serializer>(value: &f32, s: S) -> Result<S::Ok, S::Error> {
        Json32(*value).serialize(s)
    }

    /// Deserialises one float.
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f32, D::Error> {
        JsonFloat::deserialize(d)?.to_f32()
    }
}

/// A fixed or growable sequence of `f32` (`[f32; N]` or `Vec<f32>`).
pub mod seq {
    /// The JSON Schema: an array of [`super::scalar::schema`]'s values.
    pub fn schema(generator: &mut schemars::SchemaGenerator) -> schemars::Schema {
        schemars::json_schema!({"type": "array", "items": super::scalar::schema(generator)})
    }

    use super::*;

    /// Serialises a sequence of floats.
    pub fn serialize<S: Serializer, T: AsRef<[f32]>>(values: &T, s: S) -> Result<S::Ok, S::Error> {
        let values = values.as_ref();
        let mut seq = s.serialize_seq(Some(values.len()))?;
        for v in values {
            seq.serialize_element(&Json32(*v))?;
        }
        seq.end()
    }

    /// Deserialises a sequence of floats into anything built from a `Vec<f32>`.
    pub fn deserialize<'de, D, T>(d: D) -> Result<T, D::Error>
    where
        D: Deserializer<'de>,
        T: TryFrom<Vec<f32>>,
    {
        let raw = Vec::<JsonFloat>::deserialize(d)?;
        let values = raw
            .iter()
            .map(JsonFloat::to_f32)
            .collect::<Result<Vec<f32>, D::Error>>()?;
        let len = values.len();
        T::try_from(values).map_err(|_| de::Error::custom(format!("wrong number of floats: {len}")))
    }
}

#[cfg(test)]
mod tests {
    use serde::{Deserialize, Serialize};

    #[derive(Serialize, Deserialize, Debug)]
    struct Sample {
        #[serde(with = "super::scalar")]
        a: f32,
        #[serde(with = "super::seq")]
        b: [f32; 3],
        #[serde(with = "super::seq")]
        c: Vec<f32>,
    }

    #[test]
    fn non_finite_values_survive_json() {
        let s = Sample {
            a: f32::NAN,
            b: [f32::INFINITY, f32::NEG_INFINITY, 1.5],
            c: vec![],
        };
        let text = serde_json::to_string(&s).unwrap();
        assert_eq!(
            text,
            r#"{"a":"NaN","b":["Infinity","-Infinity",1.5],"c":[]}"#
        );
        let back: Sample = serde_json::from_str(&text).unwrap();
        assert!(back.a.is_nan());
        assert_eq!(back.b, [f32::INFINITY, f32::NEG_INFINITY, 1.5]);
    }

    #[test]
    fn bad_values_are_errors() {
        assert!(serde_json::from_str::<Sample>(r#"{"a":"x","b":[1,2,3],"c":[]}"#).is_err());
        assert!(serde_json::from_str::<Sample>(r#"{"a":1,"b":[1,2],"c":[]}"#).is_err());
    }
}
