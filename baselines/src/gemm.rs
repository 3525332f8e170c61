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
}

impl Mat<'_> {
    fn slice(&self) -> &[f32] {
        match self {
            Mat::N(s) | Mat::T(s) => s,
        }
    }
    /// Row and column strides of `op(X)` for a product shape `rows × cols`.
    fn strides(&self, rows: usize, cols: usize) -> (isize, isize) {
        // Cannot overflow: the caller checked rows * cols <= slice length <= isize::MAX.
        match self {
            Mat::N(_) => (cols as isize, 1),
            Mat::T(_) => (1, rows as isize),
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
    assert!(
        m.checked_mul(k).is_some_and(|x| x <= asl.len())
            && k.checked_mul(n).is_some_and(|x| x <= bsl.len())
            && m.checked_mul(n) == Some(c.len()),
        "gemm: shapes {m}x{k}x{n} do not fit slices of {}, {}, {}",
        asl.len(),
        bsl.len(),
        c.len()
    );
    if m == 0 || n == 0 {
        return;
    }
    if k == 0 {
        for v in c.iter_mut() {
            *v = if beta == 0.0 { 0.0 } else { beta * *v };
        }
        return;
    }
    let (rsa, csa) = a.strides(m, k);
    let (rsb, csb) = b.strides(k, n);
    // SAFETY: the assert above guarantees that `a` holds at least m·k values, `b` at least k·n
    // and `c` exactly m·n. With the strides chosen by `Mat::strides` the largest offset read in
    // `a` is (m−1)·rsa + (k−1)·csa = m·k − 1 in both layouts (likewise for `b`), and the largest
    // written in `c` is (m−1)·n + n − 1 = m·n − 1, so every access is in bounds. `c` is a unique
    // borrow, so it aliases neither `a` nor `b`.
    #[allow(unsafe_code)]
    unsafe {
        matrixmultiply::sgemm(
            m,
            k,
            n,
            alpha,
            asl.as_ptr(),
            rsa,
            csa,
            bsl.as_ptr(),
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
    #[should_panic(expected = "do not fit")]
    fn short_slices_panic_before_the_call() {
        let a = [0.0; 5];
        let mut c = [0.0; 4];
        gemm(2, 3, 2, 1.0, Mat::N(&a), Mat::N(&[0.0; 6]), 0.0, &mut c);
    }
}
