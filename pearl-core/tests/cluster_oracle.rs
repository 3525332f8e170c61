//! `pearl_core::cluster` against `kodama` (scipy-compatible Ward linkage, dev-dependency).
//!
//! - Random points (`next_f32`, so on a grid of 2⁻²⁴: exact ties are rare but possible, e.g. two
//!   pairs of 1-D points with the same gap): the merge sequences must be identical (labels,
//!   sizes) and the heights equal within 1e-5, and the flat partitions at thresholds must equal
//!   those the kodama dendrogram gives under scikit-learn's rule (merges with height `< t`). A
//!   difference is allowed only where the dendrogram stops being unique: replaying our merges in
//!   height order ([`replay`]) must find a step, at or before the first difference, where another
//!   live pair was within 1e-9 of the minimum Ward distance, and every merge must be at the
//!   current minimum. There equally valid dendrograms exist and rounding decides which one each
//!   implementation returns.
//! - Duplicate points: the merge *order* among duplicates is arbitrary (all at height 0), so the
//!   test compares what is well-defined: the sorted heights, and the partitions at every
//!   threshold between two distinct heights (after the zero merges the problem is a generic
//!   weighted one, so those partitions are unique).
//! - Ties at positive heights (grid data): different dendrograms are equally valid (e.g. 0, 1,
//!   2, 3.5 can start with {0,1} or {1,2}, and the later heights differ), so not even the height
//!   multiset is defined. The test checks validity instead (the replay: each merge joins a pair
//!   at the current minimum Ward distance), plus the smallest height, the number of zero
//!   heights, and determinism.

use kodama::{Method, linkage};
use pearl_core::cluster::{
    ClusterScratch, MergeStep, ThresholdSchedule, clusters_at, labels_at_threshold, ward_linkage,
};
use pearl_core::rng::Pcg32;
use proptest::prelude::*;

/// Our dendrogram of `pts` (row-major, `D` per point).
fn ours<const D: usize>(pts: &[f32]) -> Vec<MergeStep> {
    let n = pts.len() / D;
    let mut s = vec![ClusterScratch::<D>::EMPTY; n];
    let mut st = vec![MergeStep::EMPTY; n.saturating_sub(1)];
    assert_eq!(ward_linkage::<D>(pts, &mut s, &mut st), Ok(n));
    st
}

/// kodama's Ward dendrogram on the condensed Euclidean distances (in f64) of `pts`.
fn theirs(pts: &[f32], d: usize) -> Vec<(usize, usize, f64, usize)> {
    let n = pts.len() / d;
    let mut condensed = Vec::with_capacity(n * n.saturating_sub(1) / 2);
    for i in 0..n {
        for j in i + 1..n {
            let mut s = 0.0f64;
            for k in 0..d {
                let diff = f64::from(pts[i * d + k]) - f64::from(pts[j * d + k]);
                s += diff * diff;
            }
            condensed.push(s.sqrt());
        }
    }
    let dend = linkage(&mut condensed, n, Method::Ward);
    dend.steps()
        .iter()
        .map(|s| (s.cluster1, s.cluster2, s.dissimilarity, s.size))
        .collect()
}

/// Flat partition (labels by first appearance) from kodama-style steps, applying merges with
/// height < t: union–find over points, representative of cluster `n + j` = a point of step j.
fn partition(steps: &[(usize, usize, f64, usize)], n: usize, t: f64) -> Vec<u32> {
    fn find(p: &mut [usize], mut x: usize) -> usize {
        while p[x] != x {
            p[x] = p[p[x]];
            x = p[x];
        }
        x
    }
    let mut parent: Vec<usize> = (0..n).collect();
    let mut rep = vec![0usize; steps.len()];
    for (j, &(a, b, h, _)) in steps.iter().enumerate() {
        let ra = if a < n { a } else { rep[a - n] };
        let rb = if b < n { b } else { rep[b - n] };
        rep[j] = ra;
        if h < t {
            let (x, y) = (find(&mut parent, ra), find(&mut parent, rb));
            parent[x.max(y)] = x.min(y);
        }
    }
    let mut label_of_root = vec![u32::MAX; n];
    let mut next = 0;
    (0..n)
        .map(|i| {
            let r = find(&mut parent, i);
            if label_of_root[r] == u32::MAX {
                label_of_root[r] = next;
                next += 1;
            }
            label_of_root[r]
        })
        .collect()
}

