//! The exploration bonus: its closed forms, its derivatives against central differences,
//! its errors, and a needle in a flat task that the loop finds only with it.

use nalgebra::{DMatrix, DVector};
use nnddp::Error;
use nnddp::Gaussian;
use nnddp::analytic::FnModel;
use nnddp::ddp::{Chain, DdpConfig, DdpPlanner, PlanRequest, Planner, Process};
use nnddp::rl::{EpisodeRecord, Exploration, LearnerConfig, ModelKind, OnlineLearner, Regret};
use nnddp::task::{ActionBounds, DecomposedTask, QuadraticReward, Reward};

use crate::support::finite_difference;

fn bounds() -> ActionBounds {
    ActionBounds::from_pairs(&[(-0.2, 0.6), (1.0, 3.0)]).unwrap()
}

#[test]
fn the_bonus_is_one_far_from_every_tried_action_and_shrinks_with_repeats() {
    let e = Exploration::default();
    let none = e.bonus(&bounds(), 1, &[], 1.0, None).unwrap();
    assert_eq!(none.sigma(&DVector::from_vec(vec![0.1, 2.0])), 1.0);
    let far = [0.6, 3.0];
    let bonus = e.bonus(&bounds(), 1, &[&far], 1.0, None).unwrap();
    let sigma = bonus.sigma(&DVector::from_vec(vec![-0.2, 1.0]));
    assert!((sigma - 1.0).abs() < 1e-12, "{sigma}");
    // c repeats of one action: kᵀ(K + λI)⁻¹k = c / (c + λ), so σ² = λ / (c + λ).
    let a = [0.3, 1.5];
    for c in [1, 2, 5] {
        let tried = vec![&a[..]; c];
        let bonus = e.bonus(&bounds(), 1, &tried, 1.0, None).unwrap();
        let s = bonus.sigma(&DVector::from_row_slice(&a));
        let exact = (e.nugget / (c as f64 + e.nugget)).sqrt();
        assert!((s - exact).abs() < 1e-9, "c = {c}: {s} vs {exact}");
    }
}

#[test]
fn the_bonus_gradient_and_hessian_match_central_differences() {
    let e = Exploration {
        length_scale: 0.3,
        nugget: 0.05,
        ..Exploration::default()
    };
    let tried = [[0.0, 1.2], [0.1, 2.5], [0.4, 1.9], [0.4, 1.9], [0.55, 2.9]];
    let tried: Vec<&[f64]> = tried.iter().map(|a| &a[..]).collect();
    let inner = QuadraticReward::target(
        DVector::from_vec(vec![0.5, -1.0, 0.2, 2.0]),
        &DVector::from_vec(vec![1.0, 2.0, 0.5, 0.1]),
    )
    .unwrap();
    // A positive weight (a bonus) and a negative one (the caution's penalty).
    for weight in [2.5, -0.7] {
        check_bonus_derivatives(&e.bonus(&bounds(), 2, &tried, weight, Some(&inner)).unwrap());
    }
}

#[test]
fn the_promise_is_the_posterior_mean_of_the_returns_with_exact_derivatives() {
    let e = Exploration {
        length_scale: 0.3,
        nugget: 0.05,
        ..Exploration::default()
    };
    let tried = [[0.0, 1.2], [0.1, 2.5], [0.4, 1.9], [0.55, 2.9]];
    let tried: Vec<&[f64]> = tried.iter().map(|a| &a[..]).collect();
    let values = [1.5, -0.5, -2.0, 0.25];
    // With no novelty weight the bonus is π kᵀ(K + λI)⁻¹ v: one tried action, alone,
    // gets π v k(u, u) / (1 + λ) = π v / (1 + λ) at itself.
    let one = e.bonus(&bounds(), 0, &tried[..1], 0.0, None).unwrap();
    let one = one.with_promise(&values[..1], 2.0).unwrap();
    let at = one.value(&DVector::from_row_slice(tried[0])).unwrap();
    assert!((at - 2.0 * 1.5 / 1.05).abs() < 1e-12, "{at}");
    // Far from every tried action the mean returns to the prior's 0.
    let far = one.value(&DVector::from_vec(vec![0.6, 3.0])).unwrap();
    assert!(far.abs() < 1e-2, "{far}");
    let inner = QuadraticReward::target(
        DVector::from_vec(vec![0.5, -1.0, 0.2, 2.0]),
        &DVector::from_vec(vec![1.0, 2.0, 0.5, 0.1]),
    )
    .unwrap();
    for weight in [0.0, 2.5, -0.7] {
        let bonus = e.bonus(&bounds(), 2, &tried, weight, Some(&inner)).unwrap();
        check_bonus_derivatives(&bonus.with_promise(&values, 0.8).unwrap());
    }
    let bonus = e.bonus(&bounds(), 2, &tried, 1.0, None).unwrap();
    assert!(matches!(
        bonus.with_promise(&values[..2], 1.0),
        Err(Error::DimensionMismatch { .. })
    ));
    let bonus = e.bonus(&bounds(), 2, &tried, 1.0, None).unwrap();
    assert!(bonus.with_promise(&[f64::NAN, 0.0, 0.0, 0.0], 1.0).is_err());
}

