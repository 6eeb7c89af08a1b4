//! What each experiment runs: its cells (system, planner, strategy, T_init, Δt, noise), in
//! the order they are run and reported. A trial is one launch of one cell with one seed.
use super::{Experiment, HarnessConfig, HarnessError};
use serde::{Deserialize, Serialize};

/// One combination of settings; its trials differ only in the seed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Cell {
    /// The base scenario's file stem (config/scenarios/NAME.toml).
    pub scenario: String,
    /// The scene's system (`kinematic_car`, `double_integrator`, `pushing`).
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
/// default subset and the full one), its wall-time T_init and restart threshold. Every
/// per-system fact the harness uses (cells, checks, the paper's claim in the summaries)
/// comes from here.
#[derive(Debug)]
pub struct SystemSetup {
    /// The base scenario's file stem (config/scenarios/NAME.toml).
    pub scenario: &'static str,
    /// The scene's system ([`aura_model::System::name`]).
    pub system: &'static str,
    /// How the summaries name it in prose.
    pub label: &'static str,
    pub t_init_sweep: &'static [f64],
    pub t_init_sweep_paper: &'static [f64],
    pub t_init_wall_time: f64,
    pub tracking_threshold: f64,
    /// Whether the paper claims that AURA at the sweep's smallest T_init is no worse
    /// than the vanilla planner at its largest (the car: AURA with 5 s ≈ vanilla with
    /// 30 s); the cost summary checks it where claimed.
    pub small_t_init_claim: bool,
}

/// The paper's setups (aura-reference.md, Experiments): T_init sweeps car [5…25] s,
/// double integrator [2…10] s and pushing [4…20] s (five points each, as the car's and
/// the double integrator's steps of 5 and 2 s); wall time at T_init car 5 s, double
/// integrator 10 s, pushing 3 s; restart thresholds car 0.02, double integrator 0.1,
/// pushing 0.075.
pub const SYSTEMS: [SystemSetup; 3] = [
    SystemSetup {
        scenario: "car_two_routes",
        system: "kinematic_car",
        label: "car",
        t_init_sweep: &[5.0, 15.0, 25.0],
        t_init_sweep_paper: &[5.0, 10.0, 15.0, 20.0, 25.0],
        t_init_wall_time: 5.0,
        tracking_threshold: 0.02,
        small_t_init_claim: true,
    },
    SystemSetup {
        scenario: "di_boxes",
        system: "double_integrator",
        label: "double integrator",
        t_init_sweep: &[2.0, 6.0, 10.0],
        t_init_sweep_paper: &[2.0, 4.0, 6.0, 8.0, 10.0],
        t_init_wall_time: 10.0,
        tracking_threshold: 0.1,
        small_t_init_claim: false,
    },
    SystemSetup {
        scenario: "push_gaussian",
        system: "pushing",
        label: "pushing",
        t_init_sweep: &[4.0, 12.0, 20.0],
        t_init_sweep_paper: &[4.0, 8.0, 12.0, 16.0, 20.0],
        t_init_wall_time: 3.0,
        tracking_threshold: 0.075,
        small_t_init_claim: false,
    },
];

impl SystemSetup {
    /// The option value that selects it (`--system car`): the registry's.
    pub fn option(&self) -> &'static str {
        aura_model::SystemInfo::find(self.system).expect("a harness system is registered").option
    }
}

/// The setup of a system by its name, if the harness has one.
pub fn setup_of(system: &str) -> Option<&'static SystemSetup> {
    SYSTEMS.iter().find(|s| s.system == system)
}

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
        SYSTEMS.iter().filter(|s| c.systems.is_empty() || c.systems.iter().any(|o| o == s.option())).collect();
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

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::PathBuf;

    fn config(experiment: Experiment, system: &str) -> HarnessConfig {
        HarnessConfig {
            experiment,
            trials: 1,
            seed: 0,
            out: PathBuf::from("unused"),
            time_scale: 0.25,
            paper: false,
            systems: vec![system.into()],
            planners: Vec::new(),
            strategies: Vec::new(),
            t_init: None,
            dt: None,
            scenarios: PathBuf::from("unused"),
            bin_dir: PathBuf::from("unused"),
            commit: String::new(),
            machine: String::new(),
        }
    }

    #[test]
    fn pushing_cells_carry_the_papers_settings() {
        let cost = cells(&config(Experiment::Cost, "pushing")).unwrap();
        assert_eq!(cost.len(), 9, "3 planners × T_init 4, 12, 20 s");
        assert!(cost.iter().all(|c| c.scenario == "push_gaussian" && c.system == "pushing" && c.noise_scale == 0.0));
        assert_eq!(cost.iter().map(|c| c.t_init_s).take(3).collect::<Vec<_>>(), [4.0, 12.0, 20.0]);
        let mut paper = config(Experiment::Cost, "pushing");
        paper.paper = true;
        assert_eq!(cells(&paper).unwrap().len(), 15, "T_init 4…20 s, step 4");
        let wall = cells(&config(Experiment::WallTime, "pushing")).unwrap();
        assert_eq!(wall.iter().map(|c| c.strategy.as_str()).collect::<Vec<_>>(), WALL_TIME_STRATEGIES);
        assert!(wall.iter().all(|c| c.t_init_s == 3.0 && c.noise_scale == 1.0 && c.planner == "sst"));
        let restart = wall.iter().find(|c| c.strategy == "restart").unwrap();
        assert_eq!(restart.tracking_threshold, Some(0.075));
        assert_eq!(restart.id(), "push_gaussian-sst-restart-t3-dt1");
    }

    #[test]
    fn every_system_has_a_setup_found_by_its_name() {
        for s in &SYSTEMS {
            assert_eq!(setup_of(s.system).map(|x| x.option()), Some(s.option()));
            assert!(s.t_init_sweep.iter().all(|t| s.t_init_sweep_paper.contains(t)), "{}", s.option());
        }
        assert!(setup_of("unicycle").is_none());
    }
}
