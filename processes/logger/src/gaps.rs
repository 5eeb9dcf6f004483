/// Samples missing from a publisher's sequence: `from_seq..=to_seq` never arrived.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Gap {
    pub from_seq: u64,
    pub to_seq: u64,
}

impl Gap {
    pub fn len(&self) -> u64 {
        self.to_seq - self.from_seq + 1
    }

    pub fn is_empty(&self) -> bool {
        false
    }
}

/// Counts samples missing from a publisher's sequence (1, 2, 3, ...). A sequence that starts
/// again from 1 is a restarted publisher, not a gap.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct GapCounter {
    last: Option<u64>,
    pub received: u64,
    pub missing: u64,
    pub restarts: u64,
    /// How many gaps (runs of missing samples) were seen.
    pub gaps: u64,
}

impl GapCounter {
    /// A counter that goes on after `seq`: a restarted logger seeds it with the last sample the
    /// previous instance wrote, so the gap is what was lost while no logger ran.
    pub fn resume_after(seq: u64) -> Self {
        Self {
            last: Some(seq),
            ..Self::default()
        }
    }

    /// The last sequence number seen (or resumed after).
    pub fn last(&self) -> Option<u64> {
        self.last
    }

    /// Counts `seq`; returns the samples missing before it, if any.
    pub fn observe(&mut self, seq: u64) -> Option<Gap> {
        self.received += 1;
        let gap = match self.last {
            Some(last) if seq > last + 1 => Some(Gap {
                from_seq: last + 1,
                to_seq: seq - 1,
            }),
            Some(last) if seq > last => None,
            Some(_) => {
                self.restarts += 1;
                None
            }
            None => (seq > 1).then(|| Gap {
                from_seq: 1,
                to_seq: seq - 1,
            }),
        };
        if let Some(g) = gap {
            self.missing += g.len();
            self.gaps += 1;
        }
        self.last = Some(seq);
        gap
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_gaps_and_restarts() {
        let mut g = GapCounter::default();
        let gaps: Vec<Option<Gap>> = [1, 2, 3, 5, 6, 9].iter().map(|&s| g.observe(s)).collect();
        assert_eq!((g.received, g.missing, g.restarts, g.gaps), (6, 3, 0, 2));
        let found: Vec<Gap> = gaps.into_iter().flatten().collect();
        assert_eq!(
            found,
            [
                Gap {
                    from_seq: 4,
                    to_seq: 4
                },
                Gap {
                    from_seq: 7,
                    to_seq: 8
                }
            ]
        );
        assert_eq!(g.observe(1), None);
        assert_eq!(g.observe(2), None);
        assert_eq!((g.received, g.missing, g.restarts), (8, 3, 1));
    }

    #[test]
    fn a_late_start_counts_what_came_before() {
        let mut g = GapCounter::default();
        assert_eq!(
            g.observe(4),
            Some(Gap {
                from_seq: 1,
                to_seq: 3
            })
        );
        assert_eq!(g.missing, 3);
    }

    #[test]
    fn a_resumed_counter_counts_only_what_came_after_the_previous_instance() {
        let mut g = GapCounter::resume_after(10);
        assert_eq!(
            g.observe(16),
            Some(Gap {
                from_seq: 11,
                to_seq: 15
            })
        );
        assert_eq!((g.received, g.missing, g.restarts), (1, 5, 0));
        let mut g = GapCounter::resume_after(10);
        assert_eq!(g.observe(11), None);
        assert_eq!(g.missing, 0);
    }
}
