//! Re-training an [`NnModel`] on its samples: the scalings refreshed and folded into the
//! networks, then `F` and its cross-fitting copies, then `ΔF` on the residuals with the
//! asymmetric loss of Eq. 23 ([`LearningModel::fit`]).

use nalgebra::{DMatrix, DVector};
use rand::SeedableRng;
use rand::rngs::Xoshiro256PlusPlus;

use super::{NnModel, residual_start};
use crate::error::{Error, Result, check_finite, check_sample};
use crate::model::{FitReport, LearningModel, ProcessModel};
use crate::nn::crossfit::{fit_mean, fold_copies};
use crate::nn::mlp::Mlp;
use crate::nn::params::Normalization;
use crate::nn::scaling::{Scaling, fold_input_change, fold_output_change};
use crate::nn::train::{Loss, OptimizerState, train};

impl LearningModel for NnModel {
    fn add_sample(&mut self, x: &DVector<f64>, y: &DVector<f64>) -> Result<()> {
        check_sample(self.input_dim(), self.output_dim(), x, y)?;
        self.inputs.push(x.clone());
        self.outputs.push(y.clone());
        self.spread.clear();
        Ok(())
    }

    /// # Errors
    /// As [`LearningModel::fit`]; a fit that diverges or data whose scale overflows give
    /// [`Error::NonFinite`] and leave the model as it was before the call.
    fn fit(&mut self) -> Result<FitReport> {
        let backup = self.clone();
        let result = self.fit_once();
        match &result {
            Ok(_) => self.fit_failure = None,
            Err(e) => {
                *self = backup;
                self.fit_failure = Some(e.to_string());
            }
        }
        result
    }

    fn num_samples(&self) -> usize {
        self.inputs.len()
    }
}

impl NnModel {
    fn data_matrices(&self) -> (DMatrix<f64>, DMatrix<f64>) {
        let x = DMatrix::from_columns(&self.inputs);
        let y = DMatrix::from_columns(&self.outputs);
        (x, y)
    }

    /// Recomputes the scalings from the data and folds the change into the networks.
    /// Fresh random networks and optimiser states (same sizes, a seed derived from the
    /// model's).
    fn reinitialise(&mut self) {
        let mut sizes = vec![self.input_dim()];
        sizes.extend(&self.params.hidden);
        sizes.push(self.output_dim());
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(self.params.seed ^ 0x6e6f_726d);
        self.mean_net = Mlp::random(&sizes, self.params.mean_init, &mut rng)
            .expect("sizes were valid at construction");
        self.error_net = Mlp::random(&sizes, self.params.error_init, &mut rng)
            .expect("sizes were valid at construction");
        self.mean_net = residual_start(self.mean_net.clone(), &self.params);
        self.folds = fold_copies(&self.mean_net, self.params.cross_fit_folds());
        self.mean_opt = OptimizerState::default();
        self.error_opt = OptimizerState::default();
    }

    fn refresh_scalings(&mut self, x: &DMatrix<f64>, y: &DMatrix<f64>) {
        // Statistics of one or two samples are degenerate (zero std everywhere, floored):
        // folding them in and out again blows the first layer's weights up. Train on raw
        // values until there are enough samples to estimate them.
        if self.params.normalization == Normalization::None
            || x.ncols() < self.params.min_samples.max(3)
        {
            return;
        }
        let floor = self.params.min_std;
        let (new_x, new_y) = (Scaling::of_rows(x, floor), Scaling::of_rows(y, floor));
        if self.input_scaling.is_identity() && self.output_scaling.is_identity() {
            // The first statistics: start the networks afresh in normalised units. Folding a
            // net trained on raw values into them would amplify its raw residuals by 1/std.
            self.reinitialise();
            self.input_scaling = new_x;
            self.output_scaling = new_y;
            return;
        }
        let folds = self.folds.iter_mut().map(|f| &mut f.net);
        for net in [&mut self.mean_net, &mut self.error_net]
            .into_iter()
            .chain(folds)
        {
            fold_input_change(net, &self.input_scaling, &new_x);
        }
        // With an affine part the networks model a residual, which is rescaled, not shifted.
        let shifted = self.affine.is_none();
        let folds = self.folds.iter_mut().map(|f| &mut f.net);
        for net in std::iter::once(&mut self.mean_net).chain(folds) {
            fold_output_change(net, &self.output_scaling, &new_y, shifted);
        }
        fold_output_change(&mut self.error_net, &self.output_scaling, &new_y, false);
        self.input_scaling = new_x;
        self.output_scaling = new_y;
    }

