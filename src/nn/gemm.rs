//! Matrix products through two sgemm engines, `rten-gemm` and `matrixmultiply`, with a
//! bounds-checked safe wrapper, and a small GEMV path for batch-1 evaluation.
//!
//! Both engines sum every element of `A·B` the same way (fused multiply–adds over `k` in
//! order, in depth blocks of 256, then `α·AB + β·C`), so they give the same bits: the
//! test `engines_agree_bit_for_bit` checks it over shapes, transposes, `α` and `β`, and
//! [`gemm`] takes, for each product, the engine that is faster at its shape (see
//! `rten_is_faster`). `rten-gemm` packs a row-major `A` faster; `matrixmultiply` is
//! faster with a transposed `A` (the weight gradients `dYᵀ·X`) and with a short inner
//! dimension. Neither engine gets threads from here: `rten-gemm`, which would spread a
//! product over rayon's pool, is given a one-thread global pool (see `one_thread_rayon`);
//! the two-thread split is [`with_threads`]'.
#![allow(unsafe_code)]

use rten_gemm::{GemmExecutor, GemmInputA, GemmInputB, GemmOptions};
use rten_tensor::Matrix;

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
            helper.run_beside(bottom, || product(alpha, a_top, b, beta, c_top));
        });
        return;
    }
    product(alpha, a, b, beta, c);
}

/// Which sgemm engines [`gemm`] may use (process-wide; see [`set_engines`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Engines {
    /// Per product, the faster of `rten-gemm` and `matrixmultiply` (the default).
    Auto,
    /// `matrixmultiply` alone (how products ran before `rten-gemm` was added): for
    /// benchmarks that compare the two, and to rule the engine out when chasing a
    /// difference. The results are the same bits.
    Matrixmultiply,
}

impl Engines {
    /// Every choice, in the order `risc bench --gemm` lists them.
    pub const ALL: [Engines; 2] = [Engines::Auto, Engines::Matrixmultiply];

    /// The engines named `name` (as [`Engines::as_str`] writes them), if any.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|e| e.as_str() == name)
    }

    /// The name `risc bench --gemm` takes.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Auto => "auto",
            Self::Matrixmultiply => "matrixmultiply",
        }
    }
}

static MATRIXMULTIPLY_ONLY: std::sync::atomic::AtomicBool =
    std::sync::atomic::AtomicBool::new(false);

/// Sets the engines every thread's [`gemm`] uses from now on.
pub fn set_engines(engines: Engines) {
    MATRIXMULTIPLY_ONLY.store(
        engines == Engines::Matrixmultiply,
        std::sync::atomic::Ordering::Relaxed,
    );
}

/// The engines [`gemm`] uses now.
pub fn engines() -> Engines {
    if MATRIXMULTIPLY_ONLY.load(std::sync::atomic::Ordering::Relaxed) {
        Engines::Matrixmultiply
    } else {
        Engines::Auto
    }
}

/// `C ← α·A·B + β·C` on checked views (`k > 0`), by the engine faster at this shape.
fn product(alpha: f32, a: MatRef<'_>, b: MatRef<'_>, beta: f32, c: MatMut<'_>) {
    if engines() == Engines::Auto && rten_is_faster(&a, &b, &c) {
        rten_product(alpha, a, b, beta, c);
    } else {
        sgemm_checked(alpha, a, b, beta, c);
    }
}

/// Whether `rten-gemm` computes this product faster than `matrixmultiply`. Measured at the
/// networks' shapes (`assets/results/bench.md`, "Two sgemm engines"): with a row-major `A`
/// of at least two rows and an inner dimension of at least 32, `rten-gemm` took 0.4–0.85
/// of the time at 64 rows and more, and at fewer rows when `n ≥ 32`; it was slower with a
/// transposed `A` (0.85–1.7×), at `k ≤ 16` and for thin products of few rows. One row goes
/// to `matrixmultiply` always: `rten-gemm` takes a GEMV path there that sums in another
/// order. Its output must be a dense row-major `m × n` block.
fn rten_is_faster(a: &MatRef<'_>, b: &MatRef<'_>, c: &MatMut<'_>) -> bool {
    let (m, k, n) = (a.rows, a.cols, b.cols);
    a.cs == 1 && m >= 2 && k >= 32 && (m >= 64 || n >= 32) && c.cs == 1 && c.rs == n
}

thread_local! {
    /// `rten-gemm`'s executor, with the kernel it picked for this CPU at run time.
    static RTEN: GemmExecutor<f32> = {
        one_thread_rayon();
        GemmExecutor::default()
    };
}

/// Makes rayon's global pool one thread, once, before `rten-gemm` first asks its size, so
/// that a product runs on the thread that calls it (with more, `rten-gemm` would hand its
/// column blocks to the pool). If the pool was already built, it stays as it is: the column
/// blocks are independent, so the results are the same bits either way. Where threads
/// cannot be spawned (wasm in the browser), a failed `build_global` would leave rayon with
/// no global pool at all, so the global pool is only built if a throw-away one-thread pool
/// can be; otherwise rayon's own fallback, a pool of the calling thread, serves.
fn one_thread_rayon() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let one = || rayon::ThreadPoolBuilder::new().num_threads(1);
        if one().build().is_err() {
            return;
        }
        if let Err(e) = one().build_global() {
            tracing::debug!("rayon's global pool was already built ({e}); rten-gemm uses it");
        }
    });
}

