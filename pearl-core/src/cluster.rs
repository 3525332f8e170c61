//! Agglomerative clustering with Ward linkage, heap-free, on caller-provided storage.
//!
//! Flexible refinement (paper, "Learning flexible refinements"; docs/algorithm.md §3.4) clusters the
//! per-sample scores J(s) (paper eq. 4) with Ward agglomerative clustering and an adaptive
//! distance threshold. The reference code re-runs scikit-learn's
//! `AgglomerativeClustering(n_clusters=None, distance_threshold=t, linkage="ward")` for
//! `t = 0.1, 0.11, …` until at most `max_clusters` clusters remain. Here the whole dendrogram is
//! computed once ([`ward_linkage`]) and every cut is read off it exactly ([`labels_at_threshold`],
//! [`ThresholdSchedule::cut`]).
//!
//! # Algorithm
//!
//! [`ward_linkage`] is the nearest-neighbour-chain algorithm (Müllner 2011, "Modern hierarchical,
//! agglomerative clustering algorithms", fig. 4), written to make the same choices as
//! `kodama::nnchain` (and so scipy's `linkage(method="ward")`):
//!
//! - the chain starts at the lowest-index active cluster;
//! - a nearest neighbour must be *strictly* closer than the chain's previous link, and among
//!   equally close candidates the lowest index wins;
//! - when clusters `a < b` merge, the merged cluster takes slot `b`;
//! - the merges are finally sorted by height (stably) and relabelled the scipy way: a singleton is
//!   its point index, the cluster made by step `i` is `n + i`, and each step names the smaller
//!   label first.
//!
//! Instead of a condensed n² distance matrix updated by the Lance–Williams formula, each active
//! cluster keeps its centroid and size, and the Ward distance is computed directly:
//! `d(A, B)² = 2·|A|·|B| / (|A| + |B|) · ‖c_A − c_B‖²`. This is the closed form of the
//! Lance–Williams recurrence on Euclidean distances, so the heights equal scipy's (for singletons
//! `d` is the Euclidean distance). Memory is one [`ClusterScratch`] per point.
//!
//! # Number type
//!
//! Points come in as `f32` (the type the statistics buffers hold); all arithmetic is `f64`. Ward
//! heights of nearby merges can be close, and the merge *order* must match the oracle's, so `f64`
//! keeps accidental near-ties (relative gap below ~1e-15) out of reach. Clustering runs once per
//! refinement, so the cost of soft-float `f64` on a Cortex-M4F is acceptable.
//!
//! # Ties and duplicates
//!
//! All choices are deterministic functions of the input order (the rules above). Heights are made
//! monotone (a merge is never lower than the merges that built its two halves; rounding could
//! otherwise undercut by an ulp), so the sorted sequence is always a valid dendrogram. With exact
//! ties at positive heights, different but equally valid dendrograms exist; which one is returned
//! follows the tie rules above and may differ from scipy's in such cases.

use core::fmt;

use crate::math;

/// Marker for "no index" in the scratch fields.
const NONE: u32 = u32::MAX;

/// Largest number of points [`ward_linkage`] accepts (cluster labels go up to `2n − 2` in `u32`).
pub const MAX_POINTS: usize = (u32::MAX / 2) as usize;

/// One merge of the dendrogram, in scipy / kodama convention.
///
/// Labels `< n` are single points (their index); label `n + i` is the cluster made by step `i`.
/// `cluster1 < cluster2` always.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct MergeStep {
    /// The smaller label of the two merged clusters.
    pub cluster1: u32,
    /// The larger label of the two merged clusters.
    pub cluster2: u32,
    /// The Ward distance between them (scipy's `linkage(method="ward")` height).
    pub height: f64,
    /// Number of points in the merged cluster.
    pub size: u32,
}

impl MergeStep {
    /// An unused step (an empty slot of the caller's step buffer).
    pub const EMPTY: MergeStep = MergeStep {
        cluster1: 0,
        cluster2: 0,
        height: 0.0,
        size: 0,
    };
}

/// Per-point working storage for [`ward_linkage`] and the cut functions.
///
/// `D` is the dimension of the points (PEARL clusters J values, `D = 1`). The caller lends a slice
/// of at least `n` of these (`[ClusterScratch::EMPTY; N]` or `vec![ClusterScratch::EMPTY; n]`);
/// its contents on return are unspecified.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ClusterScratch<const D: usize> {
    /// Centroid of the cluster held in this slot.
    centroid: [f64; D],
    /// Squared height at which this slot's cluster was formed (0 for a single point).
    height2: f64,
    /// Points in this slot's cluster; 0 when the slot is inactive.
    size: u32,
    /// Label-reuse flag of step `j` (cuts).
    next: u32,
    /// Entry `k` of the dense ascending list of active slots (clustering).
    prev: u32,
    /// Nearest-neighbour chain storage (entry `k` of the chain), later a step's representative.
    chain: u32,
    /// Union–find parent (relabelling and cuts).
    parent: u32,
    /// Cluster label of a union–find root (relabelling), or flat label (cuts).
    id: u32,
}

impl<const D: usize> ClusterScratch<D> {
    /// An unused scratch entry.
    pub const EMPTY: Self = ClusterScratch {
        centroid: [0.0; D],
        height2: 0.0,
        size: 0,
        next: NONE,
        prev: NONE,
        chain: NONE,
        parent: NONE,
        id: NONE,
    };
}

