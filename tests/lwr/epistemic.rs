//! LWR's epistemic spread: the targets' spread far from the data, far smaller among them,
//! wider in a gap and narrower once it is filled; its Jacobian against central differences; batches equal to single
//! points.

use nalgebra::{DVector, dvector};
use nnddp::Epistemic;
use nnddp::lwr::{Lwr, LwrConfig};
use nnddp::{LearningModel, ProcessModel};

use crate::support::{finite_difference, rel_max_error};

/// `y = [sin x, 0.5 x, 3]` at `xs`.
fn model_at(xs: &[f64]) -> Lwr {
    let mut m = Lwr::new(1, 3, LwrConfig::default()).unwrap();
    for &x in xs {
        m.add_sample(&dvector![x], &dvector![x.sin(), 0.5 * x, 3.0])
            .unwrap();
    }
    m.fit().unwrap();
    m
}

fn spread(m: &Lwr, x: f64) -> DVector<f64> {
    m.epistemic_point(&dvector![x], false).unwrap().std
}

/// Evenly spaced on [−3, −1] and [1, 3]: a gap around 0.
fn gapped() -> Vec<f64> {
    (0..40)
        .map(|i| {
            let t = i as f64 / 19.0;
            if i < 20 {
                -3.0 + 2.0 * t
            } else {
                1.0 + 2.0 * (t - 20.0 / 19.0)
            }
        })
        .collect()
}

#[test]
fn far_from_the_data_the_spread_is_the_targets_and_among_them_far_smaller() {
    let xs = gapped();
    let m = model_at(&xs);
    let far = spread(&m, 40.0);
    for d in 0..2 {
        let ys: Vec<f64> = xs
            .iter()
            .map(|&x| if d == 0 { x.sin() } else { 0.5 * x })
            .collect();
        let mean = ys.iter().sum::<f64>() / ys.len() as f64;
        let var = ys.iter().map(|y| (y - mean).powi(2)).sum::<f64>() / ys.len() as f64;
        assert!(
            (far[d] - var.sqrt()).abs() < 1e-12 * var.sqrt(),
            "{d}: {far}"
        );
        let among = spread(&m, -2.03)[d];
        let gap = spread(&m, 0.0)[d];
        assert!(among < 0.1 * far[d], "{d}: among {among}, far {}", far[d]);
        // The density kernel of 200 points in 1-D is about half a unit wide, so the gap of 2
        // reads as thin data rather than none.
        assert!(gap > 1.25 * among, "{d}: gap {gap}, among {among}");
    }
    // An output that never varies is known everywhere.
    assert_eq!(far[2], 0.0);
    assert_eq!(spread(&m, 0.0)[2], 0.0);
}

#[test]
fn the_spread_shrinks_as_samples_fill_a_gap() {
    let mut xs = gapped();
    let before = spread(&model_at(&xs), 0.0)[0];
    xs.extend((0..20).map(|i| -0.5 + i as f64 / 19.0));
    let after = spread(&model_at(&xs), 0.0)[0];
    assert!(after < 0.75 * before, "before {before}, after {after}");
}

#[test]
fn the_spread_jacobian_matches_central_differences() {
    let m = model_at(&gapped());
    // Among the data and at the gap's edges (deep inside evenly spaced data the spread is
    // nearly flat and a relative check against differences measures their rounding).
    for x in [-2.41, -0.97, -0.93, 0.95, 1.05] {
        let p = m.epistemic_point(&dvector![x], true).unwrap();
        let fd_std = finite_difference(
            |v| m.epistemic_point(v, false).unwrap().std,
            &dvector![x],
            1e-6,
        );
        let std_j = p.std_jacobian.unwrap();
        // Rows of the constant output are zero in both.
        let rows = std_j.rows(0, 2).into_owned();
        let err = rel_max_error(&rows, &fd_std.rows(0, 2).into_owned());
        assert!(err < 1e-6, "x {x}: σ Jacobian {err:e}");
        assert_eq!(std_j.row(2).amax(), 0.0);
        // The mean's Jacobian is the model's own (its local slope by default).
        let own = m.predict_point(&dvector![x], true).unwrap().jacobian;
        assert_eq!(p.mean_jacobian, own);
    }
}

#[test]
fn batches_of_points_equal_single_points() {
    let m = model_at(&gapped());
    let inputs: Vec<_> = [-2.5, -0.2, 0.0, 2.7, 9.0]
        .iter()
        .map(|&x| dvector![x])
        .collect();
    let batch = m.epistemic_points(&inputs).unwrap();
    for (x, (mean, std)) in inputs.iter().zip(batch) {
        let p = m.epistemic_point(x, false).unwrap();
        assert_eq!(std, p.std);
        assert!((mean - p.mean).amax() < 1e-12);
    }
    // Bad input gets a typed error.
    assert!(m.epistemic_point(&dvector![f64::NAN], false).is_err());
    assert!(m.epistemic_point(&dvector![0.0, 1.0], true).is_err());
    assert!(m.epistemic_points(&[dvector![0.0, 1.0]]).is_err());
}
