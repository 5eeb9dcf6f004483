use super::*;

#[test]
fn the_generator_is_deterministic_per_seed() {
    for seed in [1, 2, 77, 1_000_003] {
        for density in [0.25, 1.0] {
            assert_eq!(
                field::generate(seed, density),
                field::generate(seed, density)
            );
        }
    }
    assert_ne!(field::generate(1, 1.0), field::generate(2, 1.0));
}

#[test]
fn fields_keep_start_and_goal_apart_and_free() {
    for seed in 0..200 {
        let s = field::generate(seed, 1.25);
        let d = (s.goal.x_m - s.start.x_m).hypot(s.goal.y_m - s.start.y_m);
        assert!(d >= field::MIN_START_GOAL_M, "seed {seed}: {d}");
        assert!(s.clearance_m(s.start.x_m, s.start.y_m) >= field::KEEP_OUT_M);
        assert!(s.clearance_m(s.goal.x_m, s.goal.y_m) >= field::KEEP_OUT_M);
        assert_eq!(
            s.obstacles.len(),
            field::obstacle_count(1.25),
            "seed {seed}"
        );
    }
}

fn small_spec() -> SweepSpec {
    SweepSpec {
        fields: 10,
        densities: vec![0.5, 1.0],
        ..SweepSpec::default_fields()
    }
}

#[test]
fn a_sweep_of_20_fields_gives_the_same_rows_twice() {
    let spec = small_spec();
    let a = run_sweep(&spec, &|| {});
    let b = run_sweep(&spec, &|| {});
    assert_eq!(a.len(), 20 * 2);
    assert_eq!(a, b);
    assert_eq!(to_csv(&a), to_csv(&b));
    // And each row is what its reproduction (`--only`) gives.
    let r = &a[7];
    let only = SweepSpec {
        only: Some(r.field_seed),
        densities: vec![r.density.unwrap_or(f64::NAN)],
        variants: vec![apf::PlannerVariant::parse(r.variant).unwrap()],
        ..spec
    };
    assert_eq!(run_sweep(&only, &|| {}), vec![r.clone()]);
}

#[test]
fn the_papers_cycle_keeps_the_papers_timing() {
    let p = Scenario::paper().robot;
    assert_eq!(cycle::robot_for_cycle(&p, 0.480), p);
    assert_eq!(cycle::periods_for_cycle(0.240), 7);
    assert_eq!(cycle::periods_for_cycle(0.120), 3);
    assert_eq!(cycle::periods_for_cycle(0.060), 1);
    assert_eq!(cycle::periods_for_cycle(0.030), 0);
    let r = cycle::robot_for_cycle(&p, 0.120);
    assert!((r.pi_period_s(0.120) - 0.033).abs() < 1e-12);
    // 13 periods: 90 + 18 bytes = 9.375 ms (docs/protocol.md, section 10).
    assert!((cycle::wire_time_s(13) - 0.009_375).abs() < 1e-6);
}

#[test]
fn the_paper_scenario_through_the_sweep_is_simulate() {
    let spec = SweepSpec {
        scenario: Some(Scenario::paper()),
        fields: 1,
        variants: vec![apf::PlannerVariant::Paper],
        ..SweepSpec::default_fields()
    };
    let rows = run_sweep(&spec, &|| {});
    let (o, _) = simulate(&Scenario::paper(), &MissionOptions::EXPERIMENT_2);
    assert_eq!(rows.len(), 1);
    assert_eq!(rows[0].goal_error_m, o.goal_error_m);
    assert_eq!(rows[0].cycles, o.cycles);
    assert_eq!(rows[0].min_clearance_m, o.min_clearance_m);
    // The verdict says reached; the true pose ended outside the 0.10 m circle (0.202 m).
    assert!(rows[0].reached && !rows[0].true_reached, "{:?}", rows[0]);
    assert_eq!(rows[0].estimate_goal_error_m, o.estimate.goal_error_m);
    let csv = to_csv(&rows);
    let header: Vec<&str> = CSV_HEADER.split(',').collect();
    let line: Vec<&str> = csv.lines().nth(1).expect("a row").split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).expect(name);
    assert_eq!(line[col("reached")], "true");
    assert_eq!(line[col("true_reached")], "false");
    assert_eq!(header.len(), line.len());
}

