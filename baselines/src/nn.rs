//! Small fixed-architecture multilayer perceptrons with explicit backpropagation, Adam, gradient
//! norm clipping and Polyak averaging: the numeric layer of the baselines.
//!
//! Why hand-written: the baselines' networks are one or two hidden layers of 128–256 units, run
//! on batches of a few hundred rows, so a general tensor library spends its time allocating and
//! dispatching (see the crate README for the measurements). Here a network is a list of layer
//! sizes and one flat `f32` parameter vector; a [`Tape`] holds every buffer a forward and a
//! backward pass need, allocated once for a maximum batch; the products go through
//! [`crate::gemm`]. Nothing allocates after construction.
//!
//! Layout of [`Mlp::params`]: layer by layer, the weight matrix `W` (`out × in`, row-major, as
//! PyTorch's `nn.Linear.weight`) then the bias `b` (`out`). A layer computes `y = act(x·Wᵀ + b)`
//! over a batch of row vectors; hidden layers use the network's hidden activation, the last
//! layer its output activation. The same shapes serve MP-DQN (ReLU hidden, linear output) and
//! HyAR's TD3 and VAE (ReLU hidden, `tanh` heads).
//!
//! `f32` throughout: the authors' PyTorch code runs in `float32`, and the products' speed halves
//! in `f64`. Gradient checks are run in `f32` with central differences (see the tests).

use pearl_core::rng::Pcg32;

use crate::gemm::{Mat, gemm};

/// An activation function.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Activation {
    /// `max(0, x)` (PyTorch's `F.relu`; its derivative at 0 is taken as 0, as PyTorch does).
    Relu,
    /// `tanh(x)`.
    Tanh,
    /// The identity.
    Identity,
}

impl Activation {
    /// `relu`, `tanh` or `identity`.
    pub fn name(self) -> &'static str {
        match self {
            Activation::Relu => "relu",
            Activation::Tanh => "tanh",
            Activation::Identity => "identity",
        }
    }

    fn apply(self, v: &mut [f32]) {
        match self {
            Activation::Relu => v.iter_mut().for_each(|x| *x = x.max(0.0)),
            Activation::Tanh => v.iter_mut().for_each(|x| *x = x.tanh()),
            Activation::Identity => {}
        }
    }
    /// `d ← d ⊙ act'(·)`, written from the activation's output `y`.
    fn backprop(self, y: &[f32], d: &mut [f32]) {
        match self {
            // Always a store (a select, not a branch), so that it vectorises.
            Activation::Relu => d
                .iter_mut()
                .zip(y)
                .for_each(|(d, &y)| *d = if y <= 0.0 { 0.0 } else { *d }),
            Activation::Tanh => d.iter_mut().zip(y).for_each(|(d, &y)| *d *= 1.0 - y * y),
            Activation::Identity => {}
        }
    }
}

/// How a layer's weights are drawn by [`Mlp::init`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Init {
    /// `nn.init.kaiming_normal_` (fan-in, ReLU gain): `N(0, 2/in)`; bias 0.
    KaimingNormal,
    /// `N(0, std²)`; bias 0.
    Normal(f32),
    /// All zero, bias 0.
    Zero,
    /// PyTorch's default `nn.Linear` initialisation: weight and bias `U(−1/√in, 1/√in)`.
    TorchDefault,
}

/// One standard normal draw (Box–Muller on two uniforms of `rng`).
pub fn normal(rng: &mut Pcg32) -> f64 {
    // 1 − u lies in (0, 1], so the logarithm is finite.
    let u1 = 1.0 - rng.next_f64();
    let u2 = rng.next_f64();
    (-2.0 * u1.ln()).sqrt() * (core::f64::consts::TAU * u2).cos()
}

/// A multilayer perceptron: its sizes, activations and parameters.
#[derive(Clone, Debug, PartialEq)]
pub struct Mlp {
    sizes: Vec<usize>,
    hidden: Activation,
    output: Activation,
    /// Offsets of each layer's `W` in [`Mlp::params`] (its `b` follows `W`).
    offsets: Vec<usize>,
    /// Every parameter, layer by layer: `W` (`out × in`, row-major) then `b`.
    pub params: Vec<f32>,
}

