//! Wall time of one MPPI call at the reference settings on the shipped scenes, 1 and 2
//! rayon threads, and (with `--closed-loop`) a noise-free closed loop from each scene's
//! start: `cargo run --release -p aura-mppi --example per_call [-- --closed-loop]`.
use aura_model::{Scene, State, System, SystemVisitor};
use aura_mppi::{Mppi, MppiSettings};
use std::path::PathBuf;
use std::time::{Duration, Instant};

fn scene(name: &str) -> Scene {
    Scene::load(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(format!("../../config/scenes/{name}.toml"))).unwrap()
}

/// The q-quantile (nearest rank) of the times, in ms.
fn quantile_ms(v: &[Duration], q: f64) -> f64 {
    aura_stats::quantile_of(&v.iter().map(|d| d.as_secs_f64() * 1e3).collect::<Vec<f64>>(), q).unwrap_or(f64::NAN)
}

struct Measure {
    closed_loop: bool,
}

impl SystemVisitor for Measure {
    type Output = ();
    fn visit<const NX: usize, const NU: usize, S: System<NX, NU>>(self, system: &S, scene: &Scene) {
        measure(system, scene, self.closed_loop)
    }
}

fn measure<const NX: usize, const NU: usize, S: System<NX, NU>>(system: &S, scene: &Scene, closed_loop: bool) {
    let settings = MppiSettings::for_system(system.name(), scene.control_duration).expect("reference settings");
    for threads in [1, 2] {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        let mut mppi = Mppi::new(system.clone(), scene, settings.clone()).unwrap();
        let x0 = scene.start_state::<NX>();
        let times: Vec<Duration> = (0..200)
            .map(|i| {
                let t = Instant::now();
                pool.install(|| mppi.control(&x0, i, None));
                t.elapsed()
            })
            .collect();
        println!(
            "{:<16} {} threads: one call (H {}, K {}, 1 iteration) min {:.2} ms, median {:.2} ms, p90 {:.2} ms",
            scene.name,
            threads,
            settings.horizon,
            settings.samples,
            quantile_ms(&times, 0.0),
            quantile_ms(&times, 0.5),
            quantile_ms(&times, 0.9),
        );
    }
    if closed_loop {
        let iterations: usize = std::env::var("MPPI_ITERATIONS").ok().and_then(|s| s.parse().ok()).unwrap_or(1);
        let mut s = settings.clone();
        s.iterations = iterations;
        let mut mppi = Mppi::new(system.clone(), scene, s).unwrap();
        let mut x: State<NX> = scene.start_state();
        let mut cost = 0.0;
        for i in 0..200 {
            let step = mppi.control(&x, i, None);
            let end = system.propagate(&x, &step.control, settings.dt);
            if !mppi.cost().edge_valid(system, &x, &step.control, settings.dt, &end) {
                println!("  step {i}: collided at {:?}", end.as_slice());
            }
            cost += system.distance(&x, &end);
            x = end;
            if mppi.cost().reached(system, &x) {
                println!("  closed loop ({iterations} it/call): goal after {} steps, path cost {cost:.2}", i + 1);
                return;
            }
        }
        println!(
            "  closed loop ({iterations} it/call): no goal in 200 steps, last {:?}, distance {:.2}",
            x.as_slice(),
            mppi.cost().goal_distance(system, &x)
        );
    }
}

#[derive(Debug, clap::Parser)]
struct Args {
    /// Also run a noise-free closed loop from each scene's start.
    #[arg(long)]
    closed_loop: bool,
}

fn main() {
    let Args { closed_loop } = clap::Parser::parse();
    if let Ok(load) = std::fs::read_to_string("/proc/loadavg") {
        println!("load average {}", load.trim());
    }
    for name in ["car_two_routes", "di_boxes", "push_table"] {
        let s = scene(name);
        s.visit(Measure { closed_loop });
    }
}
