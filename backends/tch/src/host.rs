//! Direct access to the values of contiguous CPU `f32` tensors, for the fused optimiser steps.
//!
//! The only `unsafe` of the crate: slices over libtorch's memory. [`Host`] reads a tensor the
//! backend never writes again; [`Fresh`] writes a tensor nobody else has seen yet.

use crate::OrFramework;
use hgb_core::tensor::{BackendError, BackendResult};
use tch::{Device, Kind, Tensor};

/// Refuses a tensor whose memory is not plain `f32` values in host memory.
fn check(op: &'static str, t: &Tensor) -> BackendResult<()> {
    let kind = t.f_kind().fw()?;
    let device = t.device();
    if kind != Kind::Float || device != Device::Cpu {
        return Err(BackendError::Framework {
            backend: crate::NAME,
            message: format!("{op}: expected an f32 CPU tensor, got {kind:?} on {device:?}"),
        });
    }
    Ok(())
}

/// A contiguous CPU `f32` tensor whose values are read in place.
pub(crate) struct Host {
    /// A contiguous tensor over the same values (the tensor itself when it already is one).
    t: Tensor,
    len: usize,
}

impl Host {
    /// `t`'s values, made contiguous when they are not.
    pub(crate) fn new(op: &'static str, t: &Tensor) -> BackendResult<Self> {
        check(op, t)?;
        let t = t.f_contiguous().fw()?;
        let len = t.numel();
        Ok(Self { t, len })
    }

    /// The values, row-major.
    pub(crate) fn values(&self) -> &[f32] {
        if self.len == 0 {
            return &[];
        }
        let ptr = self.t.data_ptr().cast::<f32>().cast_const();
        // SAFETY: `self.t` is a contiguous f32 tensor in host memory (checked in `new`) of
        // `len` elements, and `data_ptr` points at its first element (storage offset
        // included), so `ptr..ptr + len` are its initialised values, aligned for f32. The
        // storage lives as long as `self.t`, which the returned borrow cannot outlive. Nobody
        // writes it meanwhile: the backend makes a new tensor for every result and never
        // writes into one it has handed out.
        unsafe { std::slice::from_raw_parts(ptr, self.len) }
    }
}

/// A new contiguous CPU `f32` tensor, not yet shared with anyone, written through a slice.
pub(crate) struct Fresh {
    t: Tensor,
    len: usize,
}

impl Fresh {
    /// A new `shape` tensor holding a copy of `src`'s values (same number of elements).
    pub(crate) fn copy_of(op: &'static str, src: &Tensor, shape: [i64; 2]) -> BackendResult<Self> {
        let src = Host::new(op, src)?;
        let t = Tensor::f_empty(shape, (Kind::Float, Device::Cpu)).fw()?;
        let len = t.numel();
        if len != src.len {
            return Err(BackendError::Shape {
                op,
                detail: format!("{} values for a {shape:?} tensor", src.len),
            });
        }
        if len > 0 {
            let dst = t.data_ptr().cast::<f32>();
            let from = src.values();
            // SAFETY: `t` was just made by `Tensor::empty` as a contiguous f32 CPU tensor of
            // `len` elements, so `dst..dst + len` is its memory, aligned for f32, and no other
            // handle to it exists; `from` holds `len` values of another tensor's storage, so
            // the two ranges do not overlap. Writing through the raw pointer initialises the
            // values before any slice over them is made.
            unsafe { std::ptr::copy_nonoverlapping(from.as_ptr(), dst, len) };
        }
        Ok(Self { t, len })
    }

    /// The values, row-major, for writing.
    pub(crate) fn values_mut(&mut self) -> &mut [f32] {
        if self.len == 0 {
            return &mut [];
        }
        let ptr = self.t.data_ptr().cast::<f32>();
        // SAFETY: `self.t` was made by `copy_of` as a contiguous f32 CPU tensor of `len`
        // initialised elements, so `ptr..ptr + len` is its memory, aligned for f32. No other handle to the tensor
        // exists until `into_tensor`, and the `&mut self` borrow makes this slice the only
        // access meanwhile.
        unsafe { std::slice::from_raw_parts_mut(ptr, self.len) }
    }

    /// The tensor, to be handed out.
    pub(crate) fn into_tensor(self) -> Tensor {
        self.t
    }
}
