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

// ---------------------------------------------------------------------------------------------
// NumPy's ziggurat tables (`numpy/random/src/distributions/ziggurat_constants.h`), bit for bit.
// BSD-3-Clause, Copyright (c) 2005-2024, NumPy Developers.
// ---------------------------------------------------------------------------------------------

const KI_DOUBLE: [u64; 256] = [
    0x000E_F33D_8025_EF6A,
    0x0000_0000_0000_0000,
    0x000C_08BE_98FB_C6A8,
    0x000D_A354_FABD_8142,
    0x000E_51F6_7EC1_EEEA,
    0x000E_B255_E9D3_F77E,
    0x000E_EF4B_817E_CAB9,
    0x000F_1947_0AFA_44AA,
    0x000F_37ED_61FF_CB18,
    0x000F_4F46_9561_255C,
    0x000F_61A5_E41B_A396,
    0x000F_707A_7553_96A4,
    0x000F_7CB2_EC28_449A,
    0x000F_86F1_0C63_57D3,
    0x000F_8FA6_5783_25DE,
    0x000F_9724_C74D_D0DA,
    0x000F_9DA9_07DB_F509,
    0x000F_A360_F581_FA74,
    0x000F_A86F_DE5B_4BF8,
    0x000F_ACF1_60D3_54DC,
    0x000F_B0FB_6718_B90F,
    0x000F_B49F_8D53_74C6,
    0x000F_B7EC_2366_FE77,
    0x000F_BAEC_E9A1_E50E,
    0x000F_BDAB_9D04_0BED,
    0x000F_C030_60FF_6C57,
    0x000F_C282_1037_A248,
    0x000F_C4A6_7AE2_5BD1,
    0x000F_C6A2_977A_EE31,
    0x000F_C87A_A928_96A4,
    0x000F_CA32_5E4B_DE85,
    0x000F_CBCC_E902_231A,
    0x000F_CD4D_12F8_39C4,
    0x000F_CEB5_4D8F_EC99,
    0x000F_D007_BF1D_C930,
    0x000F_D146_4DD6_C4E6,
    0x000F_D272_A8E2_F450,
    0x000F_D38E_4FF0_C91E,
    0x000F_D49A_9990_B478,
    0x000F_D598_B892_0F53,
    0x000F_D689_C08E_99EC,
    0x000F_D76E_A9C8_E832,
    0x000F_D848_547B_08E8,
    0x000F_D917_8BAD_2C8C,
    0x000F_D9DD_07A7_ADD2,
    0x000F_DA99_7010_5E8C,
    0x000F_DB4D_5DC0_2E20,
    0x000F_DBF9_5C5B_FCD0,
    0x000F_DC9D_EBB9_9A7D,
    0x000F_DD3B_8118_729D,
    0x000F_DDD2_8834_2F90,
    0x000F_DE63_6436_9F64,
    0x000F_DEEE_708D_514E,
    0x000F_DF74_01A6_B42E,
    0x000F_DFF4_6599_ED40,
    0x000F_E06F_E4BC_24F2,
    0x000F_E0E6_C225_A258,
    0x000F_E159_3C28_B84C,
    0x000F_E1C7_8CBC_3F99,
    0x000F_E231_E9DB_1CAA,
    0x000F_E298_85DA_1B91,
    0x000F_E2FB_8FB5_4186,
    0x000F_E35B_3355_8D4A,
    0x000F_E3B7_99D0_002A,
    0x000F_E410_E99E_AD7F,
    0x000F_E467_46D4_7734,
    0x000F_E4BA_D34C_095C,
    0x000F_E50B_AED2_9524,
    0x000F_E559_F74E_BC78,
    0x000F_E5A5_C8E4_1212,
    0x000F_E5EF_3E13_8689,
    0x000F_E636_6FD9_1078,
    0x000F_E67B_75C6_D578,
    0x000F_E6BE_661E_11AA,
    0x000F_E6FF_55E5_F4F2,
    0x000F_E73E_5900_A702,
    0x000F_E77B_823E_9E39,
    0x000F_E7B6_E370_70A2,
    0x000F_E7F0_8D77_4243,
    0x000F_E828_9053_F08C,
    0x000F_E85E_FB35_173A,
    0x000F_E893_DC84_0864,
    0x000F_E8C7_41F0_CEBC,
    0x000F_E8F9_387D_4EF6,
    0x000F_E929_CC87_9B1D,
    0x000F_E959_09D3_88EA,
    0x000F_E986_FB93_9AA2,
    0x000F_E9B3_AC71_4866,
    0x000F_E9DF_2694_B6D5,
    0x000F_EA09_73AB_E67C,
    0x000F_EA32_9CF1_66A4,
    0x000F_EA5A_AB32_952C,
    0x000F_EA81_A6D5_741A,
    0x000F_EAA7_97DE_1CF0,
    0x000F_EACC_85F3_D920,
    0x000F_EAF0_7865_E63C,
    0x000F_EB13_762F_EC13,
    0x000F_EB35_85FE_2A4A,
    0x000F_EB56_AE31_62B4,
    0x000F_EB76_F4E2_84FA,
    0x000F_EB96_5FE6_2014,
    0x000F_EBB4_F4CF_9D7C,
    0x000F_EBD2_B8F4_49D0,
    0x000F_EBEF_B16E_2E3E,
    0x000F_EC0B_E31E_BDE8,
    0x000F_EC27_52B1_5A15,
    0x000F_EC42_049D_AFD3,
    0x000F_EC5B_FD29_F196,
    0x000F_EC75_406C_EEF4,
    0x000F_EC8D_D250_0CB4,
    0x000F_ECA5_B691_1F12,
    0x000F_ECBC_F0C4_27FE,
    0x000F_ECD3_8454_FB15,
    0x000F_ECE9_7488_C8B3,
    0x000F_ECFE_C47F_91B7,
    0x000F_ED13_7735_8528,
    0x000F_ED27_8F84_4903,
    0x000F_ED3B_1024_2F4C,
    0x000F_ED4D_FBAD_586E,
    0x000F_ED60_5498_C3DD,
    0x000F_ED72_1D41_4FE8,
    0x000F_ED83_57E4_A982,
    0x000F_ED94_06A4_2CC8,
    0x000F_EDA4_2B85_B704,
    0x000F_EDB3_C874_6AB4,
    0x000F_EDC2_DF41_6652,
    0x000F_EDD1_71A4_6E52,
    0x000F_EDDF_813C_8AD3,
    0x000F_EDED_0F90_9980,
    0x000F_EDFA_1E0F_D414,
    0x000F_EE06_AE12_4BC4,
    0x000F_EE12_C0D9_5A06,
    0x000F_EE1E_5790_06E0,
    0x000F_EE29_734B_6524,
    0x000F_EE34_150A_E4BC,
    0x000F_EE3E_3DB8_9B3C,
    0x000F_EE47_EE29_82F4,
    0x000F_EE51_271D_B086,
    0x000F_EE59_E940_7F41,
    0x000F_EE62_3528_B42E,
    0x000F_EE6A_0B58_97F1,
    0x000F_EE71_6C3E_077A,
    0x000F_EE78_5832_7B82,
    0x000F_EE7E_CF7B_06BA,
    0x000F_EE84_D248_4AB2,
    0x000F_EE8A_60B6_6343,
    0x000F_EE8F_7ACC_C851,
    0x000F_EE94_207E_25DA,
    0x000F_EE98_51A8_29EA,
    0x000F_EE9C_0E13_485C,
    0x000F_EE9F_5572_73F4,
    0x000F_EEA2_2762_CCAE,
    0x000F_EEA4_836B_42AC,
    0x000F_EEA6_68FC_2D71,
    0x000F_EEA7_D76E_D6FA,
    0x000F_EEA8_CE04_FA0A,
    0x000F_EEA9_4BE8_333B,
    0x000F_EEA9_5029_6410,
    0x000F_EEA8_D9C0_075E,
    0x000F_EEA7_E789_7654,
    0x000F_EEA6_7848_1D24,
    0x000F_EEA4_8AA2_9E83,
    0x000F_EEA2_1D22_E4DA,
    0x000F_EE9F_2E35_2024,
    0x000F_EE9B_BC26_AF2E,
    0x000F_EE97_C524_F2E4,
    0x000F_EE93_473C_0A3A,
    0x000F_EE8E_4055_7516,
    0x000F_EE88_AE36_9C7A,
    0x000F_EE82_8E7F_3DFD,
    0x000F_EE7B_DEA7_B888,
    0x000F_EE74_9BFF_37FF,
    0x000F_EE6C_C3A9_BD5E,
    0x000F_EE64_529E_007E,
    0x000F_EE5B_45A3_2888,
    0x000F_EE51_994E_57B6,
    0x000F_EE47_4A00_06CF,
    0x000F_EE3C_53E1_2C50,
    0x000F_EE30_B2E0_2AD8,
    0x000F_EE24_62AD_8205,
    0x000F_EE17_5EB8_3C5A,
    0x000F_EE09_A22A_1447,
    0x000F_EDFB_27E3_49CC,
    0x000F_EDEB_EA76_216C,
    0x000F_EDDB_E422_047E,
    0x000F_EDCB_0ECE_39D3,
    0x000F_EDB9_6404_2CF4,
    0x000F_EDA6_DCE9_38C9,
    0x000F_ED93_7237_E98D,
    0x000F_ED7F_1C38_A836,
    0x000F_ED69_D2B9_C02B,
    0x000F_ED53_8D06_AE00,
    0x000F_ED3C_41DE_A422,
    0x000F_ED23_E76A_2FD8,
    0x000F_ED0A_732F_E644,
    0x000F_ECEF_DA07_FE34,
    0x000F_ECD4_100E_B7B8,
    0x000F_ECB7_0895_6EB4,
    0x000F_EC98_B612_30C1,
    0x000F_EC79_0A0D_A978,
    0x000F_EC57_F50F_31FE,
    0x000F_EC35_6686_C962,
    0x000F_EC11_4CB4_B335,
    0x000F_EBEB_948E_6FD0,
    0x000F_EBC4_29A0_B692,
    0x000F_EB9A_F5EE_0CDC,
    0x000F_EB6F_E1C9_8542,
    0x000F_EB42_D3AD_1F9E,
    0x000F_EB13_B00B_2D4B,
    0x000F_EAE2_591A_02E9,
    0x000F_EAAE_AE99_2257,
    0x000F_EA78_8D8E_E326,
    0x000F_EA3F_CFFD_73E5,
    0x000F_EA04_4C8D_D9F6,
    0x000F_E9C5_D62F_563B,
    0x000F_E984_3BA9_47A4,
    0x000F_E93F_471D_4728,
    0x000F_E8F6_BD76_C5D6,
    0x000F_E8AA_5DC4_E8E6,
    0x000F_E859_E07A_B1EA,
    0x000F_E804_F690_A940,
    0x000F_E7AB_4882_33C0,
    0x000F_E74C_751F_6AA5,
    0x000F_E6E8_102A_A202,
    0x000F_E67D_A0B6_ABD8,
    0x000F_E60C_9F38_307E,
    0x000F_E594_7338_F742,
    0x000F_E514_7097_7280,
    0x000F_E48B_D436_F458,
    0x000F_E3F9_BFFD_1E37,
    0x000F_E35D_35EE_B19C,
    0x000F_E2B5_122F_E4FE,
    0x000F_E200_0399_5557,
    0x000F_E13C_8278_8314,
    0x000F_E068_C4EE_67B0,
    0x000F_DF82_B02B_71AA,
    0x000F_DE87_C57E_FEAA,
    0x000F_DD75_09C6_3BFD,
    0x000F_DC46_E529_BF13,
    0x000F_DAF8_F82E_0282,
    0x000F_D985_E1B2_BA75,
    0x000F_D7E6_EF48_CF04,
    0x000F_D613_ADBD_650B,
    0x000F_D401_49E2_F012,
    0x000F_D1A1_A7B4_C7AC,
    0x000F_CEE2_0476_1F9E,
    0x000F_CBA8_D85E_11B2,
    0x000F_C7D2_6ECD_2D22,
    0x000F_C32B_2F1E_22ED,
    0x000F_BD65_81C0_B83A,
    0x000F_B606_C400_5434,
    0x000F_AC40_582A_2874,
    0x000F_9E97_1E01_4598,
    0x000F_89FA_48A4_1DFC,
    0x000F_66C5_F7F0_302C,
    0x000F_1A5A_4B33_1C4A,
];