impl Mlp {
    /// A network with layer sizes `sizes` (input, hidden…, output; at least two entries, none
    /// zero) and all parameters zero.
    ///
    /// # Panics
    /// Fewer than two sizes or a zero size (a programmer error; configurations are checked
    /// before this).
    pub fn new(sizes: &[usize], hidden: Activation, output: Activation) -> Self {
        assert!(
            sizes.len() >= 2 && sizes.iter().all(|&s| s > 0),
            "bad MLP sizes {sizes:?}"
        );
        let mut offsets = Vec::with_capacity(sizes.len() - 1);
        let mut n = 0;
        for w in sizes.windows(2) {
            offsets.push(n);
            n += w[1] * w[0] + w[1];
        }
        Mlp {
            sizes: sizes.to_vec(),
            hidden,
            output,
            offsets,
            params: vec![0.0; n],
        }
    }

    /// The layer sizes.
    pub fn sizes(&self) -> &[usize] {
        &self.sizes
    }

    /// The hidden layers' activation and the output layer's.
    pub fn activations(&self) -> (Activation, Activation) {
        (self.hidden, self.output)
    }
    /// Input width.
    pub fn input(&self) -> usize {
        self.sizes[0]
    }
    /// Output width.
    pub fn output(&self) -> usize {
        self.sizes[self.sizes.len() - 1]
    }
    /// Number of layers (weight matrices).
    pub fn layers(&self) -> usize {
        self.sizes.len() - 1
    }
    /// Number of parameters.
    pub fn len(&self) -> usize {
        self.params.len()
    }
    /// `true` for a network without parameters (never: every layer has a bias).
    pub fn is_empty(&self) -> bool {
        self.params.is_empty()
    }
    /// The range of layer `l`'s weight matrix in [`Mlp::params`].
    pub fn weight_range(&self, l: usize) -> core::ops::Range<usize> {
        let o = self.offsets[l];
        o..o + self.sizes[l + 1] * self.sizes[l]
    }
    /// The range of layer `l`'s bias in [`Mlp::params`].
    pub fn bias_range(&self, l: usize) -> core::ops::Range<usize> {
        let o = self.offsets[l] + self.sizes[l + 1] * self.sizes[l];
        o..o + self.sizes[l + 1]
    }

    /// Draws layer `l`'s weights and bias by `init`, in row-major order from `rng`.
    pub fn init_layer(&mut self, l: usize, init: Init, rng: &mut Pcg32) {
        let fan_in = self.sizes[l] as f64;
        let (w, b) = (self.weight_range(l), self.bias_range(l));
        match init {
            Init::KaimingNormal | Init::Normal(_) => {
                let std = match init {
                    Init::Normal(s) => f64::from(s),
                    _ => (2.0 / fan_in).sqrt(),
                };
                for p in &mut self.params[w] {
                    *p = (std * normal(rng)) as f32;
                }
                self.params[b].fill(0.0);
            }
            Init::Zero => {
                self.params[w].fill(0.0);
                self.params[b].fill(0.0);
            }
            Init::TorchDefault => {
                let bound = 1.0 / fan_in.sqrt();
                for p in &mut self.params[w] {
                    *p = rng.uniform(-bound, bound) as f32;
                }
                for p in &mut self.params[b] {
                    *p = rng.uniform(-bound, bound) as f32;
                }
            }
        }
    }

    /// The authors' usual initialisation: hidden layers [`Init::KaimingNormal`], the output
    /// layer `N(0, out_std²)` (or zero weights when `out_std` is `None`), every bias 0.
    pub fn init(&mut self, out_std: Option<f32>, rng: &mut Pcg32) {
        let last = self.layers() - 1;
        for l in 0..last {
            self.init_layer(l, Init::KaimingNormal, rng);
        }
        self.init_layer(last, out_std.map_or(Init::Zero, Init::Normal), rng);
    }

    /// A tape for batches of at most `max_batch` rows.
    pub fn tape(&self, max_batch: usize) -> Tape {
        Tape {
            max_batch,
            batch: 0,
            acts: self
                .sizes
                .iter()
                .map(|&s| vec![0.0; s * max_batch])
                .collect(),
            deltas: self
                .sizes
                .iter()
                .map(|&s| vec![0.0; s * max_batch])
                .collect(),
        }
    }

