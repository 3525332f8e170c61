//! TD(λ) with accumulating traces in a fixed-capacity trace set.
//!
//! On an abstract transition (s̄, ā, R̄, s̄') (docs/algorithm.md §2; paper Alg. 1; reference
//! `AbstractTDlambdaAgent.update_qvalue`):
//!
//! 1. δ = R̄ + γ·max_ā' Q(s̄', ā') − Q(s̄, ā), or δ = R̄ − Q(s̄, ā) on a terminal step
//!    ([`td_error`]);
//! 2. e(s̄, ā) += 1 (accumulating trace, [`Traces::visit`]);
//! 3. Q(x) += α·δ·e(x) for every traced pair x, then e(x) *= γ·λ ([`Traces::update`]).
//!
//! Traces are cleared at the start of each episode ([`Traces::clear`]) and not cut on
//! exploratory actions. Pairs are [`ActionId`]s (an abstract action names its state).
//!
//! **Bounded memory.** The set holds at most `entries.len()` traced pairs. A trace that decays
//! to `≤ threshold` is dropped (recommended: [`F32_THRESHOLD`] = 1e-4 for `f32`, zero for
//! [`crate::math::Fix`], where a trace decays to exactly zero; with λ = 0 every trace is dropped
//! after its update, so one slot suffices). When the set is full and a new pair is visited,
//! the entry with the **smallest trace** (the first such in storage order) is evicted: its
//! remaining credit is lost, which is the least damaging choice because it is the pair the next
//! updates would have moved least. Arithmetic is [`Value`]'s, saturating for `Fix`.
//!
//! RAM cost (checked by a unit test): one [`TraceEntry`] is **8 bytes** (`f32` and `Fix`). With
//! γλ = 0.099 (Office) a trace falls below 1e-4 after 4 updates, so 16 slots is plenty; Pinball's
//! γλ = 0.0999 likewise.

use crate::apt::ActionId;
use crate::math::Value;
use crate::tree::{Arena, NewError};

/// Recommended drop threshold of `f32` traces.
pub const F32_THRESHOLD: f32 = 1e-4;

/// One traced pair: an abstract action (of one abstract state) and its eligibility.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct TraceEntry<V> {
    /// The (state, action) pair.
    pub action: ActionId,
    /// Its eligibility e.
    pub e: V,
}

impl<V: Value> TraceEntry<V> {
    /// An unused slot.
    pub const EMPTY: TraceEntry<V> = TraceEntry {
        action: ActionId::NONE,
        e: V::ZERO,
    };
}

/// The TD error δ (docs/algorithm.md §2): `reward + γ·max_next − q_sa`, or `reward − q_sa` when
/// `terminal` (the target is R̄ on a terminal step).
#[inline]
pub fn td_error<V: Value>(reward: V, gamma: V, max_next: V, q_sa: V, terminal: bool) -> V {
    let target = if terminal {
        reward
    } else {
        reward.add(gamma.mul(max_next))
    };
    target.sub(q_sa)
}

/// A fixed-capacity set of accumulating eligibility traces.
#[derive(Debug)]
pub struct Traces<'a, V> {
    entries: &'a mut [TraceEntry<V>],
    len: usize,
    threshold: V,
}

impl<'a, V: Value> Traces<'a, V> {
    /// An empty trace set over `entries`; traces `≤ threshold` are dropped after a decay.
    ///
    /// # Errors
    /// [`NewError::TooSmall`]`(Traces)` when `entries` is empty.
    pub fn new(entries: &'a mut [TraceEntry<V>], threshold: V) -> Result<Self, NewError> {
        if entries.is_empty() {
            return Err(NewError::TooSmall(Arena::Traces));
        }
        Ok(Traces {
            entries,
            len: 0,
            threshold,
        })
    }

    /// Forgets every trace (start of an episode).
    pub fn clear(&mut self) {
        self.len = 0;
    }
    /// Number of traced pairs.
    pub fn len(&self) -> usize {
        self.len
    }
    /// `true` when nothing is traced.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
    /// Number of slots.
    pub fn capacity(&self) -> usize {
        self.entries.len()
    }
    /// `true` when every slot is used.
    pub fn is_full(&self) -> bool {
        self.len >= self.entries.len()
    }
    /// The drop threshold.
    pub fn threshold(&self) -> V {
        self.threshold
    }
    /// The traced pairs.
    pub fn entries(&self) -> &[TraceEntry<V>] {
        self.entries.get(..self.len).unwrap_or_default()
    }
    /// The trace of `a` (0 if not traced).
    pub fn trace(&self, a: ActionId) -> V {
        self.entries()
            .iter()
            .find(|t| t.action == a)
            .map_or(V::ZERO, |t| t.e)
    }

