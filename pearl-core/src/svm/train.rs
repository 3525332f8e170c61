//! Training: [`train_linear`], and the steps it shares with [`super::train_rff`]: the input
//! checks, the min–max normalisation, the cross-validated fit on the mapped features, and
//! dropping the classes no training point is predicted as.

use super::classes::Classes;
use super::cv::select_and_fit;
use super::{
    LinearClassifier, MAX_CLASSES, MAX_RFF, RffClassifier, SolveOutcome, SvmConfig, SvmError,
    SvmScratch,
};
use crate::rng::Pcg32;
use crate::space::MAX_STATE_VARS;

/// What training did, besides the classifier it wrote.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrainReport {
    /// The `C` of the final fit.
    pub c: f64,
    /// Cross-validation folds used (0: no cross-validation, `C` = [`SvmConfig::c_default`]).
    pub folds: u8,
    /// Mean fold accuracy per `c_grid` entry (NaN without cross-validation).
    pub cv_accuracy: [f64; 3],
    /// Binary cross-validation solves that hit the iteration cap.
    pub cv_capped: u32,
    /// The final fit's outcome (the worst over its binary problems).
    pub outcome: SolveOutcome,
    /// Stored classes (children).
    pub n_classes: u8,
    /// Stored class `c` → the original label it predicts (`class_map[..n_classes]`).
    pub class_map: [u32; MAX_CLASSES],
    /// Fraction of training points whose stored class maps back to their own label.
    pub train_accuracy: f64,
    /// The `γ` used (random Fourier features only; 0 for [`train_linear`]).
    pub gamma: f64,
}

/// Checks the shared inputs; returns `n`.
pub(super) fn check_inputs<S: AsRef<[f32]>>(
    rows: &[S],
    labels: &[u32],
    cfg: &SvmConfig,
    scratch_len: usize,
) -> Result<usize, SvmError> {
    if !cfg.is_valid() {
        return Err(SvmError::InvalidConfig);
    }
    let n = rows.len();
    if labels.len() != n {
        return Err(SvmError::LengthMismatch);
    }
    if n < 2 {
        return Err(SvmError::TooFewSamples);
    }
    if n > u32::MAX as usize {
        return Err(SvmError::ScratchTooSmall {
            needed: n,
            got: u32::MAX as usize,
        });
    }
    if scratch_len < n {
        return Err(SvmError::ScratchTooSmall {
            needed: n,
            got: scratch_len,
        });
    }
    Ok(n)
}

/// Min–max normalisation of the variables `0..n_vars` that are not constant over `rows`
/// (reference: `np.ptp(states, axis=0) != 0`, then `(s − min) / (max − min)`; here the scale is
/// stored as `1 / (max − min)` in `f32`). Returns the number of features.
pub(super) fn fit_normalisation<S: AsRef<[f32]>>(
    rows: &[S],
    n_vars: usize,
    vars: &mut [u8; MAX_STATE_VARS],
    offset: &mut [f32; MAX_STATE_VARS],
    scale: &mut [f32; MAX_STATE_VARS],
) -> Result<u8, SvmError> {
    let mut nf = 0usize;
    for v in 0..n_vars.min(MAX_STATE_VARS) {
        let mut lo = f32::INFINITY;
        let mut hi = f32::NEG_INFINITY;
        for (i, r) in rows.iter().enumerate() {
            let x = r.as_ref().get(v).copied().unwrap_or(0.0);
            if !x.is_finite() {
                return Err(SvmError::NonFinite(i));
            }
            lo = lo.min(x);
            hi = hi.max(x);
        }
        if hi > lo {
            let sc = (1.0 / (f64::from(hi) - f64::from(lo))) as f32;
            if sc.is_finite()
                && sc > 0.0
                && let (Some(va), Some(o), Some(s)) =
                    (vars.get_mut(nf), offset.get_mut(nf), scale.get_mut(nf))
            {
                *va = v as u8;
                *o = lo;
                *s = sc;
                nf += 1;
            }
        }
    }
    if nf == 0 {
        return Err(SvmError::NoFeatures);
    }
    Ok(nf as u8)
}

/// Keeps the classes in `hit` (in order), moving their rows to the front and clearing the rest;
/// fills `class_map`. Returns how many were kept.
pub(super) fn keep_predicted<const W: usize>(
    hit: &[bool; MAX_CLASSES],
    classes: &Classes,
    weights: &mut [[f32; W]; MAX_CLASSES],
    bias: &mut [f32; MAX_CLASSES],
    class_map: &mut [u32; MAX_CLASSES],
) -> usize {
    let mut m = 0usize;
    for c in 0..classes.k.min(MAX_CLASSES) {
        if hit.get(c) != Some(&true) {
            continue;
        }
        let (Some(&wc), Some(&bc), Some(&lc)) =
            (weights.get(c), bias.get(c), classes.labels.get(c))
        else {
            continue;
        };
        if let (Some(wm), Some(bm), Some(cm)) =
            (weights.get_mut(m), bias.get_mut(m), class_map.get_mut(m))
        {
            *wm = wc;
            *bm = bc;
            *cm = lc;
        }
        m += 1;
    }
    for ((w, b), cm) in weights
        .iter_mut()
        .zip(bias.iter_mut())
        .zip(class_map.iter_mut())
        .skip(m)
    {
        *w = [0.0; W];
        *b = 0.0;
        *cm = 0;
    }
    m
}

