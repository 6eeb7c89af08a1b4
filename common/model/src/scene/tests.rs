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
    for name in ["car_two_routes", "di_boxes", "car_wide", "di_wide"] {
        let t = Scene::load(config(&format!("{name}.toml"))).unwrap();
        let j = Scene::load(config(&format!("neutral/{name}.json"))).unwrap();
        assert_eq!(Scene { source: PathBuf::new(), ..t }, Scene { source: PathBuf::new(), ..j }, "{name}");
    }
}

#[test]
fn shipped_neutral_scenes_are_identical_to_the_shared_ones() {
    // ../shared sits beside the project on developer and CI machines; skip loudly elsewhere.
    for name in ["car_two_routes", "di_boxes"] {
        let shared = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(format!("../../../shared/scenes/{name}.json"));
        match std::fs::read(&shared) {
            Ok(theirs) => assert_eq!(std::fs::read(config(&format!("neutral/{name}.json"))).unwrap(), theirs, "{name}"),
            Err(_) => eprintln!("note: {} not found; comparison skipped", shared.display()),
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