/// Why clustering or a cut failed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum ClusterError {
    /// No points were given.
    NoPoints,
    /// The point buffer's length is not a multiple of the dimension `D`, or `D` is 0.
    BadDimension,
    /// More than [`MAX_POINTS`] points.
    TooManyPoints,
    /// A coordinate is NaN or infinite (the index of the point).
    NonFinite(usize),
    /// The scratch slice is shorter than the number of points.
    ScratchTooSmall {
        /// Entries needed.
        needed: usize,
        /// Entries given.
        got: usize,
    },
    /// The step buffer is shorter than `n − 1`.
    StepsTooSmall {
        /// Steps needed.
        needed: usize,
        /// Steps given.
        got: usize,
    },
    /// A merge step names a cluster that does not exist yet, or one already merged.
    InvalidDendrogram(usize),
    /// An internal invariant failed (a bug in this module, never expected).
    Internal,
}

impl fmt::Display for ClusterError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ClusterError::NoPoints => write!(f, "no points to cluster"),
            ClusterError::BadDimension => {
                write!(f, "point buffer length is not a multiple of the dimension")
            }
            ClusterError::TooManyPoints => write!(f, "more than {MAX_POINTS} points"),
            ClusterError::NonFinite(i) => write!(f, "point {i} has a NaN or infinite coordinate"),
            ClusterError::ScratchTooSmall { needed, got } => {
                write!(f, "cluster scratch too small: need {needed}, got {got}")
            }
            ClusterError::StepsTooSmall { needed, got } => {
                write!(f, "merge step buffer too small: need {needed}, got {got}")
            }
            ClusterError::InvalidDendrogram(i) => write!(f, "merge step {i} is not valid"),
            ClusterError::Internal => write!(f, "internal clustering invariant failed"),
        }
    }
}

impl core::error::Error for ClusterError {}

/// Squared Ward distance `2·|A|·|B|/(|A|+|B|)·‖c_A − c_B‖²`, symmetric bit for bit.
#[inline]
fn ward2<const D: usize>(a: &ClusterScratch<D>, b: &ClusterScratch<D>) -> f64 {
    let mut s = 0.0;
    for k in 0..D {
        let d = a.centroid[k] - b.centroid[k];
        s += d * d;
    }
    let na = f64::from(a.size);
    let nb = f64::from(b.size);
    2.0 * (na * nb) / (na + nb) * s
}

/// `Some(ward2(a, b))` when it is below `min`. A division-free pre-test
/// (`2·|A|·|B|·‖Δ‖² ≤ min·(|A|+|B|)`, with a relative slack of 1e-12 so that it never rejects a
/// candidate the exact test would accept) skips most candidates; survivors get the exact value.
#[inline]
fn closer<const D: usize>(a: &ClusterScratch<D>, b: &ClusterScratch<D>, min: f64) -> Option<f64> {
    let mut s = 0.0;
    for k in 0..D {
        let d = a.centroid[k] - b.centroid[k];
        s += d * d;
    }
    let na = f64::from(a.size);
    let nb = f64::from(b.size);
    let nn = na * nb;
    let den = na + nb;
    if 2.0 * nn * s > min * den * (1.0 + 1e-12) {
        return None;
    }
    let d = 2.0 * nn / den * s;
    if d < min { Some(d) } else { None }
}

/// Union–find root with path halving. `x` and every parent must be `< s.len()`.
#[inline]
fn find<const D: usize>(s: &mut [ClusterScratch<D>], mut x: u32) -> Result<u32, ClusterError> {
    // A union–find path is at most n long; the bound turns a corrupted parent cycle into an
    // error instead of a hang.
    for _ in 0..=s.len() {
        let p = s.get(x as usize).ok_or(ClusterError::Internal)?.parent;
        if p == x {
            return Ok(x);
        }
        let gp = s.get(p as usize).ok_or(ClusterError::Internal)?.parent;
        if let Some(e) = s.get_mut(x as usize) {
            e.parent = gp;
        }
        x = gp;
    }
    Err(ClusterError::Internal)
}

/// Number of points in a flat `f32` buffer of `D`-dimensional points, validated.
fn count_points<const D: usize>(points: &[f32]) -> Result<usize, ClusterError> {
    if D == 0 || !points.len().is_multiple_of(D) {
        return Err(ClusterError::BadDimension);
    }
    let n = points.len() / D;
    if n == 0 {
        return Err(ClusterError::NoPoints);
    }
    if n > MAX_POINTS {
        return Err(ClusterError::TooManyPoints);
    }
    Ok(n)
}