    /// Forward pass over `batch` rows of `x` (`batch × input`, row-major), recorded in `tape`;
    /// returns the output (`batch × output`).
    ///
    /// # Panics
    /// `batch` above the tape's maximum, or `x` of the wrong length.
    pub fn forward<'t>(&self, x: &[f32], batch: usize, tape: &'t mut Tape) -> &'t [f32] {
        assert!(
            batch <= tape.max_batch && x.len() == batch * self.input(),
            "forward: bad batch"
        );
        tape.batch = batch;
        tape.acts[0][..x.len()].copy_from_slice(x);
        self.run_layers(0, tape);
        &tape.acts[self.layers()][..batch * self.output()]
    }

    fn act_of(&self, l: usize) -> Activation {
        if l + 1 == self.layers() {
            self.output
        } else {
            self.hidden
        }
    }

    /// Layers `from..` of the forward pass, each reading the tape's previous activation.
    fn run_layers(&self, from: usize, tape: &mut Tape) {
        self.run_layers_to(from, self.layers(), tape);
    }

    /// Layers `from..to` of the forward pass.
    fn run_layers_to(&self, from: usize, to: usize, tape: &mut Tape) {
        let batch = tape.batch;
        for l in from..to {
            let (i, o) = (self.sizes[l], self.sizes[l + 1]);
            let (before, after) = tape.acts.split_at_mut(l + 1);
            let input = &before[l][..batch * i];
            let out = &mut after[0][..batch * o];
            let b = &self.params[self.bias_range(l)];
            for row in out.chunks_exact_mut(o) {
                row.copy_from_slice(b);
            }
            let w = &self.params[self.weight_range(l)];
            gemm(batch, i, o, 1.0, Mat::N(input), Mat::T(w), 1.0, out);
            self.act_of(l).apply(out);
        }
    }

    /// For a caller that computes the first layer itself (e.g. MP-DQN's multi-pass, whose `K`
    /// copies share the state's part of it): the buffer where layer 0's output *before* its
    /// activation goes, `batch × sizes[1]`, and the batch size recorded for the rest of the
    /// pass. Then [`Mlp::forward_after_layer0`]; the tape holds no input (a following backward
    /// must stop at layer 0, [`Mlp::backward_to_layer0`]).
    ///
    /// # Panics
    /// `batch` above the tape's maximum, or a network without hidden layer.
    pub fn layer0_preactivation<'t>(&self, tape: &'t mut Tape, batch: usize) -> &'t mut [f32] {
        assert!(
            batch <= tape.max_batch && self.layers() >= 2,
            "layer0: bad batch or net"
        );
        tape.batch = batch;
        &mut tape.acts[1][..batch * self.sizes[1]]
    }

    /// The rest of a forward pass begun by [`Mlp::layer0_preactivation`]; returns the output.
    pub fn forward_after_layer0<'t>(&self, tape: &'t mut Tape) -> &'t [f32] {
        let batch = tape.batch;
        self.act_of(0)
            .apply(&mut tape.acts[1][..batch * self.sizes[1]]);
        self.run_layers(1, tape);
        &tape.acts[self.layers()][..batch * self.output()]
    }

    /// The hidden layers of a forward pass begun by [`Mlp::layer0_preactivation`], without the
    /// output layer (for a caller that computes only some outputs); returns the last hidden
    /// layer's activation (`batch × sizes[layers − 1]`).
    pub fn forward_hidden_after_layer0<'t>(&self, tape: &'t mut Tape) -> &'t [f32] {
        let batch = tape.batch;
        self.act_of(0)
            .apply(&mut tape.acts[1][..batch * self.sizes[1]]);
        let top = self.layers() - 1;
        self.run_layers_to(1, top, tape);
        &tape.acts[top][..batch * self.sizes[top]]
    }

    /// The last hidden layer's activation recorded in `tape` (`batch × sizes[layers − 1]`).
    pub fn last_hidden<'t>(&self, tape: &'t Tape) -> &'t [f32] {
        let top = self.layers() - 1;
        &tape.acts[top][..tape.batch * self.sizes[top]]
    }

    /// The output of the last [`Mlp::forward`] recorded in `tape`.
    pub fn last_output<'t>(&self, tape: &'t Tape) -> &'t [f32] {
        &tape.acts[self.layers()][..tape.batch * self.output()]
    }

    /// Backward pass of the last forward recorded in `tape`, for the loss gradient `dout`
    /// (`batch × output`, with respect to the network's output). Adds the parameter gradient
    /// to `grads` (same layout as [`Mlp::params`]) when given, and writes the input gradient
    /// (`batch × input`) to `dinput` when given.
    ///
    /// # Panics
    /// Slices of the wrong length.
    pub fn backward(
        &self,
        tape: &mut Tape,
        dout: &[f32],
        grads: Option<&mut [f32]>,
        dinput: Option<&mut [f32]>,
    ) {
        let cols = 0..self.input();
        self.backward_cols(tape, dout, grads, dinput.map(|d| (d, cols)));
    }

    /// [`Mlp::backward`] writing only the input gradient's columns `cols` (`batch × cols.len()`
    /// values), e.g. the action parameters of a Q-network's input and not its state.
    ///
    /// # Panics
    /// Slices of the wrong length, or `cols` outside the input.
    pub fn backward_cols(
        &self,
        tape: &mut Tape,
        dout: &[f32],
        grads: Option<&mut [f32]>,
        dinput: Option<(&mut [f32], core::ops::Range<usize>)>,
    ) {
        self.backward_from(tape, dout, grads, self.layers(), 0, dinput);
    }

    /// The backward pass through layers `1..` of a pass begun by
    /// [`Mlp::layer0_preactivation`]: adds their parameter gradient to `grads` (when given; layer
    /// 0's entries are left to the caller) and returns the loss gradient with respect to layer
    /// 0's output before its activation (`batch × sizes[1]`).
    ///
    /// # Panics
    /// Slices of the wrong length, or a network without hidden layer.
    pub fn backward_to_layer0<'t>(
        &self,
        tape: &'t mut Tape,
        dout: &[f32],
        grads: Option<&mut [f32]>,
    ) -> &'t [f32] {
        assert!(self.layers() >= 2, "backward_to_layer0: no hidden layer");
        self.backward_from(tape, dout, grads, self.layers(), 1, None);
        let n = tape.batch * self.sizes[1];
        self.act_of(0)
            .backprop(&tape.acts[1][..n], &mut tape.deltas[1][..n]);
        &tape.deltas[1][..n]
    }

    /// [`Mlp::backward_to_layer0`] for a pass run by [`Mlp::forward_hidden_after_layer0`]:
    /// `dhidden` is the loss gradient with respect to the last hidden activation
    /// (`batch × sizes[layers − 1]`); the output layer's gradient is the caller's.
    ///
    /// # Panics
    /// Slices of the wrong length, or a network without hidden layer.
    pub fn backward_hidden_to_layer0<'t>(
        &self,
        tape: &'t mut Tape,
        dhidden: &[f32],
        grads: Option<&mut [f32]>,
    ) -> &'t [f32] {
        assert!(
            self.layers() >= 2,
            "backward_hidden_to_layer0: no hidden layer"
        );
        let top = self.layers() - 1;
        // With one hidden layer there is no layer between: the gradient is copied in place.
        self.backward_from(tape, dhidden, grads, top, 1, None);
        let n = tape.batch * self.sizes[1];
        self.act_of(0)
            .backprop(&tape.acts[1][..n], &mut tape.deltas[1][..n]);
        &tape.deltas[1][..n]
    }

    /// The backward pass from the gradient `dout` of activation `top` (the output when `top` is
    /// the number of layers) down to layer `stop`.
    fn backward_from(
        &self,
        tape: &mut Tape,
        dout: &[f32],
        mut grads: Option<&mut [f32]>,
        top: usize,
        stop: usize,
        dinput: Option<(&mut [f32], core::ops::Range<usize>)>,
    ) {
        let batch = tape.batch;
        let last = top;
        assert!(dout.len() == batch * self.sizes[top], "backward: bad dout");
        if let Some(g) = grads.as_deref() {
            assert!(g.len() == self.params.len(), "backward: bad grads");
        }
        tape.deltas[last][..dout.len()].copy_from_slice(dout);
        for l in (stop..last).rev() {
            let (i, o) = (self.sizes[l], self.sizes[l + 1]);
            let act = self.act_of(l);
            // delta of this layer's pre-activation
            let (dlo, dhi) = tape.deltas.split_at_mut(l + 1);
            let d = &mut dhi[0][..batch * o];
            act.backprop(&tape.acts[l + 1][..batch * o], d);
            let x = &tape.acts[l][..batch * i];
            if let Some(g) = grads.as_deref_mut() {
                let (wr, br) = (self.weight_range(l), self.bias_range(l));
                // dW (o × i) += dᵀ (o × batch) · x (batch × i)
                gemm(o, batch, i, 1.0, Mat::T(d), Mat::N(x), 1.0, &mut g[wr]);
                let gb = &mut g[br];
                for row in d.chunks_exact(o) {
                    for (g, &v) in gb.iter_mut().zip(row) {
                        *g += v;
                    }
                }
            }
            let w = &self.params[self.weight_range(l)];
            if l > 0 {
                // dx (batch × i) = d (batch × o) · W (o × i)
                gemm(
                    batch,
                    o,
                    i,
                    1.0,
                    Mat::N(d),
                    Mat::N(w),
                    0.0,
                    &mut dlo[l][..batch * i],
                );
            } else if let Some((dx, cols)) = dinput {
                let c = cols.len();
                assert!(
                    cols.end <= i && dx.len() == batch * c,
                    "backward: bad dinput"
                );
                gemm(
                    batch,
                    o,
                    c,
                    1.0,
                    Mat::N(d),
                    Mat::Cols(w, i, cols.start),
                    0.0,
                    dx,
                );
                return;
            }
        }
    }

    /// Polyak averaging towards `source`: `θ ← τ·θ_source + (1 − τ)·θ` (the authors'
    /// `soft_update_target_network`, in that arithmetic order).
    pub fn soft_update(&mut self, source: &Mlp, tau: f32) {
        for (t, &s) in self.params.iter_mut().zip(&source.params) {
            *t = tau * s + (1.0 - tau) * *t;
        }
    }
}

