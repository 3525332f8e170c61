//! The three reference-compatibility switches of flexible refinement against fixtures made by
//! running the reference Python code (`tests/fixtures/README.md` says how):
//!
//! - the reference's threshold loop (`ThresholdSchedule::REFERENCE`) gives the reference's Ward
//!   partition, and the exact cut gives the cluster count scipy's heights give it;
//! - `merge_close_clusters` returns exactly the labels of the reference's `merge_clusters`;
//! - `reference_concrete_step` over a frozen copy of the memo gives the reference's buffered δ̂
//!   and its live concrete Q value after every step.

use std::collections::BTreeMap;

use pearl_core::cluster::{
    ClusterScratch, MERGE_THRESHOLD, MergeStep, ThresholdSchedule, cluster_values,
    effective_max_clusters, merge_close_clusters,
};
use pearl_core::stats::{ConcreteMemo, MemoSlot, reference_concrete_step, state_key};

const CLUSTERS: &str = include_str!("fixtures/reference_clusters.csv");
const FROZEN: &str = include_str!("fixtures/reference_frozen_q.csv");

/// The CSV's rows as fields (no quoting in these files: fields hold no commas).
fn rows(text: &str) -> Vec<Vec<&str>> {
    text.lines()
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect()
}

fn numbers<T: std::str::FromStr>(field: &str) -> Vec<T>
where
    T::Err: std::fmt::Debug,
{
    field.split(' ').map(|x| x.parse().unwrap()).collect()
}

/// Whether two labelings describe the same partition.
fn same_partition(a: &[u32], b: &[u32]) -> bool {
    let mut ab = BTreeMap::new();
    let mut ba = BTreeMap::new();
    a.iter()
        .zip(b)
        .all(|(x, y)| *ab.entry(*x).or_insert(*y) == *y && *ba.entry(*y).or_insert(*x) == *x)
}

fn cut(values: &[f32], max_clusters: usize, schedule: &ThresholdSchedule) -> (usize, Vec<u32>) {
    let n = values.len();
    let mut scratch = vec![ClusterScratch::<1>::EMPTY; n];
    let mut steps = vec![MergeStep::EMPTY; n];
    let mut labels = vec![0u32; n];
    let c = cluster_values(
        values,
        max_clusters,
        schedule,
        &mut scratch,
        &mut steps,
        &mut labels,
    )
    .unwrap();
    (c.n_clusters, labels)
}

#[test]
fn reference_threshold_loop_gives_the_reference_partition() {
    let cases = rows(CLUSTERS);
    assert_eq!(cases.len(), 40);
    let mut differs_from_exact = 0;
    for r in &cases {
        let (max_clusters, values): (usize, Vec<f32>) = (r[2].parse().unwrap(), numbers(r[3]));
        let ward: Vec<u32> = numbers(r[4]);
        let exact_expected: usize = r[6].parse().unwrap();
        let (k, labels) = cut(&values, max_clusters, &ThresholdSchedule::REFERENCE);
        assert!(
            same_partition(&labels, &ward),
            "case {}: pearl {labels:?} vs reference {ward:?}",
            r[0]
        );
        let ref_k = ward.iter().collect::<std::collections::BTreeSet<_>>().len();
        assert_eq!(k, ref_k, "case {}", r[0]);
        let (k_exact, _) = cut(&values, max_clusters, &ThresholdSchedule::EXACT);
        assert_eq!(k_exact, exact_expected, "case {}: exact cut", r[0]);
        if k_exact != ref_k {
            differs_from_exact += 1;
        }
    }
    // The fixture holds cases where the switch matters: the loop overshoots to fewer clusters.
    assert!(differs_from_exact >= 2, "{differs_from_exact}");
}