fn check_bonus_derivatives(bonus: &dyn Reward) {
    for x in [
        [0.1, 0.3, 0.2, 2.2],
        [-0.4, 1.0, 0.05, 1.4],
        [0.0, 0.0, 0.45, 2.6],
    ] {
        let x = DVector::from_row_slice(&x);
        let g = bonus.gradient(&x).unwrap();
        let value = |y: &DVector<f64>| DVector::from_element(1, bonus.value(y).unwrap());
        let fd = finite_difference(value, &x, 1e-6).transpose();
        assert!((&g - fd.column(0)).amax() < 1e-6, "{g} vs {fd}");
        let h = bonus.hessian(&x).unwrap();
        let fd: DMatrix<f64> = finite_difference(|y| bonus.gradient(y).unwrap(), &x, 1e-6);
        assert!((&h - &fd).amax() < 1e-5, "{h} vs {fd}");
    }
}

#[test]
fn the_weight_is_kappa_times_the_recent_regret_less_the_caution() {
    let e = Exploration {
        kappa: 2.0,
        best_return: 1.0,
        window: 2,
        caution: 0.0,
        regret: Regret::Mean,
        ..Exploration::default()
    };
    assert_eq!(e.weight(&[]), 0.0);
    assert_eq!(e.weight(&[-9.0]), 20.0);
    // Only the last two returns count; a return above R* does not make the regret negative.
    assert_eq!(e.weight(&[-100.0, -1.0, 0.0]), 2.0 * 1.5);
    assert_eq!(e.weight(&[-100.0, 3.0, 2.0]), 0.0);
    // The caution: a penalty once the regret is below ρ / κ.
    let cautious = Exploration { caution: 0.5, ..e };
    assert_eq!(cautious.weight(&[-9.0]), 19.5);
    assert!((cautious.weight(&[1.0, 0.9]) - (2.0 * 0.05 - 0.5)).abs() < 1e-15);
    assert_eq!(cautious.weight(&[-100.0, 3.0, 2.0]), -0.5);
    // The median: one failure among the last three does not raise the regret; two do.
    let median = Exploration {
        window: 3,
        regret: Regret::Median,
        ..e
    };
    assert_eq!(median.weight(&[0.5, -9.0, 1.0]), 2.0 * 0.5);
    assert_eq!(median.weight(&[1.0, -9.0, -3.0]), 2.0 * 4.0);
    assert_eq!("median".parse::<Regret>().unwrap(), Regret::Median);
    assert_eq!("mean".parse::<Regret>().unwrap(), Regret::Mean);
    assert!(matches!(
        "mode".parse::<Regret>(),
        Err(Error::InvalidParameter { .. })
    ));
    assert_eq!(nnddp::rl::median(&[]), None);
    assert_eq!(nnddp::rl::median(&[3.0, -1.0, 2.0]), Some(2.0));
    assert_eq!(nnddp::rl::median(&[4.0, -1.0, 2.0, 9.0]), Some(3.0));
    let even = Exploration {
        window: 2,
        ..median
    };
    assert_eq!(even.weight(&[7.0, -9.0, 1.0]), 2.0 * 5.0);
}

