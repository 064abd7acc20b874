//! ReLU and the bias add as candle custom ops, with their own backward passes.

use candle_core::{CpuStorage, CustomOp1, CustomOp2, Layout, Shape, Tensor};

/// The contiguous `f32` values a CPU storage holds under `layout`.
fn contiguous<'a>(
    op: &'static str,
    storage: &'a CpuStorage,
    layout: &Layout,
) -> candle_core::Result<&'a [f32]> {
    let data = storage.as_slice::<f32>()?;
    match layout.contiguous_offsets() {
        Some((start, end)) => Ok(&data[start..end]),
        None => candle_core::bail!("{op}: expected a contiguous tensor, got {layout:?}"),
    }
}

/// `max(x, 0)` with the gradient `grad * (out > 0)`: zero at `x = 0`, as in PyTorch.
struct Relu;

impl CustomOp1 for Relu {
    fn name(&self) -> &'static str {
        "hgb-relu"
    }

    fn cpu_fwd(
        &self,
        storage: &CpuStorage,
        layout: &Layout,
    ) -> candle_core::Result<(CpuStorage, Shape)> {
        let xs = contiguous(self.name(), storage, layout)?;
        let out = xs.iter().map(|&x| x.max(0.0)).collect();
        Ok((CpuStorage::F32(out), layout.shape().clone()))
    }

    fn bwd(
        &self,
        _arg: &Tensor,
        res: &Tensor,
        grad_res: &Tensor,
    ) -> candle_core::Result<Option<Tensor>> {
        let grad = grad_res.contiguous()?;
        Ok(Some(grad.apply_op2_no_bwd(res, &ReluGrad)?))
    }
}

/// `grad * (out > 0)`, elementwise.
struct ReluGrad;

impl CustomOp2 for ReluGrad {
    fn name(&self) -> &'static str {
        "hgb-relu-grad"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> candle_core::Result<(CpuStorage, Shape)> {
        let grad = contiguous(self.name(), s1, l1)?;
        let out = contiguous(self.name(), s2, l2)?;
        if grad.len() != out.len() {
            candle_core::bail!("{}: {l1:?} vs {l2:?}", self.name());
        }
        let g = grad
            .iter()
            .zip(out)
            .map(|(&g, &y)| if y > 0.0 { g } else { 0.0 })
            .collect();
        Ok((CpuStorage::F32(g), l1.shape().clone()))
    }
}

/// Elementwise ReLU through [`Relu`].
pub(crate) fn relu(x: &Tensor) -> candle_core::Result<Tensor> {
    x.contiguous()?.apply_op1(Relu)
}

/// `x + b` with the row `b: [1, m]` broadcast over the rows of `x: [n, m]`; the gradient of
/// `b` is the column sum of the output's gradient, accumulated row by row (candle's own
/// broadcast backward sums over the rows with two integer divisions per element).
struct AddRow;

impl CustomOp2 for AddRow {
    fn name(&self) -> &'static str {
        "hgb-add-row"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> candle_core::Result<(CpuStorage, Shape)> {
        let x = contiguous(self.name(), s1, l1)?;
        let b = contiguous(self.name(), s2, l2)?;
        let (_, m) = l1.shape().dims2()?;
        if l2.shape().dims2()? != (1, m) {
            candle_core::bail!("{}: {:?} + {:?}", self.name(), l1.shape(), l2.shape());
        }
        let mut out = Vec::with_capacity(x.len());
        for row in x.chunks_exact(m.max(1)) {
            out.extend(row.iter().zip(b).map(|(&x, &b)| x + b));
        }
        Ok((CpuStorage::F32(out), l1.shape().clone()))
    }

    fn bwd(
        &self,
        _x: &Tensor,
        _b: &Tensor,
        _res: &Tensor,
        grad_res: &Tensor,
    ) -> candle_core::Result<(Option<Tensor>, Option<Tensor>)> {
        let grad = grad_res.contiguous()?;
        let grad_b = grad.apply_op1_no_bwd(&ColumnSum)?;
        Ok((Some(grad), Some(grad_b)))
    }
}

/// `[n, m] -> [1, m]`: the sum of the rows, in row order.
struct ColumnSum;

impl CustomOp1 for ColumnSum {
    fn name(&self) -> &'static str {
        "hgb-column-sum"
    }

    fn cpu_fwd(
        &self,
        storage: &CpuStorage,
        layout: &Layout,
    ) -> candle_core::Result<(CpuStorage, Shape)> {
        let g = contiguous(self.name(), storage, layout)?;
        let (_, m) = layout.shape().dims2()?;
        let mut sum = vec![0f32; m];
        for row in g.chunks_exact(m.max(1)) {
            for (s, &v) in sum.iter_mut().zip(row) {
                *s += v;
            }
        }
        Ok((CpuStorage::F32(sum), Shape::from((1, m))))
    }
}

/// `x + b` for a row `b` through [`AddRow`].
pub(crate) fn add_row(x: &Tensor, b: &Tensor) -> candle_core::Result<Tensor> {
    x.contiguous()?.apply_op2(&b.contiguous()?, AddRow)
}
