//! "Did you mean": the nearest spelling among candidates, for every unknown-name diagnostic
//! (operations, defs, names in scope, functions, keyword parameters, initialisers).

/// The candidate nearest to a misspelt `name`, if one is close enough to suggest.
///
/// Distance is the optimal-string-alignment edit distance (insert, delete, substitute,
/// swap of two neighbours), on ASCII-lowercased names, so `sgate` and `Sagte` both find
/// `Sgate`. A name is close when the distance is at most 1 for names of up to 4 characters,
/// 2 up to 8 and 3 beyond; ties go to the earlier candidate. A candidate spelt exactly as
/// `name` is never suggested (it would not be unknown); one differing only in case is.
pub fn nearest<'c>(name: &str, candidates: impl IntoIterator<Item = &'c str>) -> Option<&'c str> {
    let query: Vec<u8> = name.bytes().map(|b| b.to_ascii_lowercase()).collect();
    let limit = match query.len() {
        0 => return None,
        1..=4 => 1,
        5..=8 => 2,
        _ => 3,
    };
    let mut best: Option<(usize, &'c str)> = None;
    for candidate in candidates {
        // Lengths differing by more than the limit cannot be within it.
        if candidate == name || candidate.len().abs_diff(query.len()) > limit {
            continue;
        }
        let lowered: Vec<u8> = candidate.bytes().map(|b| b.to_ascii_lowercase()).collect();
        let distance = osa_distance(&query, &lowered);
        if distance <= limit && best.is_none_or(|(bd, _)| distance < bd) {
            best = Some((distance, candidate));
        }
    }
    best.map(|(_, n)| n)
}

/// Optimal string alignment distance (Damerau-Levenshtein without repeated edits of a
/// substring), by the usual dynamic programme over three rolling rows.
fn osa_distance(a: &[u8], b: &[u8]) -> usize {
    let n = b.len();
    let mut prev2 = vec![0usize; n + 1];
    let mut prev: Vec<usize> = (0..=n).collect();
    let mut cur = vec![0usize; n + 1];
    for i in 1..=a.len() {
        cur[0] = i;
        for j in 1..=n {
            let cost = usize::from(a[i - 1] != b[j - 1]);
            let mut v = (prev[j] + 1).min(cur[j - 1] + 1).min(prev[j - 1] + cost);
            if i > 1 && j > 1 && a[i - 1] == b[j - 2] && a[i - 2] == b[j - 1] {
                v = v.min(prev2[j - 2] + 1);
            }
            cur[j] = v;
        }
        std::mem::swap(&mut prev2, &mut prev);
        std::mem::swap(&mut prev, &mut cur);
    }
    prev[n]
}

#[cfg(test)]
mod tests {
    use super::{nearest, osa_distance};

    #[test]
    fn osa_distance_basics() {
        assert_eq!(osa_distance(b"", b"abc"), 3);
        assert_eq!(osa_distance(b"sgate", b"sgate"), 0);
        assert_eq!(osa_distance(b"sgat", b"sgate"), 1);
        assert_eq!(osa_distance(b"sagte", b"sgate"), 1);
        assert_eq!(osa_distance(b"kitten", b"sitting"), 3);
    }

    #[test]
    fn nearest_skips_the_exact_spelling_and_keeps_the_first_tie() {
        assert_eq!(nearest("theta", ["theta", "theta1"]), Some("theta1"));
        assert_eq!(nearest("Theta", ["theta"]), Some("theta"));
        assert_eq!(nearest("ab", ["ax", "ay"]), Some("ax"));
        assert_eq!(nearest("sqr", ["sqrt", "exp"]), Some("sqrt"));
        assert_eq!(nearest("completely", ["sqrt", "exp"]), None);
    }
}
