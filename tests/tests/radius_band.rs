//! A robot pushed to within its radius of a wall gets out on its own. The state is the one
//! where a hyperparameter trial held for 180 cycles (2.3 mm inside the car's radius of the
//! left wall's end, in the gap): every edge from it was invalid, so every restart plan found
//! nothing. Here the whole process group meets it: the bridge fixture puts the plant there at
//! the end of cycle 3, the synchroniser asks for a restart plan from that observed state,
//! and the run must reach the goal without ever going deeper into the wall.
use aura_model::{Scene, State, System, SystemVisitor};
use aura_tests::*;
use std::time::Duration;

const STUCK: [f64; 3] = [2.697702149472068, 0.03732345457875382, 1.6865489619622138];
const SHOVE_CYCLE: u64 = 3;

/// How far the robot at each state is from touching an obstacle or a bound (negative:
/// inside its radius of one).
struct Spare(Vec<Vec<f64>>);
impl SystemVisitor for Spare {
    type Output = Vec<f64>;
    fn visit<const NX: usize, const NU: usize, S: System<NX, NU>>(self, s: &S, scene: &Scene) -> Vec<f64> {
        self.0
            .iter()
            .map(|x| {
                let p = s.position(&State::<NX>::from_column_slice(x));
                scene.world.box_spare(&p, &p)
            })
            .collect()
    }
}

#[test]
fn a_robot_pushed_within_its_radius_of_a_wall_plans_its_way_out_and_reaches_the_goal() {
    let tmp = Scratch::new("radius-band");
    let shove = STUCK.map(|v| v.to_string()).join(",");
    let bridge =
        format!("bridge = [\"{}\", \"shove={shove}\", \"{SHOVE_CYCLE}\"]", env!("CARGO_BIN_EXE_aura-test-bridge"));
    let scenario =
        scenario("car_two_routes.toml", &[("bridge =", &bridge), ("noise_scale =", "noise_scale = 0.0")], &tmp.0);
    let mut run = Run::start(&scenario, &tmp.0.join("run"));
    let status = run.wait(Duration::from_secs(180));
    let summary = run.file("summary.json");
    assert_eq!(status.code(), Some(0), "{}\n{summary}", run.stderr());
    assert!(summary.contains("\"reached_goal\": true"), "{summary}");

    let scene = Scene::load(repo().join("config/scenes/car_two_routes.toml")).unwrap();
    let r = trajectory_rows(&run.file("trajectory.csv"));
    let at = r
        .iter()
        .position(|row| row.observed.iter().zip(STUCK).all(|(a, b)| (a - b).abs() < 1e-9))
        .expect("the shoved state was observed");
    let spares = scene.visit(Spare(r.iter().map(|row| row.observed.clone()).collect()));
    let depth = spares[at];
    assert!(depth < 0.0 && depth > -0.003, "the shoved state is inside the radius band: {depth}");
    assert!(
        r[at..].iter().any(|row| row.fallbacks & aura_bus::FALLBACK_RESTART_PLAN != 0),
        "a restart plan from the band"
    );
    assert!(spares[at + 1..].iter().all(|s| *s >= depth), "never deeper than the shove: {:?}", &spares[at..]);
    assert!(spares[at + 1..].iter().any(|s| *s >= 0.0), "out of the band");
    assert!(spares.last().is_some_and(|s| *s >= 0.0), "ends clear of the wall");
}
