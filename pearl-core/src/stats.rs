//! What refinement needs, in bounded memory.
//!
//! Gathered during the training episodes of one refinement interval (docs/algorithm.md §2, paper
//! Alg. 1 lines 8–11) and emptied after each refinement phase:
//!
//! - [`PairStats`]: per abstract action (an abstract action belongs to exactly one abstract
//!   state, so this is per (s̄, ā)), a [`Welford`] accumulator of the abstract TD errors
//!   δ(s̄, ā) computed against the Q snapshot taken at the start of the interval (paper eq. 1).
//! - [`LeafStats`]: per abstract state, Welford accumulators of every state variable over the
//!   visited concrete states (the *spread* that uniform refinement bisects along) and of the
//!   concrete value estimates V̂(s_i) (paper eq. 2), whose standard deviation is the value term of
//!   the heterogeneity (paper eq. 3).
//! - [`SamplePool`]: per abstract state, a reservoir of concrete samples (state, abstract
//!   action, δ̂, V̂) for flexible refinement (paper eq. 4). Each abstract state visited in the
//!   interval gets a block of `per_leaf` slots from a pool lent by the caller; once a block is
//!   full, reservoir sampling (Vitter's algorithm R, with the caller's generator) keeps a uniform
//!   sample of everything seen. When the pool has no free block, a newly visited state keeps no
//!   samples (counted in [`SamplePool::dropped`]): its flexible split is then skipped.
//! - [`IntervalStates`]: per (concrete state, abstract action) of the interval, the sums of δ̂
//!   and V̂ and the visit count, as the reference's per-interval buffers keep them
//!   (`tderror_buffer_s_absa`): a flexible split then clusters every distinct concrete state of
//!   the interval once, with its mean value ([`crate::agent::ClusterPoints::IntervalStates`]), instead of the
//!   reservoir's samples. A fixed-capacity open-addressing table; a new key that finds the table
//!   at its load limit is dropped and counted ([`IntervalStates::dropped`]).
//! - [`ConcreteMemo`]: the reference's one-step "concrete" Q table Q_c(s, ā), keyed by the state
//!   rounded to 5 decimals, as a fixed-capacity open-addressing table. A state it does not hold
//!   reads as the abstract value Q̄(s̄, ā) (docs/algorithm.md §2). When the probe window of a new key
//!   is full, the oldest-probed slot is overwritten (documented and tested).
//!
//! Standard deviations are population SDs (numpy's `np.std`, ddof = 0).

use crate::math::{self, Value};
use crate::rng::Pcg32;
use crate::space::MAX_STATE_VARS;

/// Running mean and variance (Welford's algorithm), in `f64` for accuracy with large rewards.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Welford {
    n: u32,
    mean: f64,
    m2: f64,
}

impl Welford {
    /// No observation yet.
    pub const EMPTY: Welford = Welford {
        n: 0,
        mean: 0.0,
        m2: 0.0,
    };

    /// Adds an observation (NaN is ignored).
    #[inline]
    pub fn push(&mut self, x: f64) {
        if x.is_nan() {
            return;
        }
        self.n = self.n.saturating_add(1);
        let d = x - self.mean;
        self.mean += d / f64::from(self.n);
        self.m2 += d * (x - self.mean);
    }
    /// Number of observations.
    pub fn count(&self) -> u32 {
        self.n
    }
    /// Mean (0 without observations).
    pub fn mean(&self) -> f64 {
        self.mean
    }
    /// Population variance (0 with fewer than two observations).
    pub fn variance(&self) -> f64 {
        if self.n < 2 {
            0.0
        } else {
            let v = self.m2 / f64::from(self.n);
            if v > 0.0 { v } else { 0.0 }
        }
    }
    /// Population standard deviation.
    pub fn sd(&self) -> f64 {
        math::sqrt(self.variance())
    }
}

/// TD-error statistics per abstract action, indexed by the abstract action's index.
pub struct PairStats<'a> {
    slots: &'a mut [Welford],
}