fn our_labels<const D: usize>(st: &[MergeStep], n: usize, t: f64) -> Vec<u32> {
    let mut s = vec![ClusterScratch::<D>::EMPTY; n];
    let mut lab = vec![0u32; n];
    let k = labels_at_threshold(st, t, &mut s, &mut lab).unwrap();
    assert_eq!(k, clusters_at(st, t));
    assert_eq!(lab.iter().max().map_or(0, |&m| m as usize + 1), k);
    lab
}

fn random_points(seed: u64, n: usize, d: usize) -> Vec<f32> {
    let mut g = Pcg32::new(seed, 17);
    (0..n * d).map(|_| g.next_f32()).collect()
}

/// Thresholds halfway between consecutive distinct heights (gap > 1e-6), plus the extremes.
fn mid_thresholds(heights: &[f64]) -> Vec<f64> {
    let mut h: Vec<f64> = heights.to_vec();
    h.sort_by(f64::total_cmp);
    let mut t = vec![0.0, 1e-12];
    for w in h.windows(2) {
        if w[1] - w[0] > 1e-6 {
            t.push(0.5 * (w[0] + w[1]));
        }
    }
    if let Some(&m) = h.last() {
        t.push(m + 1.0);
    }
    t
}

/// Relative margin below which two Ward distances count as tied: far above the rounding of
/// either implementation (~1e-15), so outside a tie both must make the same choice.
const TIE: f64 = 1e-9;

/// Replays `steps` (ours, in height order) on `pts` with direct `f64` Ward distances between
/// live clusters. Fails unless every merge joins two live clusters at the current minimum
/// distance (within 1e-9) with the right height and size. Returns the first step at which
/// another live pair was within [`TIE`] of that minimum (so that another valid dendrogram
/// exists), or `None` if the minimum was unique at every step.
fn replay(pts: &[f32], d: usize, steps: &[MergeStep]) -> Result<Option<usize>, TestCaseError> {
    let n = pts.len() / d;
    let mut live: Vec<Option<(Vec<f64>, f64)>> = (0..n)
        .map(|i| Some(((0..d).map(|k| f64::from(pts[i * d + k])).collect(), 1.0)))
        .collect();
    let ward = |a: &(Vec<f64>, f64), b: &(Vec<f64>, f64)| {
        let s: f64 = a.0.iter().zip(&b.0).map(|(x, y)| (x - y) * (x - y)).sum();
        (2.0 * a.1 * b.1 / (a.1 + b.1) * s).sqrt()
    };
    let mut first_tie = None;
    for (j, st) in steps.iter().enumerate() {
        let (a, b) = (st.cluster1 as usize, st.cluster2 as usize);
        prop_assert!(
            a < live.len() && b < live.len(),
            "step {}: label out of range",
            j
        );
        let ca = live[a].take().expect("cluster1 live");
        let cb = live[b].take().expect("cluster2 live");
        let h = ward(&ca, &cb);
        prop_assert!(
            (h - st.height).abs() <= 1e-9,
            "step {}: {} vs {}",
            j,
            h,
            st.height
        );
        let alive: Vec<&(Vec<f64>, f64)> = live.iter().flatten().collect();
        let mut best = f64::INFINITY;
        for x in 0..alive.len() {
            best = best.min(ward(alive[x], &ca)).min(ward(alive[x], &cb));
            for y in x + 1..alive.len() {
                best = best.min(ward(alive[x], alive[y]));
            }
        }
        prop_assert!(
            h <= best + 1e-9,
            "step {} at {} but a pair at {} was live",
            j,
            h,
            best
        );
        if first_tie.is_none() && best - h <= TIE * h.max(f64::MIN_POSITIVE) {
            first_tie = Some(j);
        }
        let size = ca.1 + cb.1;
        let centroid =
            ca.0.iter()
                .zip(&cb.0)
                .map(|(x, y)| (ca.1 * x + cb.1 * y) / size)
                .collect();
        prop_assert_eq!(st.size as f64, size);
        live.push(Some((centroid, size)));
    }
    Ok(first_tie)
}

