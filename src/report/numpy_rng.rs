//! A bit-exact re-implementation of the parts of NumPy's random module that the RISC paper's
//! figure scripts use: `np.random.default_rng([i]).normal(mu, sigma, n)`.
//!
//! The paper (`visualization/plot_utils.py::run_trial`) draws its synthetic Minitaur baseline
//! rows with `np.random.default_rng([worker_id]).normal(mean, std, 5)`. Reproducing the
//! published aggregate numbers exactly therefore needs NumPy's generator, which is:
//!
//! 1. [`SeedSequence`]: NumPy's entropy mixer (`numpy.random.SeedSequence`, pool of four
//!    32-bit words, hash constants from Melissa O'Neill's `seed_seq` design);
//! 2. [`Pcg64`]: the 128-bit PCG XSL-RR generator, seeded from `generate_state(4, uint64)`;
//! 3. [`NumpyGenerator::standard_normal`]: NumPy's 256-layer ziggurat
//!    (`random_standard_normal` in `numpy/random/src/distributions/distributions.c`), using
//!    NumPy's own precomputed tables (`ziggurat_constants.h`), copied below bit for bit. The
//!    tables cannot be recomputed in `f64` at run time: the published ones differ from a fresh
//!    computation in the last bit of dozens of entries, which would change the draws.
//!
//! Verified against NumPy 2.4 (unit tests below pin hexadecimal reference values and a hash of
//! 200 000 standard normals). The algorithms have been stable since NumPy 1.17.
//!
//! The ziggurat tables are NumPy's (BSD-3-Clause, Copyright (c) 2005-2024, NumPy Developers);
//! the rest is an independent implementation of the published algorithms.

use super::ziggurat::{FI_DOUBLE, KI_DOUBLE, WI_DOUBLE};
use rand::RngCore;

/// `SeedSequence` hash constants (NumPy `bit_generator.pyx`).
const INIT_A: u32 = 0x43b0_d7e5;
const MULT_A: u32 = 0x931e_8875;
const INIT_B: u32 = 0x8b51_f9dd;
const MULT_B: u32 = 0x58f3_8ded;
const MIX_MULT_L: u32 = 0xca01_f9dd;
const MIX_MULT_R: u32 = 0x4973_f715;
const XSHIFT: u32 = 16;
/// NumPy's default pool size (in 32-bit words).
const POOL_SIZE: usize = 4;

/// NumPy's `numpy.random.SeedSequence` (no spawn key), reduced to what seeding needs.
///
/// `SeedSequence::new(&[i])` is what `np.random.default_rng([i])` (and `default_rng(i)`)
/// builds internally.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SeedSequence {
    pool: [u32; POOL_SIZE],
}

fn hashmix(value: u32, hash_const: &mut u32) -> u32 {
    let mut value = value ^ *hash_const;
    *hash_const = hash_const.wrapping_mul(MULT_A);
    value = value.wrapping_mul(*hash_const);
    value ^ (value >> XSHIFT)
}

fn mix(x: u32, y: u32) -> u32 {
    let result = MIX_MULT_L
        .wrapping_mul(x)
        .wrapping_sub(MIX_MULT_R.wrapping_mul(y));
    result ^ (result >> XSHIFT)
}

impl SeedSequence {
    /// Builds the sequence from Python-style integer entropy.
    ///
    /// Each integer is split into little-endian 32-bit words exactly as NumPy's
    /// `_coerce_to_uint32_array` does (`0` gives one zero word, values below 2³² one word,
    /// larger values two words), and the words are concatenated. An empty slice behaves like
    /// `SeedSequence([])`.
    pub fn new(entropy: &[u64]) -> Self {
        let mut words = Vec::with_capacity(entropy.len() * 2);
        for &value in entropy {
            let low = (value & 0xffff_ffff) as u32;
            let high = (value >> 32) as u32;
            words.push(low);
            if high != 0 {
                words.push(high);
            }
        }
        Self::from_words(&words)
    }