/// The buffers of one forward and backward pass of an [`Mlp`], for batches up to a maximum.
#[derive(Clone, Debug)]
pub struct Tape {
    max_batch: usize,
    batch: usize,
    /// `acts[0]` is the input, `acts[l + 1]` layer `l`'s output after its activation.
    acts: Vec<Vec<f32>>,
    /// Scratch for the backward pass, same shapes as `acts`.
    deltas: Vec<Vec<f32>>,
}

impl Tape {
    /// The largest batch the tape holds.
    pub fn max_batch(&self) -> usize {
        self.max_batch
    }
}

/// `torch.nn.utils.clip_grad_norm_`: when the gradient's 2-norm exceeds `max_norm`, scales it by
/// `max_norm / (norm + 1e−6)`. Returns the norm before clipping. `max_norm <= 0` does nothing
/// (the authors skip the call then).
pub fn clip_grad_norm(grads: &mut [f32], max_norm: f32) -> f32 {
    let norm = grads.iter().map(|&g| g * g).sum::<f32>().sqrt();
    if max_norm > 0.0 {
        let coef = max_norm / (norm + 1e-6);
        if coef < 1.0 {
            grads.iter_mut().for_each(|g| *g *= coef);
        }
    }
    norm
}

/// Adam (Kingma and Ba 2015) as `torch.optim.Adam` computes it with its defaults
/// (`β = (0.9, 0.999)`, `ε = 1e−8`, no weight decay, no AMSGrad).
#[derive(Clone, Debug, PartialEq)]
pub struct Adam {
    /// Step size.
    pub lr: f32,
    /// First-moment decay.
    pub beta1: f32,
    /// Second-moment decay.
    pub beta2: f32,
    /// Denominator offset.
    pub eps: f32,
    t: i32,
    m: Vec<f32>,
    v: Vec<f32>,
}