impl<'a> PairStats<'a> {
    /// Statistics over `slots` (one per APT node of the abstraction; extra slots are unused).
    pub fn new(slots: &'a mut [Welford]) -> Self {
        for s in slots.iter_mut() {
            *s = Welford::EMPTY;
        }
        PairStats { slots }
    }
    /// Records the TD error `delta` of abstract action `action`; an index outside the storage
    /// is ignored.
    #[inline]
    pub fn record(&mut self, action: usize, delta: f64) {
        if let Some(s) = self.slots.get_mut(action) {
            s.push(delta);
        }
    }
    /// The accumulator of `action` (empty for an index outside the storage).
    #[inline]
    pub fn get(&self, action: usize) -> Welford {
        self.slots.get(action).copied().unwrap_or(Welford::EMPTY)
    }
    /// Forgets everything.
    pub fn clear(&mut self) {
        for s in self.slots.iter_mut() {
            *s = Welford::EMPTY;
        }
    }
}

/// Per abstract state: spread of the visited concrete states and dispersion of V̂.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LeafStat {
    /// One accumulator per state variable, over the concrete states visited.
    pub vars: [Welford; MAX_STATE_VARS],
    /// Over the concrete value estimates V̂(s_i) of the primitive steps taken from this state.
    pub v_hat: Welford,
}

impl LeafStat {
    /// Nothing recorded.
    pub const EMPTY: LeafStat = LeafStat {
        vars: [Welford::EMPTY; MAX_STATE_VARS],
        v_hat: Welford::EMPTY,
    };
}

/// [`LeafStat`] per SPA-CAT node, indexed by the node index.
pub struct LeafStats<'a> {
    slots: &'a mut [LeafStat],
}

impl<'a> LeafStats<'a> {
    /// Statistics over `slots` (one per SPA-CAT node).
    pub fn new(slots: &'a mut [LeafStat]) -> Self {
        for s in slots.iter_mut() {
            *s = LeafStat::EMPTY;
        }
        LeafStats { slots }
    }
    /// Records a visit of concrete state `s` in abstract state `leaf`.
    #[inline]
    pub fn record_state(&mut self, leaf: usize, s: &[f32]) {
        if let Some(slot) = self.slots.get_mut(leaf) {
            for (w, &x) in slot.vars.iter_mut().zip(s.iter()) {
                w.push(f64::from(x));
            }
        }
    }
    /// Records a concrete value estimate V̂ in abstract state `leaf`.
    #[inline]
    pub fn record_v_hat(&mut self, leaf: usize, v_hat: f64) {
        if let Some(slot) = self.slots.get_mut(leaf) {
            slot.v_hat.push(v_hat);
        }
    }
    /// The statistics of `leaf` (empty outside the storage).
    pub fn get(&self, leaf: usize) -> LeafStat {
        self.slots.get(leaf).copied().unwrap_or(LeafStat::EMPTY)
    }
    /// Forgets everything.
    pub fn clear(&mut self) {
        for s in self.slots.iter_mut() {
            *s = LeafStat::EMPTY;
        }
    }
}

/// `x` saturated to ±`f32::MAX` (an infinity becomes the limit, NaN zero; a finite value is
/// unchanged): [`Value::from_f32`].
#[inline]
fn saturate(x: f32) -> f32 {
    <f32 as Value>::from_f32(x)
}

/// One concrete sample kept for flexible refinement.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sample {
    /// The concrete state s_i.
    pub state: [f32; MAX_STATE_VARS],
    /// The abstract action taken there (its index).
    pub action: u32,
    /// δ̂(s_i, ā) of paper eq. 2.
    pub delta_hat: f32,
    /// V̂(s_i) of paper eq. 2.
    pub v_hat: f32,
}

impl Sample {
    /// An empty slot.
    pub const EMPTY: Sample = Sample {
        state: [0.0; MAX_STATE_VARS],
        action: 0,
        delta_hat: 0.0,
        v_hat: 0.0,
    };
}

/// Marks a node without a block.
const NO_BLOCK: u32 = u32::MAX;

/// Per-node bookkeeping of the [`SamplePool`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BlockRef {
    block: u32,
    seen: u32,
}

impl BlockRef {
    /// A node without samples.
    pub const EMPTY: BlockRef = BlockRef {
        block: NO_BLOCK,
        seen: 0,
    };
}