/// Ward agglomerative clustering of `points` (row-major, `D` coordinates per point): writes the
/// `n − 1` merges into `steps[..n − 1]` sorted by height and returns `n`.
///
/// The result equals `kodama::linkage(condensed_euclidean, n, Method::Ward)` and scipy's
/// `linkage(points, method="ward")` (labels, sizes, and heights to rounding) whenever no two
/// candidate merges tie; see the [module docs](self) for ties. Time `O(n²·D)`, memory: the
/// `n` scratch entries.
///
/// # Errors
///
/// [`ClusterError::NoPoints`], [`ClusterError::BadDimension`], [`ClusterError::TooManyPoints`],
/// [`ClusterError::NonFinite`], [`ClusterError::ScratchTooSmall`] (fewer than `n` entries),
/// [`ClusterError::StepsTooSmall`] (fewer than `n − 1` steps).
pub fn ward_linkage<const D: usize>(
    points: &[f32],
    scratch: &mut [ClusterScratch<D>],
    steps: &mut [MergeStep],
) -> Result<usize, ClusterError> {
    let n = count_points::<D>(points)?;
    let got = scratch.len();
    let scratch = scratch
        .get_mut(..n)
        .ok_or(ClusterError::ScratchTooSmall { needed: n, got })?;
    let got = steps.len();
    let steps = steps
        .get_mut(..n - 1)
        .ok_or(ClusterError::StepsTooSmall { needed: n - 1, got })?;

    // Slots 0..n hold one point each.
    for (i, (slot, p)) in scratch.iter_mut().zip(points.chunks_exact(D)).enumerate() {
        let mut centroid = [0.0f64; D];
        for (c, &x) in centroid.iter_mut().zip(p) {
            if !x.is_finite() {
                return Err(ClusterError::NonFinite(i));
            }
            *c = f64::from(x);
        }
        // `i < n ≤ MAX_POINTS < u32::MAX`, so these casts are exact.
        *slot = ClusterScratch {
            centroid,
            height2: 0.0,
            size: 1,
            next: NONE,
            prev: i as u32,
            chain: NONE,
            parent: i as u32,
            id: i as u32,
        };
    }
    nn_chain(scratch, steps)?;
    relabel(scratch, steps)?;
    Ok(n)
}

/// The nearest-neighbour-chain loop (Müllner 2011, fig. 4), kodama's choices. Leaves raw steps:
/// `cluster1 < cluster2` are the merged *slots*, `height` the squared height, `size` the step's
/// position in merge order (the stable-sort key).
fn nn_chain<const D: usize>(
    s: &mut [ClusterScratch<D>],
    steps: &mut [MergeStep],
) -> Result<(), ClusterError> {
    let bad = ClusterError::Internal;
    // The active slots, ascending, as a dense list in `prev` of entries 0..m (independent loads
    // scan faster than a linked list).
    let mut m = s.len();
    for (i, e) in s.iter_mut().enumerate() {
        e.prev = i as u32;
    }
    let act = |s: &[ClusterScratch<D>], k: usize| s.get(k).map(|e| e.prev).ok_or(bad);
    let mut chain_len: usize = 0;
    for (step_no, step) in steps.iter_mut().enumerate() {
        let (mut a, mut b, mut min): (u32, u32, f64);
        if chain_len < 4 {
            // Restart the chain at the lowest active slot and its nearest neighbour.
            a = act(s, 0)?;
            chain_len = 0;
            s.get_mut(chain_len).ok_or(bad)?.chain = a;
            chain_len += 1;
            let sa = *s.get(a as usize).ok_or(bad)?;
            b = act(s, 1)?;
            min = ward2(&sa, s.get(b as usize).ok_or(bad)?);
            for k in 2..m {
                let x = act(s, k)?;
                if let Some(d) = closer(&sa, s.get(x as usize).ok_or(bad)?, min) {
                    min = d;
                    b = x;
                }
            }
        } else {
            // The last two chain entries were merged; resume from the third-last.
            chain_len -= 3;
            b = s.get(chain_len).ok_or(bad)?.chain;
            a = s
                .get(chain_len.checked_sub(1).ok_or(bad)?)
                .ok_or(bad)?
                .chain;
            min = ward2(s.get(a as usize).ok_or(bad)?, s.get(b as usize).ok_or(bad)?);
        }
        loop {
            s.get_mut(chain_len).ok_or(bad)?.chain = b;
            chain_len += 1;
            // Nearest neighbour of b, strictly closer than its chain predecessor a.
            let sb = *s.get(b as usize).ok_or(bad)?;
            for k in 0..m {
                let x = act(s, k)?;
                if x != b
                    && let Some(d) = closer(s.get(x as usize).ok_or(bad)?, &sb, min)
                {
                    min = d;
                    a = x;
                }
            }
            b = a;
            a = s.get(chain_len - 1).ok_or(bad)?.chain;
            if b == s
                .get(chain_len.checked_sub(2).ok_or(bad)?)
                .ok_or(bad)?
                .chain
            {
                break;
            }
        }
        if a > b {
            core::mem::swap(&mut a, &mut b);
        }
        // Merge slot a into slot b.
        let sa = *s.get(a as usize).ok_or(bad)?;
        let sb = *s.get(b as usize).ok_or(bad)?;
        let na = f64::from(sa.size);
        let nb = f64::from(sb.size);
        let mut centroid = [0.0f64; D];
        for (k, c) in centroid.iter_mut().enumerate() {
            *c = (na * sa.centroid[k] + nb * sb.centroid[k]) / (na + nb);
        }
        // Monotone heights: never below the merges that formed either half.
        let h2 = min.max(sa.height2).max(sb.height2);
        {
            let eb = s.get_mut(b as usize).ok_or(bad)?;
            eb.centroid = centroid;
            eb.size = sa.size + sb.size;
            eb.height2 = h2;
        }
        s.get_mut(a as usize).ok_or(bad)?.size = 0;
        // Remove a from the active list: find it (the list is sorted), shift the tail left.
        let (mut lo, mut hi) = (0usize, m);
        while lo < hi {
            let mid = lo + (hi - lo) / 2;
            if act(s, mid)? < a {
                lo = mid + 1;
            } else {
                hi = mid;
            }
        }
        if act(s, lo)? != a {
            return Err(bad);
        }
        for k in lo..m - 1 {
            let next = act(s, k + 1)?;
            s.get_mut(k).ok_or(bad)?.prev = next;
        }
        m -= 1;
        *step = MergeStep {
            cluster1: a,
            cluster2: b,
            height: h2,
            // `step_no < n − 1 < u32::MAX`.
            size: step_no as u32,
        };
    }
    Ok(())
}

