//! The simulated power of the pre-stated tests (`nnddp_lab::power`) against closed forms
//! and large simulations of normal differences (SciPy 1.17: the noncentral t for the
//! t-test's power, 200 000 simulated studies for the TOST's and the one-sided test's), and
//! the one-sided non-inferiority test against SciPy's `ttest_1samp`.

use nnddp_lab::power::{PowerOf, PowerSetup, power};
use nnddp_lab::stats::paired_non_inferiority;
use rand_distr::{Distribution, StandardNormal};

use crate::rng;

/// 4000 standard normal differences: the "archive" the studies are drawn from.
fn normal_differences() -> Vec<f64> {
    let mut r = rng(11);
    let d: Vec<f64> = (0..4000).map(|_| StandardNormal.sample(&mut r)).collect();
    let mean = d.iter().sum::<f64>() / d.len() as f64;
    let sd = (d.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (d.len() - 1) as f64).sqrt();
    d.iter().map(|v| (v - mean) / sd).collect()
}

fn setup() -> PowerSetup {
    PowerSetup {
        draws: 4000,
        seed: 5,
        ..PowerSetup::default()
    }
}

#[test]
fn the_power_of_normal_differences_matches_theory() {
    let d = normal_differences();
    let s = setup();
    // A true difference of half a standard deviation, 30 pairs, α = 0.05: the t-test's
    // power is 0.754 (noncentral t), the signed-rank test's about 0.733 (its asymptotic
    // relative efficiency 3/π on 30 pairs).
    let found = power(&d, 30, PowerOf::Difference { shift: 0.5 }, &s).unwrap();
    assert!((0.70..0.78).contains(&found), "difference power {found}");
    // The TOST within ±0.5 sd at a true difference of 0: 0.695; the one-sided test that
    // the difference is not below −0.5 sd: 0.849 (SciPy, 200 000 simulated studies).
    let equivalent = power(&d, 30, PowerOf::Equivalence { margin: 0.5 }, &s).unwrap();
    assert!(
        (equivalent - 0.695).abs() < 0.03,
        "equivalence power {equivalent}"
    );
    let not_worse = power(&d, 30, PowerOf::NonInferiority { margin: 0.5 }, &s).unwrap();
    assert!(
        (not_worse - 0.849).abs() < 0.03,
        "non-inferiority power {not_worse}"
    );
    // At the observed difference, 0, the signed-rank test rejects at about its level.
    let level = power(&d, 30, PowerOf::ObservedDifference, &s).unwrap();
    assert!((0.03..0.07).contains(&level), "level {level}");
    // Equivalence and difference powers are about a true difference the simulation sets:
    // the archive's own mean does not move them; the observed-difference power sees it.
    let moved: Vec<f64> = d.iter().map(|v| v + 3.0).collect();
    let moved_eq = power(&moved, 30, PowerOf::Equivalence { margin: 0.5 }, &s).unwrap();
    assert!(
        (moved_eq - equivalent).abs() < 0.005,
        "{moved_eq} against {equivalent}"
    );
    let moved_found = power(&moved, 30, PowerOf::Difference { shift: 0.5 }, &s).unwrap();
    assert!(
        (moved_found - found).abs() < 0.005,
        "{moved_found} against {found}"
    );
    assert_eq!(
        power(&moved, 30, PowerOf::ObservedDifference, &s).unwrap(),
        1.0
    );
}

#[test]
fn power_grows_with_the_trials_and_shrinks_with_the_family() {
    let d = normal_differences();
    let s = setup();
    let at = |n, test| power(&d, n, test, &s).unwrap();
    let eq = PowerOf::Equivalence { margin: 0.5 };
    assert!(at(20, eq) < at(40, eq) && at(40, eq) < at(80, eq));
    let diff = PowerOf::Difference { shift: 0.5 };
    let holm9 = PowerSetup { family: 9, ..s };
    assert!(power(&d, 30, diff, &holm9).unwrap() < at(30, diff));
    // The same seed gives the same figure.
    assert_eq!(at(30, eq), at(30, eq));
}

#[test]
fn constant_differences_decide_for_certain() {
    // Every pair alike: equivalent and not inferior in every simulated study.
    let zeros = vec![0.0; 10];
    let s = setup();
    assert_eq!(
        power(&zeros, 10, PowerOf::Equivalence { margin: 0.1 }, &s).unwrap(),
        1.0
    );
    assert_eq!(
        power(&zeros, 10, PowerOf::NonInferiority { margin: 0.1 }, &s).unwrap(),
        1.0
    );
    // One arm always a full unit worse: never within a margin of 0.5.
    let worse = vec![-1.0; 10];
    assert_eq!(
        power(&worse, 10, PowerOf::NonInferiority { margin: 0.5 }, &s).unwrap(),
        0.0
    );
}

#[test]
fn bad_power_inputs_give_typed_errors() {
    let s = setup();
    let eq = PowerOf::Equivalence { margin: 0.5 };
    assert!(power(&[1.0], 10, eq, &s).is_err());
    assert!(power(&[1.0, 2.0], 1, eq, &s).is_err());
    assert!(power(&[1.0, f64::NAN], 10, eq, &s).is_err());
    assert!(power(&[1.0, 2.0], 10, eq, &PowerSetup { draws: 0, ..s }).is_err());
    assert!(power(&[1.0, 2.0], 10, eq, &PowerSetup { alpha: 1.5, ..s }).is_err());
    assert!(power(&[1.0, 2.0], 10, PowerOf::Equivalence { margin: -1.0 }, &s).is_err());
}

/// The one-sided test that `a` is not worse than `b` by `Δ` against SciPy 1.17's
/// `ttest_1samp(a - b, -Δ, alternative="greater")` on the TOST test's data.
#[test]
fn paired_non_inferiority_matches_scipy() {
    let a = [
        -0.0021, -0.0011, -0.0001, -0.30, -0.0001, -0.0001, 0.0, -0.0001, -0.0016, -0.05,
    ];
    let b = [
        -0.0006, -0.09, -0.0005, -0.0051, -0.0005, -0.0006, -0.0006, -0.0001, -0.0046, -0.0022,
    ];
    let at_005 = paired_non_inferiority(&a, &b, 0.05).unwrap();
    assert!((at_005.p - 0.2261981755260306).abs() < 1e-10, "{at_005:?}");
    assert!(
        (at_005.lower95 + 0.08329603033789776).abs() < 1e-10,
        "{at_005:?}"
    );
    let at_01 = paired_non_inferiority(&a, &b, 0.1).unwrap();
    assert!((at_01.p - 0.021345116005564425).abs() < 1e-10, "{at_01:?}");
    // Identical arms are not inferior for any margin; a constant deficit beyond it is.
    assert_eq!(paired_non_inferiority(&a, &a, 1e-6).unwrap().p, 0.0);
    let worse: Vec<f64> = a.iter().map(|v| v - 1.0).collect();
    assert_eq!(paired_non_inferiority(&worse, &a, 0.5).unwrap().p, 1.0);
    assert!(paired_non_inferiority(&a, &b[..9], 0.05).is_err());
    assert!(paired_non_inferiority(&a, &b, f64::NAN).is_err());
}