/// One stage, `y = f(a)` on `a ∈ [0, 1]²` and `R = −(y − 1)²`: the model's value at the
/// tried incumbent `(0.3, 0.5)` is `−0.0486` (a narrow peak), at the untried corner
/// `(1, 0)` `−0.0459` (a broad one), a hair better (as seed 517's corner plan at episode 99 of
/// issue 24's test seeds, where the models were wrong and the pour spilled).
fn two_peaks(a: &DVector<f64>) -> f64 {
    let bump = |c: [f64; 2], h: f64, w: f64| {
        let d2 = (a[0] - c[0]).powi(2) + (a[1] - c[1]).powi(2);
        h * (-d2 / (2.0 * w * w)).exp()
    };
    -0.05 + bump([0.3, 0.5], 0.0014, 0.1) + bump([1.0, 0.0], 0.0041, 0.3)
}

fn plan_two_peaks(weight: f64) -> DVector<f64> {
    let model = FnModel::new(
        3,
        1,
        |x| DVector::from_element(1, two_peaks(&x.rows(1, 2).into_owned())),
        |x| {
            let a = x.rows(1, 2).into_owned();
            let mut j = DMatrix::zeros(1, 3);
            for i in 0..2 {
                let mut p = a.clone();
                let mut m = a.clone();
                p[i] += 1e-6;
                m[i] -= 1e-6;
                j[(0, i + 1)] = (two_peaks(&p) - two_peaks(&m)) / 2e-6;
            }
            j
        },
    )
    .unwrap();
    let bounds = ActionBounds::from_pairs(&[(0.0, 1.0), (0.0, 1.0)]).unwrap();
    let reward = QuadraticReward::target(
        DVector::from_element(1, 1.0),
        &DVector::from_element(1, 1.0),
    )
    .unwrap();
    // Thirty episodes at the incumbent and a few spread over the box, none at the corner.
    let mut tried = vec![vec![0.3, 0.5]; 30];
    tried.extend([[0.1, 0.9], [0.6, 0.8], [0.5, 0.2], [0.8, 0.5]].map(|a| a.to_vec()));
    let tried: Vec<&[f64]> = tried.iter().map(Vec::as_slice).collect();
    let bonus = Exploration::default()
        .bonus(&bounds, 1, &tried, weight, None)
        .unwrap();
    let process = Process {
        model: &model,
        bounds: &bounds,
    };
    let chain = Chain::new(&[1, 1], vec![process], vec![None, Some(&reward)])
        .unwrap()
        .with_stage_reward(0, &bonus)
        .unwrap();
    let request = PlanRequest::new(0, Gaussian::point(DVector::zeros(1)).unwrap())
        .with_seed(3)
        .with_guesses(vec![vec![DVector::from_vec(vec![0.3, 0.5])]]);
    let planner = DdpPlanner::new(DdpConfig::default()).unwrap();
    planner.plan(&chain, &request).unwrap().first().clone()
}

#[test]
fn the_caution_keeps_a_healthy_trial_at_its_incumbent() {
    // Regret 0: without the caution the planner leaves the incumbent for the corner the
    // model rates a hair better; with the default caution (weight −ρ) it stays.
    let corner = DVector::from_vec(vec![1.0, 0.0]);
    let incumbent = DVector::from_vec(vec![0.3, 0.5]);
    let bold = plan_two_peaks(0.0);
    assert!((&bold - &corner).norm() < 0.05, "no caution: {bold}");
    let cautious = plan_two_peaks(-Exploration::default().caution);
    assert!(
        (&cautious - &incumbent).norm() < 0.05,
        "caution: {cautious}"
    );
}

