//! Small statistics shared by runs, flights and benchmarks: percentiles and prefaulted sample buffers.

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