/// Sorts raw steps by (height, merge order) and relabels them scipy-style with a union–find over
/// the points (the root of a set is its lowest point index; its `id` is the set's label).
fn relabel<const D: usize>(
    s: &mut [ClusterScratch<D>],
    steps: &mut [MergeStep],
) -> Result<(), ClusterError> {
    steps.sort_unstable_by(|x, y| x.height.total_cmp(&y.height).then(x.size.cmp(&y.size)));
    let n = s.len() as u32;
    for (i, e) in s.iter_mut().enumerate() {
        e.parent = i as u32;
        e.id = i as u32;
        e.size = 1;
    }
    for (j, step) in steps.iter_mut().enumerate() {
        let ra = find(s, step.cluster1)?;
        let rb = find(s, step.cluster2)?;
        if ra == rb {
            return Err(ClusterError::Internal);
        }
        let ea = *s.get(ra as usize).ok_or(ClusterError::Internal)?;
        let eb = *s.get(rb as usize).ok_or(ClusterError::Internal)?;
        let (root, other) = if ra < rb { (ra, rb) } else { (rb, ra) };
        s.get_mut(other as usize)
            .ok_or(ClusterError::Internal)?
            .parent = root;
        let er = s.get_mut(root as usize).ok_or(ClusterError::Internal)?;
        er.id = n + j as u32;
        er.size = ea.size + eb.size;
        *step = MergeStep {
            cluster1: ea.id.min(eb.id),
            cluster2: ea.id.max(eb.id),
            height: math::sqrt(step.height),
            size: ea.size + eb.size,
        };
    }
    Ok(())
}

/// Number of flat clusters at distance threshold `t`: `#{steps with height ≥ t} + 1`.
///
/// This is scikit-learn's rule (`AgglomerativeClustering.fit`: `n_clusters_ =
/// count_nonzero(distances_ >= distance_threshold) + 1`), i.e. the merges with height strictly
/// below `t` are applied. `steps` are the `n − 1` steps of one dendrogram; an empty slice (one
/// point) gives 1.
pub fn clusters_at(steps: &[MergeStep], threshold: f64) -> usize {
    steps.iter().filter(|s| s.height >= threshold).count() + 1
}

/// Flat cluster labels after applying the first `n − k` merges (`k` clusters), written to
/// `labels` (its length is `n`); returns `k`.
///
/// Labels are `0..k` in order of first appearance: point 0 has label 0, the first point not in
/// its cluster has label 1, and so on. This mirrors scikit-learn's `_hc_cut`, which undoes the
/// `k − 1` last merges (sklearn numbers the clusters in its heap order instead).
///
/// # Errors
///
/// [`ClusterError::NoPoints`] (empty `labels`), [`ClusterError::StepsTooSmall`],
/// [`ClusterError::ScratchTooSmall`], [`ClusterError::InvalidDendrogram`] when a step names a
/// label that does not exist at that point or merges a cluster twice.
pub fn labels_for_clusters<const D: usize>(
    steps: &[MergeStep],
    n_clusters: usize,
    scratch: &mut [ClusterScratch<D>],
    labels: &mut [u32],
) -> Result<usize, ClusterError> {
    let n = labels.len();
    if n == 0 {
        return Err(ClusterError::NoPoints);
    }
    if n > MAX_POINTS {
        return Err(ClusterError::TooManyPoints);
    }
    let got = steps.len();
    let steps = steps
        .get(..n - 1)
        .ok_or(ClusterError::StepsTooSmall { needed: n - 1, got })?;
    let got = scratch.len();
    let s = scratch
        .get_mut(..n)
        .ok_or(ClusterError::ScratchTooSmall { needed: n, got })?;
    let k = n_clusters.clamp(1, n);
    let applied = n - k;
    for (i, e) in s.iter_mut().enumerate() {
        e.parent = i as u32;
        e.id = i as u32;
        // `size` of entry i: 1 while point label i is unmerged, 0 once a step used it.
        e.size = 1;
        // `chain` of entry j: a point of the cluster made by step j; `next` of entry j: 1 while
        // label n + j is unmerged, 0 once used.
        e.chain = NONE;
        e.next = 1;
    }
    let n32 = n as u32;
    for (j, step) in steps.iter().enumerate() {
        // Every step is validated (labels exist and are used once), applied or not.
        let mut rep = [0u32; 2];
        for (r, c) in rep.iter_mut().zip([step.cluster1, step.cluster2]) {
            *r = if c < n32 {
                let e = s.get_mut(c as usize).ok_or(ClusterError::Internal)?;
                if e.size == 0 {
                    return Err(ClusterError::InvalidDendrogram(j));
                }
                e.size = 0;
                c
            } else {
                let made_by = (c - n32) as usize;
                if made_by >= j {
                    return Err(ClusterError::InvalidDendrogram(j));
                }
                let e = s.get_mut(made_by).ok_or(ClusterError::Internal)?;
                if e.next == 0 || e.chain == NONE {
                    return Err(ClusterError::InvalidDendrogram(j));
                }
                e.next = 0;
                e.chain
            };
        }
        if step.cluster1 == step.cluster2 {
            return Err(ClusterError::InvalidDendrogram(j));
        }
        let ra = find(s, rep[0])?;
        let rb = find(s, rep[1])?;
        if ra == rb {
            return Err(ClusterError::InvalidDendrogram(j));
        }
        let (root, other) = if ra < rb { (ra, rb) } else { (rb, ra) };
        s.get_mut(other as usize)
            .ok_or(ClusterError::Internal)?
            .parent = root;
        s.get_mut(j).ok_or(ClusterError::Internal)?.chain = root;
        if j + 1 == applied {
            // Freeze the partition: later steps only validate.
            for i in 0..n {
                let r = find(s, i as u32)?;
                s.get_mut(i).ok_or(ClusterError::Internal)?.id = r;
            }
        }
    }
    // `id` now holds each point's root under the applied merges (the lowest index of its
    // cluster, so a root is met before its members). Number clusters by first appearance,
    // reusing `parent` of a root to hold its label.
    let mut next_label = 0u32;
    for i in 0..n {
        let r = s.get(i).ok_or(ClusterError::Internal)?.id;
        let label = if r as usize == i {
            let l = next_label;
            next_label += 1;
            s.get_mut(i).ok_or(ClusterError::Internal)?.parent = l;
            l
        } else {
            s.get(r as usize).ok_or(ClusterError::Internal)?.parent
        };
        if let Some(out) = labels.get_mut(i) {
            *out = label;
        }
    }
    Ok(next_label as usize)
}

