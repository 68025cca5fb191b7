//! The radial-basis-function network `f_hat = W^T sigma(z)` of paper eqs. (6)-(7).

use crate::math::{Real, Wrench};

/// Number of network inputs: `z = [1, e, e_dot, e_ddot]` (paper section 3.1) has
/// 1 + 3 + 3 + 3 = 10 entries. The paper and the spec say `N1 = 13`, which the listed
/// composition cannot give; this crate follows the explicit list (docs/choices.md).
pub const INPUTS: usize = 10;

/// One input vector `z` of the network.
pub type NetworkInput = [Real; INPUTS];

/// A single-layer Gaussian RBF network with `L` neurons and 3 outputs.
///
/// `sigma_i(z) = prod_k exp(-(z_k - mu_ik)^2 / (2 p_ik))` (paper section 3.1), output
/// `f_hat = W^T sigma` (eq. (7)) with `W` of `L` rows of 3. All memory is allocated by
/// [`RbfNetwork::new`]; evaluation is allocation-free.
#[derive(Clone, Debug, PartialEq)]
pub struct RbfNetwork {
    centres: Vec<NetworkInput>,
    /// `1 / (2 p_ik)`, precomputed.
    inv_two_widths: Vec<NetworkInput>,
    /// Weight rows `W_i` (one `Wrench`-shaped row per neuron).
    pub(crate) weights: Vec<Wrench>,
    /// Activations of the last evaluation.
    pub(crate) sigma: Vec<Real>,
}

impl RbfNetwork {
    /// A network with neuron `i` centred at `centres[i]` (same value for all inputs) with
    /// variance `widths[i]` (`p`), zero weights. Lengths must agree and widths be positive;
    /// the caller ([`super::ControllerConfig::validate`]) checks.
    pub fn new(centres: &[Real], widths: &[Real]) -> Self {
        let l = centres.len();
        Self {
            centres: centres.iter().map(|&c| [c; INPUTS]).collect(),
            inv_two_widths: widths.iter().map(|&p| [1.0 / (2.0 * p); INPUTS]).collect(),
            weights: vec![Wrench::zeros(); l],
            sigma: vec![0.0; l],
        }
    }

    /// Number of neurons `L`.
    pub fn neurons(&self) -> usize {
        self.centres.len()
    }

    /// The weight rows of `W` (L rows of 3).
    pub fn weights(&self) -> &[Wrench] {
        &self.weights
    }

    /// Frobenius norm `|W|_F`.
    pub fn weight_norm(&self) -> Real {
        self.weights
            .iter()
            .map(|w| w.norm_squared())
            .sum::<Real>()
            .sqrt()
    }

    /// Activations of the last [`RbfNetwork::evaluate`].
    pub fn activations(&self) -> &[Real] {
        &self.sigma
    }

    /// Computes `sigma(z)` into the network's buffer and returns `f_hat = W^T sigma(z)`.
    /// One pass over the inputs per neuron, one `exp` per neuron.
    #[inline]
    pub fn evaluate(&mut self, z: &NetworkInput) -> Wrench {
        let mut out = Wrench::zeros();
        for i in 0..self.centres.len() {
            let mu = &self.centres[i];
            let k = &self.inv_two_widths[i];
            let mut s = 0.0;
            for j in 0..INPUTS {
                let d = z[j] - mu[j];
                s += d * d * k[j];
            }
            let sigma = (-s).exp();
            self.sigma[i] = sigma;
            out += self.weights[i] * sigma;
        }
        out
    }

    /// The largest value `|sigma(z)|_2` can take over all inputs with `z_1 = 1` (the bias
    /// input is fixed), used by the a priori bound of Remark 5.
    pub fn max_activation_norm(&self) -> Real {
        self.centres
            .iter()
            .zip(&self.inv_two_widths)
            .map(|(mu, k)| (-2.0 * (1.0 - mu[0]).powi(2) * k[0]).exp())
            .sum::<Real>()
            .sqrt()
    }
}