    /// Builds the sequence from already-assembled 32-bit entropy words.
    pub fn from_words(entropy: &[u32]) -> Self {
        let mut pool = [0u32; POOL_SIZE];
        let mut hash_const = INIT_A;
        for (i, slot) in pool.iter_mut().enumerate() {
            let word = entropy.get(i).copied().unwrap_or(0);
            *slot = hashmix(word, &mut hash_const);
        }
        for i_src in 0..POOL_SIZE {
            for i_dst in 0..POOL_SIZE {
                if i_src != i_dst {
                    let h = hashmix(pool[i_src], &mut hash_const);
                    pool[i_dst] = mix(pool[i_dst], h);
                }
            }
        }
        for &word in entropy.iter().skip(POOL_SIZE) {
            for slot in pool.iter_mut() {
                let h = hashmix(word, &mut hash_const);
                *slot = mix(*slot, h);
            }
        }
        Self { pool }
    }

    /// NumPy's `generate_state(n_words, dtype=np.uint32)`.
    pub fn generate_state_u32(&self, n_words: usize) -> Vec<u32> {
        let mut hash_const = INIT_B;
        (0..n_words)
            .map(|i| {
                let mut value = self.pool[i % POOL_SIZE] ^ hash_const;
                hash_const = hash_const.wrapping_mul(MULT_B);
                value = value.wrapping_mul(hash_const);
                value ^ (value >> XSHIFT)
            })
            .collect()
    }

    /// NumPy's `generate_state(n_words, dtype=np.uint64)`: pairs of 32-bit words, little-endian.
    pub fn generate_state_u64(&self, n_words: usize) -> Vec<u64> {
        self.generate_state_u32(n_words * 2)
            .chunks_exact(2)
            .map(|pair| u64::from(pair[0]) | (u64::from(pair[1]) << 32))
            .collect()
    }
}

/// The 128-bit LCG multiplier of PCG64 (`PCG_DEFAULT_MULTIPLIER_128`).
const PCG_MULTIPLIER: u128 = 0x2360_ed05_1fc6_5da4_4385_df64_9fcc_f645;

/// NumPy's `PCG64` bit generator (PCG XSL-RR 128/64), including its 32-bit output buffering.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Pcg64 {
    state: u128,
    increment: u128,
    buffered_u32: Option<u32>,
}

impl Pcg64 {
    /// Seeds like `PCG64(seed_sequence)`: `generate_state(4, uint64)` gives
    /// `initstate = w0·2⁶⁴ + w1`, `initseq = w2·2⁶⁴ + w3`.
    pub fn from_seed_sequence(seed: &SeedSequence) -> Self {
        let words = seed.generate_state_u64(4);
        let word = |i: usize| u128::from(words.get(i).copied().unwrap_or(0));
        let init_state = (word(0) << 64) | word(1);
        let init_seq = (word(2) << 64) | word(3);
        Self::from_state_and_sequence(init_state, init_seq)
    }

    /// `pcg_setseq_128_srandom_r(initstate, initseq)`.
    pub fn from_state_and_sequence(init_state: u128, init_seq: u128) -> Self {
        let mut rng = Self {
            state: 0,
            increment: (init_seq << 1) | 1,
            buffered_u32: None,
        };
        rng.step();
        rng.state = rng.state.wrapping_add(init_state);
        rng.step();
        rng
    }

    fn step(&mut self) {
        self.state = self
            .state
            .wrapping_mul(PCG_MULTIPLIER)
            .wrapping_add(self.increment);
    }

    /// The next raw 64-bit output (`bit_generator.random_raw()`).
    pub fn next_raw(&mut self) -> u64 {
        self.step();
        let high = (self.state >> 64) as u64;
        let low = self.state as u64;
        let rotation = (self.state >> 122) as u32;
        (high ^ low).rotate_right(rotation)
    }

