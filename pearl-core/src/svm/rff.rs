//! Random Fourier features (Rahimi & Recht 2007): [`train_rff`] draws the map
//! `z(x) = √(2/D) · cos(W x + b)` and trains the linear SVM on `z`, approximating an RBF kernel.

use core::f64::consts::PI;

use super::model::normalise;
use super::train::{Inputs, TrainSet, fit_normalisation, fit_on_features, prepare};
#[cfg(doc)]
use super::train_linear;
use super::{MAX_RFF, RffClassifier, SvmConfig, SvmError, SvmScratch, TrainReport};
use crate::math;
use crate::rng::Pcg32;
use crate::space::MAX_STATE_VARS;

/// How the bandwidth `γ` of the approximated RBF kernel is chosen.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum Gamma {
    /// scikit-learn's `gamma="scale"`, the reference's choice: `1 / (n_features · Var(X))` over
    /// all entries of the normalised training features (1 when that variance is 0).
    Scale,
    /// A fixed `γ > 0`.
    Value(f64),
}

/// Random-Fourier-feature options for [`train_rff`].
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct RffConfig {
    /// Number of random features `D`, `1..=MAX_RFF`.
    pub components: u8,
    /// Kernel bandwidth.
    pub gamma: Gamma,
}

/// A standard normal draw (Box–Muller, the cosine branch) from `rng`.
pub(super) fn normal(rng: &mut Pcg32) -> f64 {
    let u1 = 1.0 - rng.next_f64(); // (0, 1]
    let u2 = rng.next_f64();
    math::sqrt(-2.0 * math::ln(u1)) * math::cos(2.0 * PI * u2)
}

/// [`train_linear`] behind random Fourier features (the RBF-kernel option of docs/algorithm.md §6): the same
/// normalisation, then `z(x) = √(2/D)·cos(W x + b)` with `W ~ N(0, 2γ I)` and `b ~ U(0, 2π)`
/// drawn from `rng` (row by row of `W`, then `b`), then the same cross-validated one-vs-rest
/// SVM on `z`. Cross-validation uses the same features (the reference cross-validates a linear
/// kernel even when the final kernel is RBF).
///
/// `features` needs `rows.len() × rff.components` entries.
///
/// # Errors
///
/// As [`train_linear`]; [`SvmError::InvalidConfig`] for `components` outside `1..=MAX_RFF` or
/// a fixed `γ ≤ 0`. On error `out` is [`RffClassifier::EMPTY`].
pub fn train_rff<S: AsRef<[f32]>>(
    set: TrainSet<'_, S>,
    cfg: &SvmConfig,
    rff: &RffConfig,
    scratch: &mut [SvmScratch],
    features: &mut [f32],
    rng: &mut Pcg32,
    out: &mut RffClassifier,
) -> Result<TrainReport, SvmError> {
    *out = RffClassifier::EMPTY;
    let inputs = Inputs::new(set, cfg);
    let result = train_rff_inner(&inputs, rff, scratch, features, rng, out);
    if result.is_err() {
        *out = RffClassifier::EMPTY;
    }
    result
}

pub(super) fn train_rff_inner<S: AsRef<[f32]>>(
    inputs: &Inputs<'_, S>,
    rff: &RffConfig,
    scratch: &mut [SvmScratch],
    features: &mut [f32],
    rng: &mut Pcg32,
    out: &mut RffClassifier,
) -> Result<TrainReport, SvmError> {
    let d = usize::from(rff.components);
    if d == 0 || d > MAX_RFF {
        return Err(SvmError::InvalidConfig);
    }
    if let Gamma::Value(g) = rff.gamma
        && !(g > 0.0 && g.is_finite())
    {
        return Err(SvmError::InvalidConfig);
    }
    let (rows, n_vars) = (inputs.rows, inputs.n_vars);
    let prep = prepare(inputs, scratch)?;
    let nf = fit_normalisation(rows, n_vars, &mut out.vars, &mut out.offset, &mut out.scale)?;
    out.n_features = nf;
    let gamma = match rff.gamma {
        Gamma::Value(g) => g,
        Gamma::Scale => {
            // Var over all n × nf normalised entries (Welford).
            let (mut count, mut mean, mut m2) = (0.0f64, 0.0f64, 0.0f64);
            let mut x = [0.0f32; MAX_STATE_VARS];
            for r in rows {
                let k = normalise(nf, &out.vars, &out.offset, &out.scale, r.as_ref(), &mut x);
                for &v in x.iter().take(k) {
                    count += 1.0;
                    let dv = f64::from(v) - mean;
                    mean += dv / count;
                    m2 += dv * (f64::from(v) - mean);
                }
            }
            let var = if count > 0.0 { m2 / count } else { 0.0 };
            if var > 0.0 {
                1.0 / (f64::from(nf) * var)
            } else {
                1.0
            }
        }
    };
    let sd = math::sqrt(2.0 * gamma);
    for w in out.projection.iter_mut().take(d) {
        for wj in w.iter_mut().take(usize::from(nf)) {
            *wj = (sd * normal(rng)) as f32;
        }
    }
    for b in out.phase.iter_mut().take(d) {
        *b = (2.0 * PI * rng.next_f64()) as f32;
    }
    out.n_components = d as u8;
    fit_on_features(inputs, prep, d, features, rng, out, gamma)
}