/// The first step at which `mine` and `kod` differ (labels, sizes, or heights beyond 1e-5).
fn first_difference(mine: &[MergeStep], kod: &[(usize, usize, f64, usize)]) -> Option<usize> {
    mine.iter().zip(kod).position(|(m, k)| {
        (m.cluster1 as usize, m.cluster2 as usize, m.size as usize) != (k.0, k.1, k.3)
            || (m.height - k.2).abs() > 1e-5
    })
}

fn check_exact<const D: usize>(pts: &[f32]) -> Result<(), TestCaseError> {
    let n = pts.len() / D;
    let mine = ours::<D>(pts);
    let kod = theirs(pts, D);
    prop_assert_eq!(mine.len(), kod.len());
    if let Some(j) = first_difference(&mine, &kod) {
        // Allowed only where the dendrogram stops being unique, at or before step j.
        let first_tie = replay(pts, D, &mine)?;
        prop_assert!(
            first_tie.is_some_and(|t| t <= j),
            "step {}: {:?} vs {:?}, and the minimum was unique up to there (first tie {:?})",
            j,
            mine[j],
            kod[j],
            first_tie
        );
        return Ok(());
    }
    for t in mid_thresholds(&kod.iter().map(|k| k.2).collect::<Vec<_>>()) {
        prop_assert_eq!(
            our_labels::<D>(&mine, n, t),
            partition(&kod, n, t),
            "t = {}",
            t
        );
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]

    #[test]
    fn same_dendrogram_as_kodama(seed in any::<u64>(), n in 1usize..=120, d in 1usize..=3) {
        let pts = random_points(seed, n, d);
        match d {
            1 => check_exact::<1>(&pts)?,
            2 => check_exact::<2>(&pts)?,
            _ => check_exact::<3>(&pts)?,
        }
    }

    #[test]
    fn duplicates_agree_on_what_is_defined(seed in any::<u64>(), n in 2usize..=80, m in 1usize..=12) {
        // n points drawn (with repetition) from m distinct random values.
        let mut g = Pcg32::new(seed, 5);
        let values: Vec<f32> = (0..m).map(|_| g.next_f32()).collect();
        let pts: Vec<f32> = (0..n).map(|_| values[g.below(m as u32) as usize]).collect();
        let mine = ours::<1>(&pts);
        let kod = theirs(&pts, 1);
        let mut hm: Vec<f64> = mine.iter().map(|s| s.height).collect();
        let mut hk: Vec<f64> = kod.iter().map(|s| s.2).collect();
        hm.sort_by(f64::total_cmp);
        hk.sort_by(f64::total_cmp);
        for (a, b) in hm.iter().zip(&hk) {
            prop_assert!((a - b).abs() <= 1e-5, "{:?} vs {:?}", hm, hk);
        }
        let distinct = {
            let mut v = pts.clone();
            v.sort_by(f32::total_cmp);
            v.dedup();
            v.len()
        };
        prop_assert_eq!(hm.iter().filter(|&&h| h == 0.0).count(), n - distinct);
        for t in mid_thresholds(&hk) {
            prop_assert_eq!(our_labels::<1>(&mine, n, t), partition(&kod, n, t), "t = {}", t);
        }
    }

    #[test]
    fn grid_ties_give_a_valid_ward_dendrogram(seed in any::<u64>(), n in 2usize..=60, d in 1usize..=2) {
        // Coordinates on {0, 0.25, …, 1}: many exact ties at positive heights.
        let mut g = Pcg32::new(seed, 9);
        let pts: Vec<f32> = (0..n * d).map(|_| g.below(5) as f32 * 0.25).collect();
        let mine = if d == 1 { ours::<1>(&pts) } else { ours::<2>(&pts) };
        let again = if d == 1 { ours::<1>(&pts) } else { ours::<2>(&pts) };
        prop_assert_eq!(&mine, &again);
        // Replay: every merge joins two live clusters at the minimum current Ward distance.
        replay(&pts, d, &mine)?;
        let kod = theirs(&pts, d);
        let zeros = |h: &mut dyn Iterator<Item = f64>| h.filter(|&x| x == 0.0).count();
        prop_assert_eq!(
            zeros(&mut mine.iter().map(|s| s.height)),
            zeros(&mut kod.iter().map(|s| s.2))
        );
        let first_pos = |h: Vec<f64>| h.into_iter().filter(|&x| x > 0.0).fold(f64::INFINITY, f64::min);
        let a = first_pos(mine.iter().map(|s| s.height).collect());
        let b = first_pos(kod.iter().map(|s| s.2).collect());
        prop_assert!(a == b || (a - b).abs() <= 1e-9, "{} vs {}", a, b);
    }
}

