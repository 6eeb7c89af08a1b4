//! The one list of systems. A new system is a file implementing [`crate::System`] and
//! [`crate::scene::SceneModel`], and one line below: the scene format, the dispatch to
//! code generic over the system ([`SystemSpec::visit`]), command-line choices and the
//! conformance test all read this list.
use crate::car::KinematicCar;
use crate::double_integrator::DoubleIntegrator;
use crate::pushing::Pushing;
use crate::scene::model::{parse_as, section_keys, NoiseSpec, SceneModel};
use crate::scene::validate::Checker;
use crate::scene::{RawScene, SceneError};
use crate::system::System;

/// Code generic over a system: [`SystemSpec::visit`] calls it with the concrete model, so
/// hot loops are monomorphised per system.
pub trait SpecVisitor {
    type Output;
    fn visit<const NX: usize, const NU: usize, S: System<NX, NU>>(self, system: &S) -> Self::Output;
}

/// What the registry knows of a system without its parameters.
#[derive(Debug, Clone, Copy)]
pub struct SystemInfo {
    /// The scene's `system` value.
    pub name: &'static str,
    /// The command-line value (`--system car`).
    pub option: &'static str,
    /// A shipped scene of it, relative to the repository root.
    pub example_scene: &'static str,
    pub state_dim: usize,
    pub(crate) section_keys: fn(&str) -> &'static [&'static str],
}

impl SystemInfo {
    /// The system selected by a command-line value: its option or its scene name.
    pub fn find(option_or_name: &str) -> Result<&'static SystemInfo, String> {
        SYSTEMS.iter().find(|s| s.option == option_or_name || s.name == option_or_name).ok_or_else(|| {
            let known: Vec<_> = SYSTEMS.iter().map(|s| s.option).collect();
            format!("unknown system `{option_or_name}`: expected one of {}", known.join(", "))
        })
    }
}

macro_rules! registry {
    ($($variant:ident($ty:ty): $nx:literal, $nu:literal;)+) => {
        /// The system of a scene, with its parameters and metric weights.
        #[derive(Debug, Clone, PartialEq)]
        pub enum SystemSpec {
            $($variant($ty),)+
        }

        /// Every registered system, in the order of this list.
        pub const SYSTEMS: &[SystemInfo] = &[$(SystemInfo {
            name: <$ty as SceneModel>::NAME,
            option: <$ty as SceneModel>::OPTION,
            example_scene: <$ty as SceneModel>::EXAMPLE_SCENE,
            state_dim: $nx,
            section_keys: section_keys::<$ty>,
        },)+];

        impl SystemSpec {
            /// Calls `v` with the concrete model.
            pub fn visit<V: SpecVisitor>(&self, v: V) -> V::Output {
                match self {
                    $(SystemSpec::$variant(s) => v.visit::<$nx, $nu, _>(s),)+
                }
            }

            /// The model named by `raw.system`, from its sections.
            pub(crate) fn parse(raw: &mut RawScene, c: &Checker) -> Result<(SystemSpec, NoiseSpec), SceneError> {
                $(if raw.system == <$ty as SceneModel>::NAME {
                    return parse_as::<$ty>(raw, c).map(|(s, n)| (SystemSpec::$variant(s), n));
                })+
                let known: Vec<_> = SYSTEMS.iter().map(|s| format!("`{}`", s.name)).collect();
                Err(c.err("system", format!("unknown system `{}`: expected {}", raw.system, known.join(", "))))
            }
        }
    };
}

registry! {
    KinematicCar(KinematicCar): 3, 2;
    DoubleIntegrator(DoubleIntegrator): 6, 3;
    Pushing(Pushing): 3, 3;
}

impl SystemSpec {
    /// The system's name ([`System::name`]).
    pub fn name(&self) -> &'static str {
        struct Name;
        impl SpecVisitor for Name {
            type Output = &'static str;
            fn visit<const NX: usize, const NU: usize, S: System<NX, NU>>(self, s: &S) -> &'static str {
                s.name()
            }
        }
        self.visit(Name)
    }

    /// Its registry entry.
    pub fn info(&self) -> &'static SystemInfo {
        let name = self.name();
        SYSTEMS.iter().find(|s| s.name == name).expect("every SystemSpec variant is registered")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_and_options_are_unique_and_each_example_scene_is_its_system() {
        for (i, a) in SYSTEMS.iter().enumerate() {
            for b in &SYSTEMS[i + 1..] {
                assert!(a.name != b.name && a.option != b.option, "{a:?} / {b:?}");
            }
            let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").join(a.example_scene);
            let scene = crate::Scene::load(&path).unwrap_or_else(|e| panic!("{e}"));
            assert_eq!(scene.system.name(), a.name);
            assert_eq!(scene.system.info().state_dim, scene.start.len());
            assert_eq!(SystemInfo::find(a.option).unwrap().name, a.name);
        }
        assert!(SystemInfo::find("hovercraft").unwrap_err().contains("car"));
    }
}
