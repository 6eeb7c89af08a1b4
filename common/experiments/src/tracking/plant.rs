//! The plant a tracking trial executes its controls on: the nominal model with the scene's
//! Gaussian noise (the paper's "Gaussian" rows), or a MuJoCo simulation in a Python process
//! (its "MuJoCo" rows), where the deviation is the model's mismatch with the simulator.
use super::TrackingError;
use aura_model::{Control, Scene, State, System};
use std::io::{BufRead, BufReader, Write};
use std::path::PathBuf;
use std::process::{Child, ChildStdin, ChildStdout, Command, Stdio};

/// Where the executed controls act.
#[derive(Debug, Clone, PartialEq)]
pub enum Environment {
    /// Γ then additive Gaussian noise with the scene's σ, one draw per interval.
    Gaussian,
    /// `python server`: services/mujoco/plant_server.py, one process per
    /// trial; no noise is added (the simulator is the uncertainty).
    Mujoco { python: PathBuf, server: PathBuf },
}

impl Environment {
    pub fn name(&self) -> &'static str {
        match self {
            Environment::Gaussian => "gaussian",
            Environment::Mujoco { .. } => "mujoco",
        }
    }
}

/// One trial's plant: it is put at a state, then steps one control interval at a time.
pub(crate) trait Plant<const NX: usize, const NU: usize> {
    /// Puts the plant at `x` (at rest) and returns the state it reports there.
    fn reset(&mut self, x: &State<NX>) -> Result<State<NX>, TrackingError>;
    /// Executes `u` for one interval (the `k`-th of the trial) and returns the state after.
    fn step(&mut self, u: &Control<NU>, k: usize) -> Result<State<NX>, TrackingError>;
}

/// The nominal model plus a fixed noise sequence, so that every method of a trial meets the
/// same noise at the same step.
pub(crate) struct GaussianPlant<'a, const NX: usize, S> {
    pub system: &'a S,
    pub dt: f64,
    pub noise: Vec<State<NX>>,
    pub x: State<NX>,
}

impl<const NX: usize, const NU: usize, S: System<NX, NU>> Plant<NX, NU> for GaussianPlant<'_, NX, S> {
    fn reset(&mut self, x: &State<NX>) -> Result<State<NX>, TrackingError> {
        self.x = *x;
        Ok(self.x)
    }

    fn step(&mut self, u: &Control<NU>, k: usize) -> Result<State<NX>, TrackingError> {
        self.x = self.system.normalize(self.system.propagate(&self.x, u, self.dt) + self.noise[k]);
        Ok(self.x)
    }
}

/// A MuJoCo plant behind a line protocol on the child's stdin and stdout: one JSON object
/// per line each way (the scene first, then `{"reset": x}` / `{"apply": u, "seconds": dt}`
/// → `{"state": x}` or `{"error": why}`). Closing stdin ends the process.
pub(crate) struct MujocoPlant {
    child: Child,
    to: ChildStdin,
    from: BufReader<ChildStdout>,
    dt: f64,
}

impl MujocoPlant {
    pub fn start(python: &PathBuf, server: &PathBuf, scene: &Scene) -> Result<Self, TrackingError> {
        let mut child = Command::new(python)
            .arg(server)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .map_err(|e| {
                TrackingError::Plant(format!(
                    "cannot start {} {}: {e} (deploy/python-env.sh creates the Python environment)",
                    python.display(),
                    server.display()
                ))
            })?;
        let to = child.stdin.take().expect("piped stdin");
        let from = BufReader::new(child.stdout.take().expect("piped stdout"));
        let mut plant = MujocoPlant { child, to, from, dt: scene.control_duration };
        // The scene on one line; the server says whether it could build the plant from it.
        let scene_line = serde_json::to_string(&scene.raw).expect("a scene always serialises");
        writeln!(plant.to, "{scene_line}").and_then(|_| plant.to.flush()).map_err(|e| lost(e.to_string()))?;
        plant.reply()?;
        Ok(plant)
    }

    /// The next line from the server, or its error.
    fn reply(&mut self) -> Result<(serde_json::Value, String), TrackingError> {
        let mut line = String::new();
        if self.from.read_line(&mut line).map_err(|e| lost(e.to_string()))? == 0 {
            return Err(lost("exited without an answer (its stderr is above)".into()));
        }
        let reply: serde_json::Value = serde_json::from_str(&line).map_err(|e| lost(format!("{e} in `{line}`")))?;
        match reply.get("error").and_then(|e| e.as_str()) {
            Some(why) => Err(lost(why.to_string())),
            None => Ok((reply, line)),
        }
    }

    fn ask<const NX: usize>(&mut self, request: serde_json::Value) -> Result<State<NX>, TrackingError> {
        writeln!(self.to, "{request}").and_then(|_| self.to.flush()).map_err(|e| lost(e.to_string()))?;
        let (reply, line) = self.reply()?;
        let v: Vec<f64> = reply
            .get("state")
            .and_then(|s| serde_json::from_value(s.clone()).ok())
            .ok_or_else(|| lost(format!("no state in `{}`", line.trim())))?;
        if v.len() != NX || v.iter().any(|x| !x.is_finite()) {
            return Err(lost(format!("a state of {} numbers, finite, expected {NX}: {v:?}", v.len())));
        }
        Ok(State::<NX>::from_column_slice(&v))
    }
}

fn lost(e: String) -> TrackingError {
    TrackingError::Plant(format!("the MuJoCo plant process: {e}"))
}

impl<const NX: usize, const NU: usize> Plant<NX, NU> for MujocoPlant {
    fn reset(&mut self, x: &State<NX>) -> Result<State<NX>, TrackingError> {
        self.ask(serde_json::json!({ "reset": x.as_slice() }))
    }

    fn step(&mut self, u: &Control<NU>, _k: usize) -> Result<State<NX>, TrackingError> {
        let dt = self.dt;
        self.ask(serde_json::json!({ "apply": u.as_slice(), "seconds": dt }))
    }
}

impl Drop for MujocoPlant {
    fn drop(&mut self) {
        // The server keeps nothing worth a clean exit: killed, and reaped so no zombie is left.
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}
