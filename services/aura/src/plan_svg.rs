//! The picture of a plan: the scene seen from above (x, y), the tree, the best path.
use aura_model::{Obstacle, Scene, System};
use aura_planning::AnytimePlanner;
use std::fmt::Write;

/// Most tree edges drawn; larger trees are thinned evenly so the file stays small.
const MAX_EDGES: usize = 20_000;
const SIZE: f64 = 800.0;

struct View {
    min: [f64; 2],
    scale: f64,
    height: f64,
}

impl View {
    fn x(&self, x: f64) -> f64 {
        (x - self.min[0]) * self.scale
    }
    fn y(&self, y: f64) -> f64 {
        self.height - (y - self.min[1]) * self.scale
    }
}

/// An SVG of the scene, the planner's tree and its best path.
pub fn draw<const NX: usize, const NU: usize, S: System<NX, NU>>(
    scene: &Scene,
    planner: &dyn AnytimePlanner<NX, NU, S>,
) -> String {
    let w = &scene.world;
    let (width, height) = (w.max[0] - w.min[0], w.max[1] - w.min[1]);
    let scale = SIZE / width.max(height);
    let v = View { min: [w.min[0], w.min[1]], scale, height: height * scale };
    let mut s = String::new();
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{:.0}" height="{:.0}" viewBox="0 0 {:.0} {:.0}">"#,
        width * scale,
        v.height + 24.0,
        width * scale,
        v.height + 24.0
    );
    let _ = writeln!(s, r##"<rect width="100%" height="100%" fill="#ffffff"/>"##);
    let _ = writeln!(
        s,
        r##"<rect x="0" y="0" width="{:.1}" height="{:.1}" fill="none" stroke="#000"/>"##,
        width * scale,
        v.height
    );
    for o in &w.obstacles {
        match o {
            Obstacle::Box { min, max } => {
                let _ = writeln!(
                    s,
                    r##"<rect x="{:.2}" y="{:.2}" width="{:.2}" height="{:.2}" fill="#555"/>"##,
                    v.x(min[0]),
                    v.y(max[1]),
                    (max[0] - min[0]) * scale,
                    (max[1] - min[1]) * scale
                );
            }
            Obstacle::Ball { center, radius } => {
                let _ = writeln!(
                    s,
                    r##"<circle cx="{:.2}" cy="{:.2}" r="{:.2}" fill="#555"/>"##,
                    v.x(center[0]),
                    v.y(center[1]),
                    radius * scale
                );
            }
        }
    }
    let sys = &planner.problem().system;
    let tree = planner.tree();
    let stride = tree.len().div_ceil(MAX_EDGES).max(1);
    let _ = write!(s, r##"<path fill="none" stroke="#7aa6d8" stroke-width="0.6" d=""##);
    for (k, id) in tree.ids().enumerate() {
        if k % stride != 0 {
            continue;
        }
        if let Some(p) = tree.node(id).parent {
            let (a, b) = (sys.position(tree.state(p)), sys.position(tree.state(id)));
            let _ = write!(s, "M{:.1} {:.1}L{:.1} {:.1}", v.x(a[0]), v.y(a[1]), v.x(b[0]), v.y(b[1]));
        }
    }
    let _ = writeln!(s, r#""/>"#);
    let goal = sys.position(&scene.goal_state::<NX>());
    let _ = writeln!(
        s,
        r##"<circle cx="{:.2}" cy="{:.2}" r="{:.2}" fill="#3c3" fill-opacity="0.5" stroke="#080"/>"##,
        v.x(goal[0]),
        v.y(goal[1]),
        (scene.goal_radius * scale).max(4.0)
    );
    let start = sys.position(&scene.start_state::<NX>());
    let _ = writeln!(s, r##"<circle cx="{:.2}" cy="{:.2}" r="5" fill="#d33"/>"##, v.x(start[0]), v.y(start[1]));
    if let Some(best) = planner.best() {
        let dt = planner.problem().control_duration;
        let _ = write!(s, r##"<polyline fill="none" stroke="#e69500" stroke-width="3" points=""##);
        for (i, u) in best.controls.iter().enumerate() {
            for k in 0..10 {
                let p = sys.position(&sys.propagate(&best.states[i], u, dt * k as f64 / 10.0));
                let _ = write!(s, "{:.1},{:.1} ", v.x(p[0]), v.y(p[1]));
            }
        }
        let end = sys.position(best.states.last().expect("a path has states"));
        let _ = writeln!(s, r#"{:.1},{:.1}"/>"#, v.x(end[0]), v.y(end[1]));
    }
    let caption = match planner.best() {
        Some(b) => format!(
            "{} on {}: cost {:.3}, {} nodes, {} iterations",
            planner.kind(),
            scene.name,
            b.cost,
            tree.len(),
            planner.iterations()
        ),
        None => format!(
            "{} on {}: no solution, {} nodes, {} iterations",
            planner.kind(),
            scene.name,
            tree.len(),
            planner.iterations()
        ),
    };
    let _ = writeln!(
        s,
        r#"<text x="4" y="{:.0}" font-family="sans-serif" font-size="14">{caption}</text>"#,
        v.height + 17.0
    );
    s.push_str("</svg>\n");
    s
}
