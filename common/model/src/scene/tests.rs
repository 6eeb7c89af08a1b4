use super::*;
use std::path::PathBuf;

fn config(rel: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../config/scenes").join(rel)
}

fn car_json() -> String {
    std::fs::read_to_string(config("neutral/car_two_routes.json")).unwrap()
}

fn broken(edit: impl FnOnce(&mut serde_json::Value)) -> SceneError {
    let mut v: serde_json::Value = serde_json::from_str(&car_json()).unwrap();
    edit(&mut v);
    Scene::from_json(&v.to_string(), Path::new("bad.json")).unwrap_err()
}

#[test]
fn toml_and_neutral_json_give_the_same_scenes() {
    for name in ["car_two_routes", "di_boxes", "car_wide", "di_wide", "push_table"] {
        let t = Scene::load(config(&format!("{name}.toml"))).unwrap();
        let j = Scene::load(config(&format!("neutral/{name}.json"))).unwrap();
        assert_eq!(Scene { source: PathBuf::new(), ..t }, Scene { source: PathBuf::new(), ..j }, "{name}");
    }
}

#[test]
fn shipped_neutral_scenes_are_identical_to_the_shared_ones() {
    // ../shared sits beside the project on developer and CI machines. Elsewhere the
    // comparison is skipped loudly, and under CI=true a missing copy fails the test.
    let ci = std::env::var("CI").is_ok_and(|v| v == "true");
    for name in ["car_two_routes", "di_boxes"] {
        let shared = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(format!("../../../shared/scenes/{name}.json"));
        match std::fs::read(&shared) {
            Ok(theirs) => assert_eq!(std::fs::read(config(&format!("neutral/{name}.json"))).unwrap(), theirs, "{name}"),
            Err(e) if ci => panic!("CI=true: {} cannot be read ({e}): the comparison cannot run", shared.display()),
            Err(_) => {
                eprintln!("SKIPPED: {} not found; comparison not made (it fails under CI=true)", shared.display())
            }
        }
    }
}

#[test]
fn parsed_values_are_the_files_numbers() {
    let s = Scene::load(config("car_two_routes.toml")).unwrap();
    let SystemSpec::KinematicCar(car) = &s.system else { panic!("not a car") };
    assert_eq!(car.wheelbase, 0.2965);
    assert_eq!(s.world.obstacles.len(), 5);
    assert_eq!(s.noise_sigma, vec![0.0025, 0.0025, 0.025]);
    assert_eq!(s.sst.selection_radius, 0.3);
    let d = Scene::load(config("di_boxes.toml")).unwrap();
    assert_eq!(d.world.dims, 3);
    assert_eq!(d.noise_sigma[3..], [0.003; 3]);
}

#[test]
fn start_in_collision_is_refused_with_file_field_and_reason() {
    let e = broken(|v| v["start"] = serde_json::json!([0.0, 0.0, 0.0]));
    assert_eq!(e.file, PathBuf::from("bad.json"));
    assert_eq!(e.field, "start");
    assert!(e.reason.contains("collides with obstacle 0"), "{e}");
    assert!(e.to_string().starts_with("bad.json: field `start`:"), "{e}");
}

#[test]
fn goal_out_of_bounds_is_refused() {
    let e = broken(|v| v["goal"]["state"] = serde_json::json!([9.0, 5.0, 0.0]));
    assert_eq!(e.field, "goal.state");
    assert!(e.reason.contains("outside the bounds"), "{e}");
}

#[test]
fn negative_radius_wrong_dimension_unknown_system_are_refused() {
    assert_eq!(broken(|v| v["robot_radius"] = serde_json::json!(-0.1)).field, "robot_radius");
    assert_eq!(
        broken(|v| v["obstacles"][2]["circle"]["radius"] = serde_json::json!(-1.0)).field,
        "obstacles[2].circle.radius"
    );
    let e = broken(|v| v["start"] = serde_json::json!([0.0, -5.0]));
    assert_eq!(e.field, "start");
    assert!(e.reason.contains("3 components"), "{e}");
    let e = broken(|v| v["system"] = serde_json::json!("hovercraft"));
    assert_eq!(e.field, "system");
    assert!(e.reason.contains("hovercraft"));
    assert_eq!(broken(|v| v["dynamics"].as_object_mut().unwrap().clear()).field, "dynamics.wheelbase");
}