/// Flat labels at distance threshold `t` (scikit-learn `AgglomerativeClustering(n_clusters=None,
/// distance_threshold=t, linkage="ward")`: merges with height `< t` are applied); returns the
/// number of clusters. Labels as in [`labels_for_clusters`].
///
/// # Errors
///
/// As [`labels_for_clusters`].
pub fn labels_at_threshold<const D: usize>(
    steps: &[MergeStep],
    threshold: f64,
    scratch: &mut [ClusterScratch<D>],
    labels: &mut [u32],
) -> Result<usize, ClusterError> {
    let m = labels.len().saturating_sub(1);
    let k = clusters_at(steps.get(..m).unwrap_or(steps), threshold);
    labels_for_clusters(steps, k, scratch, labels)
}

/// PEARL's cap on the number of clusters: `max_clusters`, or 2 when there are at most 20 points
/// (reference `FlexibleRefinement.__init__`).
pub fn effective_max_clusters(n_points: usize, max_clusters: usize) -> usize {
    if n_points > 20 { max_clusters } else { 2 }
}

/// The adaptive distance threshold: `t_i = start + i·step`, `i = 0, 1, …`, stopping at the first
/// `t_i` that leaves at most `max_clusters` clusters (paper, "Learning flexible refinements").
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct ThresholdSchedule {
    /// The first threshold (0.1).
    pub start: f64,
    /// The increment; `0` means the limit of a vanishing step: the smallest threshold `≥ start`
    /// that leaves at most `max_clusters` clusters.
    pub step: f64,
    /// `true`: the thresholds are the running sum `start + step + step + …` in `f64`, as the
    /// reference's loop (`distance_threshold += 0.01`) computes them, rather than
    /// `start + i·step`. The two differ by a few ulps, which matters only when a merge height
    /// falls between them.
    pub accumulate: bool,
}

/// A [`ThresholdSchedule`] by name, as configuration files spell it (`"exact"`, `"reference"`,
/// `"paper"`); [`NamedSchedule::schedule`] is the schedule.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "kebab-case"))]
pub enum NamedSchedule {
    /// [`ThresholdSchedule::EXACT`]: the smallest threshold ≥ 0.1 that leaves at most
    /// `max_clusters` clusters, read off the dendrogram (the limit of a vanishing step; default).
    #[default]
    Exact,
    /// [`ThresholdSchedule::REFERENCE`]: the reference's loop, 0.1 then `+= 0.01` until at most
    /// `max_clusters` clusters remain (it can overshoot and leave fewer).
    Reference,
    /// [`ThresholdSchedule::PAPER`]: the paper's text, 0.1 in steps of 0.001.
    Paper,
}

impl NamedSchedule {
    /// The schedule this name stands for.
    pub const fn schedule(self) -> ThresholdSchedule {
        match self {
            NamedSchedule::Exact => ThresholdSchedule::EXACT,
            NamedSchedule::Reference => ThresholdSchedule::REFERENCE,
            NamedSchedule::Paper => ThresholdSchedule::PAPER,
        }
    }
}

/// The result of a threshold-schedule cut.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Cut {
    /// The threshold the schedule stopped at.
    pub threshold: f64,
    /// Clusters at that threshold (≤ the cap, unless `max_clusters` is 0).
    pub n_clusters: usize,
}

impl ThresholdSchedule {
    /// The paper's schedule: start 0.1, step 0.001.
    pub const PAPER: ThresholdSchedule = ThresholdSchedule {
        start: 0.1,
        step: 0.001,
        accumulate: false,
    };
    /// The reference code's schedule: start 0.1, then `+= 0.01` until at most `max_clusters`
    /// clusters remain (`FlexibleRefinement.find_clusters`), the running sum kept in `f64`.
    pub const REFERENCE: ThresholdSchedule = ThresholdSchedule {
        start: 0.1,
        step: 0.01,
        accumulate: true,
    };
    /// Start 0.1 and the exact limit of an infinitely fine step (the fewest merges that reach
    /// the cap).
    pub const EXACT: ThresholdSchedule = ThresholdSchedule {
        start: 0.1,
        step: 0.0,
        accumulate: false,
    };

