//! The shape checks of the [`Backend`](super::Backend) operations, written once over
//! `(rows, cols)` pairs.
//!
//! A backend works out its operands' [`Dims`] (refusing other ranks with [`rank2`] where its
//! tensor type can have them) and calls the check of the operation before calling its
//! framework, so that every backend refuses the same operands with the same
//! [`BackendError::Shape`], message included.
//!
//! # Shapes
//!
//! `(rows, cols)` everywhere; messages write them `[rows, cols]`.

use super::{BackendError, BackendResult};

/// `(rows, cols)` of a rank-2 tensor.
pub type Dims = (usize, usize);

fn refuse<T>(op: &'static str, detail: String) -> BackendResult<T> {
    Err(BackendError::Shape { op, detail })
}

/// `[rows, cols]`, as the messages write a shape.
fn show((rows, cols): Dims) -> String {
    format!("[{rows}, {cols}]")
}

/// The dims of a tensor of shape `shape` for operation `op`, refusing ranks other than 2.
pub fn rank2(op: &'static str, shape: &[usize]) -> BackendResult<Dims> {
    match *shape {
        [rows, cols] => Ok((rows, cols)),
        _ => refuse(op, format!("expected a rank-2 tensor, got shape {shape:?}")),
    }
}

/// Refuses `len` values for a `[rows, cols]` tensor unless there are exactly `rows * cols`:
/// the check of every backend's `from_slice`.
pub fn len(len: usize, rows: usize, cols: usize) -> BackendResult<()> {
    if Some(len) == rows.checked_mul(cols) {
        return Ok(());
    }
    refuse(
        "from_slice",
        format!(
            "{len} values for a [{rows}, {cols}] tensor ({} expected)",
            rows.saturating_mul(cols)
        ),
    )
}

/// Refuses operands of shapes `a` and `b` for the elementwise operation `op` unless they are
/// equal; returns the shape.
pub fn same(op: &'static str, a: Dims, b: Dims) -> BackendResult<Dims> {
    if a == b {
        return Ok(a);
    }
    refuse(op, format!("{} vs {}", show(a), show(b)))
}

/// `x · wᵀ` for operation `op`: `[n, k] x [m, k] -> [n, m]`.
fn product(op: &'static str, x: Dims, w: Dims) -> BackendResult<Dims> {
    if x.1 == w.1 {
        return Ok((x.0, w.0));
    }
    refuse(
        op,
        format!("x {} · wᵀ with w {}: inner sizes differ", show(x), show(w)),
    )
}

/// The row `b` broadcast over `x` for operation `op`: `b` must be `[1, x.cols]`.
fn row(op: &'static str, x: Dims, b: Dims) -> BackendResult<Dims> {
    if b == (1, x.1) {
        return Ok(x);
    }
    refuse(
        op,
        format!("a {} row on x {} (expected [1, {}])", show(b), show(x), x.1),
    )
}

/// `matmul_t`: `x: [n, k]`, `w: [m, k]`; returns `[n, m]`.
pub fn matmul_t(x: Dims, w: Dims) -> BackendResult<Dims> {
    product("matmul_t", x, w)
}

/// `add_row`: `x: [n, m]`, `b: [1, m]`; returns `[n, m]`.
pub fn add_row(x: Dims, b: Dims) -> BackendResult<Dims> {
    row("add_row", x, b)
}

/// `linear` (for a backend that overrides it): `x: [n, k]`, `w: [m, k]`, `b: [1, m]`;
/// returns `[n, m]`.
pub fn linear(x: Dims, w: Dims, b: Dims) -> BackendResult<Dims> {
    row("linear", product("linear", x, w)?, b)
}

/// `concat_cols`: at least one part, all with the same rows; returns `[rows, total cols]`.
pub fn concat_cols(parts: &[Dims]) -> BackendResult<Dims> {
    let Some(&(rows, _)) = parts.first() else {
        return refuse("concat_cols", "no tensors to concatenate".into());
    };
    if parts.iter().any(|&(r, _)| r != rows) {
        let shapes: Vec<String> = parts.iter().map(|&d| show(d)).collect();
        return refuse(
            "concat_cols",
            format!("row counts differ: {}", shapes.join(", ")),
        );
    }
    Ok((rows, parts.iter().map(|&(_, c)| c).sum()))
}

/// Refuses an empty tensor for operation `op` (`mean`, `log_softmax`); returns its dims.
pub fn nonempty(op: &'static str, d: Dims) -> BackendResult<Dims> {
    if d.0 > 0 && d.1 > 0 {
        return Ok(d);
    }
    refuse(op, format!("an empty {} tensor", show(d)))
}

/// Refuses a loss that is not `[1, 1]` for operation `op` (`grads`).
pub fn loss(op: &'static str, d: Dims) -> BackendResult<()> {
    if d == (1, 1) {
        return Ok(());
    }
    refuse(op, format!("the loss must be [1, 1], got {}", show(d)))
}

