//! One master seed derives every component's random stream.
//!
//! There is no global RNG anywhere in the crate: each stochastic component owns a
//! `ChaCha8Rng` ([`Rng`]) obtained from [`SeedStream::rng`] with its own name, so adding a
//! component never shifts another component's draws, and every stream is serialised in
//! checkpoints.

use rand::Rng as _;
use rand::SeedableRng;
pub use rand_chacha::ChaCha8Rng as Rng;

/// Derives named, independent random streams from one master seed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SeedStream {
    master: u64,
}

impl SeedStream {
    /// A stream family for `master`.
    pub fn new(master: u64) -> Self {
        Self { master }
    }

    /// The stream for the component called `name` (e.g. `"replay/forward"`).
    ///
    /// ```
    /// use rand::Rng as _;
    /// let s = risc::seed::SeedStream::new(7);
    /// let a: u64 = s.rng("env").random();
    /// let b: u64 = s.rng("env").random();
    /// let c: u64 = s.rng("eval").random();
    /// assert_eq!(a, b);
    /// assert_ne!(a, c);
    /// ```
    pub fn rng(&self, name: &str) -> Rng {
        // FNV-1a over the name, mixed with the master seed through splitmix64.
        let mut h: u64 = 0xcbf2_9ce4_8422_2325;
        for byte in name.bytes() {
            h ^= u64::from(byte);
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
        Rng::seed_from_u64(splitmix64(self.master ^ splitmix64(h)))
    }
}

fn splitmix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// Fills `out` with independent standard normal draws (Box–Muller on `rng`, both
/// values of each pair used).
pub fn fill_standard_normal(rng: &mut Rng, out: &mut [f32]) {
    for pair in out.chunks_mut(2) {
        let u1 = 1.0 - rng.random::<f64>(); // (0, 1]
        let u2: f64 = rng.random();
        let r = (-2.0 * u1.ln()).sqrt();
        let (s, c) = (std::f64::consts::TAU * u2).sin_cos();
        pair[0] = (r * c) as f32;
        if let Some(second) = pair.get_mut(1) {
            *second = (r * s) as f32;
        }
    }
}
