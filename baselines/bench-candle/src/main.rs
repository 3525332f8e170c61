//! The alternatives to pearl-baselines' hand-written MLPs, measured on MP-DQN's Goal update
//! (Q on a 384 × 21 multi-pass batch, hidden 256; the parameter network through Q):
//! 1. candle 0.11 on the CPU, the whole update written with candle's autograd and AdamW
//!    (weight decay 0 = Adam), gradient clipping and soft updates included;
//! 2. the matrix products of one update (their shapes and transposes as pearl-baselines'
//!    `nn::Mlp` issues them) through `matrixmultiply::sgemm` and through `gemm::gemm`.
//! Prints medians. `cargo run --release` in this directory (a project outside the workspace).

use std::time::Instant;

use candle_core::{D, DType, Device, Result, Tensor, Var};
use candle_nn::{AdamW, Optimizer, ParamsAdamW};

const B: usize = 128;
const K: usize = 3;
const S: usize = 17;
const P: usize = 4;
const H: usize = 256;

struct Net {
    w1: Var,
    b1: Var,
    w2: Var,
    b2: Var,
}

impl Net {
    fn new(i: usize, o: usize, dev: &Device) -> Result<Net> {
        let w1 = (Tensor::randn(0f32, 1f32, (H, i), dev)? * (2.0 / i as f64).sqrt())?;
        let w2 = (Tensor::randn(0f32, 1f32, (o, H), dev)? * 1e-2)?;
        Ok(Net {
            w1: Var::from_tensor(&w1)?,
            b1: Var::zeros(H, DType::F32, dev)?,
            w2: Var::from_tensor(&w2)?,
            b2: Var::zeros(o, DType::F32, dev)?,
        })
    }
    fn fwd(&self, x: &Tensor) -> Result<Tensor> {
        x.matmul(&self.w1.t()?)?
            .broadcast_add(&self.b1)?
            .relu()?
            .matmul(&self.w2.t()?)?
            .broadcast_add(&self.b2)
    }
    fn vars(&self) -> Vec<Var> {
        vec![
            self.w1.clone(),
            self.b1.clone(),
            self.w2.clone(),
            self.b2.clone(),
        ]
    }
    fn soft_update(&self, src: &Net, tau: f64) -> Result<()> {
        for (t, s) in self.vars().iter().zip(src.vars()) {
            t.set(&((s.as_tensor() * tau)? + (t.as_tensor() * (1.0 - tau))?)?)?;
        }
        Ok(())
    }
    fn copy(&self, dev: &Device) -> Result<Net> {
        let c = Net::new(self.w1.dims()[1], self.w2.dims()[0], dev)?;
        c.soft_update(self, 1.0)?;
        Ok(c)
    }
}

/// The multi-pass input: K copies of the batch, copy k with only action k's parameters.
fn multipass(s: &Tensor, x: &Tensor, masks: &[Tensor]) -> Result<Tensor> {
    let parts: Vec<Tensor> = masks
        .iter()
        .map(|m| Tensor::cat(&[s, &x.broadcast_mul(m)?], 1))
        .collect::<Result<_>>()?;
    Tensor::cat(&parts, 0)
}

/// Q_k of copy k for each k: (B, K).
fn pick(qall: &Tensor) -> Result<Tensor> {
    let cols: Vec<Tensor> = (0..K)
        .map(|k| qall.narrow(0, k * B, B)?.narrow(1, k, 1))
        .collect::<Result<_>>()?;
    Tensor::cat(&cols, 1)
}

fn clip(grads: &mut candle_core::backprop::GradStore, vars: &[Var], max: f64) -> Result<()> {
    let mut sq = 0f32;
    for v in vars {
        if let Some(g) = grads.get(v) {
            sq += g.sqr()?.sum_all()?.to_scalar::<f32>()?;
        }
    }
    let norm = f64::from(sq.sqrt());
    let coef = max / (norm + 1e-6);
    if coef < 1.0 {
        for v in vars {
            if let Some(g) = grads.get(v) {
                let g2 = (g * coef)?;
                grads.insert(v, g2);
            }
        }
    }
    Ok(())
}

struct Candle {
    dev: Device,
    q: Net,
    qt: Net,
    x: Net,
    xt: Net,
    q_opt: AdamW,
    x_opt: AdamW,
    masks: Vec<Tensor>,
    s: Tensor,
    s2: Tensor,
    p: Tensor,
    a: Tensor,
    r: Tensor,
    d: Tensor,
}

