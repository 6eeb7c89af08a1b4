//! What a system contributes to a scene file: its `system` name, the keys of its
//! `[dynamics]`, `[metric]` and `[noise]` sections (typed, so that serde refuses a typo),
//! and how those become the model and its execution noise. A new system implements
//! [`SceneModel`] in its own file and is listed once in [`crate::registry`].
use super::format::{RawScene, Section};
use super::validate::Checker;
use super::SceneError;
use serde::de::{DeserializeOwned, Visitor};
use serde::Serialize;

/// How far the execution noise moves the position in one interval, for the check that one
/// step of the plant cannot leave the workspace.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum NoiseReach {
    /// σ of the position itself per interval (noise added to the position).
    Position(f64),
    /// σ of the velocity, moving the position by σ·Δt per interval.
    Velocity(f64),
}

/// A system's execution noise, from its `[noise]` section.
#[derive(Debug, Clone, PartialEq)]
pub struct NoiseSpec {
    /// Standard deviation of the additive Gaussian noise per state component.
    pub sigma: Vec<f64>,
    pub reach: NoiseReach,
    /// The field that sets `reach` (named when the noise is refused).
    pub field: &'static str,
}

/// The typed sections of a scene for one system, after serde has refused unknown keys.
pub struct Sections<M: SceneModel> {
    pub dynamics: M::Dynamics,
    pub metric: M::Metric,
    pub noise: M::Noise,
}

impl<M: SceneModel> std::fmt::Debug for Sections<M> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Sections")
            .field("dynamics", &self.dynamics)
            .field("metric", &self.metric)
            .field("noise", &self.noise)
            .finish()
    }
}

/// The scene-file side of a system.
pub trait SceneModel: Sized {
    /// The scene's `system` value (also [`crate::System::name`]).
    const NAME: &'static str;
    /// The value that selects it in command-line options (`--system car`).
    const OPTION: &'static str;
    /// A shipped scene of this system, relative to the repository root: the default of the
    /// experiments and benchmarks that take `--system`.
    const EXAMPLE_SCENE: &'static str;

    /// The `[dynamics]` section (written back after [`SceneModel::from_sections`], which
    /// may resolve it, e.g. a relative model path made absolute).
    type Dynamics: Serialize + DeserializeOwned + std::fmt::Debug;
    /// The `[metric]` section.
    type Metric: DeserializeOwned + std::fmt::Debug;
    /// The `[noise]` section (absent: its default, normally noise-free).
    type Noise: DeserializeOwned + Default + std::fmt::Debug;

    /// The model and its noise from checked sections; `control_duration` is already
    /// validated. Errors name the field through `c`.
    fn from_sections(
        c: &Checker,
        s: &mut Sections<Self>,
        control_duration: f64,
    ) -> Result<(Self, NoiseSpec), SceneError>;
}

/// The keys a section of system `M` accepts.
pub(crate) fn section_keys<M: SceneModel>(section: &str) -> &'static [&'static str] {
    match section {
        "dynamics" => struct_fields::<M::Dynamics>(),
        "metric" => struct_fields::<M::Metric>(),
        "noise" => struct_fields::<M::Noise>(),
        _ => &[],
    }
}

/// Reads the system-specific sections of `raw` as system `M`: a key of another registered
/// system is named as such, any other unknown key as a typo; then the model is built.
pub(crate) fn parse_as<M: SceneModel>(raw: &mut RawScene, c: &Checker) -> Result<(M, NoiseSpec), SceneError> {
    for (name, section) in [("dynamics", &raw.dynamics), ("metric", &raw.metric), ("noise", &raw.noise)] {
        let own = section_keys::<M>(name);
        if let Some(key) = section.keys().find(|k| !own.contains(&k.as_str())) {
            let field = format!("{name}.{key}");
            let owners: Vec<&str> = crate::registry::SYSTEMS
                .iter()
                .filter(|s| s.name != M::NAME && (s.section_keys)(name).contains(&key.as_str()))
                .map(|s| s.name)
                .collect();
            return Err(if owners.is_empty() {
                c.err(field, format!("unknown field `{key}`: a {} scene's [{name}] has {}", M::NAME, list(own)))
            } else {
                c.err(field, format!("a {} scene has no such field (it is a {} field)", M::NAME, owners.join(" and ")))
            });
        }
    }
    let control_duration = c.scale("control_duration", raw.control_duration)?;
    let mut s = Sections::<M> {
        dynamics: typed(c, "dynamics", &raw.dynamics)?,
        metric: typed(c, "metric", &raw.metric)?,
        noise: if raw.noise.is_empty() { M::Noise::default() } else { typed(c, "noise", &raw.noise)? },
    };
    let out = M::from_sections(c, &mut s, control_duration)?;
    raw.dynamics = match toml::Value::try_from(&s.dynamics) {
        Ok(toml::Value::Table(t)) => t,
        _ => return Err(c.err("dynamics", "the resolved section does not serialise as a table")),
    };
    Ok(out)
}

fn list(keys: &[&str]) -> String {
    if keys.is_empty() {
        "no fields".into()
    } else {
        keys.iter().map(|k| format!("`{k}`")).collect::<Vec<_>>().join(", ")
    }
}

fn typed<T: DeserializeOwned>(c: &Checker, name: &str, section: &Section) -> Result<T, SceneError> {
    serde_path_to_error::deserialize(toml::Value::Table(section.clone())).map_err(|e| {
        let inner = e.path().to_string();
        let field = if inner == "." { name.to_string() } else { format!("{name}.{inner}") };
        // The TOML deserializer appends "\nin `key`": the field already says where.
        let why = e.into_inner().to_string();
        c.err(field, why.lines().next().unwrap_or("").trim().to_string())
    })
}

/// The field names serde's derive gives a struct, read by asking it to deserialise from a
/// probe that records them (and then fails on purpose).
fn struct_fields<T: DeserializeOwned>() -> &'static [&'static str] {
    let mut probe = FieldProbe(&[]);
    let _ = T::deserialize(&mut probe);
    probe.0
}

struct FieldProbe(&'static [&'static str]);

impl<'de> serde::Deserializer<'de> for &mut FieldProbe {
    type Error = serde::de::value::Error;

    fn deserialize_any<V: Visitor<'de>>(self, _v: V) -> Result<V::Value, Self::Error> {
        Err(serde::de::Error::custom("not a struct"))
    }

    fn deserialize_struct<V: Visitor<'de>>(
        self,
        _name: &'static str,
        fields: &'static [&'static str],
        _v: V,
    ) -> Result<V::Value, Self::Error> {
        self.0 = fields;
        Err(serde::de::Error::custom("probed"))
    }

    serde::forward_to_deserialize_any! {
        bool i8 i16 i32 i64 i128 u8 u16 u32 u64 u128 f32 f64 char str string bytes byte_buf
        option unit unit_struct newtype_struct seq tuple tuple_struct map enum identifier ignored_any
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde::Deserialize;

    #[derive(Deserialize)]
    #[allow(dead_code)]
    struct Two {
        a: f64,
        b: Option<f64>,
    }

    #[test]
    fn the_probe_reads_a_structs_field_names() {
        assert_eq!(struct_fields::<Two>(), &["a", "b"]);
    }
}