#[test]
fn missing_and_mistyped_fields_name_their_path() {
    let e = broken(|v| {
        v["goal"].as_object_mut().unwrap().remove("radius");
    });
    assert_eq!(e.field, "goal");
    assert!(e.reason.contains("radius"), "{e}");
    let e = broken(|v| v["sst"]["goal_bias"] = serde_json::json!("high"));
    assert_eq!(e.field, "sst.goal_bias");
    let text = std::fs::read_to_string(config("di_boxes.toml")).unwrap().replace("radius = 0.2", "radius = \"big\"");
    let e = Scene::from_toml(&text, Path::new("x.toml")).unwrap_err();
    assert_eq!(e.field, "goal.radius", "{e}");
}

#[test]
fn unknown_extension_is_refused() {
    let e = Scene::load("scene.yaml").unwrap_err();
    assert_eq!(e.field, "(file)");
}

/// The typos of the reliability issue: each names the file and the misspelt key, in TOML
/// and in JSON, instead of planning in an empty world or without noise.
#[test]
fn unknown_keys_and_trailing_data_are_refused() {
    let di = std::fs::read_to_string(config("di_boxes.toml")).unwrap();
    for (from, to, field) in [
        ("velocity_sigma", "velocty_sigma", "noise.velocty_sigma"),
        ("[[obstacles]]", "[[obstacle]]", "obstacle"),
        ("[noise]", "[noize]", "noize"),
        ("selection_radius", "selection_raduis", "sst.selection_raduis"),
    ] {
        let e = Scene::from_toml(&di.replacen(from, to, 1), Path::new("typo.toml")).unwrap_err();
        assert_eq!((e.file.as_path(), e.field.as_str()), (Path::new("typo.toml"), field), "{e}");
        assert!(e.reason.contains(to.trim_matches(['[', ']'])), "{e}");
    }
    let e = broken(|v| v["goal"]["radious"] = serde_json::json!(0.2));
    assert_eq!(e.field, "goal.radious", "{e}");
    assert!(e.reason.contains("radious"), "{e}");
    let e = broken(|v| v["obstacles"][0]["box"]["mn"] = serde_json::json!([0.0, 0.0]));
    assert!(e.reason.contains("mn"), "{e}");
    let e = Scene::from_json(&format!("{} trailing", car_json()), Path::new("t.json")).unwrap_err();
    assert_eq!(e.field, "(syntax)", "{e}");
}

/// Numbers no physical scene has, which crashed or stalled the planners before they were
/// refused here: each is refused up front with the field that holds it.
#[test]
fn unreasonable_numbers_are_refused_up_front() {
    use serde_json::json;
    type Edit = Box<dyn Fn(&mut serde_json::Value)>;
    let cases: [(&str, Edit); 8] = [
        ("bounds.min[0]", Box::new(|v| v["bounds"]["min"] = json!([-1e9, -6.0]))),
        ("bounds.max[1]", Box::new(|v| v["bounds"]["max"] = json!([6.0, 1e308]))),
        ("sst.selection_radius", Box::new(|v| v["sst"]["selection_radius"] = json!(1e-300))),
        ("sst.pruning_radius", Box::new(|v| v["sst"]["pruning_radius"] = json!(1e-300))),
        ("collision_step", Box::new(|v| v["collision_step"] = json!(1e-9))),
        ("metric.position_weight", Box::new(|v| v["metric"]["position_weight"] = json!(1e7))),
        ("dynamics.speed", Box::new(|v| v["dynamics"]["speed"] = json!([-1e308, 1e308]))),
        ("collision_step", Box::new(|v| v["collision_step"] = json!(1e-5))),
    ];
    for (field, edit) in cases {
        let e = broken(edit);
        assert_eq!(e.field, field, "{e}");
    }
    let di = std::fs::read_to_string(config("di_boxes.toml")).unwrap();
    let e = Scene::from_toml(&di.replace("velocity = [-0.5, 0.5]", "velocity = [-1e308, 1e308]"), Path::new("d.toml"))
        .unwrap_err();
    assert_eq!(e.field, "dynamics.velocity", "{e}");
}

/// A key of the other system is a typo as much as a misspelt one: it would be ignored.
#[test]
fn fields_of_the_other_system_are_refused() {
    let di = std::fs::read_to_string(config("di_boxes.toml")).unwrap();
    let e = Scene::from_toml(&di.replace("velocity_sigma = 0.003", "position_sigma = 0.003"), Path::new("d.toml"))
        .unwrap_err();
    assert_eq!(e.field, "noise.position_sigma", "{e}");
    assert!(e.reason.contains("double_integrator") && e.reason.contains("kinematic_car"), "{e}");
    let e = broken(|v| v["dynamics"]["velocity"] = serde_json::json!([-0.5, 0.5]));
    assert_eq!(e.field, "dynamics.velocity", "{e}");
    let e = broken(|v| v["metric"]["velocity_weight"] = serde_json::json!(1.0));
    assert_eq!(e.field, "metric.velocity_weight", "{e}");
}