/// Reservoirs of concrete samples, one block of `per_leaf` slots per visited abstract state.
pub struct SamplePool<'a> {
    samples: &'a mut [Sample],
    refs: &'a mut [BlockRef],
    per_leaf: usize,
    next_block: usize,
    dropped: u32,
}

impl<'a> SamplePool<'a> {
    /// A pool over `samples`, cut into blocks of `per_leaf`, with one [`BlockRef`] per SPA-CAT
    /// node in `refs`. `per_leaf == 0` keeps nothing.
    pub fn new(samples: &'a mut [Sample], refs: &'a mut [BlockRef], per_leaf: usize) -> Self {
        let mut pool = SamplePool {
            samples,
            refs,
            per_leaf,
            next_block: 0,
            dropped: 0,
        };
        pool.clear();
        pool
    }

    fn blocks(&self) -> usize {
        self.samples.len().checked_div(self.per_leaf).unwrap_or(0)
    }

    /// Offers a sample of abstract state `leaf`; reservoir sampling decides whether it is kept.
    pub fn offer(&mut self, leaf: usize, sample: &Sample, rng: &mut Pcg32) {
        let blocks = self.blocks();
        let next_block = self.next_block;
        let per_leaf = self.per_leaf;
        let Some(r) = self.refs.get_mut(leaf) else {
            return;
        };
        if r.block == NO_BLOCK {
            if next_block >= blocks {
                self.dropped = self.dropped.saturating_add(1);
                return;
            }
            r.block = next_block as u32;
            self.next_block += 1;
        }
        let seen = r.seen as usize;
        r.seen = r.seen.saturating_add(1);
        let slot = if seen < per_leaf {
            Some(seen)
        } else {
            let j = rng.below(r.seen) as usize;
            (j < per_leaf).then_some(j)
        };
        if let Some(j) = slot {
            let idx = r.block as usize * per_leaf + j;
            if let Some(dst) = self.samples.get_mut(idx) {
                *dst = *sample;
                // δ̂ and V̂ of huge rewards can exceed the f32 range: keep them finite.
                dst.delta_hat = saturate(dst.delta_hat);
                dst.v_hat = saturate(dst.v_hat);
            }
        }
    }

    /// The kept samples of `leaf` (empty when it has none).
    pub fn samples(&self, leaf: usize) -> &[Sample] {
        let Some(r) = self.refs.get(leaf) else {
            return &[];
        };
        if r.block == NO_BLOCK {
            return &[];
        }
        let n = (r.seen as usize).min(self.per_leaf);
        let start = r.block as usize * self.per_leaf;
        self.samples.get(start..start + n).unwrap_or(&[])
    }

    /// How many samples were offered to `leaf` in this interval.
    pub fn seen(&self, leaf: usize) -> u32 {
        self.refs.get(leaf).map_or(0, |r| r.seen)
    }

    /// Samples refused because the pool had no free block.
    pub fn dropped(&self) -> u32 {
        self.dropped
    }

    /// Forgets everything (the sample slots are not wiped, only released).
    pub fn clear(&mut self) {
        for r in self.refs.iter_mut() {
            *r = BlockRef::EMPTY;
        }
        self.next_block = 0;
        self.dropped = 0;
    }
}

/// One entry of the [`ConcreteMemo`].
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct MemoSlot {
    key: u64,
    action: u32,
    used: bool,
    q: f32,
}

impl MemoSlot {
    /// An unused slot.
    pub const EMPTY: MemoSlot = MemoSlot {
        key: 0,
        action: 0,
        used: false,
        q: 0.0,
    };
}

/// How many slots a lookup probes.
const PROBES: usize = 8;

/// The concrete one-step Q memo Q_c(s, ā), keyed by the state rounded to 5 decimals.
///
/// Keys are 64-bit hashes of the rounded state: two different rounded states that share a hash
/// (probability about n²/2⁶⁵) would share an entry.
pub struct ConcreteMemo<'a> {
    slots: &'a mut [MemoSlot],
}

