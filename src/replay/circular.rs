//! A circular replay buffer with uniform sampling with replacement
//! (`risc/replays/circular_replay.py`): indices `rng.integers(size, size=B)` over the
//! stored items.

use rand::Rng;
use serde::{Deserialize, Serialize};

/// Fixed-capacity ring of transitions; the oldest is overwritten when full.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CircularReplay<T> {
    capacity: usize,
    items: Vec<T>,
    head: usize,
    num_added: u64,
}

impl<T: Clone> CircularReplay<T> {
    /// An empty buffer holding at most `capacity` items.
    ///
    /// # Panics
    /// If `capacity` is 0 (configs are validated before this).
    pub fn new(capacity: usize) -> Self {
        assert!(capacity > 0, "replay capacity must be positive");
        Self {
            capacity,
            items: Vec::new(),
            head: 0,
            num_added: 0,
        }
    }

    /// Stored items, `min(num_added, capacity)`.
    pub fn len(&self) -> usize {
        self.items.len()
    }

    /// Whether nothing is stored.
    pub fn is_empty(&self) -> bool {
        self.items.is_empty()
    }

    /// Items ever added.
    pub fn num_added(&self) -> u64 {
        self.num_added
    }

    /// Capacity.
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// Adds an item, overwriting the oldest when full.
    pub fn add(&mut self, item: T) {
        if self.items.len() < self.capacity {
            self.items.push(item);
        } else {
            self.items[self.head] = item;
        }
        self.head = (self.head + 1) % self.capacity;
        self.num_added += 1;
    }

    /// `n` items drawn uniformly with replacement into `out` (cleared first).
    ///
    /// # Panics
    /// If the buffer is empty.
    pub fn sample_into(&self, n: usize, rng: &mut impl Rng, out: &mut Vec<T>) {
        assert!(
            !self.items.is_empty(),
            "cannot sample an empty replay buffer"
        );
        out.clear();
        for _ in 0..n {
            out.push(self.items[rng.random_range(0..self.items.len())].clone());
        }
    }

    /// The stored items in storage order (not insertion order once wrapped).
    pub fn items(&self) -> &[T] {
        &self.items
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn wraps_around_overwriting_the_oldest() {
        let mut r = CircularReplay::new(3);
        for i in 0..5 {
            r.add(i);
        }
        assert_eq!(r.len(), 3);
        assert_eq!(r.num_added(), 5);
        let mut v = r.items().to_vec();
        v.sort();
        assert_eq!(v, vec![2, 3, 4]);
    }

    #[test]
    fn sampling_is_seeded_and_in_bounds() {
        let mut r = CircularReplay::new(10);
        for i in 0..7 {
            r.add(i);
        }
        let (mut a, mut b) = (Vec::new(), Vec::new());
        r.sample_into(1000, &mut rand_chacha::ChaCha8Rng::seed_from_u64(1), &mut a);
        r.sample_into(1000, &mut rand_chacha::ChaCha8Rng::seed_from_u64(1), &mut b);
        assert_eq!(a, b);
        assert!(a.iter().all(|&x| x < 7));
        // Every stored item is drawn (uniform with replacement).
        assert!((0..7).all(|i| a.contains(&i)));
    }
}
