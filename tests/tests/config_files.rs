//! The shipped scenarios and the base iceoryx2 config load and say what they should.
use aura_runtime::{ClockMode, Scenario};
use aura_tests::repo;

#[test]
fn shipped_scenarios_load() {
    for (name, clock) in [
        ("config/scenarios/car_two_routes", ClockMode::Realtime),
        ("config/scenarios/di_boxes", ClockMode::Realtime),
        ("config/scenarios/car_realtime_bench", ClockMode::Realtime),
        ("config/scenarios/car_soak", ClockMode::Realtime),
        ("config/scenarios/car_mujoco", ClockMode::Realtime),
        ("config/scenarios/push_gaussian", ClockMode::Realtime),
        ("tests/scenarios/car_two_routes", ClockMode::Lockstep),
        ("tests/scenarios/di_boxes", ClockMode::Lockstep),
        ("tests/scenarios/push_gaussian", ClockMode::Lockstep),
    ] {
        let s = Scenario::load(repo().join(format!("{name}.toml"))).unwrap();
        assert_eq!(s.file.clock, clock, "{name}");
        assert_eq!(s.scene.control_duration, s.file.dt);
        // The resolved form that services read parses back to the same scenario.
        let back = Scenario::from_toml(&s.to_toml(), &s.source).unwrap();
        assert_eq!(back.file, s.file);
    }
}

#[test]
fn the_base_iceoryx2_config_loads_and_the_group_overrides_prefix_and_root() {
    let mut g = aura_bus::Group::for_run(7);
    g.base_config = Some(repo().join("config/iceoryx2.toml"));
    let c = g.config().expect("config/iceoryx2.toml is valid");
    assert_eq!(c.global.prefix.to_string(), g.prefix);
    assert!(c.global.node.cleanup_dead_nodes_on_creation);
}
