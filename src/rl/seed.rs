//! Seeding: numpy's `SeedSequence` + `PCG64` (to reproduce gymnasium's resets bit for bit) and
//! the SplitMix64 derivation of per-agent seeds from a run seed.
//!
//! References (formulas re-derived from numpy's documented algorithms, not copied code):
//! - SeedSequence: M.E. O'Neill's `seed_seq` hash-mix design as used by numpy >= 1.17
//!   (pool of 4 u32 words, hashmix/mix constants below).
//! - PCG64: 128-bit LCG with the XSL-RR output function; numpy seeds it with
//!   `generate_state(4, uint64)` -> (initstate = w0<<64|w1, initseq = w2<<64|w3).
//! - `Generator.uniform(low, high)` = `low + (high - low) * ((u64 >> 11) * 2^-53)`.

const INIT_A: u32 = 0x43b0_d7e5;
const MULT_A: u32 = 0x931e_8875;
const INIT_B: u32 = 0x8b51_f9dd;
const MULT_B: u32 = 0x58f3_8ded;
const MIX_MULT_L: u32 = 0xca01_f9dd;
const MIX_MULT_R: u32 = 0x4973_f715;
const XSHIFT: u32 = 16;
const POOL_SIZE: usize = 4;

/// numpy's `SeedSequence(entropy)` for a non-negative integer entropy and no spawn key.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SeedSequence {
    pool: [u32; POOL_SIZE],
}

fn hashmix(value: u32, hash_const: &mut u32) -> u32 {
    let mut v = value ^ *hash_const;
    *hash_const = hash_const.wrapping_mul(MULT_A);
    v = v.wrapping_mul(*hash_const);
    v ^ (v >> XSHIFT)
}

fn mix(x: u32, y: u32) -> u32 {
    let r = MIX_MULT_L
        .wrapping_mul(x)
        .wrapping_sub(MIX_MULT_R.wrapping_mul(y));
    r ^ (r >> XSHIFT)
}

impl SeedSequence {
    /// `SeedSequence(seed)`: the integer is split into little-endian u32 words (0 -> `[0]`).
    pub fn new(seed: u64) -> Self {
        let lo = seed as u32;
        let hi = (seed >> 32) as u32;
        let entropy: Vec<u32> = if hi == 0 { vec![lo] } else { vec![lo, hi] };
        let mut pool = [0u32; POOL_SIZE];
        let mut hc = INIT_A;
        for (i, slot) in pool.iter_mut().enumerate() {
            *slot = hashmix(entropy.get(i).copied().unwrap_or(0), &mut hc);
        }
        // Entropy longer than the pool never happens for u64 seeds (at most 2 words).
        for i_src in 0..POOL_SIZE {
            for i_dst in 0..POOL_SIZE {
                if i_src != i_dst {
                    let h = hashmix(pool[i_src], &mut hc);
                    pool[i_dst] = mix(pool[i_dst], h);
                }
            }
        }
        SeedSequence { pool }
    }

    /// `generate_state(n_words, uint32)`.
    pub fn generate_state_u32(&self, n_words: usize) -> Vec<u32> {
        let mut hc = INIT_B;
        (0..n_words)
            .map(|i| {
                let mut v = self.pool[i % POOL_SIZE] ^ hc;
                hc = hc.wrapping_mul(MULT_B);
                v = v.wrapping_mul(hc);
                v ^ (v >> XSHIFT)
            })
            .collect()
    }

    /// `generate_state(n_words, uint64)`: pairs of u32 words, low word first.
    pub fn generate_state_u64(&self, n_words: usize) -> Vec<u64> {
        let w = self.generate_state_u32(2 * n_words);
        w.chunks_exact(2)
            .map(|c| u64::from(c[0]) | (u64::from(c[1]) << 32))
            .collect()
    }
}

const PCG_MULT: u128 = 0x2360_ed05_1fc6_5da4_4385_df64_9fcc_f645;

/// numpy's `PCG64` bit generator (PCG XSL-RR 128/64).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Pcg64 {
    state: u128,
    inc: u128,
}

impl Pcg64 {
    /// `PCG64(SeedSequence(seed))`.
    pub fn from_seed(seed: u64) -> Self {
        let w = SeedSequence::new(seed).generate_state_u64(4);
        let initstate = (u128::from(w[0]) << 64) | u128::from(w[1]);
        let initseq = (u128::from(w[2]) << 64) | u128::from(w[3]);
        // pcg_setseq_128_srandom_r: state = 0; inc = seq<<1|1; step; state += initstate; step.
        let mut g = Pcg64 {
            state: 0,
            inc: (initseq << 1) | 1,
        };
        g.step();
        g.state = g.state.wrapping_add(initstate);
        g.step();
        g
    }

    /// Restore from a saved (state, increment) pair.
    pub fn from_parts(state: u128, inc: u128) -> Self {
        Pcg64 { state, inc }
    }

    /// The (state, increment) pair, for checkpoints and the seeds.json check.
    pub fn parts(&self) -> (u128, u128) {
        (self.state, self.inc)
    }

    /// The generator as four words `[state_hi, state_lo, inc_hi, inc_lo]` (checkpoint form).
    pub fn to_words(&self) -> [u64; 4] {
        let (s, i) = (self.state, self.inc);
        [(s >> 64) as u64, s as u64, (i >> 64) as u64, i as u64]
    }

    /// Inverse of `to_words`; `Err` with a reason for a wrong length or an even increment
    /// (a PCG increment is always odd).
    pub fn from_words(words: &[u64]) -> Result<Self, String> {
        let [s_hi, s_lo, i_hi, i_lo] = words else {
            return Err(format!(
                "a PCG64 generator state needs 4 words, got {}",
                words.len()
            ));
        };
        let state = (u128::from(*s_hi) << 64) | u128::from(*s_lo);
        let inc = (u128::from(*i_hi) << 64) | u128::from(*i_lo);
        if inc & 1 == 0 {
            return Err("a PCG64 increment must be odd".into());
        }
        Ok(Pcg64 { state, inc })
    }

    fn step(&mut self) {
        self.state = self.state.wrapping_mul(PCG_MULT).wrapping_add(self.inc);
    }

    /// Next raw 64-bit output: advance, then XSL-RR of the new state.
    pub fn next_u64(&mut self) -> u64 {
        self.step();
        let s = self.state;
        let x = ((s >> 64) as u64) ^ (s as u64);
        x.rotate_right((s >> 122) as u32)
    }

    /// `random()` in [0, 1): 53 high bits.
    pub fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / 9_007_199_254_740_992.0)
    }

    /// `Generator.uniform(low, high)` for one draw.
    pub fn uniform(&mut self, low: f64, high: f64) -> f64 {
        low + (high - low) * self.next_f64()
    }
}

/// SplitMix64 output function (Steele, Lea, Flood 2014): a bijective mixer used to derive
/// independent per-agent seeds from one run seed.
pub fn splitmix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// Seed of agent `agent` in a run with seed `run_seed`: the `agent`-th SplitMix64 output of the
/// stream started at `run_seed`. Depends only on (run_seed, agent), never on scheduling.
pub fn agent_seed(run_seed: u64, agent: usize) -> u64 {
    splitmix64(run_seed.wrapping_add((agent as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15)))
}

/// Uniform f64 in [0, 1) from any 64-bit source (53 high bits).
pub fn u64_to_unit(x: u64) -> f64 {
    (x >> 11) as f64 * (1.0 / 9_007_199_254_740_992.0)
}