impl Candle {
    fn new() -> Result<Candle> {
        let dev = Device::Cpu;
        let q = Net::new(S + P, K, &dev)?;
        let x = Net::new(S, P, &dev)?;
        let adam = |lr| ParamsAdamW {
            lr,
            weight_decay: 0.0,
            ..Default::default()
        };
        let masks = [(0, 2), (2, 3), (3, 4)]
            .iter()
            .map(|&(a, b)| {
                let v: Vec<f32> = (0..P)
                    .map(|j| if j >= a && j < b { 1.0 } else { 0.0 })
                    .collect();
                Tensor::from_vec(v, (1, P), &dev)
            })
            .collect::<Result<_>>()?;
        let a: Vec<u32> = (0..B as u32).map(|i| i % K as u32).collect();
        Ok(Candle {
            qt: q.copy(&dev)?,
            xt: x.copy(&dev)?,
            q_opt: AdamW::new(q.vars(), adam(1e-3))?,
            x_opt: AdamW::new(x.vars(), adam(1e-5))?,
            q,
            x,
            masks,
            s: Tensor::rand(-1f32, 1f32, (B, S), &dev)?,
            s2: Tensor::rand(-1f32, 1f32, (B, S), &dev)?,
            p: Tensor::rand(-1f32, 1f32, (B, P), &dev)?,
            a: Tensor::from_vec(a, (B, 1), &dev)?,
            r: Tensor::zeros(B, DType::F32, &dev)?,
            d: Tensor::zeros(B, DType::F32, &dev)?,
            dev,
        })
    }

    fn update(&mut self) -> Result<()> {
        // TD target
        let x2 = self.xt.fwd(&self.s2)?;
        let q2 = pick(&self.qt.fwd(&multipass(&self.s2, &x2, &self.masks)?)?)?.max(D::Minus1)?;
        let y = (&self.r + ((1.0 - &self.d)? * 0.95)?.mul(&q2)?)?.detach();
        // Q step
        let q = pick(&self.q.fwd(&multipass(&self.s, &self.p, &self.masks)?)?)?;
        let pred = q.gather(&self.a, 1)?.squeeze(1)?;
        let loss = (pred - y)?.sqr()?.mean_all()?;
        let mut g = loss.backward()?;
        clip(&mut g, &self.q.vars(), 1.0)?;
        self.q_opt.step(&g)?;
        // parameter step through Q, inverted gradients
        let x = self.x.fwd(&self.s)?;
        let xd = Var::from_tensor(&x.detach())?;
        let qsum = (pick(
            &self
                .q
                .fwd(&multipass(&self.s, xd.as_tensor(), &self.masks)?)?,
        )?
        .sum_all()?
            / B as f64)?;
        let gq = qsum.backward()?;
        let delta = gq.get(&xd).expect("delta").clone();
        let up = ((&delta * (1.0 - &x.detach())?)? * 0.5)?;
        let down = ((&delta * (x.detach() + 1.0)?)? * 0.5)?;
        let inv = delta.gt(0f32)?.where_cond(&up, &down)?;
        let out = (x * inv.neg()?)?.sum_all()?;
        let mut gx = out.backward()?;
        clip(&mut gx, &self.x.vars(), 1.0)?;
        self.x_opt.step(&gx)?;
        self.qt.soft_update(&self.q, 0.1)?;
        self.xt.soft_update(&self.x, 0.001)?;
        let _ = &self.dev;
        Ok(())
    }
}

