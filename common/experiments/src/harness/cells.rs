//! What each experiment runs: its cells (system, planner, strategy, T_init, Δt, noise), in
//! the order they are run and reported. A trial is one launch of one cell with one seed.
use super::{Experiment, HarnessConfig, HarnessError};
use serde::{Deserialize, Serialize};

/// One combination of settings; its trials differ only in the seed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Cell {
    /// The base scenario's file stem (config/scenarios/NAME.toml).
    pub scenario: String,
    /// The scene's system (`kinematic_car`, `double_integrator`).
    pub system: String,
    pub planner: String,
    pub strategy: String,
    pub t_init_s: f64,
    pub dt_s: f64,
    /// × the scene's execution noise σ (0: noise-free).
    pub noise_scale: f64,
    /// The restart baseline's threshold on the step-wise tracking error.
    pub tracking_threshold: Option<f64>,
}

impl Cell {
    /// A stable name: the key of the cell's rows in trials.csv and of its run directories.
    pub fn id(&self) -> String {
        format!("{}-{}-{}-t{}-dt{}", self.scenario, self.planner, self.strategy, self.t_init_s, self.dt_s)
    }
}

/// The experiment's systems: base scenario, system name, the paper's T_init sweep (the
/// default subset and the full one), its wall-time T_init and restart threshold.
#[derive(Debug)]
pub struct SystemSetup {
    pub scenario: &'static str,
    pub system: &'static str,
    /// The option value that selects it (`--system car`).
    pub option: &'static str,
    pub t_init_sweep: &'static [f64],
    pub t_init_sweep_paper: &'static [f64],
    pub t_init_wall_time: f64,
    pub tracking_threshold: f64,
}

/// The paper's setups (aura-reference.md, Experiments): T_init sweeps car [5…25] s and
/// double integrator [2…10] s; wall time at T_init car 5 s, double integrator 10 s;
/// restart thresholds car 0.02, double integrator 0.1.
pub const SYSTEMS: [SystemSetup; 2] = [
    SystemSetup {
        scenario: "car_two_routes",
        system: "kinematic_car",
        option: "car",
        t_init_sweep: &[5.0, 15.0, 25.0],
        t_init_sweep_paper: &[5.0, 10.0, 15.0, 20.0, 25.0],
        t_init_wall_time: 5.0,
        tracking_threshold: 0.02,
    },
    SystemSetup {
        scenario: "di_boxes",
        system: "double_integrator",
        option: "double-integrator",
        t_init_sweep: &[2.0, 6.0, 10.0],
        t_init_sweep_paper: &[2.0, 4.0, 6.0, 8.0, 10.0],
        t_init_wall_time: 10.0,
        tracking_threshold: 0.1,
    },
];

pub const PLANNERS: [&str; 3] = ["sst", "ao-rrt", "ao-est"];
pub const WALL_TIME_STRATEGIES: [&str; 4] = ["aura", "restart", "mppi", "open-loop"];
/// The hyperparameter grid (car, AO-RRT, car_two_routes): T_init × Δt.
pub const HYPER_T_INIT: [f64; 3] = [2.5, 5.0, 10.0];
pub const HYPER_T_INIT_PAPER: [f64; 5] = [2.5, 5.0, 10.0, 15.0, 20.0];
pub const HYPER_DT: [f64; 3] = [0.5, 1.0, 2.0];
pub const HYPER_DT_PAPER: [f64; 4] = [0.5, 1.0, 1.5, 2.0];

/// The cells of the configured experiment, filtered by the options.
pub fn cells(c: &HarnessConfig) -> Result<Vec<Cell>, HarnessError> {
    let systems: Vec<&SystemSetup> =
        SYSTEMS.iter().filter(|s| c.systems.is_empty() || c.systems.iter().any(|o| o == s.option)).collect();
    let planners: Vec<&str> =
        PLANNERS.iter().copied().filter(|p| c.planners.is_empty() || c.planners.iter().any(|o| o == p)).collect();
    let mut out = Vec::new();
    match c.experiment {
        Experiment::Cost => {
            for s in &systems {
                let sweep = c.t_init.clone().unwrap_or_else(|| {
                    if c.paper {
                        s.t_init_sweep_paper.to_vec()
                    } else {
                        s.t_init_sweep.to_vec()
                    }
                });
                for p in &planners {
                    for &t in &sweep {
                        out.push(cell(s, p, "aura", t, 1.0, 0.0));
                    }
                }
            }
        }
        Experiment::WallTime => {
            let strategies: Vec<&str> = WALL_TIME_STRATEGIES
                .iter()
                .copied()
                .filter(|st| c.strategies.is_empty() || c.strategies.iter().any(|o| o == st))
                .collect();
            let planner = planners.first().copied().unwrap_or("sst");
            for s in &systems {
                for t in c.t_init.clone().unwrap_or_else(|| vec![s.t_init_wall_time]) {
                    for st in &strategies {
                        out.push(cell(s, planner, st, t, 1.0, 1.0));
                    }
                }
            }
        }
        Experiment::Hyperparameters => {
            let car = &SYSTEMS[0];
            let t_inits = c.t_init.clone().unwrap_or_else(|| {
                if c.paper {
                    HYPER_T_INIT_PAPER.to_vec()
                } else {
                    HYPER_T_INIT.to_vec()
                }
            });
            let dts = c.dt.clone().unwrap_or_else(|| if c.paper { HYPER_DT_PAPER.to_vec() } else { HYPER_DT.to_vec() });
            for &t in &t_inits {
                for &dt in &dts {
                    out.push(cell(car, "ao-rrt", "aura", t, dt, 1.0));
                }
            }
        }
    }
    if out.is_empty() {
        return Err(HarnessError::Config("the options leave no cell to run".into()));
    }
    Ok(out)
}

fn cell(s: &SystemSetup, planner: &str, strategy: &str, t_init_s: f64, dt_s: f64, noise_scale: f64) -> Cell {
    Cell {
        scenario: s.scenario.into(),
        system: s.system.into(),
        planner: planner.into(),
        strategy: strategy.into(),
        t_init_s,
        dt_s,
        noise_scale,
        tracking_threshold: (strategy == "restart").then_some(s.tracking_threshold),
    }
}

/// The default trial count per experiment, and the paper's.
pub fn default_trials(e: Experiment, paper: bool) -> usize {
    match (e, paper) {
        (Experiment::Cost, false) => 3,
        (Experiment::Cost, true) => 50,
        (Experiment::WallTime, false) => 5,
        (Experiment::WallTime, true) => 50,
        (Experiment::Hyperparameters, false) => 3,
        (Experiment::Hyperparameters, true) => 10,
    }
}