/// Each system defines its own section keys: a typo lists the keys its system accepts, a
/// key of another registered system names that system.
#[test]
fn section_keys_come_from_the_system() {
    let e = broken(|v| v["dynamics"]["wheelbse"] = serde_json::json!(0.3));
    assert_eq!(e.field, "dynamics.wheelbse", "{e}");
    assert!(e.reason.contains("`wheelbase`") && e.reason.contains("`steering`"), "{e}");
    let e = broken(|v| v["dynamics"]["model"] = serde_json::json!("m.json"));
    assert_eq!(e.field, "dynamics.model", "{e}");
    assert!(e.reason.contains("it is a pushing field"), "{e}");
    let e = broken(|v| v["noise"]["position_sigma"] = serde_json::json!("much"));
    assert_eq!(e.field, "noise.position_sigma", "{e}");
    assert!(!e.reason.contains('\n'), "one line: {e}");
    let e = broken(|v| v["dynamics"]["speed"] = serde_json::json!([0.1]));
    assert_eq!(e.field, "dynamics.speed", "{e}");
}

#[test]
fn obstacle_errors_name_the_obstacle_in_toml_as_in_json() {
    let car = std::fs::read_to_string(config("car_two_routes.toml")).unwrap();
    let t = |from: &str, to: &str| Scene::from_toml(&car.replacen(from, to, 1), Path::new("c.toml")).unwrap_err();
    assert_eq!(t("center = [-4.5, 2.5]", "centre = [-4.5, 2.5]").field, "obstacles[3].circle.centre");
    assert_eq!(t("box = { min = [3.6", "triangle = { min = [3.6").field, "obstacles[1].triangle");
    assert_eq!(t("radius = 0.5 }", "radius = nan }").field, "obstacles[4].circle.radius");
    let e = t(
        "box = { min = [3.6, -0.2], max = [6.0, 0.2] }",
        "box = { min = [3.6, -0.2], max = [6.0, 0.2] }\ncircle = { center = [0.0, 0.0], radius = 0.1 }",
    );
    assert_eq!(e.field, "obstacles[1]", "{e}");
    let e = broken(|v| v["obstacles"][0] = serde_json::json!({}));
    assert_eq!(e.field, "obstacles[0]", "{e}");
    assert!(e.reason.contains("exactly one"), "{e}");
}

#[test]
fn noise_that_leaves_the_workspace_in_one_step_is_refused() {
    // 3σ = 12 m: the car's 12 m workspace.
    let e = broken(|v| v["noise"]["position_sigma"] = serde_json::json!(4.0));
    assert_eq!(e.field, "noise.position_sigma", "{e}");
    assert!(e.reason.contains("leave the workspace"), "{e}");
    assert!(broken(|v| v["noise"]["position_sigma"] = serde_json::json!(1e300)).reason.contains("beyond"));
    let s = Scene::load(config("car_two_routes.toml")).unwrap();
    assert_eq!(s.noise_leaves_workspace(1.0), None);
    assert_eq!(s.noise_leaves_workspace(100.0), None, "3σ = 0.75 m");
    assert!(s.noise_leaves_workspace(1e6).is_some());
    assert!(s.noise_leaves_workspace(f64::INFINITY).is_some());
    let d = Scene::load(config("di_boxes.toml")).unwrap();
    // σ_v × Δt: 0.003 × 1 s × 1e6 × 3 = 9 000 m against 3 m.
    assert!(d.noise_leaves_workspace(1e6).unwrap().contains("velocity"));
}

#[test]
fn one_iteration_is_bounded_by_checks_times_obstacles() {
    let boxes: Vec<serde_json::Value> =
        (0..60_000).map(|i| serde_json::json!({"box": {"min": [5.0, -5.9 + 1e-4 * i as f64], "max": [5.01, -5.9 + 1e-4 * i as f64]}})).collect();
    // 60 000 obstacles × 20 checks per edge.
    let e = broken(|v| v["obstacles"] = serde_json::Value::Array(boxes.clone()));
    assert_eq!(e.field, "obstacles", "{e}");
    assert!(e.reason.contains("obstacle tests per edge"), "{e}");
    // The same world with 5 checks per edge passes.
    let mut v: serde_json::Value = serde_json::from_str(&car_json()).unwrap();
    v["obstacles"] = serde_json::Value::Array(boxes[..20_000].to_vec());
    assert!(Scene::from_json(&v.to_string(), Path::new("ok.json")).is_ok());
}

