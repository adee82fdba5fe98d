//! "Did you mean" suggestions for misspelt names (block kinds, ports, parameters, constants).

/// Longest prefix of a name compared: a "did you mean" for a 2 000-character name would cost 4·10⁶ steps per
/// candidate and help nobody, so longer names are compared by their first 64 characters.
pub const MAX_COMPARED: usize = 64;

/// Levenshtein distance between two strings (by chars, case-insensitive), over their first [`MAX_COMPARED`]
/// characters.
pub fn distance(a: &str, b: &str) -> usize {
    let a: Vec<char> = a.to_lowercase().chars().take(MAX_COMPARED).collect();
    let b: Vec<char> = b.to_lowercase().chars().take(MAX_COMPARED).collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    let mut cur = vec![0; b.len() + 1];
    for i in 1..=a.len() {
        cur[0] = i;
        for j in 1..=b.len() {
            let cost = usize::from(a[i - 1] != b[j - 1]);
            cur[j] = (prev[j] + 1).min(cur[j - 1] + 1).min(prev[j - 1] + cost);
        }
        std::mem::swap(&mut prev, &mut cur);
    }
    prev[b.len()]
}

/// The candidate closest to `name`, if it is close enough to be a plausible typo.
pub fn closest<'a>(name: &str, candidates: impl IntoIterator<Item = &'a str>) -> Option<&'a str> {
    let limit = (name.chars().count().min(MAX_COMPARED) / 3).max(2);
    let lower = name.to_lowercase();
    candidates
        .into_iter()
        .map(|c| (distance(name, c), c))
        .filter(|(d, c)| *d <= limit || c.to_lowercase().contains(&lower))
        .min_by_key(|(d, _)| *d)
        .map(|(_, c)| c)
}

/// Up to `n` candidates ordered by closeness to `name`.
pub fn nearest<'a>(
    name: &str,
    candidates: impl IntoIterator<Item = &'a str>,
    n: usize,
) -> Vec<&'a str> {
    let mut v: Vec<(usize, &str)> = candidates
        .into_iter()
        .map(|c| (distance(name, c), c))
        .collect();
    v.sort();
    v.into_iter().take(n).map(|(_, c)| c).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn distance_counts_edits() {
        assert_eq!(distance("kitten", "sitting"), 3);
        assert_eq!(distance("Gain", "gain"), 0);
        assert_eq!(closest("Rlqrr", ["Rlqr", "Pid", "Gain"]), Some("Rlqr"));
        assert_eq!(closest("Zzzzzz", ["Rlqr", "Pid"]), None);
    }
}
