//! Serde for arrays of a const length `D` (serde derives arrays only for literal sizes): `[T; D]`
//! and `Vec<[T; D]>`, written as sequences and refused on read when a length is not `D`.

use serde::de::{DeserializeOwned, Error as _};
use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// `[T; D]` as a sequence of `D` values.
pub mod array {
    use super::*;

    pub fn serialize<S: Serializer, T: Serialize, const D: usize>(
        v: &[T; D],
        s: S,
    ) -> Result<S::Ok, S::Error> {
        v.as_slice().serialize(s)
    }

    pub fn deserialize<'de, De: Deserializer<'de>, T: DeserializeOwned, const D: usize>(
        d: De,
    ) -> Result<[T; D], De::Error> {
        Vec::<T>::deserialize(d)?
            .try_into()
            .map_err(|v: Vec<T>| De::Error::custom(format!("expected {D} values, got {}", v.len())))
    }
}

/// `Vec<[T; D]>` as a sequence of sequences of `D` values.
pub mod vec {
    use super::*;

    pub fn serialize<S: Serializer, T: Serialize, const D: usize>(
        v: &[[T; D]],
        s: S,
    ) -> Result<S::Ok, S::Error> {
        s.collect_seq(v.iter().map(|a| a.as_slice()))
    }

    pub fn deserialize<'de, De: Deserializer<'de>, T: DeserializeOwned, const D: usize>(
        d: De,
    ) -> Result<Vec<[T; D]>, De::Error> {
        Vec::<Vec<T>>::deserialize(d)?
            .into_iter()
            .map(|v| {
                let n = v.len();
                v.try_into()
                    .map_err(|_| De::Error::custom(format!("expected {D} values, got {n}")))
            })
            .collect()
    }
}