const WI_DOUBLE: [f64; 256] = [
    8.683627060801306e-16,
    4.779330175727737e-17,
    6.354352417405262e-17,
    7.454870481247696e-17,
    8.3293668157931e-17,
    9.068060405059482e-17,
    9.714860076567762e-17,
    1.0294750314241019e-16,
    1.0823430288447684e-16,
    1.131147019610903e-16,
    1.176635945702292e-16,
    1.2193617278714363e-16,
    1.2597439914637093e-16,
    1.2981099886264032e-16,
    1.3347203736824123e-16,
    1.3697864842571203e-16,
    1.4034823001242382e-16,
    1.4359529452056943e-16,
    1.4673208742364422e-16,
    1.4976904668391037e-16,
    1.5271515003596198e-16,
    1.5557818169460764e-16,
    1.5836494009290885e-16,
    1.6108140175274928e-16,
    1.6373285203969853e-16,
    1.6632399058420835e-16,
    1.6885901708676596e-16,
    1.713417017655966e-16,
    1.737754436586486e-16,
    1.7616331923000996e-16,
    1.7850812316976727e-16,
    1.8081240285799152e-16,
    1.830784876482675e-16,
    1.853085138861802e-16,
    1.8750444639373882e-16,
    1.896680970077476e-16,
    1.918011406483862e-16,
    1.9390512930625104e-16,
    1.9598150426628824e-16,
    1.9803160683128174e-16,
    2.000566877627333e-16,
    2.0205791562071654e-16,
    2.0403638415480212e-16,
    2.0599311887403706e-16,
    2.079290829041402e-16,
    2.0984518222370352e-16,
    2.1174227035760342e-16,
    2.1362115259449868e-16,
    2.1548258978581458e-16,
    2.1732730177564367e-16,
    2.191559705042727e-16,
    2.2096924282235318e-16,
    2.2276773304789553e-16,
    2.2455202529414355e-16,
    2.263226755928568e-16,
    2.280802138345017e-16,
    2.2982514554424684e-16,
    2.3155795351040804e-16,
    2.3327909928004356e-16,
    2.3498902453470955e-16,
    2.3668815235791604e-16,
    2.3837688840454243e-16,
    2.4005562198135063e-16,
    2.4172472704675025e-16,
    2.433845631371103e-16,
    2.4503547622614954e-16,
    2.466777995232705e-16,
    2.4831185421610877e-16,
    2.4993795016204524e-16,
    2.515563865329658e-16,
    2.5316745241713583e-16,
    2.547714273816944e-16,
    2.563685819989397e-16,
    2.579591783392867e-16,
    2.5954347043351707e-16,
    2.6112170470670194e-16,
    2.6269412038597256e-16,
    2.6426094988411895e-16,
    2.658224191608307e-16,
    2.6737874806323633e-16,
    2.689301506472616e-16,
    2.704768354811995e-16,
    2.720190059327732e-16,
    2.735568604408679e-16,
    2.7509059277301666e-16,
    2.7662039226963903e-16,
    2.781464440759544e-16,
    2.79668929362423e-16,
    2.8118802553450207e-16,
    2.827039064324479e-16,
    2.842167425218406e-16,
    2.8572670107546015e-16,
    2.87233946347098e-16,
    2.887386397378482e-16,
    2.9024093995538423e-16,
    2.9174100316669455e-16,
    2.9323898314471816e-16,
    2.947350314092935e-16,
    2.9622929736280665e-16,
    2.977219284209029e-16,
    2.992130701386013e-16,
    3.007028663321331e-16,
    3.0219145919680615e-16,
    3.036789894211802e-16,
    3.051655962978219e-16,
    3.0665141783089545e-16,
    3.081365908408297e-16,
    3.0962125106629225e-16,
    3.111055332636893e-16,
    3.125895713043999e-16,
    3.140734982699446e-16,
    3.1555744654528006e-16,
    3.1704154791040285e-16,
    3.1852593363044065e-16,
    3.2001073454440114e-16,
    3.214960811527447e-16,
    3.2298210370394156e-16,
    3.244689322801698e-16,
    3.2595669688230784e-16,
    3.2744552751437067e-16,
    3.2893555426753697e-16,
    3.3042690740391284e-16,
    3.3191971744017523e-16,
    3.3341411523123725e-16,
    3.3491023205407785e-16,
    3.364081996918765e-16,
    3.37908150518595e-16,
    3.394102175841489e-16,
    3.409145347003126e-16,
    3.424212365275018e-16,
    3.4393045866258313e-16,
    3.454423377278584e-16,
    3.4695701146137835e-16,
    3.4847461880874137e-16,
    3.499953000165381e-16,
    3.5151919672760744e-16,
    3.53046452078274e-16,
    3.5457721079774357e-16,
    3.5611161930983884e-16,
    3.5764982583726505e-16,
    3.59191980508603e-16,
    3.6073823546823514e-16,
    3.6228874498941915e-16,
    3.6384366559073444e-16,
    3.65403156156137e-16,
    3.669673780588701e-16,
    3.685364952894914e-16,
    3.7011067458828983e-16,
    3.716900855823823e-16,
    3.7327490092779435e-16,
    3.7486529645684887e-16,
    3.7646145133120287e-16,
    3.7806354820089604e-16,
    3.7967177336979443e-16,
    3.8128631696783774e-16,
    3.829073731305243e-16,
    3.8453514018609596e-16,
    3.8616982085091493e-16,
    3.878116224335587e-16,
    3.894607570481926e-16,
    3.9111744183782054e-16,
    3.9278189920805415e-16,
    3.944543570720877e-16,
    3.9613504910761354e-16,
    3.9782421502646826e-16,
    3.995221008578565e-16,
    4.012289592460629e-16,
    4.029450497636328e-16,
    4.04670639241075e-16,
    4.0640600211422504e-16,
    4.0815142079049387e-16,
    4.0990718603532664e-16,
    4.1167359738030257e-16,
    4.134509635544236e-16,
    4.1523960294026883e-16,
    4.170398440568316e-16,
    4.1885202607101123e-16,
    4.206764993399015e-16,
    4.2251362598620494e-16,
    4.243637805093078e-16,
    4.262273504347798e-16,
    4.2810473700531167e-16,
    4.2999635591638323e-16,
    4.3190263810026294e-16,
    4.338240305622791e-16,
    4.357609972736849e-16,
    4.3771402012585875e-16,
    4.3968359995105214e-16,
    4.4167025761542035e-16,
    4.4367453519065673e-16,
    4.456969972112043e-16,
    4.477382320247534e-16,
    4.49798853244555e-16,
    4.518795013130059e-16,
    4.539808451870034e-16,
    4.561035841567422e-16,
    4.582484498109567e-16,
    4.604162081631153e-16,
    4.626076619547846e-16,
    4.648236531543207e-16,
    4.670650656712631e-16,
    4.693328283093329e-16,
    4.716279179838351e-16,
    4.739513632325867e-16,
    4.763042480533137e-16,
    4.786877161048723e-16,
    4.811029753147417e-16,
    4.835513029411525e-16,
    4.860340511450812e-16,
    4.885526531353603e-16,
    4.91108629959527e-16,
    4.937035980240335e-16,
    4.963392774403987e-16,
    4.990175013091822e-16,
    5.017402260718089e-16,
    5.045095430818727e-16,
    5.073276915733542e-16,
    5.101970732341562e-16,
    5.131202686306784e-16,
    5.161000557743228e-16,
    5.191394311757699e-16,
    5.222416338000234e-16,
    5.254101724177597e-16,
    5.286488569504945e-16,
    5.3196183453384e-16,
    5.353536311816497e-16,
    5.388292001334053e-16,
    5.423939782201712e-16,
    5.46053951907478e-16,
    5.498157350892814e-16,
    5.536866612467876e-16,
    5.576748932926576e-16,
    5.617895553555417e-16,
    5.660408920082422e-16,
    5.704404621291389e-16,
    5.750013768919895e-16,
    5.797385945724594e-16,
    5.846692893455479e-16,
    5.898133176477899e-16,
    5.951938149641444e-16,
    6.008379696271908e-16,
    6.067780409333449e-16,
    6.130527208725282e-16,
    6.197089894581626e-16,
    6.268046963301284e-16,
    6.344122407127506e-16,
    6.426239659548055e-16,
    6.515603317344994e-16,
    6.613827885097664e-16,
    6.723150462505587e-16,
    6.846803417564259e-16,
    6.98971833638762e-16,
    7.159994934830664e-16,
    7.372424301798799e-16,
    7.658936370805573e-16,
    8.113849337656484e-16,
];