#[test]
fn bad_exploration_input_is_an_error() {
    let e = Exploration::default();
    let wrong = [0.1];
    assert!(matches!(
        e.bonus(&bounds(), 1, &[&wrong], 1.0, None),
        Err(Error::DimensionMismatch { .. })
    ));
    let nan = [f64::NAN, 2.0];
    assert!(matches!(
        e.bonus(&bounds(), 1, &[&nan], 1.0, None),
        Err(Error::NonFinite { .. })
    ));
    assert!(matches!(
        e.bonus(&bounds(), 1, &[], f64::NAN, None),
        Err(Error::NonFinite { .. })
    ));
    let bonus = e.bonus(&bounds(), 1, &[], 1.0, None).unwrap();
    assert!(matches!(
        bonus.value(&DVector::zeros(2)),
        Err(Error::DimensionMismatch { .. })
    ));
    for bad in [
        Exploration { kappa: -1.0, ..e },
        Exploration {
            length_scale: 0.0,
            ..e
        },
        Exploration { nugget: 0.0, ..e },
        Exploration { window: 0, ..e },
        Exploration { caution: -0.1, ..e },
        Exploration { promise: -1.0, ..e },
        Exploration {
            caution: f64::INFINITY,
            ..e
        },
        Exploration {
            best_return: f64::NAN,
            ..e
        },
    ] {
        assert!(bad.validate().is_err(), "{bad:?}");
    }
    let with_horizon = LearnerConfig {
        exploration: Some(e),
        random_episodes: 2,
        ..LearnerConfig::receding_horizon(10)
    };
    assert!(matches!(
        with_horizon.validate(),
        Err(Error::InvalidParameter { .. })
    ));
}

/// One process, x0 = 0, x1 = exp(−(a − 0.85)² / (2 · 0.06²)) and R = −(x1 − 1)²: a
/// narrow peak in a flat task (return −1 except near a = 0.85).
struct Needle {
    bounds: Vec<ActionBounds>,
    reward: QuadraticReward,
}

impl Needle {
    fn new() -> Self {
        Needle {
            bounds: vec![ActionBounds::from_pairs(&[(0.0, 1.0)]).unwrap()],
            reward: QuadraticReward::target(
                DVector::from_element(1, 1.0),
                &DVector::from_element(1, 1.0),
            )
            .unwrap(),
        }
    }
}

impl DecomposedTask for Needle {
    fn state_dims(&self) -> &[usize] {
        &[1, 1]
    }
    fn action_bounds(&self) -> &[ActionBounds] {
        &self.bounds
    }
    fn reward(&self, k: usize) -> Option<&dyn Reward> {
        (k == 1).then_some(&self.reward as &dyn Reward)
    }
    fn reset(&mut self, _seed: u64) -> nnddp::Result<DVector<f64>> {
        Ok(DVector::zeros(1))
    }
    fn execute(&mut self, a: &DVector<f64>) -> nnddp::Result<DVector<f64>> {
        nnddp::task::check_action(0, &self.bounds[0], a)?;
        let d = (a[0] - 0.85) / 0.06;
        Ok(DVector::from_element(1, (-0.5 * d * d).exp()))
    }
}

fn needle_run(exploration: Option<Exploration>, seed: u64) -> Vec<EpisodeRecord> {
    let mut task = Needle::new();
    let config = LearnerConfig {
        seed,
        exploration,
        ..LearnerConfig::default()
    };
    let mut learner = OnlineLearner::new(&task, &ModelKind::lwr(), config).unwrap();
    let planner = DdpPlanner::new(DdpConfig::default()).unwrap();
    (0..25)
        .map(|_| learner.run_episode(&mut task, &planner).unwrap())
        .collect()
}

#[test]
fn exploration_finds_a_needle_that_flat_models_never_point_to() {
    // Seeds 1-8 whose three random episodes miss the needle (on the others they hit it).
    for seed in [1, 3, 6, 7, 8] {
        let records = needle_run(Some(Exploration::default()), seed);
        assert!(
            records[..3].iter().all(|r| r.total_reward < -0.99),
            "seed {seed}: a random episode hit the needle"
        );
        let found = records.iter().position(|r| r.total_reward > -0.5);
        assert!(found.is_some(), "seed {seed}: never found the needle");
        // Once found, the loop climbs it and stays: the last five episodes score near 0.
        let last = records[20..].iter().map(|r| r.total_reward).sum::<f64>() / 5.0;
        assert!(
            last > -0.2,
            "seed {seed}: found at {found:?}, last five {last}"
        );
    }
    // Without the bonus the same loop never finds the needle on seed 3: its models are
    // flat and the planner has nothing to climb (on the other seeds the first planned
    // episodes land on it by chance about as early as with the bonus).
    let first = |r: &[EpisodeRecord]| r.iter().position(|r| r.total_reward > -0.5);
    assert_eq!(first(&needle_run(None, 3)), None);
    assert!(first(&needle_run(Some(Exploration::default()), 3)).is_some());
}
