//! Named `f32` tensors, byte blobs and text metadata, in the safetensors format: weights
//! files and checkpoints. Reading validates everything (format, dtype, shapes, finiteness, and the
//! CRC-32 that hgb writes into the metadata) before any value reaches a network.

use std::collections::{BTreeMap, HashMap};

use crate::error::{Error, Result};

/// The metadata key of the CRC-32 that [`TensorFile::to_bytes`] writes.
const CHECKSUM_KEY: &str = "hgb.crc32";

/// Named `f32` tensors with their shapes, named byte blobs (`U8` tensors of one dimension),
/// plus string metadata. Metadata lives in the safetensors header, which readers cap at
/// 100 MB; anything that can grow with a run (a checkpoint's run state) goes in a blob.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TensorFile {
    tensors: BTreeMap<String, (Vec<usize>, Vec<f32>)>,
    blobs: BTreeMap<String, Vec<u8>>,
    metadata: HashMap<String, String>,
}

impl TensorFile {
    /// An empty file.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds (or replaces) a tensor.
    pub fn insert(&mut self, name: impl Into<String>, shape: Vec<usize>, values: Vec<f32>) {
        debug_assert_eq!(shape.iter().product::<usize>(), values.len());
        self.tensors.insert(name.into(), (shape, values));
    }

    /// Adds (or replaces) a byte blob.
    pub fn insert_bytes(&mut self, name: impl Into<String>, bytes: Vec<u8>) {
        self.blobs.insert(name.into(), bytes);
    }

    /// The byte blob `name`, if there is one.
    pub fn bytes(&self, name: &str) -> Option<&[u8]> {
        self.blobs.get(name).map(Vec::as_slice)
    }

    /// Sets a metadata entry.
    pub fn set_metadata(&mut self, key: impl Into<String>, value: impl Into<String>) {
        self.metadata.insert(key.into(), value.into());
    }

    /// A metadata entry.
    pub fn metadata(&self, key: &str) -> Option<&str> {
        self.metadata.get(key).map(String::as_str)
    }

    /// The tensor `name`, which must have `shape` and hold only finite values.
    pub fn get(&self, name: &str, shape: &[usize]) -> Result<&[f32]> {
        let (have, values) = self
            .tensors
            .get(name)
            .ok_or_else(|| Error::Weights(format!("missing tensor `{name}`")))?;
        if have != shape {
            return Err(Error::Weights(format!(
                "`{name}` has shape {have:?}, expected {shape:?}"
            )));
        }
        if let Some(bad) = values.iter().find(|x| !x.is_finite()) {
            return Err(Error::Weights(format!(
                "`{name}` holds a non-finite value ({bad})"
            )));
        }
        Ok(values)
    }

    /// The tensor names, sorted.
    pub fn names(&self) -> impl Iterator<Item = &str> {
        self.tensors.keys().map(String::as_str)
    }

    /// CRC-32 over the tensors (name, shape, values, in name order), the blobs (name,
    /// length, bytes, in name order) and the metadata (in key order, the checksum's own entry
    /// excepted).
    fn checksum(&self) -> u32 {
        let mut h = crc32fast::Hasher::new();
        for (name, (shape, values)) in &self.tensors {
            h.update(name.as_bytes());
            for d in shape {
                h.update(&(*d as u64).to_le_bytes());
            }
            for v in values {
                h.update(&v.to_le_bytes());
            }
        }
        for (name, bytes) in &self.blobs {
            h.update(name.as_bytes());
            h.update(&(bytes.len() as u64).to_le_bytes());
            h.update(bytes);
        }
        let mut keys: Vec<&String> = self
            .metadata
            .keys()
            .filter(|k| k.as_str() != CHECKSUM_KEY)
            .collect();
        keys.sort();
        for k in keys {
            h.update(k.as_bytes());
            h.update(self.metadata[k].as_bytes());
        }
        h.finalize()
    }

    /// The safetensors bytes, with the checksum in the metadata.
    pub fn to_bytes(&self) -> Result<Vec<u8>> {
        let bytes: Vec<(&String, &Vec<usize>, Vec<u8>)> = self
            .tensors
            .iter()
            .map(|(name, (shape, values))| {
                (
                    name,
                    shape,
                    values.iter().flat_map(|x| x.to_le_bytes()).collect(),
                )
            })
            .collect();
        let views = bytes
            .iter()
            .map(|(name, shape, data)| {
                safetensors::tensor::TensorView::new(safetensors::Dtype::F32, shape.to_vec(), data)
                    .map(|v| (name.to_string(), v))
            })
            .chain(self.blobs.iter().map(|(name, data)| {
                safetensors::tensor::TensorView::new(safetensors::Dtype::U8, vec![data.len()], data)
                    .map(|v| (name.to_string(), v))
            }))
            .collect::<std::result::Result<Vec<_>, _>>()
            .map_err(|source| Error::Safetensors {
                what: "a tensor safetensors cannot hold",
                source,
            })?;
        let mut metadata = self.metadata.clone();
        metadata.insert(CHECKSUM_KEY.into(), format!("{:08x}", self.checksum()));
        safetensors::serialize(views, Some(metadata)).map_err(|source| Error::Safetensors {
            what: "the tensors cannot be written as safetensors",
            source,
        })
    }

