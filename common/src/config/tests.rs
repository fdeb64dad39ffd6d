use super::*;

#[test]
fn paper_profile_is_valid_and_matches_method_spec() {
    let c = ShowConfig::default();
    c.validate().unwrap();
    assert_eq!(c.steps, 100);
    assert_eq!(c.orca.radius, 0.06);
    assert_eq!(c.orca.max_neighbors, 100);
    assert!((c.metrics.kappa_m() - 2.0).abs() < 1e-5);
    ShowConfig::release().validate().unwrap();
}

#[test]
fn config_round_trips_through_toml_with_the_same_hash() {
    let mut c = ShowConfig::release();
    c.field = FieldSource::Target(TargetFile::new("shape.npy".into()));
    c.start.path = Some("start.csv".into());
    c.metrics.scale_m = 100.0 / 3.0;
    let text = c.to_toml();
    let back = ShowConfig::from_toml(&text, Path::new("<test>")).unwrap();
    assert_eq!(back, c);
    assert_eq!(back.hash(), c.hash());
    let c = ShowConfig {
        field: FieldSource::Category(CategoryField {
            model: Some("my_model".into()),
            objective: Objective::Diffusion,
            ..CategoryField::named("chair")
        }),
        ..ShowConfig::default()
    };
    let back = ShowConfig::from_toml(&c.to_toml(), Path::new("<test>")).unwrap();
    assert_eq!(back, c);
}

/// The field source is one enum: each source carries only its own keys, so a key the show
/// would ignore (a model on a target flight, a target on a category show) is a parse error.
#[test]
fn each_field_source_takes_only_its_own_keys() {
    let ok = "[field]\nsource = \"category\"\ncategory = \"airplane\"\n";
    let c = ShowConfig::from_toml(ok, Path::new("a.toml")).unwrap();
    assert_eq!(c.field.category_of(0), Some("airplane"));
    for bad in [
        "[field]\nsource = \"shape\"\nmodel = \"m\"\n",
        "[field]\nsource = \"category\"\ncategory = \"airplane\"\npath = \"t.npy\"\n",
        "[field]\nsource = \"unicorn\"\n",
    ] {
        let e = ShowConfig::from_toml(bad, Path::new("b.toml")).unwrap_err();
        assert!(e.to_string().contains("b.toml"), "{e}");
    }
    let shape = ShowConfig::from_toml(
        "[field]\nsource = \"shape\"\nshape = \"torus\"\n",
        Path::new("c.toml"),
    )
    .unwrap();
    assert_eq!(
        shape.field,
        FieldSource::Shape(ShapeField {
            shape: BuiltinShape::Torus,
            ..ShapeField::default()
        })
    );
}

/// Transition mode is left out of the text while at its defaults; on, it round-trips and
/// changes the hash, and its keys validate as their own section.
#[test]
fn the_transition_section_is_absent_at_its_defaults_and_round_trips_when_set() {
    let off = ShowConfig::default();
    assert!(!off.to_toml().contains("transition"), "{}", off.to_toml());
    let mut on = off.clone();
    on.transition.enabled = true;
    on.transition.max_steps = 50;
    on.transition.hold = 0;
    on.transition.patience = 0;
    on.transition.assignment = Assignment::Optimal;
    let text = on.to_toml();
    assert!(
        text.contains("[transition]") && text.contains("enabled = true"),
        "{text}"
    );
    assert!(text.contains("assignment = \"optimal\""), "{text}");
    let back = ShowConfig::from_toml(&text, Path::new("<test>")).unwrap();
    assert_eq!(back, on);
    assert_ne!(on.hash(), off.hash());
    on.transition.tolerance = 0.0;
    let e = on.validate().unwrap_err().to_string();
    assert!(e.starts_with("transition.tolerance = 0"), "{e}");
    on.transition.tolerance = 5.0;
    on.transition.hold = 100_001;
    let e = on.validate().unwrap_err().to_string();
    assert!(e.starts_with("transition.hold = 100001"), "{e}");
    on.transition.hold = 20;
    on.drones = MAX_OPTIMAL_ASSIGNMENT + 1;
    on.field = FieldSource::Category(CategoryField::named("airplane"));
    let e = on.validate().unwrap_err().to_string();
    assert!(e.starts_with("transition.assignment = optimal"), "{e}");
    on.transition.assignment = Assignment::Index;
    on.validate().unwrap();
}