/// The runs in the order the sweep always had: fields outermost (by density, then seed), then
/// variant, cycle, noise, xi, eta.
#[test]
fn runs_are_made_from_their_index_in_the_fixed_order() {
    let spec = SweepSpec {
        fields: 3,
        densities: vec![0.5, 1.0],
        cycles_s: vec![0.48, 0.24],
        xis: vec![1.0, 2.0, 3.0],
        ..SweepSpec::default_fields()
    };
    let mut expected = Vec::new();
    for (d, &density) in spec.densities.iter().enumerate() {
        for i in 0..spec.fields {
            for &variant in &spec.variants {
                for &cycle_s in &spec.cycles_s {
                    for &xi in &spec.xis {
                        let seed = spec.seed + d as u64 * spec.fields + i;
                        expected.push((seed, density, variant, cycle_s, xi));
                    }
                }
            }
        }
    }
    let made: Vec<_> = jobs(&spec)
        .map(|j| {
            let p = j.params;
            (j.field_seed, j.density, p.variant, p.cycle_s, p.xi)
        })
        .collect();
    assert_eq!(job_count(&spec), Some(expected.len() as u64));
    assert_eq!(made, expected);
}

/// Each number past its bound is refused, naming the option and the bound; `fields` far past
/// the cap (it used to allocate the whole job list first, and abort) runs nothing.
#[test]
fn numbers_out_of_bounds_are_refused_with_the_bound_named() {
    let base = SweepSpec::default_fields;
    let cases: Vec<(SweepSpec, &str, &str)> = vec![
        (
            SweepSpec {
                cycles_s: vec![0.000_001],
                ..base()
            },
            "--cycles-ms",
            "1 ms",
        ),
        (
            SweepSpec {
                cycles_s: vec![1e6],
                ..base()
            },
            "--cycles-ms",
            "10000 ms",
        ),
        (
            SweepSpec {
                cycles_s: vec![f64::NAN],
                ..base()
            },
            "--cycles-ms",
            "between",
        ),
        (
            SweepSpec {
                densities: vec![f64::NAN],
                ..base()
            },
            "--densities",
            "at most 1000",
        ),
        (
            SweepSpec {
                densities: vec![-1.0],
                ..base()
            },
            "--densities",
            "0 or more",
        ),
        (
            SweepSpec {
                densities: vec![1e9],
                ..base()
            },
            "--densities",
            "62.5 per m²",
        ),
        (
            SweepSpec {
                noises_rad_s: vec![-0.1],
                ..base()
            },
            "--noises",
            "0 or more",
        ),
        (
            SweepSpec {
                noises_rad_s: vec![f64::INFINITY],
                ..base()
            },
            "--noises",
            "at most",
        ),
        (
            SweepSpec {
                xis: vec![f64::NAN],
                ..base()
            },
            "--xis",
            "apf.xi",
        ),
        (
            SweepSpec {
                xis: vec![-2.0],
                ..base()
            },
            "--xis",
            "greater than 0",
        ),
        (
            SweepSpec {
                etas: vec![1e9],
                ..base()
            },
            "--etas",
            "apf.eta` is 1e9: it must be greater than 0 and at most 1000000",
        ),
        (
            SweepSpec {
                fields: u64::MAX,
                ..base()
            },
            "--fields",
            "more than 2^64",
        ),
        (
            SweepSpec {
                fields: 1_000_000_000_000,
                ..base()
            },
            "--fields",
            "at most 100000",
        ),
    ];
    for (spec, option, words) in cases {
        let e = spec.check().expect_err(option);
        assert_eq!(e.option, option, "{e}");
        assert!(e.to_string().contains(words), "{words:?} not in {e}");
        assert!(run_sweep(&spec, &|| {}).is_empty(), "{e}");
    }
    assert_eq!(base().check(), Ok(()));
    let most = SweepSpec {
        densities: vec![bounds::MAX_RUNS as f64 / 1e9],
        fields: bounds::MAX_RUNS / 2,
        ..base()
    };
    assert_eq!(job_count(&most), Some(bounds::MAX_RUNS));
    assert_eq!(most.check(), Ok(()));
}

/// The solvable table counts only the fields a path leads through, and keeps the verdict and
/// the truth apart.
#[test]
fn the_solvable_table_counts_solvable_runs_with_verdict_and_truth_apart() {
    let spec = SweepSpec {
        fields: 2,
        densities: vec![1.25],
        variants: vec![apf::PlannerVariant::Paper, apf::PlannerVariant::Route],
        ..SweepSpec::default_fields()
    };
    let mut rows = run_sweep(&spec, &|| {});
    rows[0].solvable = false;
    let table = solvable_table(&rows);
    let solvable_paper = rows
        .iter()
        .filter(|r| r.variant == "paper" && r.solvable)
        .count();
    let line = table
        .lines()
        .find(|l| l.starts_with("paper"))
        .expect("a paper line");
    let n: usize = line.split_whitespace().nth(1).unwrap().parse().unwrap();
    assert_eq!(n, solvable_paper, "{table}");
    assert!(table.lines().any(|l| l.starts_with("route")), "{table}");
}