#[test]
fn merge_close_clusters_equals_the_reference() {
    let mut changed = 0;
    for r in rows(CLUSTERS) {
        let n: usize = r[1].parse().unwrap();
        let max_clusters: usize = r[2].parse().unwrap();
        let values: Vec<f32> = numbers(r[3]);
        let mut labels: Vec<u32> = numbers(r[4]);
        let expected: Vec<u32> = numbers(r[5]);
        let before = labels.clone();
        let k = merge_close_clusters(
            &values,
            &mut labels,
            MERGE_THRESHOLD,
            effective_max_clusters(n, max_clusters),
        )
        .unwrap();
        assert_eq!(labels, expected, "case {}", r[0]);
        assert_eq!(
            k,
            expected
                .iter()
                .collect::<std::collections::BTreeSet<_>>()
                .len()
        );
        if labels != before {
            changed += 1;
        }
    }
    assert!(changed >= 5, "the fixture exercises merging: {changed}");
}

#[test]
fn merge_close_clusters_handles_edges() {
    // Two far clusters stay; a close third joins its neighbour (smaller label kept).
    let values = [0.0f32, 0.02, 1.0, 0.98, 0.05];
    let mut labels = [0u32, 0, 1, 1, 2];
    assert_eq!(
        merge_close_clusters(&values, &mut labels, 0.1, 8).unwrap(),
        2
    );
    assert_eq!(labels, [0, 0, 1, 1, 0]);
    // Above the cap, far clusters merge too (the closest pair first).
    let values = [0.0f32, 0.5, 1.0];
    let mut labels = [0u32, 1, 2];
    assert_eq!(
        merge_close_clusters(&values, &mut labels, 0.1, 2).unwrap(),
        2
    );
    assert_eq!(labels, [0, 0, 1]);
    // Bad input is an error and leaves the labels alone.
    let mut labels = [0u32, 300, 1];
    assert!(merge_close_clusters(&values, &mut labels, 0.1, 2).is_err());
    assert_eq!(labels, [0, 300, 1]);
    let mut short = [0u32];
    assert!(merge_close_clusters(&values, &mut short, 0.1, 2).is_err());
    let mut none: [u32; 0] = [];
    assert_eq!(merge_close_clusters(&[], &mut none, 0.1, 2).unwrap(), 0);
}

#[test]
fn frozen_concrete_q_equals_the_reference() {
    let mut live_slots = vec![MemoSlot::EMPTY; 256];
    let mut frozen_slots = vec![MemoSlot::EMPTY; 256];
    let mut live = ConcreteMemo::new(&mut live_slots);
    let mut frozen = ConcreteMemo::new(&mut frozen_slots);
    let (alpha, gamma) = (0.1, 0.99);
    let mut interval = None;
    let mut differs_from_live = 0;
    let rows = rows(FROZEN);
    assert_eq!(rows.len(), 180);
    for r in rows {
        let f = |i: usize| -> f64 { r[i].parse().unwrap() };
        let this: u32 = r[0].parse().unwrap();
        if interval != Some(this) {
            // freeze_qtable_for_tderror_computation at the interval's start.
            frozen.copy_from(&live);
            interval = Some(this);
        }
        let state: f32 = r[2].parse().unwrap();
        let action: u32 = r[3].parse().unwrap();
        let key = state_key(&[state]);
        let (r_, boot_live, boot_frozen) = (f(4), f(6), f(7));
        let q_before_live = live.get(key, action).map_or(0.0, f64::from);
        let (_, delta) = reference_concrete_step(
            &mut live,
            &frozen,
            key,
            action,
            r_,
            boot_live,
            boot_frozen,
            alpha,
            gamma,
        );
        let tol = |x: f64| 1e-5 * x.abs().max(1.0);
        assert!(
            (delta - f(8)).abs() < tol(f(8)),
            "interval {this} step {}: δ̂ {delta} vs {}",
            r[1],
            f(8)
        );
        let q = f64::from(live.get(key, action).unwrap());
        assert!(
            (q - f(9)).abs() < tol(f(9)),
            "step {}: {q} vs {}",
            r[1],
            f(9)
        );
        // Against the live table δ̂ would differ wherever the entry moved this interval.
        let live_delta = r_ + gamma * boot_frozen - q_before_live;
        if (live_delta - delta).abs() > 1e-3 {
            differs_from_live += 1;
        }
    }
    assert!(differs_from_live > 20, "{differs_from_live}");
}
