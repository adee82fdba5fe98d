//! Small statistics shared by runs, flights and benchmarks: percentiles of a sample, a fixed-size histogram for
//! percentiles of a stream too long to keep (one value per tick of a long run), and prefaulted sample buffers.

/// The `p`-quantile (0 ≤ p ≤ 1, nearest rank) of `v`, which it sorts; 0 for an empty slice.
pub fn pct(v: &mut [f64], p: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v.get(((v.len() as f64 - 1.0) * p).round() as usize)
        .copied()
        .unwrap_or(0.0)
}

/// An empty vector with room for `n` values whose memory is already written once, so that filling it during a run
/// neither allocates nor page-faults: a long real-time flight keeps a flat resident set and no first-touch latency
/// on the hot path. (`vec![x; n]` would not do: a clone of an empty vector has no capacity, and a zeroed
/// allocation is mapped lazily.)
pub fn prefaulted(n: usize) -> Vec<f64> {
    let mut v = Vec::with_capacity(n);
    v.resize(n, 0.0);
    v.clear();
    v
}

/// Values below `2 · SUB` have a bucket each; above, each octave `[2ᵉ, 2ᵉ⁺¹)` is cut into `SUB` equal buckets.
const SUB_BITS: u32 = 6;
const SUB: usize = 1 << SUB_BITS;
/// Every `u64`: the exact range, then one row of `SUB` buckets per octave from 2⁷ to 2⁶³.
const BUCKETS: usize = 2 * SUB + (64 - SUB_BITS as usize - 1) * SUB;

/// Quantiles of a stream of non-negative values (tick times in ns) in a fixed 30 KB, whatever the stream's length:
/// a log-linear histogram (as HdrHistogram). Values are truncated to integers; those below 128 are counted exactly,
/// above that each power of two is split into 64 buckets, so a quantile is the middle of its bucket, within
/// **1/128 (0.8 %)** of the exact nearest-rank value (±0.5 below 128). The count, the mean, the minimum and the
/// maximum are exact. Adding a value neither allocates nor branches on the stream's length.
#[derive(Clone, Debug)]
pub struct LogHistogram {
    counts: Box<[u64]>,
    n: u64,
    sum: f64,
    min: f64,
    max: f64,
}

impl Default for LogHistogram {
    fn default() -> Self {
        LogHistogram::new()
    }
}

impl LogHistogram {
    /// An empty histogram (its one allocation).
    pub fn new() -> LogHistogram {
        LogHistogram {
            counts: vec![0; BUCKETS].into_boxed_slice(),
            n: 0,
            sum: 0.0,
            min: f64::INFINITY,
            max: 0.0,
        }
    }

    fn index(v: u64) -> usize {
        if v < 2 * SUB as u64 {
            return v as usize;
        }
        let e = 63 - v.leading_zeros(); // 2ᵉ ≤ v, e ≥ 7
        let shift = e - SUB_BITS;
        let sub = (v >> shift) as usize - SUB; // v >> shift is in [SUB, 2·SUB)
        2 * SUB + (shift as usize - 1) * SUB + sub
    }

    /// The value a bucket stands for: its lower end when it holds one integer, else its middle.
    fn value(i: usize) -> f64 {
        if i < 2 * SUB {
            return i as f64;
        }
        let j = i - 2 * SUB;
        let shift = (j / SUB + 1) as u32;
        let low = ((SUB + j % SUB) as u64) << shift;
        low as f64 + (1u64 << shift) as f64 / 2.0
    }

    /// Adds one value (negative and NaN count as 0).
    #[inline]
    pub fn add(&mut self, v: f64) {
        let v = if v > 0.0 { v } else { 0.0 };
        // `as` saturates: values beyond u64 land in the last bucket.
        self.counts[Self::index(v as u64)] += 1;
        self.n += 1;
        self.sum += v;
        self.min = self.min.min(v);
        self.max = self.max.max(v);
    }

    /// Number of values added.
    pub fn len(&self) -> u64 {
        self.n
    }

    /// No value added yet.
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// Exact mean; 0 when empty.
    pub fn mean(&self) -> f64 {
        if self.n == 0 {
            0.0
        } else {
            self.sum / self.n as f64
        }
    }

    /// Exact largest value; 0 when empty.
    pub fn max(&self) -> f64 {
        self.max
    }

    /// The `p`-quantile (0 ≤ p ≤ 1) with the rank [`pct`] uses, within the resolution above; exact at p = 0
    /// (the minimum) and p = 1 (the maximum); 0 when empty.
    pub fn quantile(&self, p: f64) -> f64 {
        if self.n == 0 {
            return 0.0;
        }
        let rank = ((self.n - 1) as f64 * p.clamp(0.0, 1.0)).round() as u64;
        if rank == 0 {
            return self.min;
        }
        if rank >= self.n - 1 {
            return self.max;
        }
        let mut seen = 0;
        for (i, c) in self.counts.iter().enumerate() {
            seen += c;
            if seen > rank {
                return Self::value(i).clamp(self.min, self.max);
            }
        }
        self.max
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn buckets_cover_every_value_in_order() {
        // Each bucket starts where the previous one ends, and the last one holds u64::MAX.
        let mut prev = 0;
        for v in (0..5000u64).chain([1 << 20, (1 << 20) + 1, u64::MAX / 3, u64::MAX]) {
            let i = LogHistogram::index(v);
            assert!(i >= prev && i < BUCKETS, "{v} → {i}");
            prev = i;
        }
        assert_eq!(LogHistogram::index(u64::MAX), BUCKETS - 1);
        assert_eq!(LogHistogram::index(127), 127);
        assert_eq!(LogHistogram::index(128), 128);
        assert_eq!(LogHistogram::index(129), 128);
        assert_eq!(LogHistogram::index(130), 129);
    }

    #[test]
    fn quantiles_are_within_the_stated_resolution_of_the_exact_ones() {
        // A skewed sample like tick times: mostly ~2 µs, a tail to ~5 ms, from a fixed LCG.
        let mut x: u64 = 12345;
        let mut v: Vec<f64> = (0..200_000)
            .map(|_| {
                x = x
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                let u = (x >> 11) as f64 / (1u64 << 53) as f64;
                (1500.0 / (1.0 - u).powf(0.7)).floor()
            })
            .collect();
        let mut h = LogHistogram::new();
        v.iter().for_each(|&s| h.add(s));
        assert_eq!(h.len(), v.len() as u64);
        let mean = v.iter().sum::<f64>() / v.len() as f64;
        assert_eq!(h.mean(), mean);
        for p in [0.0, 0.1, 0.5, 0.9, 0.99, 0.999, 1.0] {
            let exact = pct(&mut v, p);
            let approx = h.quantile(p);
            assert!(
                (approx - exact).abs() <= exact / 128.0 + 0.5,
                "p{p}: {approx} vs exact {exact}"
            );
        }
        assert_eq!(h.quantile(1.0), pct(&mut v, 1.0));
        assert_eq!(h.quantile(0.0), pct(&mut v, 0.0));
    }

    #[test]
    fn small_values_are_exact_and_empty_is_zero() {
        let h = LogHistogram::new();
        assert_eq!((h.quantile(0.5), h.mean(), h.max()), (0.0, 0.0, 0.0));
        let mut h = LogHistogram::new();
        for v in [5.0, 7.0, 9.0, 11.0, 100.0] {
            h.add(v);
        }
        assert_eq!(h.quantile(0.5), 9.0);
        assert_eq!(h.quantile(0.75), 11.0);
        assert_eq!(h.quantile(1.0), 100.0);
    }
}
