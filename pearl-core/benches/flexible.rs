//! One flexible refinement's learning job (docs/algorithm.md §3.4), at the size PEARL meets on Pinball:
//! Ward clustering of 2 000 J values, the threshold-schedule cut (paper schedule, at most 4
//! clusters), and the cross-validated linear SVM (3 C values × k folds, then the final fit) on
//! 2 000 samples of a 4-variable state.
//!
//! `cargo bench -p pearl-core --bench flexible`. Besides criterion's estimates, the bench prints
//! the median of 31 timed runs of the whole job (target: under 50 ms).

use std::hint::black_box;
use std::time::Instant;

use criterion::{Criterion, criterion_group, criterion_main};
use pearl_core::cluster::{
    ClusterScratch, MergeStep, ThresholdSchedule, cluster_values, labels_for_clusters, ward_linkage,
};
use pearl_core::rng::Pcg32;
use pearl_core::svm::{
    LinearClassifier, SvmConfig, SvmScratch, TrainReport, TrainSet, train_linear,
};

const N: usize = 2000;
const VARS: usize = 4;
const MAX_CLUSTERS: usize = 4;

/// States in a Pinball-like box and a J that is piecewise in two of the variables plus noise,
/// min–max normalised to [0, 1] as the reference does.
fn data() -> (Vec<[f32; VARS]>, Vec<f32>) {
    let mut g = Pcg32::new(2026, 1);
    let mut states = Vec::with_capacity(N);
    let mut j = Vec::with_capacity(N);
    for _ in 0..N {
        let s = [
            g.next_f32(),
            g.next_f32(),
            2.0 * g.next_f32() - 1.0,
            2.0 * g.next_f32() - 1.0,
        ];
        let base = if s[0] + 0.5 * s[1] > 0.8 {
            1.0
        } else if s[1] > 0.6 {
            0.5
        } else {
            0.0
        };
        j.push(base + 0.15 * (g.next_f32() - 0.5) + 0.05 * s[2]);
        states.push(s);
    }
    let (lo, hi) = j
        .iter()
        .fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), &x| {
            (a.min(x), b.max(x))
        });
    for x in &mut j {
        *x = (*x - lo) / (hi - lo);
    }
    (states, j)
}

struct Buffers {
    cs: Vec<ClusterScratch<1>>,
    steps: Vec<MergeStep>,
    labels: Vec<u32>,
    ss: Vec<SvmScratch>,
    feat: Vec<f32>,
    clf: LinearClassifier,
}

impl Buffers {
    fn new() -> Self {
        Buffers {
            cs: vec![ClusterScratch::EMPTY; N],
            steps: vec![MergeStep::EMPTY; N - 1],
            labels: vec![0; N],
            ss: vec![SvmScratch::EMPTY; N],
            feat: vec![0.0; N * VARS],
            clf: LinearClassifier::EMPTY,
        }
    }
}

/// The whole job: cluster, cut, train. Returns (clusters, report).
fn job(states: &[[f32; VARS]], j: &[f32], b: &mut Buffers) -> (usize, TrainReport) {
    let cut = cluster_values(
        j,
        MAX_CLUSTERS,
        &ThresholdSchedule::PAPER,
        &mut b.cs,
        &mut b.steps,
        &mut b.labels,
    )
    .expect("clustering");
    let mut rng = Pcg32::new(7, 2);
    let rep = train_linear(
        TrainSet {
            rows: states,
            n_vars: VARS,
            labels: &b.labels,
        },
        &SvmConfig::new(),
        &mut b.ss,
        &mut b.feat,
        &mut rng,
        &mut b.clf,
    )
    .expect("training");
    (cut.n_clusters, rep)
}

fn median_ms(mut f: impl FnMut()) -> f64 {
    let mut t: Vec<f64> = (0..31)
        .map(|_| {
            let s = Instant::now();
            f();
            s.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    t.sort_by(f64::total_cmp);
    t[t.len() / 2]
}

fn flexible(c: &mut Criterion) {
    let (states, j) = data();
    let mut b = Buffers::new();
    let (k, rep) = job(&states, &j, &mut b);
    eprintln!(
        "flexible job: {k} clusters, C = {}, {} folds, cv accuracy {:?}, final {:?}, \
         train accuracy {:.3}, {} classes kept",
        rep.c, rep.folds, rep.cv_accuracy, rep.outcome, rep.train_accuracy, rep.n_classes
    );
    let whole = median_ms(|| {
        black_box(job(&states, &j, &mut b));
    });
    let ward = median_ms(|| {
        black_box(ward_linkage::<1>(&j, &mut b.cs, &mut b.steps).expect("ward"));
    });
    let cut = median_ms(|| {
        let c = ThresholdSchedule::PAPER.cut(&b.steps, MAX_CLUSTERS);
        black_box(
            labels_for_clusters(&b.steps, c.n_clusters, &mut b.cs, &mut b.labels).expect("cut"),
        );
    });
    eprintln!(
        "median of 31 runs: whole job {whole:.2} ms (ward {ward:.2} ms, cut {cut:.3} ms, \
         svm ≈ {:.2} ms)",
        whole - ward - cut
    );

    let mut g = c.benchmark_group("flexible");
    g.sample_size(20);
    g.bench_function("ward_cut_cv_svm_2000x4", |bench| {
        bench.iter(|| black_box(job(&states, &j, &mut b)))
    });
    g.bench_function("ward_linkage_2000", |bench| {
        bench.iter(|| black_box(ward_linkage::<1>(&j, &mut b.cs, &mut b.steps)))
    });
    g.finish();
}

criterion_group!(benches, flexible);
criterion_main!(benches);
