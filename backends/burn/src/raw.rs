//! Direct access to the `f32` values behind a burn tensor, for the optimiser, the soft update
//! and reading tensors out.
//!
//! burn's own `into_data` copies a tensor that is shared (every `&Tensor` the trait hands
//! over is), and burn-ndarray then walks a dynamic-rank iterator element by element (about
//! 7 ms for a 256 x 256 weight here); the backend primitives (burn-flex's `FlexTensor`,
//! burn-ndarray's `ArcArray` storage) lend their memory as a slice instead, and can be
//! written in place when they are not shared (copy-on-write when they are).

// burn-ndarray is deprecated in burn 0.22 (burn-flex is its successor); it is one of the two
// backends this crate compares on purpose.
#![allow(deprecated)]

use burn::Tensor;
use burn::backend::TensorMetadata;
use burn_flex::{Flex, FlexTensor};
use burn_ndarray::{NdArray, NdArrayTensor};
use hgb_core::tensor::BackendError;

use crate::BurnKind;

/// The backend primitive of a plain (no autodiff) `f32` tensor.
pub(crate) enum Prim {
    Flex(FlexTensor),
    /// Always the `F32` variant, its storage owned and in standard layout.
    NdArray(NdArrayTensor),
}

fn error(kind: BurnKind, message: String) -> BackendError {
    BackendError::framework(kind.name(), message)
}

impl Prim {
    /// The primitive of `t` (its autodiff association dropped), contiguous and row-major.
    /// Takes `t` by value: a tensor nobody else holds can then be written in place.
    pub(crate) fn of(kind: BurnKind, t: Tensor<2>) -> Result<Prim, BackendError> {
        let t = t.without_autodiff();
        match kind {
            BurnKind::Flex => {
                let p = t
                    .try_into_primitive::<Flex>()
                    .map_err(|e| error(kind, format!("not a burn-flex tensor: {e:?}")))?;
                if p.dtype() != burn::tensor::DType::F32 {
                    return Err(error(kind, format!("expected f32, got {:?}", p.dtype())));
                }
                let p = if p.layout().contiguous_offsets().is_some() {
                    p
                } else {
                    p.to_contiguous()
                };
                Ok(Prim::Flex(p))
            }
            BurnKind::NdArray => {
                match t
                    .try_into_primitive::<NdArray>()
                    .map_err(|e| error(kind, format!("not a burn-ndarray tensor: {e:?}")))?
                {
                    NdArrayTensor::F32(mut s) => {
                        // Owned (a copy only for storage borrowed from a file), row-major.
                        let a = s.ensure_owned();
                        if !a.is_standard_layout() {
                            *a = a.as_standard_layout().into_owned().into_shared();
                        }
                        Ok(Prim::NdArray(NdArrayTensor::F32(s)))
                    }
                    other => Err(error(
                        kind,
                        format!("expected f32, got {:?}", other.dtype()),
                    )),
                }
            }
        }
    }

    fn kind(&self) -> BurnKind {
        match self {
            Prim::Flex(_) => BurnKind::Flex,
            Prim::NdArray(_) => BurnKind::NdArray,
        }
    }

    /// The values, row-major.
    pub(crate) fn slice(&self) -> Result<&[f32], BackendError> {
        let s = match self {
            Prim::Flex(p) => p.as_slice::<f32>(),
            Prim::NdArray(NdArrayTensor::F32(s)) => s.view().to_slice(),
            Prim::NdArray(_) => None,
        };
        s.ok_or_else(|| error(self.kind(), "a tensor is not contiguous".to_string()))
    }

    /// The values, row-major, for writing: copied first if another tensor shares them.
    pub(crate) fn slice_mut(&mut self) -> Result<&mut [f32], BackendError> {
        let kind = self.kind();
        let s = match self {
            Prim::Flex(p) => match p.layout().contiguous_offsets() {
                Some((start, end)) => p.storage_mut::<f32>().get_mut(start..end),
                None => None,
            },
            Prim::NdArray(NdArrayTensor::F32(s)) => s.ensure_owned().as_slice_mut(),
            Prim::NdArray(_) => None,
        };
        s.ok_or_else(|| error(kind, "a tensor is not contiguous".to_string()))
    }

    /// Back to a plain tensor.
    pub(crate) fn into_tensor(self) -> Tensor<2> {
        match self {
            Prim::Flex(p) => Tensor::from_primitive::<Flex>(p),
            Prim::NdArray(t) => Tensor::from_primitive::<NdArray>(t),
        }
    }
}