/// Which dense classes `predict` gives on the training rows.
pub(super) fn predicted<S: AsRef<[f32]>>(
    rows: &[S],
    predict: impl Fn(&[f32]) -> usize,
) -> [bool; MAX_CLASSES] {
    let mut hit = [false; MAX_CLASSES];
    for r in rows {
        if let Some(h) = hit.get_mut(predict(r.as_ref())) {
            *h = true;
        }
    }
    hit
}

/// Fraction of rows whose mapped prediction equals their label.
pub(super) fn accuracy<S: AsRef<[f32]>>(
    rows: &[S],
    labels: &[u32],
    class_map: &[u32; MAX_CLASSES],
    predict: impl Fn(&[f32]) -> usize,
) -> f64 {
    let right = rows
        .iter()
        .zip(labels)
        .filter(|(r, l)| class_map.get(predict(r.as_ref())) == Some(*l))
        .count();
    right as f64 / rows.len().max(1) as f64
}

/// Trains the multi-class linear SVM of a flexible refinement (docs/algorithm.md §3.4; see the
/// [module docs](super)) on `rows` (states; variables `0..n_vars` are candidates) labelled by
/// `labels` (cluster labels, any `u32`s, at most [`MAX_CLASSES`] distinct), into `out`.
///
/// Storage: `scratch` needs `rows.len()` entries; `features` needs `rows.len() ×` (number of
/// non-constant variables) entries — `rows.len() × n_vars` always suffices. `rng` shuffles the
/// solver's passes (results are a deterministic function of its state).
///
/// On success `out` holds the stored classes `0..n_classes`; `report.class_map` maps each back
/// to its label.
///
/// # Errors
///
/// Input and storage problems as [`SvmError`] describes; [`SvmError::OneClassPredicted`] when the
/// split should be skipped. On error `out` is [`LinearClassifier::EMPTY`].
pub fn train_linear<S: AsRef<[f32]>>(
    set: TrainSet<'_, S>,
    cfg: &SvmConfig,
    scratch: &mut [SvmScratch],
    features: &mut [f32],
    rng: &mut Pcg32,
    out: &mut LinearClassifier,
) -> Result<TrainReport, SvmError> {
    *out = LinearClassifier::EMPTY;
    let inputs = Inputs::new(set, cfg);
    let result = train_linear_inner(&inputs, scratch, features, rng, out);
    if result.is_err() {
        *out = LinearClassifier::EMPTY;
    }
    result
}

/// The samples a classifier is trained on ([`train_linear`], [`super::train_rff`]).
#[derive(Debug)]
pub struct TrainSet<'a, S> {
    /// The states (each at least `n_vars` long).
    pub rows: &'a [S],
    /// Variables `0..n_vars` of each state are candidate features.
    pub n_vars: usize,
    /// One label per state.
    pub labels: &'a [u32],
}

impl<S> Clone for TrainSet<'_, S> {
    fn clone(&self) -> Self {
        *self
    }
}

impl<S> Copy for TrainSet<'_, S> {}

impl<'a, S> Inputs<'a, S> {
    /// The set with its configuration.
    pub(super) fn new(set: TrainSet<'a, S>, cfg: &'a SvmConfig) -> Self {
        let TrainSet {
            rows,
            n_vars,
            labels,
        } = set;
        Inputs {
            rows,
            n_vars,
            labels,
            cfg,
        }
    }
}

/// The training inputs both trainers take (a [`TrainSet`] and its configuration).
pub(super) struct Inputs<'a, S> {
    /// The states.
    pub(super) rows: &'a [S],
    /// Variables `0..n_vars` of each state are candidate features.
    pub(super) n_vars: usize,
    /// One label per state.
    pub(super) labels: &'a [u32],
    /// The training configuration.
    pub(super) cfg: &'a SvmConfig,
}

/// What [`prepare`] hands on: the used scratch entries, each reset and holding its sample's
/// dense class, and the classes.
pub(super) struct Prepared<'s> {
    /// `scratch[..rows.len()]`.
    pub(super) sc: &'s mut [SvmScratch],
    /// The distinct labels.
    pub(super) classes: Classes,
}

pub(super) fn train_linear_inner<S: AsRef<[f32]>>(
    inputs: &Inputs<'_, S>,
    scratch: &mut [SvmScratch],
    features: &mut [f32],
    rng: &mut Pcg32,
    out: &mut LinearClassifier,
) -> Result<TrainReport, SvmError> {
    let prep = prepare(inputs, scratch)?;
    let nf = fit_normalisation(
        inputs.rows,
        inputs.n_vars,
        &mut out.vars,
        &mut out.offset,
        &mut out.scale,
    )?;
    out.n_features = nf;
    fit_on_features(inputs, prep, usize::from(nf), features, rng, out, 0.0)
}