    /// Most thresholds an accumulating schedule tries before it falls back to the exact cut
    /// (merge heights of min–max normalised values stay far below `start + MAX_ACCUMULATED·step`
    /// for the reference's step).
    pub const MAX_ACCUMULATED: u32 = 1 << 20;

    /// Threshold number `i` of the schedule (`start + i·step`, not an accumulated sum).
    pub fn threshold(&self, i: f64) -> f64 {
        self.start + i * self.step
    }

    /// The first schedule threshold at which the dendrogram `steps` has at most `max_clusters`
    /// clusters, found exactly from the merge heights (no re-clustering).
    ///
    /// With `h*` the `max_clusters`-th largest height, the count is `≤ max_clusters` exactly when
    /// `t > h*`; the answer is the first `t_i > h*` (or `start` if that already suffices).
    /// A `max_clusters` of 0 is treated as 1. Non-finite or negative `step` counts as 0; a step
    /// too small to move past `h*` in floating point falls back to the exact limit.
    pub fn cut(&self, steps: &[MergeStep], max_clusters: usize) -> Cut {
        let k = max_clusters.max(1);
        let at = |t: f64| Cut {
            threshold: t,
            n_clusters: clusters_at(steps, t),
        };
        if clusters_at(steps, self.start) <= k {
            return at(self.start);
        }
        // More than k clusters at `start`, so more than k − 1 heights are ≥ start and h*, the
        // k-th largest height, exists and is ≥ start. Find it without sorting (steps from
        // `ward_linkage` are sorted, but a caller's may not be): the largest height h with
        // #{height ≥ h} ≥ k.
        let sorted = steps.windows(2).all(|w| w[0].height <= w[1].height);
        let mut h_star = f64::NEG_INFINITY;
        if sorted {
            if let Some(s) = steps.len().checked_sub(k).and_then(|i| steps.get(i)) {
                h_star = s.height;
            }
        } else {
            for s in steps {
                if s.height > h_star && steps.iter().filter(|o| o.height >= s.height).count() >= k {
                    h_star = s.height;
                }
            }
        }
        let exact = h_star.next_up();
        if !(self.step > 0.0 && self.step.is_finite()) {
            return at(exact);
        }
        if self.accumulate {
            // The reference's loop, one addition at a time; a threshold passes once it is
            // above h* (then at most k clusters remain).
            let mut t = self.start;
            for _ in 0..Self::MAX_ACCUMULATED {
                if t > h_star {
                    return at(t);
                }
                t += self.step;
            }
            return at(exact);
        }
        let mut i = math::floor((h_star - self.start) / self.step) + 1.0;
        if i < 0.0 {
            i = 0.0;
        }
        for _ in 0..8 {
            if self.threshold(i) > h_star {
                break;
            }
            i += 1.0;
        }
        for _ in 0..8 {
            if i >= 1.0 && self.threshold(i - 1.0) > h_star {
                i -= 1.0;
            } else {
                break;
            }
        }
        let t = self.threshold(i);
        if t > h_star { at(t) } else { at(exact) }
    }
}

/// PEARL's clustering of the J values (docs/algorithm.md §3.4): Ward linkage of the 1-D `values`, cut by
/// `schedule` at [`effective_max_clusters`]`(n, max_clusters)`, labels into `labels[..n]`.
/// Returns the cut; `steps[..n − 1]` holds the dendrogram.
///
/// # Errors
///
/// As [`ward_linkage`]; [`ClusterError::ScratchTooSmall`] also when `labels` is shorter than `n`.
pub fn cluster_values(
    values: &[f32],
    max_clusters: usize,
    schedule: &ThresholdSchedule,
    scratch: &mut [ClusterScratch<1>],
    steps: &mut [MergeStep],
    labels: &mut [u32],
) -> Result<Cut, ClusterError> {
    let n = ward_linkage::<1>(values, scratch, steps)?;
    let got = labels.len();
    let labels = labels
        .get_mut(..n)
        .ok_or(ClusterError::ScratchTooSmall { needed: n, got })?;
    let steps = steps.get(..n - 1).ok_or(ClusterError::Internal)?;
    let cut = schedule.cut(steps, effective_max_clusters(n, max_clusters));
    let k = labels_for_clusters(steps, cut.n_clusters, scratch, labels)?;
    Ok(Cut {
        threshold: cut.threshold,
        n_clusters: k,
    })
}

/// The reference's centroid distance below which two clusters merge (its `merge_clusters` is
/// called with the clustering's starting threshold, 0.1).
pub const MERGE_THRESHOLD: f64 = 0.1;

/// Most clusters [`merge_close_clusters`] handles (labels `0..MAX_MERGE_CLUSTERS`); `max_clusters`
/// is a `u8`, so a clustering never has more.
pub const MAX_MERGE_CLUSTERS: usize = 256;

