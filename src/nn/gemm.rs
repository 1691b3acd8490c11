//! Matrix products through `matrixmultiply` (sgemm), with a bounds-checked safe wrapper,
//! and a small GEMV path for batch-1 evaluation.
#![allow(unsafe_code)]

/// A read-only strided matrix view.
#[derive(Clone, Copy, Debug)]
pub struct MatRef<'a> {
    data: &'a [f32],
    rows: usize,
    cols: usize,
    rs: usize,
    cs: usize,
}

impl<'a> MatRef<'a> {
    /// A row-major `rows × cols` view of `data`.
    ///
    /// # Panics
    /// If `data` is shorter than `rows · cols`.
    pub fn row_major(data: &'a [f32], rows: usize, cols: usize) -> Self {
        Self::strided(data, rows, cols, cols, 1)
    }

    /// A view with explicit row and column strides.
    ///
    /// # Panics
    /// If an element of the view would lie outside `data`.
    pub fn strided(data: &'a [f32], rows: usize, cols: usize, rs: usize, cs: usize) -> Self {
        assert!(
            rows == 0 || cols == 0 || (rows - 1) * rs + (cols - 1) * cs < data.len(),
            "matrix view {rows}×{cols} (strides {rs},{cs}) exceeds its {} elements",
            data.len()
        );
        Self {
            data,
            rows,
            cols,
            rs,
            cs,
        }
    }

    /// The transpose (no copy).
    pub fn t(self) -> Self {
        Self {
            rows: self.cols,
            cols: self.rows,
            rs: self.cs,
            cs: self.rs,
            ..self
        }
    }
}

/// A mutable strided matrix view.
#[derive(Debug)]
pub struct MatMut<'a> {
    data: &'a mut [f32],
    rows: usize,
    cols: usize,
    rs: usize,
    cs: usize,
}

impl<'a> MatMut<'a> {
    /// A row-major `rows × cols` view of `data`.
    ///
    /// # Panics
    /// If `data` is shorter than `rows · cols`.
    pub fn row_major(data: &'a mut [f32], rows: usize, cols: usize) -> Self {
        assert!(
            data.len() >= rows * cols,
            "output {rows}×{cols} exceeds its {} elements",
            data.len()
        );
        Self {
            data,
            rows,
            cols,
            rs: cols,
            cs: 1,
        }
    }
}

thread_local! {
    static MACS: std::cell::Cell<u64> = const { std::cell::Cell::new(0) };
}

/// Multiply–adds done by [`gemm`] on this thread so far (for benchmarks' FLOP counts).
pub fn macs_done() -> u64 {
    MACS.with(std::cell::Cell::get)
}

/// `C ← α·A·B + β·C`. When `β = 0`, `C` is not read (NaNs in it are harmless).
///
/// # Panics
/// If the shapes disagree.
pub fn gemm(alpha: f32, a: MatRef<'_>, b: MatRef<'_>, beta: f32, c: MatMut<'_>) {
    assert_eq!(a.cols, b.rows, "gemm: inner dimensions differ");
    assert_eq!(a.rows, c.rows, "gemm: output rows differ");
    assert_eq!(b.cols, c.cols, "gemm: output columns differ");
    let (m, k, n) = (a.rows, a.cols, b.cols);
    if m == 0 || n == 0 {
        return;
    }
    if k == 0 {
        for i in 0..m {
            for j in 0..n {
                let x = &mut c.data[i * c.rs + j * c.cs];
                *x = if beta == 0.0 { 0.0 } else { beta * *x };
            }
        }
        return;
    }
    MACS.with(|c| c.set(c.get() + (m * k * n) as u64));
    // SAFETY: the constructors of MatRef/MatMut checked that every element addressed by
    // (rows, cols, rs, cs) lies inside its slice, and the shapes were checked above, so
    // sgemm reads and writes only inside the three slices. `c` is a unique borrow.
    unsafe {
        matrixmultiply::sgemm(
            m,
            k,
            n,
            alpha,
            a.data.as_ptr(),
            a.rs as isize,
            a.cs as isize,
            b.data.as_ptr(),
            b.rs as isize,
            b.cs as isize,
            beta,
            c.data.as_mut_ptr(),
            c.rs as isize,
            c.cs as isize,
        );
    }
}

/// `y ← W·x + bias` for a row-major `out × in` matrix `W` (the batch-1 path of a linear
/// layer; a dot product per output, which the compiler vectorises).
pub fn gemv_bias(w: &[f32], x: &[f32], bias: &[f32], y: &mut [f32]) {
    let n_in = x.len();
    assert_eq!(w.len(), y.len() * n_in, "gemv: matrix size");
    assert_eq!(bias.len(), y.len(), "gemv: bias size");
    for ((yi, row), b) in y.iter_mut().zip(w.chunks_exact(n_in)).zip(bias) {
        *yi = dot(row, x) + b;
    }
}

/// Dot product with 8 independent accumulators (vectorisable).
pub fn dot(a: &[f32], b: &[f32]) -> f32 {
    assert_eq!(a.len(), b.len(), "dot: lengths differ");
    let mut acc = [0.0f32; 8];
    let ca = a.chunks_exact(8);
    let cb = b.chunks_exact(8);
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for i in 0..8 {
            acc[i] += x[i] * y[i];
        }
    }
    let mut s: f32 = acc.iter().sum();
    for (x, y) in ra.iter().zip(rb) {
        s += x * y;
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gemm_matches_naive_with_transposes() {
        let a: Vec<f32> = (0..6).map(|i| i as f32).collect(); // 2×3
        let b: Vec<f32> = (0..12).map(|i| (i as f32) * 0.5).collect(); // 3×4
        let mut c = vec![f32::NAN; 8];
        gemm(
            1.0,
            MatRef::row_major(&a, 2, 3),
            MatRef::row_major(&b, 3, 4),
            0.0,
            MatMut::row_major(&mut c, 2, 4),
        );
        for i in 0..2 {
            for j in 0..4 {
                let e: f32 = (0..3).map(|k| a[i * 3 + k] * b[k * 4 + j]).sum();
                assert_eq!(c[i * 4 + j], e);
            }
        }
        // (Bᵀ)(Aᵀ) = (AB)ᵀ
        let mut ct = vec![0.0; 8];
        gemm(
            1.0,
            MatRef::row_major(&b, 3, 4).t(),
            MatRef::row_major(&a, 2, 3).t(),
            0.0,
            MatMut::row_major(&mut ct, 4, 2),
        );
        for i in 0..2 {
            for j in 0..4 {
                assert_eq!(ct[j * 2 + i], c[i * 4 + j]);
            }
        }
    }

    #[test]
    fn gemv_matches_gemm() {
        let w: Vec<f32> = (0..30).map(|i| (i as f32 * 0.37).sin()).collect(); // 3×10
        let x: Vec<f32> = (0..10).map(|i| (i as f32 * 0.11).cos()).collect();
        let bias = [0.1, -0.2, 0.3];
        let mut y = [0.0; 3];
        gemv_bias(&w, &x, &bias, &mut y);
        for i in 0..3 {
            let e: f32 = (0..10).map(|k| w[i * 10 + k] * x[k]).sum::<f32>() + bias[i];
            assert!((y[i] - e).abs() < 1e-5);
        }
    }

    #[test]
    #[should_panic(expected = "exceeds")]
    fn views_are_bounds_checked() {
        let a = [0.0f32; 5];
        let _ = MatRef::row_major(&a, 2, 3);
    }
}
