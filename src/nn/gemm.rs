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
    static THREADS: std::cell::Cell<usize> = const { std::cell::Cell::new(1) };
}

/// Products of at least this many multiply–adds are split over two threads inside
/// [`with_threads`] (a 64×64×64 product takes ≈ 5 µs, about what waking the helper costs).
const SPLIT_MACS: usize = 1 << 18;

/// Runs `f` with every [`gemm`] it makes on this thread split over `threads` threads (at
/// most 2 are used): the rows of `C` are divided, so every element is the same dot product
/// over `k` in the same order and the results are bit for bit those of one thread.
pub fn with_threads<T>(threads: usize, f: impl FnOnce() -> T) -> T {
    let before = THREADS.with(|t| t.replace(threads.max(1)));
    let out = f();
    THREADS.with(|t| t.set(before));
    out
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
    crate::profile::time_gemm(|| gemm_untimed(alpha, a, b, beta, c));
}

/// [`gemm`] without the profiler's clock.
fn gemm_untimed(alpha: f32, a: MatRef<'_>, b: MatRef<'_>, beta: f32, c: MatMut<'_>) {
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
    let threads = THREADS.with(std::cell::Cell::get);
    // The two row blocks of C are disjoint slices when a row's last element lies before
    // the next row's first (any dense row-major or padded layout).
    if threads > 1 && m >= 2 && m * k * n >= SPLIT_MACS && (n - 1) * c.cs < c.rs {
        let h = m / 2;
        let (top, bottom) = c.data.split_at_mut(h * c.rs);
        let a_bottom = MatRef {
            data: &a.data[h * a.rs..],
            rows: m - h,
            ..a
        };
        let a_top = MatRef { rows: h, ..a };
        let c_top = MatMut {
            data: top,
            rows: h,
            cols: n,
            rs: c.rs,
            cs: c.cs,
        };
        let c_bottom = MatMut {
            data: bottom,
            rows: m - h,
            cols: n,
            rs: c.rs,
            cs: c.cs,
        };
        let bottom = Half::new(alpha, a_bottom, b, beta, c_bottom);
        HELPER.with(|h| {
            let mut h = h.borrow_mut();
            let helper = h.get_or_insert_with(Helper::spawn);
            helper.run_beside(bottom, || sgemm_checked(alpha, a_top, b, beta, c_top));
        });
        return;
    }
    sgemm_checked(alpha, a, b, beta, c);
}

/// One half of a split product, as the raw arguments of `sgemm`, for the helper thread.
#[derive(Clone, Copy)]
struct Half {
    m: usize,
    k: usize,
    n: usize,
    alpha: f32,
    beta: f32,
    a: (*const f32, isize, isize),
    b: (*const f32, isize, isize),
    c: (*mut f32, isize, isize),
}

// SAFETY: a `Half` is only built from checked views in `gemm`, which blocks until the
// helper has run it (`Helper::run_beside`), so the pointed-to slices outlive its use, and
// the `c` rows it writes are disjoint from those the posting thread writes meanwhile.
unsafe impl Send for Half {}

impl Half {
    fn new(alpha: f32, a: MatRef<'_>, b: MatRef<'_>, beta: f32, c: MatMut<'_>) -> Self {
        Self {
            m: a.rows,
            k: a.cols,
            n: b.cols,
            alpha,
            beta,
            a: (a.data.as_ptr(), a.rs as isize, a.cs as isize),
            b: (b.data.as_ptr(), b.rs as isize, b.cs as isize),
            c: (c.data.as_mut_ptr(), c.rs as isize, c.cs as isize),
        }
    }

    fn run(self) {
        // SAFETY: see `impl Send for Half`: the views were bounds-checked when the half was
        // built and are still borrowed by the thread waiting for this call to end.
        unsafe {
            matrixmultiply::sgemm(
                self.m, self.k, self.n, self.alpha, self.a.0, self.a.1, self.a.2, self.b.0,
                self.b.1, self.b.2, self.beta, self.c.0, self.c.1, self.c.2,
            );
        }
    }
}

/// A parked thread that runs the second half of the products this thread splits (a new
/// thread per product costs ≈ 60 µs here; waking a parked one a few).
struct Helper {
    jobs: std::sync::mpsc::Sender<Half>,
    done: std::sync::mpsc::Receiver<()>,
}

impl Helper {
    fn spawn() -> Self {
        let (jobs, inbox) = std::sync::mpsc::channel::<Half>();
        let (reply, done) = std::sync::mpsc::channel();
        let spawned = std::thread::Builder::new()
            .name("gemm-helper".into())
            .spawn(move || {
                for half in inbox {
                    half.run();
                    if reply.send(()).is_err() {
                        break;
                    }
                }
            });
        if let Err(e) = spawned {
            tracing::warn!("no gemm helper thread ({e}); products run on one thread");
        }
        Self { jobs, done }
    }

    /// Runs `half` on the helper and `here` on this thread, and returns when both ended.
    fn run_beside(&mut self, half: Half, here: impl FnOnce()) {
        if self.jobs.send(half).is_err() {
            // No helper thread: both halves here, in order.
            half.run();
            here();
            return;
        }
        here();
        // The helper never drops its end while it holds a job, and `Half::run` cannot
        // unwind, so this waits exactly for `half`.
        let _ = self.done.recv();
    }
}

thread_local! {
    static HELPER: std::cell::RefCell<Option<Helper>> = const { std::cell::RefCell::new(None) };
}

/// `matrixmultiply::sgemm` on views whose shapes [`gemm`] has checked (`k > 0`).
fn sgemm_checked(alpha: f32, a: MatRef<'_>, b: MatRef<'_>, beta: f32, c: MatMut<'_>) {
    let (m, k, n) = (a.rows, a.cols, b.cols);
    // SAFETY: the constructors of MatRef/MatMut checked that every element addressed by
    // (rows, cols, rs, cs) lies inside its slice, the shapes were checked by `gemm`, and
    // the row blocks it splits keep every addressed element inside their sub-slices, so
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

    /// Split over two threads, every product (odd row counts, transposed operands, β ≠ 0)
    /// equals the one-thread result bit for bit.
    #[test]
    fn two_threads_give_identical_bits() {
        let vals = |n: usize, seed: u32| -> Vec<f32> {
            (0..n)
                .map(|i| {
                    ((i as u32).wrapping_mul(2_654_435_761) ^ seed) as f32 / u32::MAX as f32 - 0.5
                })
                .collect()
        };
        for (m, k, n) in [(257, 129, 130), (128, 256, 256), (3, 4096, 64)] {
            let a = vals(m * k, 1);
            let b = vals(k * n, 2);
            let c0 = vals(m * n, 3);
            let product = |threads: usize, transposed: bool| {
                let mut c = c0.clone();
                with_threads(threads, || {
                    let bt: Vec<f32>;
                    let bv = if transposed {
                        bt = (0..n * k).map(|i| b[(i % k) * n + i / k]).collect();
                        MatRef::row_major(&bt, n, k).t()
                    } else {
                        MatRef::row_major(&b, k, n)
                    };
                    gemm(
                        0.5,
                        MatRef::row_major(&a, m, k),
                        bv,
                        1.0,
                        MatMut::row_major(&mut c, m, n),
                    );
                });
                c
            };
            for transposed in [false, true] {
                let one = product(1, transposed);
                let two = product(2, transposed);
                assert!(
                    one.iter()
                        .zip(&two)
                        .all(|(x, y)| x.to_bits() == y.to_bits()),
                    "{m}×{k}×{n} transposed {transposed}"
                );
            }
        }
    }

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
