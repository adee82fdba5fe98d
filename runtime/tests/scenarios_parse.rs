//! Every shipped scenario parses and has the parameters the spec gives it.
use std::path::Path;

#[test]
fn shipped_scenarios_parse() {
    let d = Path::new(env!("CARGO_MANIFEST_DIR")).join("../graphs/standalone/x.ron");
    for name in [
        "nominal",
        "gusts",
        "gusts_turbulence",
        "stress",
        "mismatch",
        "latency",
    ] {
        let s = ctrlgraph::scenario::load(name, &d).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(s.name, name);
        assert!(
            (s.duration - 25.132741228718345).abs() < 1e-12,
            "two laps (S8)"
        );
    }
    let s = ctrlgraph::scenario::load("mismatch", &d).unwrap();
    assert!((s.world.plant.gamma[0] - 4.5922 * 0.7).abs() < 1e-9);
    assert!((s.world.plant.gamma[5] - 3.0992 * 1.5).abs() < 1e-9);
    let s = ctrlgraph::scenario::load("gusts", &d).unwrap();
    assert_eq!(s.world.wind.sigma_w, 0.0);
    assert_eq!(s.world.wind.gusts.len(), 4);
    let s = ctrlgraph::scenario::load("latency", &d).unwrap();
    assert_eq!(s.world.plant.latency_ticks, 10);
    let e = ctrlgraph::scenario::load("gust", &d).unwrap_err();
    assert!(e.hint.unwrap().contains("did you mean `gusts`?"));
}