/// The memo key of a concrete state: FNV-1a over the state rounded to 5 decimals.
pub fn state_key(s: &[f32]) -> u64 {
    let mut h = crate::rng::FNV_OFFSET;
    for &x in s {
        let q = math::round(f64::from(x) * 1e5) as i64;
        h = crate::rng::fnv1a(h, &q.to_le_bytes());
    }
    crate::rng::splitmix64(h)
}

/// The home slot of (state key, action) in an open-addressing table of `n` slots (the memo's
/// and the interval-state table's).
fn home_slot(key: u64, action: u32, n: usize) -> usize {
    let h = crate::rng::splitmix64(key ^ u64::from(action).wrapping_mul(0x9E37_79B9_7F4A_7C15));
    (h % n.max(1) as u64) as usize
}

impl<'a> ConcreteMemo<'a> {
    /// A memo over `slots` (zero slots: every lookup falls back).
    pub fn new(slots: &'a mut [MemoSlot]) -> Self {
        for s in slots.iter_mut() {
            *s = MemoSlot::EMPTY;
        }
        ConcreteMemo { slots }
    }

    /// A memo over slots that already hold entries (restoring saved learning state: the memo
    /// persists across refinement intervals, so a resumed run needs it as it was, in slots of
    /// the same count, since an entry's position depends on it). Any content is safe.
    pub fn from_slots(slots: &'a mut [MemoSlot]) -> Self {
        ConcreteMemo { slots }
    }

    /// Every slot, used or not (to save the memo).
    pub fn slots(&self) -> &[MemoSlot] {
        self.slots
    }

    fn home(&self, key: u64, action: u32) -> usize {
        home_slot(key, action, self.slots.len())
    }

    /// Q_c of (state key, abstract action), if held.
    pub fn get(&self, key: u64, action: u32) -> Option<f32> {
        let n = self.slots.len();
        if n == 0 {
            return None;
        }
        let home = self.home(key, action);
        for p in 0..PROBES.min(n) {
            let s = self.slots.get((home + p) % n)?;
            if !s.used {
                return None;
            }
            if s.key == key && s.action == action {
                return Some(s.q);
            }
        }
        None
    }

    /// Sets Q_c of (state key, abstract action). When the probe window holds other keys only,
    /// the slot at the home position is overwritten.
    pub fn set(&mut self, key: u64, action: u32, q: f32) {
        // An estimate beyond the f32 range (huge rewards) is kept at the range's limit.
        let q = saturate(q);
        let n = self.slots.len();
        if n == 0 {
            return;
        }
        let home = self.home(key, action);
        let mut target = home;
        for p in 0..PROBES.min(n) {
            let i = (home + p) % n;
            match self.slots.get(i) {
                Some(s) if !s.used || (s.key == key && s.action == action) => {
                    target = i;
                    break;
                }
                _ => {}
            }
        }
        if let Some(s) = self.slots.get_mut(target) {
            *s = MemoSlot {
                key,
                action,
                used: true,
                q,
            };
        }
    }

    /// Makes this memo a copy of `other` (slot by slot, as far as both reach; slots beyond
    /// `other`'s are emptied). With equally many slots every entry is found at the same place.
    pub fn copy_from(&mut self, other: &ConcreteMemo<'_>) {
        for (i, d) in self.slots.iter_mut().enumerate() {
            *d = other.slots.get(i).copied().unwrap_or(MemoSlot::EMPTY);
        }
    }

    /// Number of used slots.
    pub fn len(&self) -> usize {
        self.slots.iter().filter(|s| s.used).count()
    }

