//! The radial-basis-function network `f_hat = W^T sigma(z)` of paper eqs. (6)-(7).

use crate::math::{Real, Wrench};

/// Number of network inputs: `z = [1, e, e_dot, e_ddot]` (paper section 3.1) has
/// 1 + 3 + 3 + 3 = 10 entries. The paper says `N1 = 13`, which the listed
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
    /// Centre `mu_i` of each neuron (the same for every input).
    centres: Vec<Real>,
    /// `1 / (2 p_i)`, precomputed.
    inv_two_widths: Vec<Real>,
    /// `INPUTS mu_i^2`, precomputed.
    centre_sq: Vec<Real>,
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
            centres: centres.to_vec(),
            inv_two_widths: widths.iter().map(|&p| 1.0 / (2.0 * p)).collect(),
            centre_sq: centres.iter().map(|&c| INPUTS as Real * c * c).collect(),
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
    ///
    /// Every neuron has one centre and one width for all inputs, so
    /// `sum_k (z_k - mu_i)^2 = S2 - 2 mu_i S1 + N1 mu_i^2` with `S1 = sum z_k`, `S2 = sum z_k^2`:
    /// one pass over the inputs for all neurons, then 3 flops and one `exp` per neuron.
    #[inline]
    pub fn evaluate(&mut self, z: &NetworkInput) -> Wrench {
        let (mut s1, mut s2) = (0.0, 0.0);
        for &v in z {
            s1 += v;
            s2 += v * v;
        }
        let mut out = Wrench::zeros();
        for i in 0..self.centres.len() {
            let mu = self.centres[i];
            // clamp at 0: the expanded square can dip below zero by round-off
            let d2 = (s2 - 2.0 * mu * s1 + self.centre_sq[i]).max(0.0);
            let sigma = (-d2 * self.inv_two_widths[i]).exp();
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
            .map(|(mu, k)| (-2.0 * (1.0 - mu).powi(2) * k).exp())
            .sum::<Real>()
            .sqrt()
    }
}