/// CPU time of the whole process so far (user + system, all threads), from
/// `/proc/self/stat` (clock ticks of 10 ms).
fn process_cpu() -> f64 {
    let s = std::fs::read_to_string("/proc/self/stat").expect("/proc/self/stat");
    let rest = &s[s.rfind(')').expect("stat") + 2..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks: f64 = f[11].parse::<f64>().expect("utime") + f[12].parse::<f64>().expect("stime");
    ticks / 100.0
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

fn time<F: FnMut()>(n: usize, mut f: F) -> f64 {
    for _ in 0..n / 10 + 1 {
        f();
    }
    median(
        (0..n)
            .map(|_| {
                let t = Instant::now();
                f();
                t.elapsed().as_secs_f64()
            })
            .collect(),
    )
}

/// The products of one update as pearl-baselines computes it now (the first layer shared by
/// the K copies, only Q_a of copy a: the K·B-row products are gone; the rest are dot products).
fn shapes_shared() -> Vec<(usize, usize, usize, bool, bool)> {
    let x_fwd = [(B, S, H, false, true), (B, H, P, false, true)];
    let q_base = (B, S, H, false, true);
    let mut v = Vec::new();
    v.extend(x_fwd);
    v.push(q_base);
    v.push(q_base);
    v.push((H, B, S, true, false)); // W_s gradient
    v.extend(x_fwd);
    v.push(q_base);
    v.extend([
        (P, B, H, true, false),
        (B, P, H, false, false),
        (H, B, S, true, false),
    ]);
    v
}

/// (m, k, n, a transposed, b transposed) of every product in one update computed the textbook
/// way (the stacked K·B × (S + P) multi-pass input), as `nn::Mlp` would issue them.
fn shapes() -> Vec<(usize, usize, usize, bool, bool)> {
    let kb = K * B;
    let q_fwd = [(kb, S + P, H, false, true), (kb, H, K, false, true)];
    let x_fwd = [(B, S, H, false, true), (B, H, P, false, true)];
    let mut v = Vec::new();
    v.extend(x_fwd); // target x'
    v.extend(q_fwd); // target Q'
    v.extend(q_fwd); // Q
    v.extend([
        (K, kb, H, true, false),
        (kb, K, H, false, false),
        (H, kb, S + P, true, false),
    ]); // Q backward
    v.extend(x_fwd); // x(s)
    v.extend(q_fwd); // Q(s, x(s))
    v.extend([(kb, K, H, false, false), (kb, H, S + P, false, false)]); // Q input gradient
    v.extend([
        (P, B, H, true, false),
        (B, P, H, false, false),
        (H, B, S, true, false),
    ]); // x backward
    v
}

fn products(what: &str, sh: &[(usize, usize, usize, bool, bool)]) {
    let flops: usize = sh.iter().map(|&(m, k, n, _, _)| 2 * m * k * n).sum();
    let bufs: Vec<(Vec<f32>, Vec<f32>, Vec<f32>)> = sh
        .iter()
        .map(|&(m, k, n, _, _)| (vec![0.5; m * k], vec![0.25; k * n], vec![0.0; m * n]))
        .collect();
    let mut bufs_mm = bufs.clone();
    let t_mm = time(2000, || {
        for (&(m, k, n, at, bt), (a, b, c)) in sh.iter().zip(bufs_mm.iter_mut()) {
            let (rsa, csa) = if at { (1, m as isize) } else { (k as isize, 1) };
            let (rsb, csb) = if bt { (1, k as isize) } else { (n as isize, 1) };
            unsafe {
                matrixmultiply::sgemm(
                    m,
                    k,
                    n,
                    1.0,
                    a.as_ptr(),
                    rsa,
                    csa,
                    b.as_ptr(),
                    rsb,
                    csb,
                    0.0,
                    c.as_mut_ptr(),
                    n as isize,
                    1,
                );
            }
        }
    });
    let mut bufs_g = bufs.clone();
    let t_g = time(2000, || {
        for (&(m, k, n, at, bt), (a, b, c)) in sh.iter().zip(bufs_g.iter_mut()) {
            let (rsa, csa) = if at { (1, m as isize) } else { (k as isize, 1) };
            let (rsb, csb) = if bt { (1, k as isize) } else { (n as isize, 1) };
            unsafe {
                gemm::gemm(
                    m,
                    n,
                    k,
                    c.as_mut_ptr(),
                    1,
                    n as isize,
                    false,
                    a.as_ptr(),
                    csa,
                    rsa,
                    b.as_ptr(),
                    csb,
                    rsb,
                    0.0,
                    1.0,
                    false,
                    false,
                    false,
                    gemm::Parallelism::None,
                );
            }
        }
    });
    println!(
        "{what}: the {} products of one update ({:.1} MFLOP): matrixmultiply {:.3} ms ({:.1} GFLOPS), gemm {:.3} ms ({:.1} GFLOPS)",
        sh.len(),
        flops as f64 / 1e6,
        t_mm * 1e3,
        flops as f64 / t_mm / 1e9,
        t_g * 1e3,
        flops as f64 / t_g / 1e9
    );
}

fn main() -> Result<()> {
    let mut c = Candle::new()?;
    let n = 300;
    let cpu0 = process_cpu();
    let t = time(n, || c.update().expect("update"));
    let cpu = (process_cpu() - cpu0) / (n + n / 10 + 1) as f64;
    println!(
        "candle 0.11 CPU, one MP-DQN update: median {:.3} ms wall over {n}, {:.3} ms of process CPU time each (all threads)",
        t * 1e3,
        cpu * 1e3
    );

    for (what, sh) in [
        ("textbook stacked", shapes()),
        ("shared first layer (this crate)", shapes_shared()),
    ] {
        products(what, &sh);
    }
    let sh = shapes();
    for &(m, k, n, at, bt) in &sh[2..4] {
        let (a, b, mut cc) = (
            vec![0.5f32; m * k],
            vec![0.25f32; k * n],
            vec![0.0f32; m * n],
        );
        let (rsa, csa) = if at { (1, m as isize) } else { (k as isize, 1) };
        let (rsb, csb) = if bt { (1, k as isize) } else { (n as isize, 1) };
        let tm = time(5000, || unsafe {
            matrixmultiply::sgemm(
                m,
                k,
                n,
                1.0,
                a.as_ptr(),
                rsa,
                csa,
                b.as_ptr(),
                rsb,
                csb,
                0.0,
                cc.as_mut_ptr(),
                n as isize,
                1,
            );
        });
        let tg = time(5000, || unsafe {
            gemm::gemm(
                m,
                n,
                k,
                cc.as_mut_ptr(),
                1,
                n as isize,
                false,
                a.as_ptr(),
                csa,
                rsa,
                b.as_ptr(),
                csb,
                rsb,
                0.0,
                1.0,
                false,
                false,
                false,
                gemm::Parallelism::None,
            );
        });
        let f = (2 * m * k * n) as f64;
        println!(
            "  {m} x {k} x {n}: matrixmultiply {:.1} GFLOPS, gemm {:.1} GFLOPS",
            f / tm / 1e9,
            f / tg / 1e9
        );
    }
    Ok(())
}