#[test]
fn a_control_duration_from_a_scenario_is_checked_as_the_scenes_own() {
    let s = || Scene::load(config("car_two_routes.toml")).unwrap();
    let ok = s().with_control_duration(0.5).unwrap();
    assert_eq!((ok.control_duration, ok.raw.control_duration, ok.collision_step), (0.5, 0.5, 0.05));
    assert_eq!(s().with_control_duration(0.01).unwrap().collision_step, 0.01);
    for dt in [1e-9, 1e300, f64::NAN, 0.0, -1.0] {
        assert_eq!(s().with_control_duration(dt).unwrap_err().field, "control_duration", "{dt}");
    }
    // 1000 s / 0.05 s = 20 000 checks per edge.
    assert_eq!(s().with_control_duration(1000.0).unwrap_err().field, "collision_step");
}

#[test]
fn only_regular_files_of_bounded_size_are_read() {
    let dir = std::env::temp_dir().join(format!("aura-model-read-{}", std::process::id()));
    std::fs::create_dir_all(dir.join("d.toml")).unwrap();
    let e = Scene::load(dir.join("d.toml")).unwrap_err();
    assert_eq!(e.field, "(file)");
    assert!(e.reason.contains("not a regular file (a directory)"), "{e}");
    let fifo = dir.join("f.toml");
    let _ = std::fs::remove_file(&fifo);
    assert!(std::process::Command::new("mkfifo").arg(&fifo).status().is_ok_and(|s| s.success()));
    assert!(Scene::load(&fifo).unwrap_err().reason.contains("a FIFO"), "a FIFO is refused, not read (which blocks)");
    let big = dir.join("big.json");
    std::fs::write(&big, vec![b' '; (MAX_FILE_BYTES + 1) as usize]).unwrap();
    assert!(Scene::load(&big).unwrap_err().reason.contains("larger than"));
    std::fs::write(dir.join("bin.toml"), [0xff, 0xfe, 0x00]).unwrap();
    assert!(Scene::load(dir.join("bin.toml")).unwrap_err().reason.contains("UTF-8"));
    std::fs::write(dir.join("empty.json"), "").unwrap();
    assert!(Scene::load(dir.join("empty.json")).unwrap_err().reason.contains("empty"));
    std::fs::write(dir.join("array.json"), "[1]").unwrap();
    assert!(Scene::load(dir.join("array.json")).unwrap_err().reason.contains("JSON object"));
    assert!(Scene::load("/dev/zero.toml").is_err());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_pushing_scene_loads_its_model_and_refuses_what_does_not_fit() {
    let s = Scene::load(config("push_table.toml")).unwrap();
    let SystemSpec::Pushing(p) = &s.system else { panic!("not a pushing scene") };
    assert_eq!((p.model.inputs(), p.model.outputs(), p.side, p.distance), (3, 3, [-0.4, 0.4], [0.0, 0.13]));
    assert_eq!(s.noise_sigma, vec![0.003, 0.003, 0.05]);
    assert_eq!(s.system.name(), "pushing");
    // The resolved form names the model absolutely, so a copy elsewhere still loads it.
    assert!(Path::new(s.raw.dynamics["model"].as_str().unwrap()).is_absolute());
    let elsewhere = Scene::from_json(&s.to_json(), Path::new("/tmp/elsewhere/scene.json")).unwrap();
    assert_eq!(elsewhere.system, s.system);

    let text = std::fs::read_to_string(config("neutral/push_table.json")).unwrap();
    let bad = |from: &str, to: &str| {
        let t = text.replacen(from, to, 1);
        assert_ne!(t, text, "{from}");
        Scene::from_json(&t, &config("neutral/bad.json")).unwrap_err()
    };
    let e = bad("mlp.json", "missing.json");
    assert!(e.field == "dynamics.model" && e.reason.contains("missing.json"), "{e}");
    let e = bad("\"side\": [-0.4, 0.4]", "\"side\": [-0.5, 0.4]");
    assert!(e.field == "dynamics.side" && e.reason.contains("trained"), "{e}");
    let e = bad("\"side\": [-0.4, 0.4],", "\"side\": [-0.4, 0.4], \"wheelbase\": 0.3,");
    assert_eq!(e.field, "dynamics.wheelbase", "{e}");
    // A car scene has no model.
    let car = car_json().replacen("\"wheelbase\": 0.2965", "\"wheelbase\": 0.2965, \"model\": \"x.json\"", 1);
    let e = Scene::from_json(&car, Path::new("bad.json")).unwrap_err();
    assert_eq!(e.field, "dynamics.model", "{e}");
}