    /// e(a) += 1 (accumulating trace). When `a` is new and the set is full, the entry with the
    /// smallest trace is replaced; its pair is returned.
    pub fn visit(&mut self, a: ActionId) -> Option<ActionId> {
        let len = self.len;
        if let Some(t) = self
            .entries
            .get_mut(..len)
            .unwrap_or_default()
            .iter_mut()
            .find(|t| t.action == a)
        {
            t.e = t.e.add(V::ONE);
            return None;
        }
        if let Some(slot) = self.entries.get_mut(len) {
            *slot = TraceEntry {
                action: a,
                e: V::ONE,
            };
            self.len = len + 1;
            return None;
        }
        let used = self.entries.get_mut(..len).unwrap_or_default();
        // Full: evict the smallest trace (first on ties).
        let mut victim = 0usize;
        for (i, t) in used.iter().enumerate() {
            if let Some(v) = used.get(victim)
                && t.e < v.e
            {
                victim = i;
            }
        }
        let slot = used.get_mut(victim)?;
        let evicted = slot.action;
        *slot = TraceEntry {
            action: a,
            e: V::ONE,
        };
        Some(evicted)
    }

    /// Q(x) += α·δ·e(x) for every traced x (ids past `q` are skipped), then e(x) *= γλ; traces
    /// that fall to `≤ threshold` are dropped (docs/algorithm.md §2).
    pub fn update(&mut self, q: &mut [V], delta: V, alpha: V, gamma_lambda: V) {
        let ad = alpha.mul(delta);
        self.update_with(q, gamma_lambda, |_, e| ad.mul(e));
    }

    /// One TD(λ) step on a traced pair with a step size per traced pair
    /// ([`crate::agent::AgentConfig::alpha_visits`]): [`Traces::visit`]`(a)`, then
    /// Q(x) += min(step(x)·e(x), 1)·δ for every traced x (ids past `q` are skipped) and
    /// e(x) *= γλ, dropping traces as [`Traces::update`] does. The cap at 1 keeps an
    /// accumulating trace from moving a value past its target. Returns the evicted pair, if
    /// any.
    pub fn step_each(
        &mut self,
        q: &mut [V],
        a: ActionId,
        delta: V,
        gamma_lambda: V,
        mut step: impl FnMut(ActionId) -> V,
    ) -> Option<ActionId> {
        let evicted = self.visit(a);
        self.update_with(q, gamma_lambda, |x, e| {
            let se = step(x).mul(e);
            let se = if se > V::ONE { V::ONE } else { se };
            se.mul(delta)
        });
        evicted
    }

    /// Q(x) += change(x, e(x)) for every traced x (ids past `q` are skipped), then e(x) *= γλ;
    /// traces that fall to `≤ threshold` are dropped.
    fn update_with(
        &mut self,
        q: &mut [V],
        gamma_lambda: V,
        mut change: impl FnMut(ActionId, V) -> V,
    ) {
        let mut i = 0;
        while i < self.len {
            let Some(t) = self.entries.get_mut(i) else {
                break;
            };
            if let Some(v) = q.get_mut(t.action.index()) {
                *v = v.add(change(t.action, t.e));
            }
            t.e = t.e.mul(gamma_lambda);
            if t.e <= self.threshold {
                // Swap-remove: deterministic, order of the rest is irrelevant to the update.
                let last = self.len - 1;
                self.entries.swap(i, last);
                self.len = last;
            } else {
                i += 1;
            }
        }
    }