#[test]
fn flexible_refinement_size_matches_kodama() {
    // 2 000 J values, the size the benchmark uses.
    let pts = random_points(2026, 2000, 1);
    check_exact::<1>(&pts).unwrap();
}

#[test]
fn schedule_cut_equals_rerunning_sklearn_rule() {
    // The reference's loop re-clusters at t = 0.1, 0.1 + step, … until ≤ max_clusters; with the
    // kodama dendrogram standing in for sklearn (sklearn's unstructured Ward is scipy's), the
    // exact cut must give the same threshold and partition.
    for seed in 0..20u64 {
        let n = 30 + 7 * seed as usize;
        let pts = random_points(seed, n, 1);
        let mine = ours::<1>(&pts);
        let kod = theirs(&pts, 1);
        for sched in [ThresholdSchedule::PAPER, ThresholdSchedule::REFERENCE] {
            for k in [2usize, 3, 4, 8] {
                // t_i = start + i·step, or the running sum for an accumulating schedule
                // (the reference's `distance_threshold += 0.01`).
                let mut i = 0.0;
                let mut sum = sched.start;
                let at = |i: f64, sum: f64| {
                    if sched.accumulate {
                        sum
                    } else {
                        sched.threshold(i)
                    }
                };
                let count = |t: f64| kod.iter().filter(|s| s.2 >= t).count() + 1;
                while count(at(i, sum)) > k {
                    i += 1.0;
                    sum += sched.step;
                }
                let t = at(i, sum);
                let cut = sched.cut(&mine, k);
                assert_eq!(cut.threshold, t, "seed {seed} k {k}");
                assert_eq!(cut.n_clusters, count(t));
                assert_eq!(our_labels::<1>(&mine, n, t), partition(&kod, n, t));
            }
        }
    }
}

#[test]
fn a_tie_in_random_points_is_found_and_the_steps_before_it_agree() {
    // A case `same_dendrogram_as_kodama` once drew: two pairs of points with the same gap
    // (heights 0.016679726009 at steps 47 and 48), which kodama merges in the opposite order.
    let pts = random_points(15_267_877_124_581_684_984, 81, 1);
    let mine = ours::<1>(&pts);
    let kod = theirs(&pts, 1);
    let first_tie = replay(&pts, 1, &mine).unwrap();
    assert_eq!(first_tie, Some(47));
    assert!((mine[47].height - mine[48].height).abs() <= 1e-12);
    // Steps 0-46 agree (labels, sizes, heights), step 47 does not.
    assert_eq!(first_difference(&mine, &kod), Some(47));
    check_exact::<1>(&pts).unwrap();
}
