//! Seeded randomness. Every random draw of radloc flows from a named
//! generator ([`RadRng`], Xoshiro256++) seeded from (seed, run, stream), so
//! that a study gives the same numbers on any number of threads.

use rand::SeedableRng;
pub use rand_xoshiro::Xoshiro256PlusPlus as RadRng;

/// Independent streams of one run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u64)]
pub enum Stream {
    /// The particle filter (prior, resampling, jitter, birth/death).
    Filter = 1,
    /// Measurement noise of the simulated detector.
    Detector = 2,
    /// Choice of the start vertex.
    Start = 3,
    /// The site's background field (seeded from `field_seed`).
    Field = 4,
    /// The no-source Gaussian noise.
    NoSource = 5,
    /// Anything else a driver needs.
    Other = 6,
}

/// SplitMix64 finaliser: a bijective mixer used to derive seeds.
pub fn mix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The generator of stream `stream` of run `run` under study seed `seed`.
pub fn stream_rng(seed: u64, run: u64, stream: Stream) -> RadRng {
    let s = mix64(mix64(mix64(seed) ^ run.wrapping_mul(0xD6E8_FEB8_6659_FD93)) ^ stream as u64);
    RadRng::seed_from_u64(s)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::RngExt;

    #[test]
    fn streams_are_reproducible_and_distinct() {
        let a: u64 = stream_rng(1, 0, Stream::Filter).random();
        let b: u64 = stream_rng(1, 0, Stream::Filter).random();
        let c: u64 = stream_rng(1, 0, Stream::Detector).random();
        let d: u64 = stream_rng(1, 1, Stream::Filter).random();
        assert_eq!(a, b);
        assert_ne!(a, c);
        assert_ne!(a, d);
    }
}