    /// One TD(λ) step on a traced pair: [`Traces::visit`]`(a)` then [`Traces::update`]. Returns
    /// the evicted pair, if any.
    pub fn step(
        &mut self,
        q: &mut [V],
        a: ActionId,
        delta: V,
        alpha: V,
        gamma_lambda: V,
    ) -> Option<ActionId> {
        let evicted = self.visit(a);
        self.update(q, delta, alpha, gamma_lambda);
        evicted
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::Fix;

    #[test]
    fn step_each_gives_every_traced_pair_its_own_capped_step() {
        let mut slots = [TraceEntry::<f32>::EMPTY; 4];
        let mut tr = Traces::new(&mut slots, 0.001).unwrap();
        let mut q = [0.0f32; 3];
        let (a, b) = (ActionId(0), ActionId(1));
        // Pair a: step 0.5; pair b: step 0.25; γλ = 0.5.
        let step = |x: ActionId| if x == a { 0.5 } else { 0.25 };
        tr.step_each(&mut q, a, 2.0, 0.5, step);
        assert_eq!(q, [1.0, 0.0, 0.0]); // 0.5 · 1 · 2
        tr.step_each(&mut q, b, 4.0, 0.5, step);
        // a: e = 0.5, 0.5 · 0.5 · 4 = 1; b: e = 1, 0.25 · 1 · 4 = 1.
        assert_eq!(q, [2.0, 1.0, 0.0]);
        // a again with step 1: e(a) = 0.25 + 1 = 1.25, capped at step·e = 1: Q(a) moves by δ
        // exactly, not past it; b (e 0.5, step 0.25) by 0.125·δ.
        tr.step_each(&mut q, a, 8.0, 0.5, |x| if x == a { 1.0 } else { 0.25 });
        assert_eq!(q, [10.0, 2.0, 0.0]);
        // With one step for all and no cap reached, it is `step` (up to the order of the
        // products: one rounding).
        let mut s1 = [TraceEntry::<f32>::EMPTY; 4];
        let mut s2 = [TraceEntry::<f32>::EMPTY; 4];
        let (mut t1, mut t2) = (
            Traces::new(&mut s1, 0.001).unwrap(),
            Traces::new(&mut s2, 0.001).unwrap(),
        );
        let (mut q1, mut q2) = ([0.0f32; 3], [0.0f32; 3]);
        for (k, d) in [(0u32, 1.0f32), (1, -2.0), (0, 0.5), (2, 3.0)] {
            t1.step(&mut q1, ActionId(k), d, 0.1, 0.9);
            t2.step_each(&mut q2, ActionId(k), d, 0.9, |_| 0.1);
        }
        for (x, y) in q1.iter().zip(&q2) {
            assert!((x - y).abs() <= 1e-6 * x.abs().max(1.0), "{q1:?} {q2:?}");
        }
    }

    #[test]
    fn sizes() {
        assert_eq!(core::mem::size_of::<TraceEntry<f32>>(), 8);
        assert_eq!(core::mem::size_of::<TraceEntry<Fix>>(), 8);
    }

    #[test]
    fn zero_capacity() {
        let mut none: [TraceEntry<f32>; 0] = [];
        assert_eq!(
            Traces::new(&mut none, 0.0).err(),
            Some(NewError::TooSmall(Arena::Traces))
        );
    }

    #[test]
    fn accumulate_decay_drop() {
        let mut buf = [TraceEntry::<f32>::EMPTY; 4];
        let mut t = Traces::new(&mut buf, F32_THRESHOLD).unwrap();
        let mut q = [0.0f32; 8];
        t.visit(ActionId(2));
        t.visit(ActionId(2));
        assert_eq!(t.trace(ActionId(2)), 2.0);
        t.update(&mut q, 1.0, 0.5, 0.1);
        assert_eq!(q[2], 1.0);
        assert!((t.trace(ActionId(2)) - 0.2).abs() < 1e-7);
        // 0.2 → 0.02 → 0.002 → 0.0002 → 0.00002 (dropped).
        for _ in 0..3 {
            t.update(&mut q, 0.0, 0.5, 0.1);
        }
        assert_eq!(t.len(), 1);
        t.update(&mut q, 0.0, 0.5, 0.1);
        assert!(t.is_empty());
        // Foreign id past q: skipped, no panic.
        t.step(&mut q, ActionId(99), 1.0, 1.0, 0.0);
        assert!(t.is_empty());
    }

    #[test]
    fn full_set_evicts_smallest() {
        let mut buf = [TraceEntry::<Fix>::EMPTY; 3];
        let mut t = Traces::new(&mut buf, Fix::ZERO).unwrap();
        let mut q = [Fix::ZERO; 8];
        let half = Fix::from_num(0.5);
        t.step(&mut q, ActionId(0), Fix::ZERO, half, half); // e0 = 0.5
        t.step(&mut q, ActionId(1), Fix::ZERO, half, half); // e0 = 0.25, e1 = 0.5
        t.step(&mut q, ActionId(2), Fix::ZERO, half, half); // 0.125, 0.25, 0.5
        assert!(t.is_full());
        assert_eq!(t.visit(ActionId(3)), Some(ActionId(0)));
        assert_eq!(t.trace(ActionId(0)), Fix::ZERO);
        assert_eq!(t.trace(ActionId(3)), Fix::ONE);
        assert_eq!(t.visit(ActionId(1)), None);
        assert_eq!(t.trace(ActionId(1)), Fix::from_num(1.25));
        t.clear();
        assert!(t.is_empty());
    }

    #[test]
    fn fixed_point_saturates() {
        let mut buf = [TraceEntry::<Fix>::EMPTY; 2];
        let mut t = Traces::new(&mut buf, Fix::ZERO).unwrap();
        let mut q = [Fix::from_num(30_000)];
        t.step(
            &mut q,
            ActionId(0),
            Fix::from_num(20_000),
            Fix::ONE,
            Fix::ZERO,
        );
        assert_eq!(q[0], Fix::MAX);
        assert!(t.is_empty());
        let d = td_error(
            Fix::from_num(1),
            Fix::from_num(0.5),
            Fix::from_num(4),
            Fix::from_num(2),
            false,
        );
        assert_eq!(d, Fix::from_num(1));
        let d = td_error(1.0f32, 0.5, 4.0, 2.0, true);
        assert_eq!(d, -1.0);
    }
}