impl Adam {
    /// An optimiser for `n` parameters with step size `lr` and PyTorch's other defaults.
    pub fn new(n: usize, lr: f32) -> Self {
        Adam {
            lr,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
            t: 0,
            m: vec![0.0; n],
            v: vec![0.0; n],
        }
    }

    /// Steps taken.
    pub fn steps(&self) -> i32 {
        self.t
    }

    /// Forgets the moments and the step count, as a newly built `torch.optim.Adam` (HyAR's
    /// `train_step` builds a new one before every VAE step).
    pub fn reset(&mut self) {
        self.t = 0;
        self.m.fill(0.0);
        self.v.fill(0.0);
    }

    /// One step: `params ← params − lr/(1−β₁ᵗ) · m / (√v / √(1−β₂ᵗ) + ε)`.
    pub fn step(&mut self, params: &mut [f32], grads: &[f32]) {
        self.t = self.t.saturating_add(1);
        let bc1 = 1.0 - self.beta1.powi(self.t);
        let bc2 = 1.0 - self.beta2.powi(self.t);
        let step = self.lr / bc1;
        let bc2s = bc2.sqrt();
        let (b1, b2, eps) = (self.beta1, self.beta2, self.eps);
        for (((p, &g), m), v) in params
            .iter_mut()
            .zip(grads)
            .zip(self.m.iter_mut())
            .zip(self.v.iter_mut())
        {
            *m = b1 * *m + (1.0 - b1) * g;
            *v = b2 * *v + (1.0 - b2) * g * g;
            *p -= step * *m / (v.sqrt() / bc2s + eps);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn adam_first_step_moves_each_parameter_by_lr() {
        // With bias correction the first Adam step is lr · g/(|g| + ε/√(1−β₂)·…) ≈ lr·sign(g).
        let mut p = vec![1.0, -2.0, 0.5];
        let mut adam = Adam::new(3, 0.01);
        adam.step(&mut p, &[3.0, -0.5, 0.0]);
        assert!((p[0] - 0.99).abs() < 1e-6);
        assert!((p[1] + 1.99).abs() < 1e-6);
        assert_eq!(p[2], 0.5);
        assert_eq!(adam.steps(), 1);
    }

    #[test]
    fn clipping_scales_to_the_limit_and_only_above_it() {
        let mut g = vec![3.0, 4.0];
        assert_eq!(clip_grad_norm(&mut g, 10.0), 5.0);
        assert_eq!(g, vec![3.0, 4.0]);
        clip_grad_norm(&mut g, 1.0);
        let n = (g[0] * g[0] + g[1] * g[1]).sqrt();
        assert!((n - 1.0).abs() < 1e-5 && (g[0] / g[1] - 0.75).abs() < 1e-6);
    }

    #[test]
    fn kaiming_init_has_the_right_spread_and_zero_bias() {
        let mut net = Mlp::new(&[64, 256, 3], Activation::Relu, Activation::Identity);
        net.init(Some(1e-5), &mut Pcg32::new(1, 2));
        let w = &net.params[net.weight_range(0)];
        let var = w.iter().map(|&x| f64::from(x) * f64::from(x)).sum::<f64>() / w.len() as f64;
        assert!(
            (var - 2.0 / 64.0).abs() < 0.1 * 2.0 / 64.0,
            "variance {var}"
        );
        assert!(net.params[net.bias_range(0)].iter().all(|&b| b == 0.0));
        let out = &net.params[net.weight_range(1)];
        assert!(out.iter().all(|&x| x.abs() < 1e-4) && out.iter().any(|&x| x != 0.0));
    }

    #[test]
    fn backward_cols_gives_those_columns_of_the_input_gradient() {
        let mut net = Mlp::new(&[6, 8, 3], Activation::Relu, Activation::Identity);
        net.init(Some(0.5), &mut Pcg32::new(3, 3));
        let x: Vec<f32> = (0..12).map(|i| (i as f32 * 0.7).sin()).collect();
        let dout = [0.3, -0.2, 0.5, 1.0, 0.1, -0.4];
        let mut tape = net.tape(2);
        net.forward(&x, 2, &mut tape);
        let mut full = vec![0.0; 12];
        net.backward(&mut tape, &dout, None, Some(&mut full));
        let mut part = vec![0.0; 4];
        net.backward_cols(&mut tape, &dout, None, Some((&mut part, 4..6)));
        assert_eq!(part, vec![full[4], full[5], full[10], full[11]]);
        assert!(part.iter().any(|&v| v != 0.0));
    }

    #[test]
    fn soft_update_is_polyak_averaging() {
        let mut a = Mlp::new(&[1, 1], Activation::Relu, Activation::Identity);
        let mut b = a.clone();
        a.params = vec![1.0, 2.0];
        b.params = vec![3.0, 6.0];
        a.soft_update(&b, 0.25);
        assert_eq!(a.params, vec![1.5, 3.0]);
    }
}