    /// Reads safetensors bytes; refuses anything but `F32` tensors and `U8` blobs, and a file
    /// whose hgb
    /// checksum does not match (files from elsewhere, without one, are accepted).
    pub fn from_bytes(bytes: &[u8]) -> Result<Self> {
        let invalid = |source| Error::Safetensors {
            what: "not a valid safetensors file",
            source,
        };
        let (_, header) = safetensors::SafeTensors::read_metadata(bytes).map_err(invalid)?;
        let file = safetensors::SafeTensors::deserialize(bytes).map_err(invalid)?;
        let mut out = TensorFile::new();
        for (name, view) in file.tensors() {
            if view.dtype() == safetensors::Dtype::U8 && view.shape().len() == 1 {
                out.blobs.insert(name, view.data().to_vec());
                continue;
            }
            if view.dtype() != safetensors::Dtype::F32 {
                return Err(Error::Weights(format!(
                    "`{name}` is {:?} of shape {:?}; only F32 tensors and U8 blobs are supported",
                    view.dtype(),
                    view.shape()
                )));
            }
            let values = view
                .data()
                .chunks_exact(4)
                .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                .collect();
            out.tensors.insert(name, (view.shape().to_vec(), values));
        }
        if let Some(metadata) = header.metadata() {
            out.metadata = metadata.clone();
        }
        if let Some(stored) = out.metadata.remove(CHECKSUM_KEY) {
            let actual = format!("{:08x}", out.checksum());
            if stored != actual {
                return Err(Error::Weights(format!(
                    "checksum mismatch (stored {stored}, computed {actual}): the file is corrupted"
                )));
            }
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trips_tensors_and_metadata() {
        let mut f = TensorFile::new();
        f.insert(
            "a.weight",
            vec![2, 3],
            vec![1.0, -2.0, 3.5, 0.0, 1e-30, -0.0],
        );
        f.insert("a.bias", vec![2], vec![0.25, 7.0]);
        f.insert_bytes("state", b"{\"x\": 1}".to_vec());
        f.insert_bytes("empty", Vec::new());
        f.set_metadata("note", "hello");
        let back = TensorFile::from_bytes(&f.to_bytes().unwrap()).unwrap();
        assert_eq!(back, f);
        assert_eq!(back.get("a.bias", &[2]).unwrap(), &[0.25, 7.0]);
        assert_eq!(back.bytes("state"), Some(&b"{\"x\": 1}"[..]));
        assert_eq!(back.bytes("empty"), Some(&[][..]));
        assert_eq!(back.bytes("none"), None);
        assert_eq!(back.metadata("note"), Some("hello"));
    }

    /// A blob past the 100 MB the header may hold (a checkpoint's run state with a large
    /// graph) round-trips, and a flipped byte inside it fails the checksum.
    #[test]
    fn a_blob_larger_than_any_header_round_trips() {
        let mut f = TensorFile::new();
        let big: Vec<u8> = (0..101_000_000u32).map(|i| (i % 251) as u8).collect();
        f.insert_bytes("state", big);
        let mut bytes = f.to_bytes().unwrap();
        let back = TensorFile::from_bytes(&bytes).unwrap();
        assert_eq!(back, f);
        let middle = bytes.len() / 2;
        bytes[middle] ^= 1;
        let err = TensorFile::from_bytes(&bytes).unwrap_err().to_string();
        assert!(err.contains("checksum"), "{err}");
    }

    #[test]
    fn refuses_wrong_shapes_missing_names_nan_and_garbage() {
        let mut f = TensorFile::new();
        f.insert("w", vec![2], vec![1.0, f32::NAN]);
        f.insert("v", vec![2], vec![1.0, 2.0]);
        let back = TensorFile::from_bytes(&f.to_bytes().unwrap()).unwrap();
        assert!(
            back.get("w", &[2])
                .unwrap_err()
                .to_string()
                .contains("non-finite")
        );
        assert!(
            back.get("v", &[1, 2])
                .unwrap_err()
                .to_string()
                .contains("shape")
        );
        assert!(
            back.get("u", &[2])
                .unwrap_err()
                .to_string()
                .contains("missing")
        );
        let bytes = f.to_bytes().unwrap();
        for cut in [0, 7, 8, 20, bytes.len() - 1] {
            assert!(
                TensorFile::from_bytes(&bytes[..cut]).is_err(),
                "accepted {cut} bytes"
            );
        }
        let mut flipped = bytes.clone();
        let last = flipped.len() - 2;
        flipped[last] ^= 1;
        let err = TensorFile::from_bytes(&flipped).unwrap_err().to_string();
        assert!(err.contains("checksum"), "{err}");
    }
}
