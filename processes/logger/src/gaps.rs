/// Counts samples missing from a publisher's sequence (1, 2, 3, ...). A sequence that starts
/// again from 1 is a restarted publisher, not a gap.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct GapCounter {
    last: Option<u64>,
    pub received: u64,
    pub missing: u64,
    pub restarts: u64,
}

impl GapCounter {
    pub fn observe(&mut self, seq: u64) {
        self.received += 1;
        match self.last {
            Some(last) if seq > last => self.missing += seq - last - 1,
            Some(_) => self.restarts += 1,
            None => self.missing += seq.saturating_sub(1),
        }
        self.last = Some(seq);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_gaps_and_restarts() {
        let mut g = GapCounter::default();
        for s in [1, 2, 3, 5, 6, 9] {
            g.observe(s);
        }
        assert_eq!((g.received, g.missing, g.restarts), (6, 3, 0));
        g.observe(1);
        g.observe(2);
        assert_eq!((g.received, g.missing, g.restarts), (8, 3, 1));
    }

    #[test]
    fn a_late_start_counts_what_came_before() {
        let mut g = GapCounter::default();
        g.observe(4);
        assert_eq!(g.missing, 3);
    }
}