    /// `true` when no slot is used.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// One primitive step of the reference's concrete Q table (the agent's
/// [`ConcreteQ::Frozen`](crate::agent::ConcreteQ::Frozen)): `estimate_concrete_qvalue` updates
/// the live entry, `Q_c ← Q_c + α·(r + γ·boot_live − Q_c)`, and `add_measure_to_concrete_tderror`
/// returns the TD error against the frozen copy, `δ̂ = r + γ·boot_frozen − Q_c,frozen`. A missing
/// entry reads as 0 in both (the reference's initial value). `boot_live` and `boot_frozen` are
/// the largest abstract Q value of the next abstract state in the live and the frozen table (0
/// on a terminal step). Returns `(Q_c,frozen, δ̂)`.
#[allow(clippy::too_many_arguments)]
pub fn reference_concrete_step(
    live: &mut ConcreteMemo<'_>,
    frozen: &ConcreteMemo<'_>,
    key: u64,
    action: u32,
    r: f64,
    boot_live: f64,
    boot_frozen: f64,
    alpha: f64,
    gamma: f64,
) -> (f64, f64) {
    let q = live.get(key, action).map_or(0.0, f64::from);
    live.set(
        key,
        action,
        (q + alpha * (r + gamma * boot_live - q)) as f32,
    );
    let qf = frozen.get(key, action).map_or(0.0, f64::from);
    (qf, r + gamma * boot_frozen - qf)
}

/// One distinct (concrete state, abstract action) of the current interval in [`IntervalStates`].
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct StatePoint {
    /// [`state_key`] of the state (with `action`, the table's key).
    pub key: u64,
    /// The concrete state (the first visit's values).
    pub state: [f32; MAX_STATE_VARS],
    /// The abstract action's slot.
    pub action: u32,
    /// The abstract state (SPA-CAT leaf index) the state was in.
    pub leaf: u16,
    /// Visits in the interval (0: an empty slot).
    pub count: u32,
    /// Sum of δ̂ over the visits.
    pub sum_delta: f64,
    /// Sum of V̂ over the visits.
    pub sum_v: f64,
}

impl StatePoint {
    /// An empty slot.
    pub const EMPTY: StatePoint = StatePoint {
        key: 0,
        state: [0.0; MAX_STATE_VARS],
        action: 0,
        leaf: 0,
        count: 0,
        sum_delta: 0.0,
        sum_v: 0.0,
    };

    /// Mean δ̂ over the visits.
    pub fn mean_delta(&self) -> f64 {
        self.sum_delta / f64::from(self.count.max(1))
    }

    /// Mean V̂ over the visits.
    pub fn mean_v(&self) -> f64 {
        self.sum_v / f64::from(self.count.max(1))
    }
}

/// The distinct (concrete state, abstract action) pairs of one refinement interval with their
/// δ̂ and V̂ sums, in caller-provided slots (open addressing, linear probing).
///
/// The table is filled to at most 7/8 of its slots, so every probe ends at an empty slot; a new
/// key beyond that is dropped and counted. Cleared at every refinement.
pub struct IntervalStates<'a> {
    slots: &'a mut [StatePoint],
    used: usize,
    dropped: u32,
}

impl<'a> IntervalStates<'a> {
    /// A table over `slots`, emptied (zero slots: every record is dropped).
    pub fn new(slots: &'a mut [StatePoint]) -> Self {
        for s in slots.iter_mut() {
            *s = StatePoint::EMPTY;
        }
        IntervalStates {
            slots,
            used: 0,
            dropped: 0,
        }
    }

    /// The most entries the table takes (7/8 of its slots).
    pub fn limit(&self) -> usize {
        self.slots.len() - self.slots.len() / 8
    }

    fn home(&self, key: u64, action: u32) -> usize {
        home_slot(key, action, self.slots.len())
    }

    /// Adds one visit of `state` (key [`state_key`]) under `action` in `leaf`, with its δ̂ and
    /// V̂. A pair not held yet takes a new slot (its `state` is kept), or is dropped when the
    /// table is at its [`limit`](Self::limit).
    pub fn record(&mut self, state: &[f32], key: u64, action: u32, leaf: u16, delta: f64, v: f64) {
        let n = self.slots.len();
        if n == 0 {
            self.dropped = self.dropped.saturating_add(1);
            return;
        }
        let mut i = self.home(key, action);
        for _ in 0..n {
            let full = self.used >= self.limit();
            let Some(slot) = self.slots.get_mut(i) else {
                break;
            };
            if slot.count == 0 {
                if full {
                    break;
                }
                let mut st = [0.0f32; MAX_STATE_VARS];
                for (d, &x) in st.iter_mut().zip(state.iter()) {
                    *d = x;
                }
                *slot = StatePoint {
                    key,
                    state: st,
                    action,
                    leaf,
                    count: 1,
                    sum_delta: delta,
                    sum_v: v,
                };
                self.used += 1;
                return;
            }
            if slot.key == key && slot.action == action && slot.leaf == leaf {
                slot.count = slot.count.saturating_add(1);
                slot.sum_delta += delta;
                slot.sum_v += v;
                return;
            }
            i = if i + 1 == n { 0 } else { i + 1 };
        }
        self.dropped = self.dropped.saturating_add(1);
    }