const FI_DOUBLE: [f64; 256] = [
    1.0,
    0.9771017012676716,
    0.9598790918001067,
    0.9451989534422996,
    0.9320600759592305,
    0.919991505039347,
    0.9087264400521309,
    0.8980959218983434,
    0.8879846607558334,
    0.8783096558089174,
    0.869008688036857,
    0.8600336211963315,
    0.851346258458678,
    0.8429156531122042,
    0.8347162929868834,
    0.8267268339462214,
    0.8189291916037024,
    0.8113078743126563,
    0.8038494831709643,
    0.796542330422959,
    0.7893761435660246,
    0.7823418326548025,
    0.7754313049811872,
    0.7686373157984863,
    0.7619533468367954,
    0.7553735065070961,
    0.7488924472191568,
    0.742505296340151,
    0.7362075981268627,
    0.7299952645614762,
    0.7238645334686302,
    0.717811932630722,
    0.7118342488782484,
    0.7059285013327543,
    0.7000919181365116,
    0.6943219161261167,
    0.6886160830046718,
    0.6829721616449949,
    0.6773880362187735,
    0.6718617198970821,
    0.6663913439087501,
    0.6609751477766631,
    0.6556114705796973,
    0.6502987431108167,
    0.6450354808208223,
    0.6398202774530566,
    0.6346517992876236,
    0.6295287799248367,
    0.6244500155470265,
    0.6194143606058343,
    0.6144207238889139,
    0.6094680649257734,
    0.6045553906974678,
    0.5996817526191253,
    0.5948462437679874,
    0.590047996332826,
    0.5852861792633715,
    0.5805599961007909,
    0.5758686829723537,
    0.5712115067352532,
    0.5665877632561644,
    0.5619967758145243,
    0.557437893618766,
    0.5529104904258323,
    0.5484139632552658,
    0.5439477311900263,
    0.5395112342569521,
    0.5351039323804576,
    0.5307253044036621,
    0.5263748471716845,
    0.5220520746723218,
    0.5177565172297564,
    0.513487720747327,
    0.5092452459957479,
    0.5050286679434681,
    0.5008375751261487,
    0.4966715690524897,
    0.49253026364386854,
    0.48841328470545803,
    0.4843202694266833,
    0.48025086590904675,
    0.47620473271950586,
    0.4721815384677302,
    0.4681809614056936,
    0.46420268904817436,
    0.46024641781284287,
    0.45631185267871643,
    0.4523987068618485,
    0.44850670150720306,
    0.4446355653957394,
    0.440785034665804,
    0.43695485254798555,
    0.43314476911265226,
    0.4293545410294414,
    0.42558393133802197,
    0.4218327092294959,
    0.4181006498378482,
    0.4143875340408911,
    0.41069314827018816,
    0.40701728432947337,
    0.4033597392211145,
    0.3997203149801972,
    0.39609881851583245,
    0.3924950614593156,
    0.3889088600187887,
    0.3853400348400773,
    0.38178841087339366,
    0.3782538172456192,
    0.37473608713789114,
    0.3712350576682395,
    0.3677505697790326,
    0.36428246812900406,
    0.36083060098964803,
    0.3573948201457805,
    0.3539749808000768,
    0.3505709414814061,
    0.34718256395679364,
    0.3438097131468507,
    0.34045225704452187,
    0.33711006663700605,
    0.33378301583071845,
    0.3304709813791636,
    0.3271738428136014,
    0.3238914823763911,
    0.32062378495690536,
    0.3173706380299136,
    0.3141319315963372,
    0.3109075581262865,
    0.30769741250429206,
    0.30450139197665,
    0.30131939610080305,
    0.2981513266966855,
    0.2949970877999618,
    0.2918565856170952,
    0.2887297284821829,
    0.28561642681550176,
    0.2825165930837076,
    0.27943014176163794,
    0.2763569892956683,
    0.27329705406857707,
    0.27025025636587546,
    0.26721651834356147,
    0.2641957639972612,
    0.2611879191327212,
    0.25819291133761924,
    0.25521066995466196,
    0.2522411260559422,
    0.24928421241852852,
    0.24633986350126383,
    0.2434080154227503,
    0.2404886059405006,
    0.2375815744312381,
    0.23468686187233,
    0.23180441082433872,
    0.22893416541468034,
    0.22607607132238028,
    0.22323007576391748,
    0.220396127480152,
    0.21757417672433113,
    0.21476417525117358,
    0.21196607630703018,
    0.20917983462112508,
    0.2064054063978808,
    0.2036427493103349,
    0.2008918224946566,
    0.19815258654577514,
    0.1954250035141343,
    0.19270903690358918,
    0.19000465167046499,
    0.1873118142238003,
    0.18463049242679927,
    0.18196065559952251,
    0.17930227452284758,
    0.17665532144373486,
    0.17401977008183855,
    0.17139559563750575,
    0.1687827748012113,
    0.1661812857644819,
    0.16359110823236558,
    0.161012223437511,
    0.15844461415592428,
    0.1558882647244792,
    0.15334316106026286,
    0.15080929068184568,
    0.14828664273257455,
    0.14577520800599403,
    0.14327497897351346,
    0.1407859498144447,
    0.13830811644855073,
    0.13584147657125376,
    0.13338602969166916,
    0.13094177717364436,
    0.12850872227999957,
    0.1260868702201859,
    0.12367622820159657,
    0.1212768054847903,
    0.11888861344291006,
    0.11651166562561087,
    0.11414597782783849,
    0.11179156816383809,
    0.1094484571468118,
    0.1071166677746838,
    0.10479622562248707,
    0.10248715894193525,
    0.10018949876881002,
    0.09790327903886246,
    0.095628536713009,
    0.09336531191269101,
    0.09111364806637376,
    0.08887359206827589,
    0.08664519445055807,
    0.08442850957035347,
    0.0822235958132029,
    0.08003051581466307,
    0.07784933670209612,
    0.07568013035892718,
    0.07352297371398132,
    0.0713779490588904,
    0.06924514439700676,
    0.0671246538277885,
    0.0650165779712429,
    0.06292102443775814,
    0.06083810834953988,
    0.05876795292093374,
    0.0567106901062029,
    0.05466646132488892,
    0.05263541827679219,
    0.05061772386094778,
    0.04861355321586854,
    0.04662309490193038,
    0.044646552251294463,
    0.04268414491647446,
    0.04073611065594094,
    0.03880270740452615,
    0.036884215688567305,
    0.034980941461716125,
    0.03309321945857858,
    0.0312214171919203,
    0.02936593975813336,
    0.027527235669603113,
    0.02570580400854891,
    0.02390220330579588,
    0.02211706270730885,
    0.02035109623004451,
    0.018605121275724622,
    0.016880083152543142,
    0.01517708830793531,
    0.013497450601739867,
    0.011842757857907879,
    0.010214971439701459,
    0.008616582769398726,
    0.007050875471373222,
    0.0055224032992509916,
    0.0040379725933630236,
    0.0026090727461021593,
    0.001260285930498598,
];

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