    /// NumPy's `next_double`: the top 53 bits of a raw output, scaled to `[0, 1)`.
    pub fn next_double(&mut self) -> f64 {
        (self.next_raw() >> 11) as f64 * (1.0 / 9_007_199_254_740_992.0)
    }

    /// NumPy's `next_uint32`: the low half of a raw output, then its high half.
    pub fn next_u32_buffered(&mut self) -> u32 {
        if let Some(high) = self.buffered_u32.take() {
            return high;
        }
        let raw = self.next_raw();
        self.buffered_u32 = Some((raw >> 32) as u32);
        raw as u32
    }
}

impl RngCore for Pcg64 {
    fn next_u32(&mut self) -> u32 {
        self.next_u32_buffered()
    }

    fn next_u64(&mut self) -> u64 {
        self.next_raw()
    }

    fn fill_bytes(&mut self, dst: &mut [u8]) {
        for chunk in dst.chunks_mut(8) {
            let bytes = self.next_raw().to_le_bytes();
            chunk.copy_from_slice(&bytes[..chunk.len()]);
        }
    }
}

/// `ziggurat_nor_r`: the start of the ziggurat's tail.
const ZIGGURAT_NOR_R: f64 = 3.654_152_885_361_009;
/// `ziggurat_nor_inv_r` = 1 / `ziggurat_nor_r`.
const ZIGGURAT_NOR_INV_R: f64 = 0.273_661_237_329_758_3;

/// NumPy's `Generator` on a [`Pcg64`] (what `np.random.default_rng` returns), restricted to
/// uniform and normal draws.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NumpyGenerator {
    bit_generator: Pcg64,
}

impl NumpyGenerator {
    /// `np.random.default_rng(entropy)` for a list of non-negative integers, e.g.
    /// `default_rng(&[i])` for `np.random.default_rng([i])`.
    pub fn default_rng(entropy: &[u64]) -> Self {
        Self {
            bit_generator: Pcg64::from_seed_sequence(&SeedSequence::new(entropy)),
        }
    }

    /// The underlying bit generator.
    pub fn bit_generator_mut(&mut self) -> &mut Pcg64 {
        &mut self.bit_generator
    }

    /// `Generator.random()`: a uniform double in `[0, 1)`.
    pub fn random(&mut self) -> f64 {
        self.bit_generator.next_double()
    }

    /// `Generator.standard_normal()`: NumPy's ziggurat (`random_standard_normal`).
    pub fn standard_normal(&mut self) -> f64 {
        let rng = &mut self.bit_generator;
        loop {
            let mut r = rng.next_raw();
            let idx = (r & 0xff) as usize;
            r >>= 8;
            let negative = r & 0x1 == 1;
            let rabs = (r >> 1) & 0x000f_ffff_ffff_ffff;
            let mut x = rabs as f64 * WI_DOUBLE[idx];
            if negative {
                x = -x;
            }
            if rabs < KI_DOUBLE[idx] {
                return x;
            }
            if idx == 0 {
                loop {
                    let xx = -ZIGGURAT_NOR_INV_R * (-rng.next_double()).ln_1p();
                    let yy = -(-rng.next_double()).ln_1p();
                    if yy + yy > xx * xx {
                        return if (rabs >> 8) & 0x1 == 1 {
                            -(ZIGGURAT_NOR_R + xx)
                        } else {
                            ZIGGURAT_NOR_R + xx
                        };
                    }
                }
            }
            let u = rng.next_double();
            if (FI_DOUBLE[idx - 1] - FI_DOUBLE[idx]) * u + FI_DOUBLE[idx] < (-0.5 * x * x).exp() {
                return x;
            }
        }
    }

    /// `Generator.normal(loc, scale)`: `loc + scale · standard_normal()`.
    pub fn normal(&mut self, loc: f64, scale: f64) -> f64 {
        loc + scale * self.standard_normal()
    }