/// The first steps of both trainers: checks the inputs and returns the used scratch entries,
/// each reset and holding its sample's dense class, with the classes.
pub(super) fn prepare<'s, S: AsRef<[f32]>>(
    inputs: &Inputs<'_, S>,
    scratch: &'s mut [SvmScratch],
) -> Result<Prepared<'s>, SvmError> {
    let (rows, labels, cfg) = (inputs.rows, inputs.labels, inputs.cfg);
    let n = check_inputs(rows, labels, cfg, scratch.len())?;
    let sc = scratch.get_mut(..n).ok_or(SvmError::Internal)?;
    let classes = Classes::new(labels)?;
    for (e, &l) in sc.iter_mut().zip(labels) {
        *e = SvmScratch::EMPTY;
        e.class = classes.dense(l);
    }
    Ok(Prepared { sc, classes })
}

/// What the shared end of training needs of a classifier whose input map is already set: its
/// feature map, its prediction, and its per-class weights (`W` a class) and biases.
pub(super) trait Trainable<const W: usize> {
    fn map(&self, s: &[f32], out: &mut [f32]) -> usize;
    fn class_of(&self, s: &[f32]) -> usize;
    fn weights_bias(&mut self) -> (&mut [[f32; W]; MAX_CLASSES], &mut [f32; MAX_CLASSES]);
    fn set_classes(&mut self, n: u8);
}

impl Trainable<MAX_STATE_VARS> for LinearClassifier {
    fn map(&self, s: &[f32], out: &mut [f32]) -> usize {
        self.features(s, out)
    }
    fn class_of(&self, s: &[f32]) -> usize {
        self.predict(s)
    }
    fn weights_bias(
        &mut self,
    ) -> (
        &mut [[f32; MAX_STATE_VARS]; MAX_CLASSES],
        &mut [f32; MAX_CLASSES],
    ) {
        (&mut self.weights, &mut self.bias)
    }
    fn set_classes(&mut self, n: u8) {
        self.n_classes = n;
    }
}

impl Trainable<MAX_RFF> for RffClassifier {
    fn map(&self, s: &[f32], out: &mut [f32]) -> usize {
        self.features(s, out)
    }
    fn class_of(&self, s: &[f32]) -> usize {
        self.predict(s)
    }
    fn weights_bias(&mut self) -> (&mut [[f32; MAX_RFF]; MAX_CLASSES], &mut [f32; MAX_CLASSES]) {
        (&mut self.weights, &mut self.bias)
    }
    fn set_classes(&mut self, n: u8) {
        self.n_classes = n;
    }
}

/// The shared end of both trainers: maps every row to its `dim` features in `features`, runs
/// the cross-validated one-vs-rest fit into `out`'s weights, drops the classes no training row
/// is predicted as, and reports (`gamma` as given).
pub(super) fn fit_on_features<S: AsRef<[f32]>, const W: usize, C: Trainable<W>>(
    inputs: &Inputs<'_, S>,
    prep: Prepared<'_>,
    dim: usize,
    features: &mut [f32],
    rng: &mut Pcg32,
    out: &mut C,
    gamma: f64,
) -> Result<TrainReport, SvmError> {
    let (rows, labels, cfg) = (inputs.rows, inputs.labels, inputs.cfg);
    let Prepared { sc, classes } = prep;
    let classes = &classes;
    let got = features.len();
    let needed = sc
        .len()
        .checked_mul(dim)
        .ok_or(SvmError::FeaturesTooSmall {
            needed: usize::MAX,
            got,
        })?;
    let x = features
        .get_mut(..needed)
        .ok_or(SvmError::FeaturesTooSmall { needed, got })?;
    for (chunk, r) in x.chunks_exact_mut(dim).zip(rows) {
        out.map(r.as_ref(), chunk);
    }
    let x = &*x;
    let (weights, bias) = out.weights_bias();
    let fit = select_and_fit(x, dim, sc, classes, cfg, rng, |c, w, b| {
        if let (Some(wc), Some(bc)) = (weights.get_mut(c), bias.get_mut(c)) {
            for (o, &v) in wc.iter_mut().zip(w) {
                *o = v as f32;
            }
            *bc = b as f32;
        }
    });
    out.set_classes(classes.k as u8);
    let hit = predicted(rows, |s| out.class_of(s));
    let mut class_map = [0u32; MAX_CLASSES];
    let (weights, bias) = out.weights_bias();
    let m = keep_predicted(&hit, classes, weights, bias, &mut class_map);
    out.set_classes(m as u8);
    if m < 2 {
        return Err(SvmError::OneClassPredicted);
    }
    Ok(TrainReport {
        c: fit.c,
        folds: fit.folds,
        cv_accuracy: fit.cv_accuracy,
        cv_capped: fit.cv_capped,
        outcome: fit.outcome,
        n_classes: m as u8,
        class_map,
        train_accuracy: accuracy(rows, labels, &class_map, |s| out.class_of(s)),
        gamma,
    })
}