/// `rten-gemm` on views whose shapes [`gemm`] has checked and [`rten_is_faster`] accepted.
/// It cannot fail on them; if it ever refused, `matrixmultiply` computes the product (the
/// same bits), so this never unwinds (the helper thread relies on that).
fn rten_product(alpha: f32, a: MatRef<'_>, b: MatRef<'_>, beta: f32, c: MatMut<'_>) {
    let (m, n) = (a.rows, b.cols);
    let done = match (rten_view(a), rten_view(b)) {
        (Ok(av), Ok(bv)) => RTEN.with(|ex| {
            let opts = GemmOptions {
                alpha,
                beta,
                ..Default::default()
            };
            let out = &mut c.data[..m * n];
            ex.gemm(
                out,
                GemmInputA::Unpacked(av),
                GemmInputB::Unpacked(bv),
                opts,
            )
            .is_ok()
        }),
        _ => false,
    };
    if !done {
        sgemm_checked(alpha, a, b, beta, c);
    }
}

/// A checked view as an `rten-tensor` matrix (it cannot fail on one).
fn rten_view(v: MatRef<'_>) -> Result<Matrix<'_, f32>, rten_tensor::errors::FromDataError> {
    Matrix::from_slice_with_strides([v.rows, v.cols], v.data, [v.rs, v.cs])
}

/// One half of a split product, as raw views, for the helper thread.
#[derive(Clone, Copy)]
struct Half {
    alpha: f32,
    beta: f32,
    a: RawView<*const f32>,
    b: RawView<*const f32>,
    c: RawView<*mut f32>,
}

/// A checked view's slice and layout, as a pointer and a length.
#[derive(Clone, Copy)]
struct RawView<P> {
    ptr: P,
    len: usize,
    rows: usize,
    cols: usize,
    rs: usize,
    cs: usize,
}

// SAFETY: a `Half` is only built from checked views in `gemm`, which blocks until the
// helper has run it (`Helper::run_beside`), so the pointed-to slices outlive its use, and
// the `c` rows it writes are disjoint from those the posting thread writes meanwhile.
unsafe impl Send for Half {}

impl Half {
    fn new(alpha: f32, a: MatRef<'_>, b: MatRef<'_>, beta: f32, c: MatMut<'_>) -> Self {
        let raw = |v: MatRef<'_>| RawView {
            ptr: v.data.as_ptr(),
            len: v.data.len(),
            rows: v.rows,
            cols: v.cols,
            rs: v.rs,
            cs: v.cs,
        };
        Self {
            alpha,
            beta,
            a: raw(a),
            b: raw(b),
            c: RawView {
                ptr: c.data.as_mut_ptr(),
                len: c.data.len(),
                rows: c.rows,
                cols: c.cols,
                rs: c.rs,
                cs: c.cs,
            },
        }
    }

    fn run(self) {
        let view = |v: RawView<*const f32>| MatRef {
            // SAFETY: see `impl Send for Half`: the slice was borrowed from a checked view
            // when the half was built and is still borrowed by the thread waiting for this
            // call to end.
            data: unsafe { std::slice::from_raw_parts(v.ptr, v.len) },
            rows: v.rows,
            cols: v.cols,
            rs: v.rs,
            cs: v.cs,
        };
        let c = MatMut {
            // SAFETY: as above; the posting thread writes only rows of C outside this slice
            // meanwhile.
            data: unsafe { std::slice::from_raw_parts_mut(self.c.ptr, self.c.len) },
            rows: self.c.rows,
            cols: self.c.cols,
            rs: self.c.rs,
            cs: self.c.cs,
        };
        product(self.alpha, view(self.a), view(self.b), self.beta, c);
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

    /// The two engines give the same bits (so which one [`gemm`] takes cannot change a
    /// result): row-major `A`, plain and transposed `B`, depths across the 256-deep blocks,
    /// `α` and `β` as the layers use them and not. On x86-64 both run their AVX-512 kernels
    /// where the CPU has them and their AVX2 + FMA kernels otherwise.
    #[test]
    fn engines_agree_bit_for_bit() {
        let mut state = 0x2545_f491_4f6c_dd1du64;
        let mut vals = |n: usize| -> Vec<f32> {
            (0..n)
                .map(|_| {
                    state = state
                        .wrapping_mul(6_364_136_223_846_793_005)
                        .wrapping_add(1);
                    ((state >> 40) as f32 / (1u64 << 24) as f32 - 0.5) * 3.0
                })
                .collect()
        };
        let mut cases = 0;
        for m in [2, 5, 17, 64, 129, 256] {
            for k in [32, 53, 255, 256, 257, 700] {
                for n in [1, 6, 31, 50, 256] {
                    for (alpha, beta) in [(1.0, 0.0), (1.0, 1.0), (-0.5, 0.25)] {
                        for transposed in [false, true] {
                            let a = vals(m * k);
                            let b = vals(k * n);
                            let c0 = vals(m * n);
                            let bv = if transposed {
                                MatRef::strided(&b, k, n, 1, k)
                            } else {
                                MatRef::row_major(&b, k, n)
                            };
                            let av = MatRef::row_major(&a, m, k);
                            let (mut c1, mut c2) = (c0.clone(), c0.clone());
                            sgemm_checked(alpha, av, bv, beta, MatMut::row_major(&mut c1, m, n));
                            rten_product(alpha, av, bv, beta, MatMut::row_major(&mut c2, m, n));
                            assert!(
                                c1.iter().zip(&c2).all(|(x, y)| x.to_bits() == y.to_bits()),
                                "{m}×{k}×{n}, B transposed {transposed}, α {alpha}, β {beta}"
                            );
                            cases += 1;
                        }
                    }
                }
            }
        }
        assert_eq!(cases, 6 * 6 * 5 * 3 * 2);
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
