//! Seeded, deterministic random numbers for simulated noise and faults.
//!
//! Where it sits: the sonar devices ([`crate::devices`]) draw range noise and dropouts from
//! it, so a run is reproducible bit for bit from its seed, on the host and on the chip. The
//! generator is xorshift64* seeded through SplitMix64 (so seeds 0, 1, 2, … give unrelated
//! streams); Gaussian samples come from the Box–Muller transform computed with `libm`.
//! Nothing here allocates or panics.
#![deny(clippy::indexing_slicing, clippy::unwrap_used, clippy::expect_used, clippy::panic)]

/// A small seeded pseudo-random generator (xorshift64*), deterministic for a seed.
///
/// ```
/// use hal_sim::rng::Rng;
/// let (mut a, mut b) = (Rng::new(5), Rng::new(5));
/// assert_eq!(a.gaussian(), b.gaussian());
/// assert!((0.0..1.0).contains(&a.uniform()));
/// ```
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Rng {
    state: u64,
}

impl Rng {
    /// A generator whose whole stream is fixed by `seed` (any value, 0 included).
    pub fn new(seed: u64) -> Self {
        // SplitMix64 scrambles the seed so nearby seeds give unrelated streams; xorshift
        // needs a nonzero state.
        let mut z = seed.wrapping_add(0x9E37_79B9_7F4A_7C15);
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        Self { state: if z == 0 { 0x2545_F491_4F6C_DD1D } else { z } }
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        let mut x = self.state;
        x ^= x >> 12;
        x ^= x << 25;
        x ^= x >> 27;
        self.state = x;
        x.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }

    /// The next 32 random bits (the high half of [`Rng::next_u64`]).
    pub fn next_u32(&mut self) -> u32 {
        (self.next_u64() >> 32) as u32
    }

    /// Uniform in [0, 1), with 24 random bits (every value exactly representable in f32).
    pub fn uniform(&mut self) -> f32 {
        (self.next_u64() >> 40) as f32 * (1.0 / 16_777_216.0)
    }

    /// Uniform in [`lo`, `hi`).
    pub fn uniform_range(&mut self, lo: f32, hi: f32) -> f32 {
        lo + (hi - lo) * self.uniform()
    }

    /// True with probability `p` (p ≤ 0 never, p ≥ 1 always; one draw either way).
    pub fn chance(&mut self, p: f32) -> bool {
        self.uniform() < p
    }

    /// A standard normal sample (mean 0, standard deviation 1), by Box–Muller.
    ///
    /// Always consumes exactly two uniforms, so the stream stays aligned whatever the caller
    /// does with the result.
    pub fn gaussian(&mut self) -> f32 {
        // u1 in (0, 1] keeps the logarithm finite.
        let u1 = 1.0 - self.uniform();
        let u2 = self.uniform();
        let r = libm::sqrtf(-2.0 * libm::logf(u1));
        r * libm::cosf(core::f32::consts::TAU * u2)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_seed_same_stream_different_seed_different_stream() {
        let mut a = Rng::new(7);
        let mut b = Rng::new(7);
        let mut c = Rng::new(8);
        let xs: [u64; 4] = core::array::from_fn(|_| a.next_u64());
        let ys: [u64; 4] = core::array::from_fn(|_| b.next_u64());
        let zs: [u64; 4] = core::array::from_fn(|_| c.next_u64());
        assert_eq!(xs, ys);
        assert_ne!(xs, zs);
    }

    #[test]
    fn uniform_stays_in_unit_interval_and_gaussian_is_finite() {
        let mut r = Rng::new(0);
        for _ in 0..10_000 {
            let u = r.uniform();
            assert!((0.0..1.0).contains(&u));
            assert!(r.gaussian().is_finite());
        }
    }
}
