//! Exploration: the Ornstein–Uhlenbeck process on the action parameters and the linear
//! ε schedule over episodes (the authors' `agents/utils/noise.py` and `PDQNAgent.end_episode`).

use pearl_core::rng::Pcg32;

use crate::nn::normal;

/// `OrnsteinUhlenbeckActionNoise`: `X ← X + θ(μ − X) + σ·N(0, I)` per sample, starting at `μ`.
/// The authors never reset it between episodes; neither does the agent.
#[derive(Clone, Debug, PartialEq)]
pub struct OuNoise {
    /// Mean.
    pub mu: f64,
    /// Mean reversion.
    pub theta: f64,
    /// Scale of the Gaussian increments.
    pub sigma: f64,
    x: Vec<f64>,
}

impl OuNoise {
    /// A process of dimension `dim` at `mu`.
    pub fn new(dim: usize, mu: f64, theta: f64, sigma: f64) -> Self {
        OuNoise {
            mu,
            theta,
            sigma,
            x: vec![mu; dim],
        }
    }
    /// Back to `mu` (`reset`).
    pub fn reset(&mut self) {
        self.x.fill(self.mu);
    }
    /// Advances every dimension by one step (one normal draw each, in order) and returns the
    /// state (`sample`).
    pub fn sample(&mut self, rng: &mut Pcg32) -> &[f64] {
        for x in &mut self.x {
            let dx = self.theta * (self.mu - *x) + self.sigma * normal(rng);
            *x += dx;
        }
        &self.x
    }
}

/// The authors' ε schedule: after episode `e` (counted from 1), `ε = ε₀ − (ε₀ − ε₁)·e/E` while
/// `e < E`, then `ε₁`.
pub fn epsilon(episodes_done: u64, start: f64, end: f64, anneal_episodes: u64) -> f64 {
    if episodes_done < anneal_episodes {
        start - (start - end) * (episodes_done as f64 / anneal_episodes as f64)
    } else {
        end
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn epsilon_is_linear_then_flat() {
        assert_eq!(epsilon(0, 1.0, 0.01, 1000), 1.0);
        assert!((epsilon(500, 1.0, 0.01, 1000) - 0.505).abs() < 1e-12);
        assert_eq!(epsilon(1000, 1.0, 0.01, 1000), 0.01);
        assert_eq!(epsilon(5000, 1.0, 0.01, 1000), 0.01);
        assert_eq!(epsilon(0, 1.0, 0.01, 0), 0.01);
    }

    #[test]
    fn ou_process_has_its_stationary_moments() {
        // Stationary variance of X_{t+1} = (1 − θ)X_t + σε is σ²/(1 − (1 − θ)²).
        let (theta, sigma) = (0.15, 0.2);
        let mut ou = OuNoise::new(1, 0.5, theta, sigma);
        let mut rng = Pcg32::new(11, 5);
        for _ in 0..1000 {
            ou.sample(&mut rng);
        }
        let n = 200_000;
        let (mut s, mut s2, mut lag) = (0.0, 0.0, 0.0);
        let mut prev = ou.sample(&mut rng)[0] - 0.5;
        for _ in 0..n {
            let x = ou.sample(&mut rng)[0] - 0.5;
            s += x;
            s2 += x * x;
            lag += x * prev;
            prev = x;
        }
        let mean = s / n as f64;
        let var = s2 / n as f64 - mean * mean;
        let want = sigma * sigma / (1.0 - (1.0 - theta) * (1.0 - theta));
        assert!(mean.abs() < 0.03, "mean {mean}");
        assert!((var - want).abs() < 0.05 * want, "var {var} want {want}");
        // Lag-1 autocorrelation 1 − θ.
        let rho = lag / n as f64 / var;
        assert!((rho - (1.0 - theta)).abs() < 0.01, "rho {rho}");
        ou.reset();
        assert_eq!(ou.x, vec![0.5]);
    }
}
