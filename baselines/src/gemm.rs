//! The one matrix product the networks use, a safe wrapper over `matrixmultiply::sgemm`.
//!
//! Every matrix is a row-major `f32` slice. [`gemm`] computes `C ← α·op(A)·op(B) + β·C` for
//! `op(A)` of shape `m × k` and `op(B)` of shape `k × n`; `op` is the identity or the transpose,
//! chosen by passing the operand's storage as [`Mat::N`] (stored as it is used) or [`Mat::T`]
//! (stored transposed). The slices' lengths are checked against the shapes before the unsafe call,
//! which is the only `unsafe` in the crate.

/// A row-major operand of [`gemm`] and how it is stored.
#[derive(Clone, Copy, Debug)]
pub enum Mat<'a> {
    /// Stored as used: `op(X) = X`, `rows × cols` as the product needs.
    N(&'a [f32]),
    /// Stored transposed: `op(X) = Xᵀ`, so the slice holds `cols × rows` of the product's shape.
    T(&'a [f32]),
    /// A block of columns of a wider row-major matrix: `op(X)` is `X[:, offset..offset + cols]`
    /// of a matrix whose rows are `ld` long.
    Cols(&'a [f32], usize, usize),
    /// The transpose of a block of columns: `op(X)` is `X[:, offset..offset + rows]ᵀ` of a
    /// row-major matrix whose rows are `ld` long (`rows` being the product's shape).
    TCols(&'a [f32], usize, usize),
}

impl Mat<'_> {
    fn slice(&self) -> &[f32] {
        match self {
            Mat::N(s) | Mat::T(s) | Mat::Cols(s, _, _) | Mat::TCols(s, _, _) => s,
        }
    }
    /// Whether a `rows × cols` operand fits the slice; the offset of its first element.
    fn fits(&self, rows: usize, cols: usize) -> Option<usize> {
        match *self {
            Mat::N(s) | Mat::T(s) => rows.checked_mul(cols).filter(|&x| x <= s.len()).map(|_| 0),
            Mat::Cols(s, ld, off) => {
                // The last element read is (rows − 1)·ld + off + cols − 1.
                let end = rows
                    .checked_sub(1)?
                    .checked_mul(ld)?
                    .checked_add(off)?
                    .checked_add(cols)?;
                (off.checked_add(cols)? <= ld && end <= s.len()).then_some(off)
            }
            Mat::TCols(s, ld, off) => {
                // X's rows 0..cols, its columns off..off + rows: the last element read is
                // (cols − 1)·ld + off + rows − 1.
                let end = cols
                    .checked_sub(1)?
                    .checked_mul(ld)?
                    .checked_add(off)?
                    .checked_add(rows)?;
                (off.checked_add(rows)? <= ld && end <= s.len()).then_some(off)
            }
        }
    }
    /// Row and column strides of `op(X)` for a product shape `rows × cols`.
    fn strides(&self, rows: usize, cols: usize) -> (isize, isize) {
        // Cannot overflow: the caller checked rows * cols <= slice length <= isize::MAX.
        match self {
            Mat::N(_) => (cols as isize, 1),
            Mat::T(_) => (1, rows as isize),
            Mat::Cols(_, ld, _) => (*ld as isize, 1),
            Mat::TCols(_, ld, _) => (1, *ld as isize),
        }
    }
}

/// `c ← alpha·op(a)·op(b) + beta·c`, `op(a)` being `m × k`, `op(b)` `k × n`, `c` `m × n`
/// (row-major, `c.len() == m·n`). With `beta == 0` the old contents of `c` are ignored (NaN
/// included), as BLAS does.
///
/// # Panics
/// If a slice is shorter than its shape (`a` needs `m·k` values, `b` `k·n`, `c` exactly `m·n`):
/// a programmer error in this crate's layer code.
#[allow(clippy::too_many_arguments)] // the BLAS signature: shapes, scalars, operands
pub fn gemm(
    m: usize,
    k: usize,
    n: usize,
    alpha: f32,
    a: Mat<'_>,
    b: Mat<'_>,
    beta: f32,
    c: &mut [f32],
) {
    let (asl, bsl) = (a.slice(), b.slice());
    if m == 0 || n == 0 {
        return;
    }
    let (aoff, boff) = (a.fits(m, k.max(1)), b.fits(k.max(1), n));
    assert!(
        aoff.is_some() && boff.is_some() && m.checked_mul(n) == Some(c.len()),
        "gemm: shapes {m}x{k}x{n} do not fit slices of {}, {}, {}",
        asl.len(),
        bsl.len(),
        c.len()
    );
    if k == 0 {
        for v in c.iter_mut() {
            *v = if beta == 0.0 { 0.0 } else { beta * *v };
        }
        return;
    }
    let (rsa, csa) = a.strides(m, k);
    let (rsb, csb) = b.strides(k, n);
    let (aoff, boff) = (aoff.unwrap_or(0), boff.unwrap_or(0));
    // SAFETY: the assert above (through `Mat::fits`) guarantees for `N` and `T` operands that
    // the slice holds at least rows·cols values; with the strides of `Mat::strides` the largest
    // offset read is (rows−1)·rs + (cols−1)·cs = rows·cols − 1 in both layouts. For a `Cols`
    // operand it guarantees offset + cols <= ld and (rows−1)·ld + offset + cols <= len, the
    // largest offset read from the block's start being (rows−1)·ld + cols − 1; for `TCols`
    // offset + rows <= ld and (cols−1)·ld + offset + rows <= len, the largest offset read from
    // the block's start being (rows−1)·1 + (cols−1)·ld. `c` holds
    // exactly m·n values, the largest written offset being (m−1)·n + n − 1. `c` is a unique
    // borrow, so it aliases neither `a` nor `b`.
    #[allow(unsafe_code)]
    unsafe {
        matrixmultiply::sgemm(
            m,
            k,
            n,
            alpha,
            asl[aoff..].as_ptr(),
            rsa,
            csa,
            bsl[boff..].as_ptr(),
            rsb,
            csb,
            beta,
            c.as_mut_ptr(),
            n as isize,
            1,
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn naive(m: usize, k: usize, n: usize, a: &[f32], at: bool, b: &[f32], bt: bool) -> Vec<f32> {
        let mut c = vec![0.0; m * n];
        for i in 0..m {
            for j in 0..n {
                let mut s = 0.0f64;
                for p in 0..k {
                    let x = if at { a[p * m + i] } else { a[i * k + p] };
                    let y = if bt { b[j * k + p] } else { b[p * n + j] };
                    s += f64::from(x) * f64::from(y);
                }
                c[i * n + j] = s as f32;
            }
        }
        c
    }

    #[test]
    fn all_four_layouts_match_the_naive_product() {
        let (m, k, n) = (5, 7, 3);
        let a: Vec<f32> = (0..m * k).map(|i| (i as f32 * 0.37).sin()).collect();
        let b: Vec<f32> = (0..k * n).map(|i| (i as f32 * 0.91).cos()).collect();
        for (at, bt) in [(false, false), (true, false), (false, true), (true, true)] {
            let want = naive(m, k, n, &a, at, &b, bt);
            let mut c = vec![f32::NAN; m * n];
            let am = if at { Mat::T(&a) } else { Mat::N(&a) };
            let bm = if bt { Mat::T(&b) } else { Mat::N(&b) };
            gemm(m, k, n, 1.0, am, bm, 0.0, &mut c);
            for (x, y) in c.iter().zip(&want) {
                assert!((x - y).abs() < 1e-5, "{at} {bt}: {x} vs {y}");
            }
            // beta = 1 accumulates.
            gemm(m, k, n, 1.0, am, bm, 1.0, &mut c);
            for (x, y) in c.iter().zip(&want) {
                assert!((x - 2.0 * y).abs() < 1e-5);
            }
        }
    }

    #[test]
    fn a_column_block_is_the_product_with_those_columns() {
        // b is 3 × 5; use columns 1..4.
        let a: Vec<f32> = (0..6).map(|i| i as f32 - 2.0).collect(); // 2 × 3
        let b: Vec<f32> = (0..15).map(|i| (i as f32 * 0.3).sin()).collect();
        let sub: Vec<f32> = (0..3)
            .flat_map(|r| b[r * 5 + 1..r * 5 + 4].to_vec())
            .collect();
        let want = naive(2, 3, 3, &a, false, &sub, false);
        let mut c = vec![0.0; 6];
        gemm(2, 3, 3, 1.0, Mat::N(&a), Mat::Cols(&b, 5, 1), 0.0, &mut c);
        for (x, y) in c.iter().zip(&want) {
            assert!((x - y).abs() < 1e-6);
        }
    }

    #[test]
    fn a_transposed_column_block_is_the_product_with_its_transpose() {
        // x is 4 × 5; op(B) = x[:, 2..5]ᵀ, 3 × 4.
        let x: Vec<f32> = (0..20).map(|i| (i as f32 * 0.45).cos()).collect();
        let a: Vec<f32> = (0..6).map(|i| i as f32 * 0.5 - 1.0).collect(); // 2 × 3
        let bt: Vec<f32> = (0..3)
            .flat_map(|q| (0..4).map(move |r| (q, r)))
            .map(|(q, r)| x[r * 5 + 2 + q])
            .collect();
        let want = naive(2, 3, 4, &a, false, &bt, false);
        let mut c = vec![0.0; 8];
        gemm(2, 3, 4, 1.0, Mat::N(&a), Mat::TCols(&x, 5, 2), 0.0, &mut c);
        for (u, v) in c.iter().zip(&want) {
            assert!((u - v).abs() < 1e-6);
        }
    }

    #[test]
    #[should_panic(expected = "do not fit")]
    fn a_column_block_past_the_row_panics() {
        let mut c = vec![0.0; 6];
        gemm(
            2,
            3,
            3,
            1.0,
            Mat::N(&[0.0; 6]),
            Mat::Cols(&[0.0; 15], 5, 3),
            0.0,
            &mut c,
        );
    }

    #[test]
    #[should_panic(expected = "do not fit")]
    fn short_slices_panic_before_the_call() {
        let a = [0.0; 5];
        let mut c = [0.0; 4];
        gemm(2, 3, 2, 1.0, Mat::N(&a), Mat::N(&[0.0; 6]), 0.0, &mut c);
    }
}