#[test]
fn any_changed_value_changes_the_hash() {
    let a = ShowConfig::default();
    let mut b = a.clone();
    b.orca.radius = 0.0601;
    assert_ne!(a.hash(), b.hash());
    let mut c = a.clone();
    c.seed += 1;
    assert_ne!(a.hash(), c.hash());
}

#[test]
fn validate_names_the_bad_field_and_value() {
    let mut c = ShowConfig::default();
    c.orca.radius = -0.1;
    let e = c.validate().unwrap_err().to_string();
    assert_eq!(e, "orca.radius = -0.1: must be a finite number > 0");
    let c = ShowConfig {
        drones: 0,
        ..ShowConfig::default()
    };
    assert!(
        c.validate()
            .unwrap_err()
            .to_string()
            .starts_with("drones = 0")
    );
    let mut c = ShowConfig::default();
    c.metrics.scale_m = f32::NAN;
    assert!(
        c.validate()
            .unwrap_err()
            .to_string()
            .starts_with("metrics.scale_m = NaN")
    );
}

/// Values that pass a sign check but mean nothing, or would exhaust the machine, are refused
/// by name: a huge thread count, an episode number near the wrap-around, a huge ORCA length.
#[test]
fn numeric_extremes_are_refused_by_name() {
    type Case = (&'static str, fn(&mut ShowConfig));
    let cases: [Case; 5] = [
        ("navigator.threads = 100000", |c| {
            c.navigator.threads = 100_000
        }),
        ("first_episode = 18446744073709551615", |c| {
            c.first_episode = u64::MAX
        }),
        (
            "orca.neighbor_dist = 1000000000000000000000000000000",
            |c| c.orca.neighbor_dist = 1e30,
        ),
        ("orca.max_neighbors = 0", |c| c.orca.max_neighbors = 0),
        ("ipc.startup_timeout_ms = 0", |c| {
            c.ipc.startup_timeout_ms = 0
        }),
    ];
    for (expected, set) in cases {
        let mut c = ShowConfig::default();
        set(&mut c);
        let e = c.validate().unwrap_err().to_string();
        assert!(e.starts_with(expected), "{expected}: {e}");
    }
}

/// Several categories take turns over the episodes; an empty name is refused.
#[test]
fn categories_take_turns_over_the_episodes() {
    let mut c = ShowConfig::default();
    assert_eq!(c.field.category_of(0), None);
    c.field = FieldSource::Category(CategoryField::named("airplane, chair,guitar"));
    c.validate().unwrap();
    let turns: Vec<_> = (0..5).map(|e| c.field.category_of(e).unwrap()).collect();
    assert_eq!(turns, ["airplane", "chair", "guitar", "airplane", "chair"]);
    c.field = FieldSource::Category(CategoryField::named("airplane,,chair"));
    let e = c.validate().unwrap_err().to_string();
    assert!(e.starts_with("field.category = airplane,,chair"), "{e}");
}

/// The optimal assignment's drone limit binds target flights only: a category show pairs
/// no drones with target points, so it may fly more drones than the assignment allows.
#[test]
fn the_assignment_limit_binds_target_flights_only() {
    let mut c = ShowConfig {
        drones: MAX_OPTIMAL_ASSIGNMENT + 1,
        ..ShowConfig::default()
    };
    let e = c.validate().unwrap_err().to_string();
    assert!(e.starts_with("field.assignment = optimal"), "{e}");
    assert!(e.contains(&MAX_OPTIMAL_ASSIGNMENT.to_string()), "{e}");
    c.field = FieldSource::Category(CategoryField::named("airplane"));
    c.validate().unwrap();
}

#[test]
fn unknown_or_mistyped_keys_are_parse_errors_naming_the_file() {
    let e = ShowConfig::from_toml("dronez = 5", Path::new("show.toml")).unwrap_err();
    let msg = e.to_string();
    assert!(msg.contains("show.toml") && msg.contains("dronez"), "{msg}");
    let e = ShowConfig::from_toml("[orca]\nradius = \"big\"", Path::new("x.toml"));
    assert!(e.unwrap_err().to_string().contains("radius"));
}

#[test]
fn time_grids_follow_method_spec_5_2() {
    let c = ShowConfig::default();
    assert_eq!(c.t_flow(0), 1.0);
    assert!((c.t_flow(99) - 0.01).abs() < 1e-6);
    let r = ShowConfig::release();
    assert_eq!(r.t_flow(0), 1.0);
    assert!(r.t_flow(49).abs() < 1e-6);
}
