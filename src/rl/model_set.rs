//! The learner's models: one per distinct [`DecomposedTask::model_index`], each trained on
//! the transitions of every process that maps to it (a time-invariant model shared by the
//! steps of a time-stepped task), optionally on the change of the state
//! ([`StateChange`]), with the angles of the states kept on the unit circle
//! ([`UnitCircle`]), and re-trained after an episode all or nothing.

use crate::angles::{UnitCircle, check_angles};
use crate::error::{Result, check_dim};
use crate::gaussian::Gaussian;
use crate::model::{FitReport, LearningModel, Prediction, ProcessModel};
use crate::rl::log::stage_input;
use crate::rl::online_model::OnlineModel;
use crate::state_change::{StateChange, change_target};
use crate::task::DecomposedTask;

/// The models of a learner and which process each one learns.
pub(crate) struct ModelSet {
    models: Vec<OnlineModel>,
    model_of: Vec<usize>,
    predict_change: bool,
    /// Per process, the angles of its output state kept on the unit circle (empty: none).
    angles: Vec<Vec<usize>>,
}

/// The model of one process as the planner sees it: the model itself, or `x + Δ` around a
/// model of the change, either with the angles of its output put back on the unit circle
/// where the state has them.
pub(crate) enum ModelView<'a> {
    Plain(&'a OnlineModel),
    Change(StateChange<&'a OnlineModel>),
    PlainCircle(UnitCircle<&'a OnlineModel>),
    ChangeCircle(UnitCircle<StateChange<&'a OnlineModel>>),
}

impl ProcessModel for ModelView<'_> {
    fn input_dim(&self) -> usize {
        self.get().input_dim()
    }
    fn output_dim(&self) -> usize {
        self.get().output_dim()
    }
    fn can_predict(&self) -> bool {
        self.get().can_predict()
    }
    fn predict(&self, x: &Gaussian, with_jacobian: bool) -> Result<Prediction> {
        self.get().predict(x, with_jacobian)
    }
    crate::model::forward_adjoint!(self => self.get());
}

impl ModelView<'_> {
    fn get(&self) -> &dyn ProcessModel {
        match self {
            ModelView::Plain(m) => *m,
            ModelView::Change(m) => m,
            ModelView::PlainCircle(m) => m,
            ModelView::ChangeCircle(m) => m,
        }
    }
}

/// `model_index(n)` of every process of `task`, and the number of models (one more than
/// the largest index).
///
/// # Errors
/// [`crate::Error::InvalidParameter`] when an index is skipped (every model must learn a
/// process).
pub(crate) fn model_indices(task: &dyn DecomposedTask) -> Result<(Vec<usize>, usize)> {
    let model_of: Vec<usize> = (0..task.num_processes())
        .map(|n| task.model_index(n))
        .collect();
    let count = model_of.iter().max().map_or(0, |m| m + 1);
    if let Some(m) = (0..count).find(|m| !model_of.contains(m)) {
        return Err(crate::Error::invalid(
            "model_index",
            format!("no process maps to model {m} of {count}: the indices must be 0, 1, …"),
        ));
    }
    Ok((model_of, count))
}

impl ModelSet {
    /// Checks `models` against the task's dimensions and its model indices (and the
    /// task's angles, with `project_angles`).
    pub(crate) fn new(
        task: &dyn DecomposedTask,
        models: Vec<OnlineModel>,
        predict_change: bool,
        project_angles: bool,
    ) -> Result<Self> {
        let (model_of, count) = model_indices(task)?;
        check_dim("models (distinct model indices)", count, models.len())?;
        let (dims, bounds) = (task.state_dims(), task.action_bounds());
        for (n, &m) in model_of.iter().enumerate() {
            let what = |part: &str| format!("model {m} {part} (process {n})");
            let input = dims[n] + bounds[n].dim();
            check_dim(&what("input"), input, models[m].input_dim())?;
            check_dim(&what("output"), dims[n + 1], models[m].output_dim())?;
            if predict_change {
                check_dim(
                    &what("state change: next state = state"),
                    dims[n],
                    dims[n + 1],
                )?;
            }
        }
        let angles = (0..model_of.len())
            .map(|n| {
                let a = if project_angles {
                    task.angles(n + 1)
                } else {
                    &[]
                };
                check_angles(a, dims[n + 1]).map(|()| a.to_vec())
            })
            .collect::<Result<_>>()?;
        Ok(ModelSet {
            models,
            model_of,
            predict_change,
            angles,
        })
    }

    pub(crate) fn models(&self) -> &[OnlineModel] {
        &self.models
    }

    pub(crate) fn models_mut(&mut self) -> &mut [OnlineModel] {
        &mut self.models
    }

    pub(crate) fn replace(&mut self, models: Vec<OnlineModel>) {
        self.models = models;
    }

    /// The model index of process `n`.
    pub(crate) fn model_of(&self, n: usize) -> usize {
        self.model_of[n]
    }

    /// The processes model `m` learns.
    pub(crate) fn processes_of(&self, m: usize) -> Vec<usize> {
        (0..self.model_of.len())
            .filter(|&n| self.model_of[n] == m)
            .collect()
    }

    /// Process `n`'s model as the planner sees it.
    pub(crate) fn view(&self, n: usize) -> ModelView<'_> {
        let m = &self.models[self.model_of[n]];
        let checked = "checked by ModelSet::new";
        let change = || StateChange::new(m).expect(checked);
        match (self.predict_change, self.angles[n].as_slice()) {
            (false, []) => ModelView::Plain(m),
            (true, []) => ModelView::Change(change()),
            (false, a) => ModelView::PlainCircle(UnitCircle::new(m, a).expect(checked)),
            (true, a) => ModelView::ChangeCircle(UnitCircle::new(change(), a).expect(checked)),
        }
    }

    /// The angles of process `n`'s output state that its view keeps on the unit circle.
    pub(crate) fn angles_of(&self, n: usize) -> &[usize] {
        &self.angles[n]
    }

    /// How process `n`'s view is made of its model when that is simple (no angles):
    /// what a hallucinated view may compute its batch's mean from.
    pub(crate) fn view_shortcut(&self, n: usize) -> Option<crate::rl::optimism::Shortcut> {
        use crate::rl::optimism::Shortcut;
        match (self.predict_change, self.angles[n].is_empty()) {
            (false, true) => Some(Shortcut::Plain),
            (true, true) => Some(Shortcut::Change),
            (_, false) => None,
        }
    }

    /// A copy of every model that can be copied (custom models that cannot: `None`).
    pub(crate) fn backup(&self) -> Vec<Option<OnlineModel>> {
        self.models.iter().map(OnlineModel::try_clone).collect()
    }

    /// Puts back the models of [`Self::backup`] (custom models that could not be copied
    /// keep what they were given since).
    pub(crate) fn restore(&mut self, backup: Vec<Option<OnlineModel>>) {
        for (m, b) in self.models.iter_mut().zip(backup) {
            if let Some(b) = b {
                *m = b;
            }
        }
    }

    /// Adds the transitions `([x_n; a_n], x_{n+1})` of one episode (`states` one longer
    /// than `actions`) in the chunks of [`refit_chunks`], re-fitting every model that got
    /// a sample after each, in model order: what the loop did. On an error the models are
    /// restored as they were before.
    pub(crate) fn learn_episode(
        &mut self,
        states: &[Vec<f64>],
        actions: &[Vec<f64>],
        refit_every: Option<usize>,
    ) -> Result<Vec<FitReport>> {
        let backup = self.backup();
        let mut fits = Vec::new();
        for chunk in refit_chunks(actions.len(), refit_every) {
            match self.learn_steps(states, actions, chunk) {
                Ok(f) => fits.extend(f),
                Err(e) => {
                    self.restore(backup);
                    return Err(e);
                }
            }
        }
        Ok(fits)
    }

    /// Adds the transitions of `steps` and re-fits every model that got one (no backup).
    pub(crate) fn learn_steps(
        &mut self,
        states: &[Vec<f64>],
        actions: &[Vec<f64>],
        steps: std::ops::Range<usize>,
    ) -> Result<Vec<FitReport>> {
        let mut touched = vec![false; self.models.len()];
        for n in steps {
            let a = &actions[n];
            let (x, y) = (&states[n], &states[n + 1]);
            let input = stage_input(x, a);
            let mut target = nalgebra::DVector::from_row_slice(y);
            if self.predict_change {
                target = change_target(&input, &target)?;
            }
            let m = self.model_of[n];
            self.models[m].add_sample(&input, &target)?;
            touched[m] = true;
        }
        let mut fits = Vec::new();
        for (m, model) in self.models.iter_mut().enumerate() {
            if touched[m] {
                let start = std::time::Instant::now();
                let mut report = model.fit()?;
                report.seconds = start.elapsed().as_secs_f64();
                fits.push(report);
            }
        }
        Ok(fits)
    }
}

/// The steps `0 … len−1` in the chunks the loop fits after: all at once without
/// `every`, else `[0, k)`, `[k, 2k)`, … and the rest.
pub(crate) fn refit_chunks(len: usize, every: Option<usize>) -> Vec<std::ops::Range<usize>> {
    let k = every.unwrap_or(len).max(1);
    (0..len).step_by(k).map(|s| s..(s + k).min(len)).collect()
}
