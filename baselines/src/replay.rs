//! The replay buffer: a ring of transitions in flat `f32` arrays, sampled uniformly with
//! replacement (the authors' `agents/memory/memory.py`, `Memory` over `RingBuffer`).

use pearl_core::rng::Pcg32;

/// A fixed-capacity ring of `(s, a, x, r, s′, terminal)` transitions; once full, each append
/// overwrites the oldest.
#[derive(Clone, Debug)]
pub struct Replay {
    cap: usize,
    obs_dim: usize,
    param_dim: usize,
    len: usize,
    next: usize,
    states: Vec<f32>,
    actions: Vec<u8>,
    params: Vec<f32>,
    rewards: Vec<f32>,
    next_states: Vec<f32>,
    terminals: Vec<f32>,
}

/// A sampled batch, written into buffers the caller owns (allocated once).
#[derive(Clone, Debug, Default)]
pub struct Batch {
    /// `batch × obs_dim`.
    pub states: Vec<f32>,
    /// `batch` action labels.
    pub actions: Vec<u8>,
    /// `batch × param_dim`: every action's parameters as the agent chose them.
    pub params: Vec<f32>,
    /// `batch` rewards.
    pub rewards: Vec<f32>,
    /// `batch × obs_dim`.
    pub next_states: Vec<f32>,
    /// `batch` terminal flags, 1.0 or 0.0.
    pub terminals: Vec<f32>,
}

impl Batch {
    /// Buffers for `batch` transitions.
    pub fn new(batch: usize, obs_dim: usize, param_dim: usize) -> Self {
        Batch {
            states: vec![0.0; batch * obs_dim],
            actions: vec![0; batch],
            params: vec![0.0; batch * param_dim],
            rewards: vec![0.0; batch],
            next_states: vec![0.0; batch * obs_dim],
            terminals: vec![0.0; batch],
        }
    }
    /// Number of transitions the buffers hold.
    pub fn len(&self) -> usize {
        self.actions.len()
    }
    /// `true` for an empty batch.
    pub fn is_empty(&self) -> bool {
        self.actions.is_empty()
    }
}

impl Replay {
    /// An empty buffer for `cap` transitions (at least 1).
    pub fn new(cap: usize, obs_dim: usize, param_dim: usize) -> Self {
        let cap = cap.max(1);
        Replay {
            cap,
            obs_dim,
            param_dim,
            len: 0,
            next: 0,
            states: vec![0.0; cap * obs_dim],
            actions: vec![0; cap],
            params: vec![0.0; cap * param_dim],
            rewards: vec![0.0; cap],
            next_states: vec![0.0; cap * obs_dim],
            terminals: vec![0.0; cap],
        }
    }

    /// Stored transitions.
    pub fn len(&self) -> usize {
        self.len
    }
    /// `true` when nothing is stored.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
    /// The capacity.
    pub fn capacity(&self) -> usize {
        self.cap
    }

    /// Appends a transition, overwriting the oldest when full.
    ///
    /// # Panics
    /// Slices of the wrong widths.
    pub fn push(&mut self, s: &[f32], a: u8, x: &[f32], r: f32, s2: &[f32], terminal: bool) {
        let (o, p, i) = (self.obs_dim, self.param_dim, self.next);
        self.states[i * o..(i + 1) * o].copy_from_slice(s);
        self.actions[i] = a;
        self.params[i * p..(i + 1) * p].copy_from_slice(x);
        self.rewards[i] = r;
        self.next_states[i * o..(i + 1) * o].copy_from_slice(s2);
        self.terminals[i] = if terminal { 1.0 } else { 0.0 };
        self.next = (i + 1) % self.cap;
        self.len = (self.len + 1).min(self.cap);
    }

    /// Fills `out` with `out.len()` transitions drawn uniformly with replacement (one
    /// `rng.below(len)` each, as `random_integers(0, len − 1)`). Nothing is drawn from an empty
    /// buffer.
    pub fn sample(&self, rng: &mut Pcg32, out: &mut Batch) {
        if self.len == 0 {
            return;
        }
        let (o, p) = (self.obs_dim, self.param_dim);
        // Cannot truncate: the capacity is a configured replay size far below u32::MAX.
        let n = self.len as u32;
        for b in 0..out.len() {
            let i = rng.below(n) as usize;
            out.states[b * o..(b + 1) * o].copy_from_slice(&self.states[i * o..(i + 1) * o]);
            out.actions[b] = self.actions[i];
            out.params[b * p..(b + 1) * p].copy_from_slice(&self.params[i * p..(i + 1) * p]);
            out.rewards[b] = self.rewards[i];
            out.next_states[b * o..(b + 1) * o]
                .copy_from_slice(&self.next_states[i * o..(i + 1) * o]);
            out.terminals[b] = self.terminals[i];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ring_overwrites_the_oldest_and_samples_only_stored_items() {
        let mut r = Replay::new(3, 1, 1);
        assert!(r.is_empty());
        for k in 0..5u8 {
            let v = f32::from(k);
            r.push(&[v], k, &[v], v, &[v + 0.5], k == 4);
        }
        assert_eq!(r.len(), 3);
        let mut b = Batch::new(200, 1, 1);
        r.sample(&mut Pcg32::new(7, 1), &mut b);
        let mut seen = [false; 5];
        for j in 0..200 {
            let k = usize::from(b.actions[j]);
            seen[k] = true;
            // Each row is one transition, its fields together.
            let v = k as f32;
            assert_eq!((b.states[j], b.params[j], b.rewards[j]), (v, v, v));
            assert_eq!(b.next_states[j], v + 0.5);
            assert_eq!(b.terminals[j], if k == 4 { 1.0 } else { 0.0 });
        }
        // 0 and 1 were overwritten; 2, 3, 4 are all drawn.
        assert_eq!(seen, [false, false, true, true, true]);
    }

    #[test]
    fn sampling_is_uniform() {
        let mut r = Replay::new(4, 1, 0);
        for k in 0..4u8 {
            r.push(&[0.0], k, &[], 0.0, &[0.0], false);
        }
        let mut b = Batch::new(40_000, 1, 0);
        r.sample(&mut Pcg32::new(3, 3), &mut b);
        let mut counts = [0usize; 4];
        b.actions.iter().for_each(|&a| counts[usize::from(a)] += 1);
        // Each count is Binomial(40000, 1/4): sd ≈ 87; 5 sd.
        assert!(
            counts.iter().all(|&c| c.abs_diff(10_000) < 435),
            "{counts:?}"
        );
    }
}
