//! Pictures of a scene seen from above (x, y): obstacles, start, goal, a tree, and any
//! number of labelled paths. `aura plan` and the runtime's run directory both draw with it.
use crate::tree::Tree;
use aura_model::{Control, Obstacle, Scene, State, System};
use aura_plot::{Canvas, Rect, Style, TextStyle};

/// Most tree edges drawn; larger trees are thinned evenly so the file stays small.
const MAX_TREE_EDGES: usize = 8_000;
/// Points drawn per edge of a path (edges are arcs for the car).
const POINTS_PER_EDGE: usize = 8;
const TREE_COLOR: &str = "#7aa6d8";

/// A line segment between two (x, y) points.
pub type Segment = ((f64, f64), (f64, f64));

/// A picture being drawn.
#[derive(Debug)]
pub struct Picture {
    canvas: Canvas,
    legend: Vec<(String, String)>,
}

impl Picture {
    /// The scene's workspace, obstacles, start and goal region, `width` pixels wide.
    pub fn new<const NX: usize, const NU: usize, S: System<NX, NU>>(scene: &Scene, system: &S, width: f64) -> Self {
        let w = &scene.world;
        let world = Rect::new(w.min[0], w.min[1], w.max[0], w.max[1]);
        let height = width * world.height() / world.width() + 30.0;
        let mut canvas = Canvas::new(width, height);
        canvas.fit_equal(world, 12.0);
        canvas.rect((w.min[0], w.min[1]), (w.max[0], w.max[1]), &Style::stroke("#000", 1.0));
        let solid = Style::fill("#555");
        for o in &w.obstacles {
            match o {
                Obstacle::Box { min, max } => canvas.rect((min[0], min[1]), (max[0], max[1]), &solid),
                Obstacle::Ball { center, radius } => canvas.circle((center[0], center[1]), *radius, &solid),
            }
        }
        let goal = system.position(&scene.goal_state::<NX>());
        canvas.circle(
            (goal[0], goal[1]),
            scene.goal_radius,
            &Style::stroke("#080", 1.5).with_fill("#3c3").with_opacity(0.6),
        );
        let start = system.position(&scene.start_state::<NX>());
        canvas.dot((start[0], start[1]), 5.0, &Style::fill("#d33"));
        Picture { canvas, legend: Vec::new() }
    }

    /// The tree's edges as straight segments between node positions (thinned if large).
    pub fn tree<const NX: usize, const NU: usize, S: System<NX, NU>>(&mut self, system: &S, tree: &Tree<NX, NU>) {
        let segments: Vec<_> = tree
            .ids()
            .filter_map(|id| {
                let p = tree.node(id).parent?;
                let (a, b) = (system.position(tree.state(p)), system.position(tree.state(id)));
                Some(((a[0], a[1]), (b[0], b[1])))
            })
            .collect();
        self.segments(&segments, &format!("tree ({} nodes)", tree.len()));
    }

    /// Tree edges already projected to (x, y) segments (a tree received over the bus).
    pub fn segments(&mut self, segments: &[Segment], label: &str) {
        let style = Style::stroke(TREE_COLOR, 0.5);
        let stride = segments.len().div_ceil(MAX_TREE_EDGES).max(1);
        for (a, b) in segments.iter().step_by(stride) {
            self.canvas.line(*a, *b, &style);
        }
        self.legend.push((label.to_string(), TREE_COLOR.into()));
    }

    /// A polyline through (x, y) points.
    pub fn polyline(&mut self, points: &[(f64, f64)], color: &str, label: &str) {
        self.canvas.polyline(points, &Style::stroke(color, 2.5));
        self.legend.push((label.to_string(), color.to_string()));
    }

    /// A path through `states`; with `controls`, each edge is drawn as the motion it is.
    pub fn path<const NX: usize, const NU: usize, S: System<NX, NU>>(
        &mut self,
        system: &S,
        states: &[State<NX>],
        controls: Option<(&[Control<NU>], f64)>,
        color: &str,
        label: &str,
    ) {
        let mut points = Vec::new();
        for (i, x) in states.iter().enumerate() {
            match controls {
                Some((us, dt)) if i < us.len() && i + 1 < states.len() => {
                    for k in 0..POINTS_PER_EDGE {
                        let p = system.position(&system.propagate(x, &us[i], dt * k as f64 / POINTS_PER_EDGE as f64));
                        points.push((p[0], p[1]));
                    }
                }
                _ => {
                    let p = system.position(x);
                    points.push((p[0], p[1]));
                }
            }
        }
        self.polyline(&points, color, label);
    }

    /// A line of text under the scene.
    pub fn caption(&mut self, text: &str) {
        let (_, area) = self.canvas.view();
        self.canvas.text_px((area.x0, area.y1 + 20.0), text, &TextStyle::sized(13.0));
    }

    /// The SVG document, with a legend of everything drawn.
    pub fn finish(mut self) -> String {
        let (_, area) = self.canvas.view();
        for (i, (label, color)) in self.legend.iter().enumerate() {
            let y = area.y0 + 16.0 + 16.0 * i as f64;
            let x = area.x0 + 8.0;
            self.canvas.rect_px(Rect::new(x, y - 9.0, x + 14.0, y + 1.0), &Style::fill(color));
            self.canvas.text_px((x + 20.0, y), label, &TextStyle::sized(12.0));
        }
        self.canvas.finish()
    }
}
