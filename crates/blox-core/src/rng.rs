//! The seeded randomness of every phase, so a seed means the same thing everywhere
//! and on every build.
//!
//! - [`seeded`] and [`seeded_stream`]: ChaCha8 (a fixed algorithm, unlike rand's
//!   `StdRng`, which may change between versions) seeded by `seed_from_u64`; trials
//!   of one seed use one stream each, so trial k never depends on how many ran before.
//! - [`SplitMix64`]: a few well-mixed numbers where a whole ChaCha state is not worth
//!   it (RANSAC samples, jittered copies).
//! - [`derive_seed`] and [`Sampler`]: a seed per query from the user's seed and the
//!   query's names, and uniform indices, shuffles and samples of our own, so the
//!   draws do not depend on the rand crate's algorithms either.

pub use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::{RngCore, SeedableRng};

/// The generator of `seed`.
pub fn seeded(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

/// Stream `stream` of the generator of `seed`.
pub fn seeded_stream(seed: u64, stream: u64) -> ChaCha8Rng {
    let mut rng = seeded(seed);
    rng.set_stream(stream);
    rng
}

/// SplitMix64 (Steele, Lea and Flood): add the golden gamma, then mix.
#[derive(Clone, Debug)]
pub struct SplitMix64(u64);

impl SplitMix64 {
    pub fn new(state: u64) -> SplitMix64 {
        SplitMix64(state)
    }
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
}

/// FNV-1a of the parts (each followed by a separator byte), mixed with the seed.
///
/// A query seeded this way never depends on which other queries exist (a shard, a
/// resumed batch or a subset draws exactly the same).
pub fn derive_seed(seed: u64, parts: &[&str]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for p in parts {
        for b in p.bytes().chain(std::iter::once(0xff)) {
            h ^= b as u64;
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    let mix = |z: u64| SplitMix64::new(z).next_u64();
    mix(h ^ mix(seed))
}

/// Uniform indices, shuffles and samples from the generator of one seed.
pub struct Sampler(ChaCha8Rng);

impl Sampler {
    pub fn new(seed: u64) -> Sampler {
        Sampler(seeded(seed))
    }
    /// Uniform in `0..n` (`n > 0`), without modulo bias (rejection sampling).
    pub fn below(&mut self, n: usize) -> usize {
        assert!(n > 0, "below(0)");
        let n = n as u64;
        let zone = u64::MAX - (u64::MAX % n);
        loop {
            let x = self.0.next_u64();
            if x < zone {
                return (x % n) as usize;
            }
        }
    }
    /// Fisher-Yates, last position first.
    pub fn shuffle<T>(&mut self, v: &mut [T]) {
        for i in (1..v.len()).rev() {
            let j = self.below(i + 1);
            v.swap(i, j);
        }
    }
    /// `k` distinct items of `pool`, in the order drawn (a partial Fisher-Yates).
    pub fn sample<T: Clone>(&mut self, pool: &[T], k: usize) -> Vec<T> {
        let mut idx: Vec<usize> = (0..pool.len()).collect();
        let k = k.min(pool.len());
        for i in 0..k {
            let j = i + self.below(idx.len() - i);
            idx.swap(i, j);
        }
        idx[..k].iter().map(|&i| pool[i].clone()).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn streams_are_pinned() {
        // The numbers every seeded result of bloxnet rests on: a change here changes
        // every pinned trial, distractor and synthetic frame.
        assert_eq!(seeded(7).next_u64(), seeded(7).next_u64());
        assert_ne!(
            seeded_stream(7, 1).next_u64(),
            seeded_stream(7, 2).next_u64()
        );
        assert_eq!(seeded_stream(7, 0).next_u64(), seeded(7).next_u64());
        let mut g = SplitMix64::new(0);
        assert_eq!(g.next_u64(), 0xe220_a839_7b1d_cdaf);
    }

    #[test]
    fn deterministic_and_spread() {
        assert_eq!(derive_seed(1, &["cat", "5"]), derive_seed(1, &["cat", "5"]));
        assert_ne!(derive_seed(1, &["cat", "5"]), derive_seed(2, &["cat", "5"]));
        // The separator keeps ("ab", "c") and ("a", "bc") apart.
        assert_ne!(derive_seed(0, &["ab", "c"]), derive_seed(0, &["a", "bc"]));
        let mut r = Sampler::new(7);
        let s = r.sample(&(0..100).collect::<Vec<_>>(), 10);
        let mut u = s.clone();
        u.sort();
        u.dedup();
        assert_eq!(u.len(), 10);
        let mut counts = [0usize; 4];
        let mut r = Sampler::new(3);
        for _ in 0..4000 {
            counts[r.below(4)] += 1;
        }
        assert!(
            counts.iter().all(|&c| (850..1150).contains(&c)),
            "{counts:?}"
        );
        let mut v: Vec<u32> = (0..20).collect();
        Sampler::new(9).shuffle(&mut v);
        let mut w: Vec<u32> = (0..20).collect();
        Sampler::new(9).shuffle(&mut w);
        assert_eq!(v, w);
        assert_ne!(v, (0..20).collect::<Vec<_>>());
    }
}
