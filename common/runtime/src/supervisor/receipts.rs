//! Which cycle records the supervisor has (by their `seq`), what it acknowledges to the
//! synchroniser, and the gaps it reports when some never came.
use std::collections::BTreeSet;

/// Gaps listed in summary.json at most (the count is always whole).
const GAPS_LISTED: usize = 20;

#[derive(Debug, Default, Clone, PartialEq)]
pub struct Receipts {
    /// Every `seq` from 1 to `through` is here.
    pub through: u64,
    /// Those above `through`.
    above: BTreeSet<u64>,
    /// Records that came after a later one (sent again after a loss).
    pub recovered: u64,
    /// Records that came twice (dropped).
    pub duplicates: u64,
}

impl Receipts {
    /// Takes `seq`; false if it was here already.
    pub fn take(&mut self, seq: u64) -> bool {
        if seq <= self.through || !self.above.insert(seq) {
            self.duplicates += 1;
            return false;
        }
        if self.above.last().is_some_and(|&h| h > seq) {
            self.recovered += 1;
        }
        while self.above.first() == Some(&(self.through + 1)) {
            self.above.pop_first();
            self.through += 1;
        }
        true
    }

    /// The largest `seq` here.
    pub fn highest(&self) -> u64 {
        self.above.last().copied().unwrap_or(self.through)
    }

    /// How many records are here.
    pub fn count(&self) -> u64 {
        self.through + self.above.len() as u64
    }

    /// The missing runs of `seq` (first, last) among 1..=`sent`, and their total.
    pub fn gaps(&self, sent: u64) -> (Vec<(u64, u64)>, u64) {
        let mut gaps = Vec::new();
        let mut missing = 0;
        let mut next = self.through + 1;
        for &s in self.above.iter().filter(|&&s| s <= sent).chain(std::iter::once(&(sent + 1))) {
            if s > next {
                missing += s - next;
                if gaps.len() < GAPS_LISTED {
                    gaps.push((next, s - 1));
                }
            }
            next = next.max(s + 1);
        }
        (gaps, missing)
    }

    /// summary.json's `records` object: what came, what was sent again, what is missing.
    pub fn json(&self, sent: Option<u64>) -> serde_json::Value {
        let sent = sent.unwrap_or_else(|| self.highest());
        let (gaps, missing) = self.gaps(sent);
        serde_json::json!({
            "sent": sent,
            "on_disk": self.count(),
            "missing": missing,
            "gaps": gaps.iter().map(|(a, b)| [a, b]).collect::<Vec<_>>(),
            "recovered": self.recovered,
            "duplicates": self.duplicates,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn in_order_records_advance_the_receipt() {
        let mut r = Receipts::default();
        for s in 1..=4 {
            assert!(r.take(s));
        }
        assert_eq!((r.through, r.highest(), r.count(), r.recovered), (4, 4, 4, 0));
        assert_eq!(r.gaps(4), (vec![], 0));
    }

    #[test]
    fn a_lost_record_holds_the_receipt_until_it_is_sent_again() {
        let mut r = Receipts::default();
        for s in [1, 2, 5, 6] {
            r.take(s);
        }
        assert_eq!((r.through, r.highest()), (2, 6));
        assert_eq!(r.gaps(8), (vec![(3, 4), (7, 8)], 4), "the tail that never came is missing too");
        assert!(r.take(3) && r.take(4));
        assert_eq!((r.through, r.recovered), (6, 2));
        assert!(!r.take(4), "a second copy is dropped");
        assert_eq!(r.duplicates, 1);
        let j = r.json(Some(6));
        assert_eq!((j["missing"].as_u64(), j["on_disk"].as_u64()), (Some(0), Some(6)));
    }

    #[test]
    fn the_gap_list_is_bounded_and_the_count_whole() {
        let mut r = Receipts::default();
        for s in (2..=200).step_by(2) {
            r.take(s);
        }
        let (gaps, missing) = r.gaps(200);
        assert_eq!((gaps.len(), missing), (GAPS_LISTED, 100));
    }
}
