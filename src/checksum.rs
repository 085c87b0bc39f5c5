//! Checksums that turn a file changed after it was written into an error, instead of a
//! model, a log record or a checkpoint that loads with other numbers.
//!
//! A JSON object (a saved model, an episode record) is written with one more key,
//! `"crc32"`: the CRC-32 (IEEE) of the object's canonical text without it, the compact
//! text `serde_json` prints for the parsed value. A reader parses the text, takes the key
//! out, prints the rest the same way and compares. Whitespace or a number written with
//! other digits for the same `f64` print the same and pass (they are the original);
//! any changed value, key or structure prints otherwise and is refused. An object without
//! the key (written by hand, or before checksums existed) is read unchecked.
//!
//! A binary file (a checkpoint) ends in an 8-byte trailer: the tag [`TRAILER_TAG`] and
//! the CRC-32 of everything before it, little-endian.

use serde::Serialize;
use serde::de::DeserializeOwned;
use serde_json::Value;

use crate::error::{Error, Result};

/// The key that holds an object's checksum.
pub const CHECKSUM_KEY: &str = "crc32";

/// The tag that opens a binary file's checksum trailer.
pub const TRAILER_TAG: &[u8; 4] = b"CRC1";

/// `value` as compact JSON text with its checksum (module docs).
///
/// # Errors
/// [`Error::Serialization`] when `value` does not serialise to a JSON object.
pub fn to_checked_json<T: Serialize + ?Sized>(value: &T) -> Result<String> {
    let mut tree = serde_json::to_value(value)?;
    let crc = crc_of(&tree)?;
    match &mut tree {
        Value::Object(map) => {
            map.insert(CHECKSUM_KEY.to_string(), Value::from(crc));
        }
        _ => {
            return Err(Error::Serialization(
                "only a JSON object carries a checksum".into(),
            ));
        }
    }
    Ok(serde_json::to_string(&tree)?)
}

/// Parses `text` written by [`to_checked_json`] (or an object without a checksum).
///
/// # Errors
/// [`Error::Serialization`] for malformed JSON, a checksum that is not a 32-bit number or
/// does not match the contents, or contents that do not deserialise into `T`.
pub fn from_checked_json<T: DeserializeOwned>(text: &str) -> Result<T> {
    let mut tree: Value = serde_json::from_str(text)?;
    if let Value::Object(map) = &mut tree
        && let Some(stored) = map.remove(CHECKSUM_KEY)
    {
        let stored = stored
            .as_u64()
            .and_then(|c| u32::try_from(c).ok())
            .ok_or_else(|| {
                Error::Serialization(format!("`{CHECKSUM_KEY}` is not a 32-bit number"))
            })?;
        let actual = crc_of(&tree)?;
        if stored != actual {
            return Err(Error::Serialization(format!(
                "checksum mismatch (stored {stored:08x}, contents {actual:08x}): \
                 the file was changed after it was written"
            )));
        }
    }
    Ok(serde_json::from_value(tree)?)
}

/// `payload` followed by its checksum trailer.
pub fn with_trailer(mut payload: Vec<u8>) -> Vec<u8> {
    let crc = crc32fast::hash(&payload);
    payload.extend_from_slice(TRAILER_TAG);
    payload.extend_from_slice(&crc.to_le_bytes());
    payload
}

/// The payload of `bytes` written by [`with_trailer`], checked.
///
/// # Errors
/// [`Error::Serialization`] for a file without the trailer or whose payload does not
/// match it.
pub fn strip_trailer(bytes: &[u8]) -> Result<&[u8]> {
    let missing = || Error::Serialization("no checksum trailer (cut short, or an old file)".into());
    let body_len = bytes.len().checked_sub(8).ok_or_else(missing)?;
    let (body, trailer) = bytes.split_at(body_len);
    let (tag, crc) = trailer.split_at(4);
    if tag != TRAILER_TAG {
        return Err(missing());
    }
    let mut stored = [0u8; 4];
    stored.copy_from_slice(crc);
    let (stored, actual) = (u32::from_le_bytes(stored), crc32fast::hash(body));
    if stored != actual {
        return Err(Error::Serialization(format!(
            "checksum mismatch (stored {stored:08x}, contents {actual:08x}): \
             the file was changed after it was written"
        )));
    }
    Ok(body)
}

fn crc_of(tree: &Value) -> Result<u32> {
    Ok(crc32fast::hash(&serde_json::to_vec(tree)?))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Serialize, serde::Deserialize, Debug, PartialEq)]
    struct Thing {
        name: String,
        values: Vec<f64>,
    }

    fn thing() -> Thing {
        Thing {
            name: "a".into(),
            values: vec![0.1, -2.5e-300, 1e300],
        }
    }

    #[test]
    fn a_checked_object_reads_back_and_any_changed_value_is_refused() {
        let text = to_checked_json(&thing()).unwrap();
        assert_eq!(from_checked_json::<Thing>(&text).unwrap(), thing());
        // The same values with other spacing and digits are the original.
        let spaced = text.replace(",", " ,\n ").replace("0.1", "0.10000");
        assert_eq!(from_checked_json::<Thing>(&spaced).unwrap(), thing());
        let changed = text.replace("0.1", "0.2");
        let e = from_checked_json::<Thing>(&changed)
            .unwrap_err()
            .to_string();
        assert!(e.contains("checksum mismatch"), "{e}");
        // Without the key the object is read unchecked.
        let plain = serde_json::to_string(&thing()).unwrap();
        assert_eq!(from_checked_json::<Thing>(&plain).unwrap(), thing());
        let bad = text.replace("\"crc32\":", "\"crc32\":-");
        assert!(from_checked_json::<Thing>(&bad).is_err());
        assert!(to_checked_json(&[1.0]).is_err());
    }

    #[test]
    fn a_trailer_catches_every_flipped_bit_and_every_cut() {
        let file = with_trailer(b"some payload".to_vec());
        assert_eq!(strip_trailer(&file).unwrap(), b"some payload");
        for i in 0..file.len() {
            for bit in 0..8 {
                let mut f = file.clone();
                f[i] ^= 1 << bit;
                assert!(strip_trailer(&f).is_err(), "byte {i} bit {bit}");
            }
            assert!(strip_trailer(&file[..i]).is_err(), "cut at {i}");
        }
    }
}
