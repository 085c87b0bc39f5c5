//! LWR as a [`LearningModel`]: samples are stored (each updating every sample's nearest
//! neighbour distance, which sets the kernel widths), and a fit only checks the data, as
//! the regression itself is solved at query time.

use nalgebra::{DMatrix, DVector};

use crate::error::{Error, Result, check_sample};
use crate::lwr::Lwr;
use crate::model::{FitReport, FitStopReason, LearningModel};

impl LearningModel for Lwr {
    fn add_sample(&mut self, x: &DVector<f64>, y: &DVector<f64>) -> Result<()> {
        check_sample(self.input_dim, self.output_dim, x, y)?;
        let d = self.input_dim;
        let n = self.num_samples();
        let mut own = f64::INFINITY;
        for (other, nearest) in self.design.column_iter().zip(self.nearest.iter_mut()) {
            let dist = (0..d)
                .map(|i| (other[i] - x[i]).powi(2))
                .sum::<f64>()
                .sqrt();
            own = own.min(dist);
            *nearest = nearest.min(dist);
        }
        let design = std::mem::replace(&mut self.design, DMatrix::zeros(0, 0));
        self.design = design.insert_column(n, 1.0);
        self.design.view_mut((0, n), (d, 1)).copy_from(x);
        let targets = std::mem::replace(&mut self.targets, DMatrix::zeros(0, 0));
        self.targets = targets.insert_column(n, 0.0);
        self.targets.set_column(n, y);
        self.nearest.push(own);
        self.spread.clear();
        Ok(())
    }

    /// LWR is fitted at query time; this checks that there is data and that its scale
    /// does not overflow the weighted normal equations (the squared sums of inputs and
    /// outputs are finite). After a failed fit the model answers predictions with
    /// [`Error::InvalidState`] naming the failure until a fit succeeds.
    fn fit(&mut self) -> Result<FitReport> {
        if self.num_samples() == 0 {
            return Err(Error::NotEnoughSamples {
                what: "LWR fitting".into(),
                needed: 1,
                got: 0,
            });
        }
        let scale = self.design.norm_squared() + self.targets.norm_squared();
        if !scale.is_finite() {
            let e = Error::NonFinite {
                what: "LWR data (the samples' squared sums overflow)".into(),
            };
            self.fit_failure = Some(e.to_string());
            return Err(e);
        }
        self.fit_failure = None;
        Ok(FitReport {
            samples: self.num_samples(),
            updates: 0,
            final_loss: 0.0,
            stop: FitStopReason::ClosedForm,
            seconds: 0.0,
            error_loss: None,
        })
    }

    fn num_samples(&self) -> usize {
        self.design.ncols()
    }
}