    fn fit_once(&mut self) -> Result<FitReport> {
        let start = std::time::Instant::now();
        if self.inputs.is_empty() {
            return Err(Error::NotEnoughSamples {
                what: "fitting".into(),
                needed: 1,
                got: 0,
            });
        }
        let (x, y) = self.data_matrices();
        self.refresh_scalings(&x, &y);
        let (sx, sy) = (&self.input_scaling, &self.output_scaling);
        check_finite(
            "sample statistics (the data's scale overflows)",
            sx.shift
                .iter()
                .chain(&sx.scale)
                .chain(&sy.shift)
                .chain(&sy.scale),
        )?;
        let xn = DMatrix::from_fn(x.nrows(), x.ncols(), |r, c| {
            (x[(r, c)] - self.input_scaling.shift[r]) / self.input_scaling.scale[r]
        });
        let yn = DMatrix::from_fn(y.nrows(), y.ncols(), |r, c| {
            (y[(r, c)] - self.output_scaling.shift[r]) / self.output_scaling.scale[r]
        });
        let stream =
            self.params.seed ^ (self.fits.wrapping_add(1)).wrapping_mul(0x9E37_79B9_7F4A_7C15);
        let fit = fit_mean(
            (&mut self.mean_net, &mut self.mean_opt),
            &mut self.folds,
            (&xn, &yn),
            self.params.linear_ridge,
            &self.params.train,
            stream,
        )?;
        if fit.affine.is_some() {
            self.affine = fit.affine;
        }
        let (mut reports, residual) = (fit.reports, fit.residuals);
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(stream ^ 0xE770_E770);
        let loss = Loss::Asymmetric {
            beta: self.params.error_beta,
        };
        let etp = *self.params.error_train_params();
        let error_report = train(
            &mut self.error_net,
            &mut self.error_opt,
            &xn,
            &residual,
            loss,
            &etp,
            &mut rng,
        )?;
        self.fits += 1;
        self.ready = self.inputs.len() >= self.params.min_samples;
        let mean_loss = reports[0].final_loss;
        reports.push(error_report);
        Ok(FitReport {
            samples: self.inputs.len(),
            updates: reports.iter().map(|r| r.updates).sum(),
            final_loss: mean_loss,
            stop: reports
                .iter()
                .fold(reports[0].stop, |acc, r| acc.worst(r.stop)),
            seconds: start.elapsed().as_secs_f64(),
            error_loss: Some(error_report.final_loss),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gaussian::Gaussian;
    use crate::nn::params::NnConfig;
    use crate::nn::propagate::Propagation;

    #[test]
    fn refreshing_the_scalings_keeps_the_function() {
        let mut m = NnModel::new(
            2,
            2,
            NnConfig::paper_training().with_hidden(&[8, 8]).with_seed(1),
        )
        .unwrap();
        m.ready = true;
        // The first statistics restart the networks; later refreshes fold exactly.
        let x0 = DMatrix::from_row_slice(2, 3, &[0.0, 1.0, 3.0, -1.0, 0.5, 2.0]);
        let y0 = DMatrix::from_row_slice(2, 3, &[50.0, 10.0, 20.0, 0.03, 0.01, 0.02]);
        m.refresh_scalings(&x0, &y0);
        assert!(!m.output_scaling.is_identity());
        let probe = Gaussian::point(DVector::from_vec(vec![0.3, -1.2])).unwrap();
        let before = m.predict_with(&probe, Propagation::Diagonal, None).unwrap();
        let x = DMatrix::from_row_slice(2, 3, &[1.0, 2.0, 4.0, -3.0, 0.5, 10.0]);
        let y = DMatrix::from_row_slice(2, 3, &[100.0, 300.0, 200.0, 0.01, 0.02, 0.04]);
        let old = m.output_scaling.scale.clone();
        m.refresh_scalings(&x, &y);
        assert_ne!(m.output_scaling.scale, old);
        let after = m.predict_with(&probe, Propagation::Diagonal, None).unwrap();
        for (a, b) in before
            .mean
            .iter()
            .zip(after.mean.iter())
            .chain(before.cov.iter().zip(after.cov.iter()))
        {
            assert!((a - b).abs() <= 1e-12 * (1.0 + a.abs()), "{a} vs {b}");
        }
    }
}
