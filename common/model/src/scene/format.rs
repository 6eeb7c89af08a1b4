//! The scene schema shared by the neutral JSON and the project's TOML files. Unknown keys
//! and trailing data are refused: a misspelt `obstacles` or `velocity_sigma` would
//! otherwise give an empty world or a noise-free plant without a word.
use super::SceneError;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// A scene as written in a file, before validation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawScene {
    pub name: String,
    pub system: String,
    pub dynamics: RawDynamics,
    pub bounds: RawBounds,
    pub robot_radius: f64,
    #[serde(default)]
    pub obstacles: Vec<RawObstacle>,
    pub start: Vec<f64>,
    pub goal: RawGoal,
    pub metric: RawMetric,
    pub control_duration: f64,
    pub collision_step: f64,
    pub sst: RawSst,
    #[serde(default)]
    pub noise: RawNoise,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawDynamics {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub wheelbase: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub speed: Option<[f64; 2]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub steering: Option<[f64; 2]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub velocity: Option<[f64; 2]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub acceleration: Option<[f64; 2]>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawBounds {
    pub min: Vec<f64>,
    pub max: Vec<f64>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum RawObstacle {
    #[serde(rename = "box")]
    Box { min: Vec<f64>, max: Vec<f64> },
    #[serde(rename = "circle", alias = "sphere")]
    Circle { center: Vec<f64>, radius: f64 },
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawGoal {
    pub state: Vec<f64>,
    pub radius: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawMetric {
    pub position_weight: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub angle_weight: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub velocity_weight: Option<f64>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawSst {
    pub selection_radius: f64,
    pub pruning_radius: f64,
    pub goal_bias: f64,
}

#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawNoise {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub position_sigma: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub angle_sigma: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub velocity_sigma: Option<f64>,
}

fn field_of(path: &serde_path_to_error::Path) -> String {
    let p = path.to_string();
    if p == "." {
        "(top level)".into()
    } else {
        p
    }
}

pub(crate) fn parse_json(text: &str, file: &Path) -> Result<RawScene, SceneError> {
    let de = &mut serde_json::Deserializer::from_str(text);
    let raw = serde_path_to_error::deserialize(&mut *de).map_err(|e| {
        let field = field_of(e.path());
        SceneError::new(file, field, e.into_inner().to_string())
    })?;
    de.end().map_err(|e| SceneError::new(file, "(syntax)", format!("data after the scene: {e}")))?;
    Ok(raw)
}

pub(crate) fn parse_toml(text: &str, file: &Path) -> Result<RawScene, SceneError> {
    let table: toml::Table = text
        .parse()
        .map_err(|e: toml::de::Error| SceneError::new(file, "(syntax)", e.to_string().trim().replace('\n', " ")))?;
    serde_path_to_error::deserialize(toml::Value::Table(table)).map_err(|e| {
        let field = field_of(e.path());
        SceneError::new(file, field, e.into_inner().to_string().trim().to_string())
    })
}