/// `adamw_step`: the gradient and both moments shaped as the parameter; returns its dims.
pub fn adamw_step(param: Dims, grad: Dims, m: Dims, v: Dims) -> BackendResult<Dims> {
    same("adamw_step", param, grad)?;
    same("adamw_step", param, m)?;
    same("adamw_step", param, v)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The op and the message of a shape error.
    fn err<T: std::fmt::Debug>(r: BackendResult<T>) -> (&'static str, String) {
        match r {
            Err(BackendError::Shape { op, detail }) => (op, detail),
            other => panic!("expected a shape error, got {other:?}"),
        }
    }

    #[test]
    fn rank2_takes_two_dimensions_only() {
        assert_eq!(rank2("relu", &[2, 3]).unwrap(), (2, 3));
        assert_eq!(
            err(rank2("relu", &[3])),
            ("relu", "expected a rank-2 tensor, got shape [3]".into())
        );
        assert_eq!(
            err(rank2("to_vec", &[])),
            ("to_vec", "expected a rank-2 tensor, got shape []".into())
        );
    }

    #[test]
    fn len_counts_values() {
        assert!(len(6, 2, 3).is_ok());
        assert!(len(0, 0, 5).is_ok());
        assert_eq!(
            err(len(3, 2, 2)),
            (
                "from_slice",
                "3 values for a [2, 2] tensor (4 expected)".into()
            )
        );
        assert_eq!(
            err(len(0, usize::MAX, 2)).1,
            format!(
                "0 values for a [{}, 2] tensor ({} expected)",
                usize::MAX,
                usize::MAX
            )
        );
    }

    #[test]
    fn same_shapes() {
        assert_eq!(same("add", (2, 3), (2, 3)).unwrap(), (2, 3));
        assert_eq!(
            err(same("sub", (2, 3), (2, 1))),
            ("sub", "[2, 3] vs [2, 1]".into())
        );
    }

    #[test]
    fn matmul_t_and_add_row_and_linear() {
        assert_eq!(matmul_t((5, 3), (4, 3)).unwrap(), (5, 4));
        assert_eq!(
            err(matmul_t((2, 3), (2, 1))),
            (
                "matmul_t",
                "x [2, 3] · wᵀ with w [2, 1]: inner sizes differ".into()
            )
        );
        assert_eq!(add_row((5, 4), (1, 4)).unwrap(), (5, 4));
        assert_eq!(
            err(add_row((2, 3), (1, 4))),
            (
                "add_row",
                "a [1, 4] row on x [2, 3] (expected [1, 3])".into()
            )
        );
        assert_eq!(
            err(add_row((2, 3), (2, 3))),
            (
                "add_row",
                "a [2, 3] row on x [2, 3] (expected [1, 3])".into()
            )
        );
        assert_eq!(linear((5, 3), (4, 3), (1, 4)).unwrap(), (5, 4));
        assert_eq!(
            err(linear((2, 3), (2, 3), (1, 3))),
            (
                "linear",
                "a [1, 3] row on x [2, 2] (expected [1, 2])".into()
            )
        );
        assert_eq!(
            err(linear((2, 3), (3, 2), (1, 3))),
            (
                "linear",
                "x [2, 3] · wᵀ with w [3, 2]: inner sizes differ".into()
            )
        );
    }

    #[test]
    fn concat_cols_rows_and_total() {
        assert_eq!(concat_cols(&[(2, 3), (2, 1), (2, 3)]).unwrap(), (2, 7));
        assert_eq!(concat_cols(&[(0, 3), (0, 2)]).unwrap(), (0, 5));
        assert_eq!(
            err(concat_cols(&[])),
            ("concat_cols", "no tensors to concatenate".into())
        );
        assert_eq!(
            err(concat_cols(&[(2, 3), (1, 3)])),
            ("concat_cols", "row counts differ: [2, 3], [1, 3]".into())
        );
    }

    #[test]
    fn nonempty_and_loss() {
        assert_eq!(nonempty("mean", (2, 3)).unwrap(), (2, 3));
        assert_eq!(
            err(nonempty("mean", (0, 3))),
            ("mean", "an empty [0, 3] tensor".into())
        );
        assert_eq!(
            err(nonempty("mean", (3, 0))),
            ("mean", "an empty [3, 0] tensor".into())
        );
        assert_eq!(
            err(nonempty("log_softmax", (2, 0))),
            ("log_softmax", "an empty [2, 0] tensor".into())
        );
        assert!(loss("grads", (1, 1)).is_ok());
        assert_eq!(
            err(loss("grads", (1, 2))),
            ("grads", "the loss must be [1, 1], got [1, 2]".into())
        );
    }

    #[test]
    fn adamw_step_shapes() {
        assert_eq!(adamw_step((2, 2), (2, 2), (2, 2), (2, 2)).unwrap(), (2, 2));
        assert_eq!(
            err(adamw_step((2, 2), (2, 3), (2, 2), (2, 2))),
            ("adamw_step", "[2, 2] vs [2, 3]".into())
        );
        assert_eq!(
            err(adamw_step((2, 2), (2, 2), (2, 2), (1, 2))),
            ("adamw_step", "[2, 2] vs [1, 2]".into())
        );
    }
}
