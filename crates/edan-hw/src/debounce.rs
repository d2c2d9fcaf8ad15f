//! Debouncing of a digital input (the head switch): a level change is accepted only after
//! it has been stable for a number of consecutive ticks.

/// An accepted edge of a debounced input.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Edge {
    /// Contact closed (a press).
    Pressed,
    /// Contact opened (a release).
    Released,
}

/// Counter-based debouncer.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Debouncer {
    stable_ticks: u32,
    state: bool,
    candidate: bool,
    count: u32,
}

impl Debouncer {
    /// Accept a new level after `stable_ticks` consecutive equal samples (at 1 kHz, 20 ticks
    /// = 20 ms covers typical mechanical bounce). `stable_ticks = 0` is treated as 1.
    pub fn new(stable_ticks: u32) -> Self {
        Debouncer { stable_ticks: stable_ticks.max(1), state: false, candidate: false, count: 0 }
    }

    /// The debounced level.
    pub fn level(&self) -> bool {
        self.state
    }

    /// Feed one raw sample; returns the edge when the debounced level changes.
    pub fn update(&mut self, raw: bool) -> Option<Edge> {
        if raw == self.state {
            self.count = 0;
            self.candidate = raw;
            return None;
        }
        if raw != self.candidate {
            self.candidate = raw;
            self.count = 0;
        }
        self.count += 1;
        if self.count >= self.stable_ticks {
            self.state = raw;
            self.count = 0;
            return Some(if raw { Edge::Pressed } else { Edge::Released });
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bounces_are_ignored_and_a_press_is_one_edge() {
        let mut d = Debouncer::new(5);
        // Bounce: 1 0 1 1 0 1 then stable 1.
        let raw = [1, 0, 1, 1, 0, 1, 1, 1, 1, 1, 1, 1, 0, 1, 0, 0, 0, 0, 0, 0];
        let edges: Vec<_> = raw.iter().filter_map(|&r| d.update(r == 1)).collect();
        assert_eq!(edges, vec![Edge::Pressed, Edge::Released]);
        // A glitch shorter than the window never passes.
        let mut d = Debouncer::new(5);
        for r in [1, 1, 1, 1, 0, 0, 0] {
            assert_eq!(d.update(r == 1), None);
        }
        assert!(!d.level());
    }
}
