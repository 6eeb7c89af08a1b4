//! One Adam update, hand-written: the whole optimiser state of a row is three small
//! fixed-size vectors, so no autodiff framework or tensor library is needed.
use crate::settings::AdamSettings;
use aura_model::Control;

/// The constants of Adam's step `t` (1-based), computed once per step for all rows.
#[derive(Debug, Clone, Copy)]
pub(crate) struct AdamStep {
    beta1: f64,
    beta2: f64,
    epsilon: f64,
    /// lr / (1 − β₁ᵗ): the bias-corrected step size.
    step: f64,
    /// 1 / √(1 − β₂ᵗ): the second moment's bias correction under the root.
    inv_sqrt_bc2: f64,
}

impl AdamStep {
    pub(crate) fn new(a: &AdamSettings, t: usize) -> Self {
        let t = t as i32;
        AdamStep {
            beta1: a.beta1,
            beta2: a.beta2,
            epsilon: a.epsilon,
            step: a.learning_rate / (1.0 - a.beta1.powi(t)),
            inv_sqrt_bc2: 1.0 / (1.0 - a.beta2.powi(t)).sqrt(),
        }
    }

    /// Updates the moments with gradient `g` and moves `u` against it (PyTorch's form).
    #[inline(always)]
    pub(crate) fn apply<const NU: usize>(
        &self,
        u: &mut Control<NU>,
        m: &mut Control<NU>,
        v: &mut Control<NU>,
        g: &Control<NU>,
    ) {
        for i in 0..NU {
            m[i] = self.beta1 * m[i] + (1.0 - self.beta1) * g[i];
            v[i] = self.beta2 * v[i] + (1.0 - self.beta2) * g[i] * g[i];
            u[i] -= self.step * m[i] / (v[i].sqrt() * self.inv_sqrt_bc2 + self.epsilon);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn first_step_moves_by_the_learning_rate_against_the_gradient() {
        // With zero moments, bias correction makes the first step exactly −lr·sign(g).
        let s = AdamStep::new(&AdamSettings::default(), 1);
        let (mut u, mut m, mut v) = (Control::<2>::new(0.5, 0.0), Control::<2>::zeros(), Control::<2>::zeros());
        s.apply(&mut u, &mut m, &mut v, &Control::<2>::new(3.0, -0.01));
        assert!((u[0] - 0.45).abs() < 1e-6 && (u[1] - 0.05).abs() < 1e-5, "{u}");
    }
}
