//! `PlannerConfig`: every planner from one serialisable value — the JSON round trip, the
//! same plans as the planners built directly, and typed errors for bad settings.

use nalgebra::dvector;
use nnddp::Gaussian;
use nnddp::ddp::{
    CemConfig, CemPlanner, DdpConfig, DdpPlanner, IlqrConfig, IlqrPlanner, PlanRequest, Planner,
    PlannerConfig, Refined,
};

use super::chain::{bounds, chain, nn_models, rewards};

fn configs() -> Vec<PlannerConfig> {
    vec![
        PlannerConfig::Ddp(DdpConfig::default()),
        PlannerConfig::Cem(CemConfig::default()),
        PlannerConfig::Ilqr(IlqrConfig::default()),
        PlannerConfig::Refined {
            first: Box::new(PlannerConfig::Cem(CemConfig::default())),
            then: Box::new(PlannerConfig::Ilqr(IlqrConfig {
                initial_guesses: 1,
                ..IlqrConfig::default()
            })),
        },
    ]
}

#[test]
fn planner_configs_survive_json_and_plan_as_the_planners_built_directly() {
    let models = nn_models(21);
    let b = bounds();
    let (q, c) = rewards();
    let chain = chain(&models, &b, &q, &c);
    let direct: Vec<Box<dyn Planner>> = vec![
        Box::new(DdpPlanner::new(DdpConfig::default()).unwrap()),
        Box::new(CemPlanner::new(CemConfig::default()).unwrap()),
        Box::new(IlqrPlanner::new(IlqrConfig::default()).unwrap()),
        Box::new(Refined::new(
            CemPlanner::new(CemConfig::default()).unwrap(),
            IlqrPlanner::new(IlqrConfig {
                initial_guesses: 1,
                ..IlqrConfig::default()
            })
            .unwrap(),
        )),
    ];
    let x0 = Gaussian::diagonal(dvector![0.5, -0.5], &dvector![0.01, 0.01]).unwrap();
    for (config, direct) in configs().iter().zip(&direct) {
        let json = serde_json::to_string(config).unwrap();
        let back: PlannerConfig = serde_json::from_str(&json).unwrap();
        assert_eq!(&back, config, "{json}");
        let built = back.build().unwrap();
        assert_eq!(built.name(), direct.name());
        assert_eq!(built.criterion(), direct.criterion());
        let request = PlanRequest::new(0, x0.clone()).with_seed(5);
        let plan = built.plan(&chain, &request).unwrap();
        assert_eq!(plan, direct.plan(&chain, &request).unwrap(), "{json}");
    }
    let tagged: serde_json::Value = serde_json::to_value(&configs()[0]).unwrap();
    assert!(tagged.get("ddp").is_some(), "externally tagged: {tagged}");
}

#[test]
fn bad_planner_configs_are_typed_errors_when_built() {
    let bad = [
        PlannerConfig::Cem(CemConfig {
            population: 0,
            ..CemConfig::default()
        }),
        PlannerConfig::Refined {
            first: Box::new(PlannerConfig::Ddp(DdpConfig::default())),
            then: Box::new(PlannerConfig::Ddp(DdpConfig {
                jump_scale: f64::NAN,
                ..DdpConfig::default()
            })),
        },
    ];
    for config in &bad {
        let e = config.build().err().expect("refused");
        assert!(matches!(e, nnddp::Error::InvalidParameter { .. }), "{e}");
    }
    assert!(serde_json::from_str::<PlannerConfig>(r#"{"simplex": {}}"#).is_err());
}
