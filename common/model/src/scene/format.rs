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
    pub dynamics: Section,
    pub bounds: RawBounds,
    pub robot_radius: f64,
    #[serde(default)]
    pub obstacles: Vec<RawObstacle>,
    pub start: Vec<f64>,
    pub goal: RawGoal,
    pub metric: Section,
    pub control_duration: f64,
    pub collision_step: f64,
    pub sst: RawSst,
    #[serde(default)]
    pub noise: Section,
}

/// A system's own section (`[dynamics]`, `[metric]`, `[noise]`): its keys are the system's
/// to define ([`super::model::SceneModel`]), and are checked against them at validation.
pub type Section = toml::Table;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawBounds {
    pub min: Vec<f64>,
    pub max: Vec<f64>,
}

/// One obstacle: `{ box = { min, max } }` or `{ circle = { center, radius } }` (`sphere` in
/// 3-D). A table of optional keys rather than an enum, so that a bad key inside it is
/// reported with its full path (`obstacles[2].circle.centre`) in TOML as in JSON; exactly
/// one of them is required (checked by the validator).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawObstacle {
    #[serde(rename = "box", default, skip_serializing_if = "Option::is_none")]
    pub aabb: Option<RawBox>,
    #[serde(rename = "circle", alias = "sphere", default, skip_serializing_if = "Option::is_none")]
    pub circle: Option<RawCircle>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawBox {
    pub min: Vec<f64>,
    pub max: Vec<f64>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawCircle {
    pub center: Vec<f64>,
    pub radius: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawGoal {
    pub state: Vec<f64>,
    pub radius: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawSst {
    pub selection_radius: f64,
    pub pruning_radius: f64,
    pub goal_bias: f64,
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
    let body = text.trim_start();
    if body.is_empty() {
        return Err(SceneError::new(file, "(top level)", "the file is empty"));
    }
    if !body.starts_with('{') {
        return Err(SceneError::new(file, "(top level)", "a scene is a JSON object `{ ... }`"));
    }
    let de = &mut serde_json::Deserializer::from_str(text);
    let raw = serde_path_to_error::deserialize(&mut *de).map_err(|e| {
        let field = field_of(e.path());
        SceneError::new(file, field, e.into_inner().to_string())
    })?;
    de.end().map_err(|e| SceneError::new(file, "(syntax)", format!("data after the scene: {e}")))?;
    Ok(raw)
}

pub(crate) fn parse_toml(text: &str, file: &Path) -> Result<RawScene, SceneError> {
    if text.trim().is_empty() {
        return Err(SceneError::new(file, "(top level)", "the file is empty"));
    }
    let table: toml::Table = text
        .parse()
        .map_err(|e: toml::de::Error| SceneError::new(file, "(syntax)", e.to_string().trim().replace('\n', " ")))?;
    let obstacles = table.get("obstacles").cloned();
    serde_path_to_error::deserialize(toml::Value::Table(table)).map_err(|e| {
        let field = field_of(e.path());
        // The TOML deserializer loses the index inside arrays of tables: find the obstacle
        // that fails on its own, so the field reads `obstacles[2].circle.centre` as in JSON.
        if field.starts_with("obstacles") {
            if let Some(toml::Value::Array(items)) = &obstacles {
                for (k, item) in items.iter().enumerate() {
                    if let Err(e) = serde_path_to_error::deserialize::<_, RawObstacle>(item.clone()) {
                        let inner = field_of(e.path());
                        let field = match inner.as_str() {
                            "(top level)" => format!("obstacles[{k}]"),
                            i if i.starts_with('[') => format!("obstacles[{k}]{i}"),
                            i => format!("obstacles[{k}].{i}"),
                        };
                        return SceneError::new(file, field, e.into_inner().to_string().trim().to_string());
                    }
                }
            }
        }
        SceneError::new(file, field, e.into_inner().to_string().trim().to_string())
    })
}