/// Merges clusters of 1-D `values` whose centroids are closer than `threshold`, and keeps merging
/// while more than `max_clusters` remain, as the reference's `FlexibleRefinement.merge_clusters`
/// does after its first SVM fit (whose result it then discards, so merging before the only fit is
/// the same).
///
/// Each round computes every cluster's centroid (the mean of its values), finds the closest pair
/// (the first in row-major order of the distance matrix over the clusters in increasing label
/// order, as `numpy.argmin` does), stops when that distance is at least `threshold` and at most
/// `max_clusters` clusters remain, and otherwise gives the larger label's points the smaller
/// label. Finally labels are renumbered `0..k` in increasing order of the surviving labels.
///
/// `labels[i]` is the cluster of `values[i]` and must be below [`MAX_MERGE_CLUSTERS`]; the
/// slices must be equally long. Returns the number of clusters left (0 for no points).
///
/// # Errors
///
/// [`ClusterError::ScratchTooSmall`] when `labels` and `values` differ in length, and
/// [`ClusterError::Internal`] for a label `≥ MAX_MERGE_CLUSTERS`; `labels` is then unchanged.
pub fn merge_close_clusters(
    values: &[f32],
    labels: &mut [u32],
    threshold: f64,
    max_clusters: usize,
) -> Result<usize, ClusterError> {
    if values.len() != labels.len() {
        return Err(ClusterError::ScratchTooSmall {
            needed: values.len(),
            got: labels.len(),
        });
    }
    if labels.iter().any(|&l| l as usize >= MAX_MERGE_CLUSTERS) {
        return Err(ClusterError::Internal);
    }
    let max_clusters = max_clusters.max(1);
    let mut sum = [0.0f64; MAX_MERGE_CLUSTERS];
    let mut count = [0u32; MAX_MERGE_CLUSTERS];
    let mut live = [0u8; MAX_MERGE_CLUSTERS];
    loop {
        sum.fill(0.0);
        count.fill(0);
        for (&v, &l) in values.iter().zip(labels.iter()) {
            let l = l as usize;
            if let (Some(s), Some(c)) = (sum.get_mut(l), count.get_mut(l)) {
                *s += f64::from(v);
                *c += 1;
            }
        }
        let mut k = 0usize;
        for (l, &c) in count.iter().enumerate() {
            if c > 0 {
                if let Some(slot) = live.get_mut(k) {
                    *slot = l as u8;
                }
                k += 1;
            }
        }
        let centroid = |l: usize| -> f64 {
            let c = count.get(l).copied().unwrap_or(1).max(1);
            sum.get(l).copied().unwrap_or(0.0) / f64::from(c)
        };
        let mut best: Option<(f64, usize, usize)> = None;
        for i in 0..k {
            for j in 0..k {
                if i == j {
                    continue;
                }
                let (li, lj) = (
                    usize::from(live.get(i).copied().unwrap_or(0)),
                    usize::from(live.get(j).copied().unwrap_or(0)),
                );
                let d = math::abs(centroid(li) - centroid(lj));
                if best.is_none_or(|(b, _, _)| d < b) {
                    best = Some((d, li, lj));
                }
            }
        }
        let Some((d, la, lb)) = best else {
            break;
        };
        if d >= threshold && k <= max_clusters {
            break;
        }
        let (keep, gone) = if la < lb { (la, lb) } else { (lb, la) };
        for l in labels.iter_mut() {
            if *l as usize == gone {
                *l = keep as u32;
            }
        }
    }
    // Renumber 0..k in increasing order of the surviving labels (numpy.unique order).
    let mut map = [0u8; MAX_MERGE_CLUSTERS];
    count.fill(0);
    for &l in labels.iter() {
        if let Some(c) = count.get_mut(l as usize) {
            *c += 1;
        }
    }
    let mut k = 0u32;
    for (l, &c) in count.iter().enumerate() {
        if c > 0 {
            if let Some(m) = map.get_mut(l) {
                *m = k as u8;
            }
            k += 1;
        }
    }
    for l in labels.iter_mut() {
        *l = u32::from(map.get(*l as usize).copied().unwrap_or(0));
    }
    Ok(k as usize)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::vec;
    use std::vec::Vec;

    fn link(points: &[f32]) -> Vec<MergeStep> {
        let n = points.len();
        let mut s = vec![ClusterScratch::<1>::EMPTY; n];
        let mut st = vec![MergeStep::EMPTY; n.saturating_sub(1)];
        assert_eq!(ward_linkage::<1>(points, &mut s, &mut st), Ok(n));
        st
    }

    #[test]
    fn three_points_by_hand() {
        // 0, 1, 3: merge {0,1} at 1; then {0,1} with 3: 2·2·1/3·(3 − 0.5)² = 25/3.
        let st = link(&[0.0, 1.0, 3.0]);
        assert_eq!((st[0].cluster1, st[0].cluster2, st[0].size), (0, 1, 2));
        assert!((st[0].height - 1.0).abs() < 1e-12);
        assert_eq!((st[1].cluster1, st[1].cluster2, st[1].size), (2, 3, 3));
        assert!((st[1].height - libm::sqrt(25.0 / 3.0)).abs() < 1e-12);
    }

    #[test]
    fn one_point_and_errors() {
        let mut s = [ClusterScratch::<1>::EMPTY; 2];
        let mut st: [MergeStep; 0] = [];
        assert_eq!(ward_linkage::<1>(&[0.5], &mut s, &mut st), Ok(1));
        let mut lab = [9u32];
        assert_eq!(labels_at_threshold(&st, 0.1, &mut s, &mut lab), Ok(1));
        assert_eq!(lab, [0]);
        assert_eq!(
            ward_linkage::<1>(&[], &mut s, &mut st),
            Err(ClusterError::NoPoints)
        );
        assert_eq!(
            ward_linkage::<2>(&[1.0, 2.0, 3.0], &mut [ClusterScratch::EMPTY; 4], &mut st),
            Err(ClusterError::BadDimension)
        );
        assert_eq!(
            ward_linkage::<1>(&[0.0, f32::NAN], &mut s, &mut [MergeStep::EMPTY]),
            Err(ClusterError::NonFinite(1))
        );
        assert_eq!(
            ward_linkage::<1>(&[0.0, 1.0, 2.0], &mut s, &mut [MergeStep::EMPTY; 2]),
            Err(ClusterError::ScratchTooSmall { needed: 3, got: 2 })
        );
        assert_eq!(
            ward_linkage::<1>(&[0.0, 1.0], &mut s, &mut st),
            Err(ClusterError::StepsTooSmall { needed: 1, got: 0 })
        );
        // Zero-capacity scratch.
        assert_eq!(
            ward_linkage::<1>(&[0.0, 1.0], &mut [], &mut [MergeStep::EMPTY]),
            Err(ClusterError::ScratchTooSmall { needed: 2, got: 0 })
        );
    }

    #[test]
    fn threshold_is_strict_and_labels_follow_first_appearance() {
        // 0.5, 0.0, 0.52, 1.0: merges {0,2} at 0.02, then {1} … heights known.
        let pts = [0.5, 0.0, 0.52, 1.0];
        let st = link(&pts);
        let h0 = st[0].height;
        let mut s = [ClusterScratch::<1>::EMPTY; 4];
        let mut lab = [0u32; 4];
        // At exactly h0 the merge is not applied (sklearn: heights ≥ t count as cuts).
        assert_eq!(labels_at_threshold(&st, h0, &mut s, &mut lab), Ok(4));
        assert_eq!(lab, [0, 1, 2, 3]);
        assert_eq!(
            labels_at_threshold(&st, h0.next_up(), &mut s, &mut lab),
            Ok(3)
        );
        assert_eq!(lab, [0, 1, 0, 2]);
        assert_eq!(labels_for_clusters(&st, 1, &mut s, &mut lab), Ok(1));
        assert_eq!(lab, [0; 4]);
    }

    #[test]
    fn schedule_cut_matches_brute_force_loop() {
        let pts: Vec<f32> = (0..40)
            .map(|i| (i * 37 % 41) as f32 / 41.0)
            .map(|x| x * x)
            .collect();
        let st = link(&pts);
        for sched in [ThresholdSchedule::PAPER, ThresholdSchedule::REFERENCE] {
            for k in 1..8 {
                let cut = sched.cut(&st, k);
                // The loop the reference runs: t_i = start + i·step, or (accumulating, as the
                // reference's `+= 0.01`) the running sum.
                let mut i = 0.0;
                let mut t = sched.start;
                let at = |i: f64, t: f64| {
                    if sched.accumulate {
                        t
                    } else {
                        sched.threshold(i)
                    }
                };
                while clusters_at(&st, at(i, t)) > k {
                    i += 1.0;
                    t += sched.step;
                }
                assert_eq!(cut.threshold, at(i, t), "k={k}");
                assert_eq!(cut.n_clusters, clusters_at(&st, at(i, t)));
                assert!(cut.n_clusters <= k);
            }
        }
        let exact = ThresholdSchedule::EXACT.cut(&st, 3);
        assert_eq!(exact.n_clusters, 3);
        assert!(clusters_at(&st, exact.threshold.next_down()) > 3);
    }

    #[test]
    fn duplicates_merge_first_at_zero() {
        let st = link(&[0.3, 0.3, 0.9, 0.3, 0.9]);
        assert_eq!(st.iter().filter(|s| s.height == 0.0).count(), 3);
        assert!(st.windows(2).all(|w| w[0].height <= w[1].height));
        let mut s = [ClusterScratch::<1>::EMPTY; 5];
        let mut lab = [0u32; 5];
        assert_eq!(labels_at_threshold(&st, 1e-9, &mut s, &mut lab), Ok(2));
        assert_eq!(lab, [0, 0, 1, 0, 1]);
    }

    #[test]
    fn invalid_dendrogram_is_an_error() {
        let mut s = [ClusterScratch::<1>::EMPTY; 3];
        let mut lab = [0u32; 3];
        let bad = [
            MergeStep {
                cluster1: 0,
                cluster2: 3,
                height: 1.0,
                size: 2,
            },
            MergeStep::EMPTY,
        ];
        assert_eq!(
            labels_for_clusters(&bad, 1, &mut s, &mut lab),
            Err(ClusterError::InvalidDendrogram(0))
        );
        let twice = [
            MergeStep {
                cluster1: 0,
                cluster2: 1,
                height: 1.0,
                size: 2,
            },
            MergeStep {
                cluster1: 0,
                cluster2: 3,
                height: 2.0,
                size: 3,
            },
        ];
        assert_eq!(
            labels_for_clusters(&twice, 1, &mut s, &mut lab),
            Err(ClusterError::InvalidDendrogram(1))
        );
    }

    #[test]
    fn cluster_values_applies_small_n_rule() {
        let vals: Vec<f32> = (0..10).map(|i| i as f32 / 9.0).collect();
        let mut s = [ClusterScratch::<1>::EMPTY; 10];
        let mut st = [MergeStep::EMPTY; 9];
        let mut lab = [0u32; 10];
        let cut = cluster_values(
            &vals,
            5,
            &ThresholdSchedule::PAPER,
            &mut s,
            &mut st,
            &mut lab,
        )
        .unwrap();
        assert!(cut.n_clusters <= 2);
        assert_eq!(effective_max_clusters(21, 5), 5);
    }
}
