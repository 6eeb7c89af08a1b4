//! The picture of a plan: the scene seen from above (x, y), the tree, the best path.
use aura_model::{Scene, System};
use aura_planning::picture::Picture;
use aura_planning::AnytimePlanner;

/// An SVG of the scene, the planner's tree and its best path.
pub fn draw<const NX: usize, const NU: usize, S: System<NX, NU>>(
    scene: &Scene,
    planner: &dyn AnytimePlanner<NX, NU, S>,
) -> String {
    let sys = &planner.problem().system;
    let mut pic = Picture::new(scene, sys, 800.0);
    pic.tree(sys, planner.tree());
    let caption = match planner.best() {
        Some(b) => {
            let dt = planner.problem().control_duration;
            pic.path(sys, &b.states, Some((&b.controls, dt)), "#e69500", &format!("best path (cost {:.3})", b.cost));
            format!(
                "{} on {}: cost {:.3} after {} iterations",
                planner.kind(),
                scene.name,
                b.cost,
                planner.iterations()
            )
        }
        None => format!("{} on {}: no solution after {} iterations", planner.kind(), scene.name, planner.iterations()),
    };
    pic.caption(&caption);
    pic.finish()
}
