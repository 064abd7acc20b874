//! Direct access to the values of contiguous CPU `f32` tensors, for the fused optimiser steps.
//!
//! The only `unsafe` of the crate: slices over libtorch's memory. [`Host`] reads a tensor the
//! backend never writes again; [`Fresh`] writes a tensor nobody else has seen yet.

use hgb_core::tensor::{BackendError, BackendResult, FrameworkResult};
use tch::{Device, Kind, Tensor};

/// Refuses a tensor whose memory is not plain `f32` values in host memory.
fn check(op: &'static str, t: &Tensor) -> BackendResult<()> {
    let kind = t.f_kind().framework(crate::NAME)?;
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
        let t = t.f_contiguous().framework(crate::NAME)?;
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

/// A new contiguous CPU `f32` tensor, not yet shared with anyone, whose values are written
/// chunk by chunk (in order) before it is handed out.
pub(crate) struct Fresh {
    t: Tensor,
    len: usize,
    /// How many values, from the start, have been written.
    written: usize,
}

impl Fresh {
    /// A new `shape` tensor, its values not yet written.
    pub(crate) fn new(shape: [i64; 2]) -> BackendResult<Self> {
        let t = Tensor::f_empty(shape, (Kind::Float, Device::Cpu)).framework(crate::NAME)?;
        let len = t.numel();
        Ok(Self { t, len, written: 0 })
    }

    /// Writes `values` as the next `values.len()` values and returns them for updating in
    /// place (while they are still in cache).
    pub(crate) fn next_chunk(&mut self, values: &[f32]) -> BackendResult<&mut [f32]> {
        let n = values.len();
        if n > self.len - self.written {
            return Err(BackendError::Framework {
                backend: crate::NAME,
                message: format!(
                    "{n} more values for a tensor of {} with {} written",
                    self.len, self.written
                ),
            });
        }
        if n == 0 {
            return Ok(&mut []);
        }
        // SAFETY: `self.t` was made by `Tensor::empty` as a contiguous f32 CPU tensor of
        // `len` elements, so `base..base + len` is its memory, aligned for f32, and
        // `written + n <= len` (checked above). No other handle to the tensor exists until
        // `into_tensor`, and `&mut self` makes the returned slice the only access to it
        // meanwhile; `values` lies in another tensor's storage (or the caller's memory), so
        // the ranges do not overlap. The values are written through the raw pointer, so the
        // slice is made over initialised memory only.
        unsafe {
            let dst = self.t.data_ptr().cast::<f32>().add(self.written);
            std::ptr::copy_nonoverlapping(values.as_ptr(), dst, n);
            self.written += n;
            Ok(std::slice::from_raw_parts_mut(dst, n))
        }
    }

    /// The tensor, to be handed out once every value is written.
    pub(crate) fn into_tensor(self) -> BackendResult<Tensor> {
        if self.written != self.len {
            return Err(BackendError::Framework {
                backend: crate::NAME,
                message: format!("{} of {} values written", self.written, self.len),
            });
        }
        Ok(self.t)
    }
}
