use grains::{LoadedScenario, SimOptions, Simulation};

const SCENARIO: &str = r#"(
    grains: (count: 200), cell: (width: 12.0), walls: (speed: 1.0),
    run: (warmup_strain: 1.0, steady: None, strain: 1.0),
    observables: [TimeSeries(every: 10)],
    plugins: [(name: "pressure_oscillation", params: (amplitude: 0.5, period: 5.0))],
)"#;

#[test]
fn imposed_pressure_follows_the_oscillation() {
    let l = LoadedScenario::from_str(SCENARIO, "test").unwrap();
    let opts = SimOptions {
        threads: 1,
        registry: grains_pressure_oscillation::registry(),
        ..Default::default()
    };
    let mut sim = Simulation::new(&l, &opts).unwrap();
    assert!(sim.systems.iter().any(|s| s.system == "oscillate"));
    sim.run_to_end(None).unwrap();
    let ts = sim.timeseries().unwrap();
    let rows: Vec<_> = ts.rows.iter().filter(|r| r.phase != 0).collect();
    let (lo, hi) = rows.iter().fold((f64::MAX, f64::MIN), |(a, b), r| {
        (a.min(r.pressure), b.max(r.pressure))
    });
    assert!(
        (hi - 1.5).abs() < 0.01 && (lo - 0.5).abs() < 0.01,
        "P_w in [{lo}, {hi}]"
    );
    // the wall follows: mean wall stress over the high half-periods exceeds the low ones
    let (mut sh, mut nh, mut sl, mut nl) = (0.0, 0, 0.0, 0);
    for r in &rows {
        if r.pressure > 1.0 {
            sh += r.sigma_top;
            nh += 1
        } else {
            sl += r.sigma_top;
            nl += 1
        }
    }
    let (mh, ml) = (sh / nh as f64, sl / nl as f64);
    // a perfect follower gives 1 + 2a/π = 1.32 and 0.68; measured here 1.22
    // and 1.10 (short run, still dilating: see the note on issue 2)
    assert!(
        mh - ml > 0.08,
        "wall stress does not follow P_w: {mh} vs {ml}"
    );
}

#[test]
fn bad_parameters_are_rejected_with_the_field() {
    let bad = SCENARIO.replace("amplitude: 0.5", "amplitude: 1.5");
    let l = LoadedScenario::from_str(&bad, "test").unwrap();
    let opts = SimOptions {
        threads: 1,
        registry: grains_pressure_oscillation::registry(),
        ..Default::default()
    };
    let e = Simulation::new(&l, &opts).err().expect("rejected");
    assert!(e.to_string().contains("amplitude"), "{e}");
    // the plain grains binary's registry does not know the plugin
    let e = Simulation::new(&l, &SimOptions::default())
        .err()
        .expect("unknown plugin");
    assert!(e.to_string().contains("pressure_oscillation"), "{e}");
}