    /// `Generator.normal(loc, scale, n)`.
    pub fn normal_vec(&mut self, loc: f64, scale: f64, n: usize) -> Vec<f64> {
        (0..n).map(|_| self.normal(loc, scale)).collect()
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    /// Reference values from NumPy 2.4.6:
    /// `[hex(int(v)) for v in SeedSequence(ent).generate_state(4, np.uint64)]`.
    #[test]
    fn seed_sequence_matches_numpy() {
        let cases: [(&[u64], [u64; 4]); 6] = [
            (
                &[0],
                [
                    0xdb2cd7e7b0f478be,
                    0xabf4641a2c71ba49,
                    0x20c6ed6d9d7b8d41,
                    0x2c4099de223c39d4,
                ],
            ),
            (
                &[1],
                [
                    0x672d8ee56d6791ff,
                    0x8ae19ca14eb1072c,
                    0x4915796d1322fc4a,
                    0xd0cc2bdcaba049bd,
                ],
            ),
            (
                &[593],
                [
                    0x0eae60341a85c2f1,
                    0x16909169e2324f7f,
                    0x3b4b964183e12a65,
                    0x2eee375772bca1d1,
                ],
            ),
            (
                &[(1 << 40) + 5],
                [
                    0xdae41755e08a170b,
                    0x8415abe87ecdcb2c,
                    0x2525c5b44b9118d0,
                    0x42c2793f3392bed3,
                ],
            ),
            (
                &[1, 2, 3, 4, 5, 6],
                [
                    0xebcd001d1d1bca21,
                    0xcfea83a4b202608b,
                    0x9b21dd81e4fcf5b6,
                    0x1b5dd0a308e2670b,
                ],
            ),
            (
                &[0xffff_ffff],
                [
                    0x2a05c5e276c1fe08,
                    0x2032e40fc20e8198,
                    0xed4ac06d787f4396,
                    0x56896cb4f3db80fd,
                ],
            ),
        ];
        for (entropy, expected) in cases {
            assert_eq!(
                SeedSequence::new(entropy).generate_state_u64(4),
                expected,
                "{entropy:?}"
            );
        }
        assert_eq!(
            SeedSequence::new(&[7]).generate_state_u32(3),
            [0x7c326e58, 0xead0f701, 0xf97e037a]
        );
    }

    /// `PCG64(SeedSequence([0])).random_raw(5)` and `default_rng([0]).random(3)`.
    #[test]
    fn pcg64_matches_numpy() {
        let mut rng = Pcg64::from_seed_sequence(&SeedSequence::new(&[0]));
        let raw: Vec<u64> = (0..5).map(|_| rng.next_raw()).collect();
        assert_eq!(
            raw,
            [
                0xa30febcfd9c2825f,
                0x4510bdf882d9d721,
                0x0a7d3da94ecde8b8,
                0x043b27b61342f01d,
                0xd0327a782cde513b
            ]
        );
        let mut generator = NumpyGenerator::default_rng(&[0]);
        let uniforms: Vec<u64> = (0..3).map(|_| generator.random().to_bits()).collect();
        // 0x1.461fd79fb3850p-1, 0x1.1442f7e20b674p-2, 0x1.4fa7b529d9bd0p-5
        assert_eq!(
            uniforms,
            [0x3fe461fd79fb3850, 0x3fd1442f7e20b674, 0x3fa4fa7b529d9bd0]
        );
    }

    fn hex_to_f64(s: &str) -> f64 {
        // Parses C99 hexadecimal floats of the form [-]0x1.<13 hex digits>p<exp>.
        let (negative, rest) = match s.strip_prefix('-') {
            Some(rest) => (true, rest),
            None => (false, s),
        };
        let rest = rest.strip_prefix("0x1.").unwrap();
        let (mantissa, exponent) = rest.split_once('p').unwrap();
        let mantissa = u64::from_str_radix(mantissa, 16).unwrap();
        let exponent: i64 = exponent.parse().unwrap();
        let bits = (u64::from(negative) << 63) | (((exponent + 1023) as u64) << 52) | mantissa;
        f64::from_bits(bits)
    }

    /// `[float(v).hex() for v in np.random.default_rng([i]).normal(mu, sd, 5)]`, including the
    /// draws that the paper's Figure 4/6 script keeps (775 for Episodic, 593 for the others).
    #[test]
    fn normal_matches_numpy_bit_for_bit() {
        let cases: [(u64, f64, f64, [&str; 5]); 5] = [
            (
                0,
                0.0,
                1.0,
                [
                    "0x1.017ed89db8441p-3",
                    "-0x1.0e8cfe9bd45ccp-3",
                    "0x1.47e57a468b06dp-1",
                    "0x1.adabbec84d4f0p-4",
                    "-0x1.1243418e643edp-1",
                ],
            ),
            (
                775,
                -41.5,
                3.4,
                [
                    "-0x1.48f6e10e7546ep+5",
                    "-0x1.4c8ff93f1cdedp+5",
                    "-0x1.4967c36db31bbp+5",
                    "-0x1.47e82b32cb93ap+5",
                    "-0x1.4970a51488d87p+5",
                ],
            ),
            (
                593,
                -1041.10,
                44.58,
                [
                    "-0x1.fe0ca27ac8e05p+9",
                    "-0x1.e84d1cd8102bap+9",
                    "-0x1.f1e1f942e115ep+9",
                    "-0x1.e0d8d59c5f4c1p+9",
                    "-0x1.c650743438f82p+9",
                ],
            ),
            (
                593,
                -986.34,
                67.95,
                [
                    "-0x1.dd2a25f30610ap+9",
                    "-0x1.bc03fc5e66d8cp+9",
                    "-0x1.ca9eb35acbdebp+9",
                    "-0x1.b0a75699203aap+9",
                    "-0x1.883636ee258ccp+9",
                ],
            ),
            (
                1,
                -186.30,
                34.79,
                [
                    "-0x1.5c8de3741d888p+7",
                    "-0x1.3b6e8b128389dp+7",
                    "-0x1.5d9bb23975010p+7",
                    "-0x1.cf460fe76952ep+7",
                    "-0x1.359af77bbf9e7p+7",
                ],
            ),
        ];
        for (seed, mu, sigma, expected) in cases {
            let got = NumpyGenerator::default_rng(&[seed]).normal_vec(mu, sigma, 5);
            let expected: Vec<f64> = expected.iter().map(|s| hex_to_f64(s)).collect();
            assert_eq!(
                got, expected,
                "default_rng([{seed}]).normal({mu}, {sigma}, 5)"
            );
        }
    }

    /// FNV-1a-style hash of the bits of `default_rng(12345).standard_normal(200000)`, which
    /// contains 46 tail (|z| > r) draws, so the slow paths are exercised too.
    #[test]
    fn many_standard_normals_match_numpy() {
        let mut generator = NumpyGenerator::default_rng(&[12345]);
        let mut hash: u64 = 0xcbf29ce484222325;
        let mut tail = 0;
        let mut last = 0.0;
        for _ in 0..200_000 {
            let z = generator.standard_normal();
            if z.abs() > ZIGGURAT_NOR_R {
                tail += 1;
            }
            hash = (hash ^ z.to_bits()).wrapping_mul(0x100000001b3);
            last = z;
        }
        assert_eq!(tail, 46);
        assert_eq!(last, hex_to_f64("-0x1.9c3af34a37563p-2"));
        assert_eq!(hash, 0x7fda8f9bbcc5ed9f);
    }

    #[test]
    fn buffered_u32_halves() {
        let mut a = Pcg64::from_seed_sequence(&SeedSequence::new(&[3]));
        let mut b = a.clone();
        let raw = b.next_raw();
        assert_eq!(a.next_u32(), raw as u32);
        assert_eq!(a.next_u32(), (raw >> 32) as u32);
        assert_eq!(a.next_u64(), b.next_raw());
        let mut bytes = [0u8; 12];
        a.fill_bytes(&mut bytes);
        assert_eq!(bytes[..8], b.next_raw().to_le_bytes());
    }
}