    /// The held pairs, in slot order.
    pub fn points(&self) -> impl Iterator<Item = &StatePoint> {
        self.slots.iter().filter(|p| p.count > 0)
    }

    /// Distinct pairs held.
    pub fn len(&self) -> usize {
        self.used
    }

    /// `true` when nothing is held.
    pub fn is_empty(&self) -> bool {
        self.used == 0
    }

    /// Visits of new pairs dropped since the last [`clear`](Self::clear) because the table was
    /// full.
    pub fn dropped(&self) -> u32 {
        self.dropped
    }

    /// Forgets everything (the start of an interval).
    pub fn clear(&mut self) {
        if self.used > 0 || self.dropped > 0 {
            for s in self.slots.iter_mut() {
                *s = StatePoint::EMPTY;
            }
        }
        self.used = 0;
        self.dropped = 0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::vec;

    #[test]
    fn welford_matches_two_pass() {
        let xs = [3.0, -1.0, 4.0, 1.0, -5.0, 9.0, 2.0, 6.0];
        let mut w = Welford::EMPTY;
        for &x in &xs {
            w.push(x);
        }
        let mean = xs.iter().sum::<f64>() / xs.len() as f64;
        let var = xs.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / xs.len() as f64;
        assert!((w.mean() - mean).abs() < 1e-12);
        assert!((w.variance() - var).abs() < 1e-12);
        assert_eq!(w.count(), 8);
        let mut one = Welford::EMPTY;
        one.push(5.0);
        one.push(f64::NAN);
        assert_eq!(one.count(), 1);
        assert_eq!(one.sd(), 0.0);
    }

    #[test]
    fn reservoir_is_bounded_and_uniform() {
        let mut samples = vec![Sample::EMPTY; 4 * 10];
        let mut refs = vec![BlockRef::EMPTY; 8];
        let mut pool = SamplePool::new(&mut samples, &mut refs, 10);
        let mut rng = Pcg32::new(1, 2);
        // Leaf 3 sees 1000 samples numbered by their action; the kept ones are spread out.
        let mut kept_hist = [0u32; 10];
        for trial in 0..200 {
            pool.clear();
            for i in 0..1000u32 {
                let s = Sample {
                    action: i,
                    ..Sample::EMPTY
                };
                pool.offer(3, &s, &mut rng);
            }
            assert_eq!(pool.samples(3).len(), 10);
            assert_eq!(pool.seen(3), 1000);
            for s in pool.samples(3) {
                kept_hist[(s.action / 100) as usize] += 1;
            }
            let _ = trial;
        }
        // 2000 kept samples over 10 deciles: each decile near 200.
        for c in kept_hist {
            assert!((140..260).contains(&c), "{kept_hist:?}");
        }
    }

    #[test]
    fn pool_out_of_blocks_drops_and_counts() {
        let mut samples = vec![Sample::EMPTY; 2 * 3];
        let mut refs = vec![BlockRef::EMPTY; 5];
        let mut pool = SamplePool::new(&mut samples, &mut refs, 3);
        let mut rng = Pcg32::new(1, 2);
        for leaf in 0..5 {
            pool.offer(leaf, &Sample::EMPTY, &mut rng);
        }
        assert_eq!(pool.samples(0).len(), 1);
        assert_eq!(pool.samples(1).len(), 1);
        assert_eq!(pool.samples(2).len(), 0);
        assert_eq!(pool.dropped(), 3);
        pool.offer(99, &Sample::EMPTY, &mut rng); // outside: ignored
        let mut none: [Sample; 0] = [];
        let mut refs0 = [BlockRef::EMPTY; 2];
        let mut empty = SamplePool::new(&mut none, &mut refs0, 0);
        empty.offer(0, &Sample::EMPTY, &mut rng);
        assert!(empty.samples(0).is_empty());
    }

    #[test]
    fn memo_set_get_and_full_window() {
        let mut slots = vec![MemoSlot::EMPTY; 16];
        let mut memo = ConcreteMemo::new(&mut slots);
        let k1 = state_key(&[0.2, 0.9, 0.0, 0.0]);
        let k2 = state_key(&[0.2, 0.9, 0.0, 0.000_001]); // same after rounding
        assert_eq!(k1, k2);
        assert_eq!(memo.get(k1, 3), None);
        memo.set(k1, 3, 1.5);
        assert_eq!(memo.get(k1, 3), Some(1.5));
        assert_eq!(memo.get(k1, 4), None);
        memo.set(k1, 3, 2.5);
        assert_eq!(memo.get(k1, 3), Some(2.5));
        assert_eq!(memo.len(), 1);
        // Fill far beyond capacity: never more than 16 used, never a panic.
        for i in 0..1000u32 {
            memo.set(u64::from(i) * 7919, i, i as f32);
        }
        assert!(memo.len() <= 16);
        let mut none: [MemoSlot; 0] = [];
        let mut zero = ConcreteMemo::new(&mut none);
        zero.set(1, 1, 1.0);
        assert_eq!(zero.get(1, 1), None);
    }

    #[test]
    fn interval_states_average_each_distinct_pair_and_refuse_beyond_the_limit() {
        let mut slots = vec![StatePoint::EMPTY; 16];
        let mut t = IntervalStates::new(&mut slots);
        assert_eq!(t.limit(), 14);
        let (a, b) = ([0.25f32, 0.5], [0.75f32, 0.5]);
        let (ka, kb) = (state_key(&a), state_key(&b));
        // State a visited three times under action 1 (δ̂ 1, 2, 6), once under action 2; b once.
        t.record(&a, ka, 1, 7, 1.0, 10.0);
        t.record(&a, ka, 1, 7, 2.0, 20.0);
        t.record(&a, ka, 2, 7, -4.0, 0.0);
        t.record(&b, kb, 1, 7, 3.0, 30.0);
        t.record(&a, ka, 1, 7, 6.0, 30.0);
        assert_eq!(t.len(), 3);
        let pa1 = t
            .points()
            .find(|p| p.key == ka && p.action == 1)
            .copied()
            .unwrap();
        assert_eq!(pa1.count, 3);
        assert_eq!(pa1.mean_delta(), 3.0);
        assert_eq!(pa1.mean_v(), 20.0);
        assert_eq!(&pa1.state[..2], &a);
        assert!(pa1.state[2..].iter().all(|&x| x == 0.0));
        let pa2 = t
            .points()
            .find(|p| p.key == ka && p.action == 2)
            .copied()
            .unwrap();
        assert_eq!((pa2.count, pa2.mean_delta()), (1, -4.0));
        // The same state in another leaf (after a split) is another pair.
        t.record(&a, ka, 1, 8, 5.0, 0.0);
        assert_eq!(t.len(), 4);
        // Fill up: 14 pairs held at most, the rest dropped and counted, never a panic; a held
        // pair still accumulates at the limit.
        for i in 0..100u32 {
            let s = [i as f32, 0.0];
            t.record(&s, state_key(&s), 9, 0, 1.0, 1.0);
        }
        assert_eq!(t.len(), 14);
        assert_eq!(t.dropped(), 100 - 10);
        t.record(&a, ka, 1, 7, 0.0, 0.0);
        let pa1 = t
            .points()
            .find(|p| p.key == ka && p.action == 1 && p.leaf == 7)
            .copied()
            .unwrap();
        assert_eq!(pa1.count, 4);
        assert_eq!(t.points().count(), 14);
        t.clear();
        assert!(t.is_empty());
        assert_eq!((t.points().count(), t.dropped()), (0, 0));
        // Zero slots: every visit is dropped.
        let mut none: [StatePoint; 0] = [];
        let mut zero = IntervalStates::new(&mut none);
        zero.record(&a, ka, 1, 0, 1.0, 1.0);
        assert_eq!((zero.len(), zero.dropped()), (0, 1));
    }
}
