//! The terminal loss a system declares, chosen at run time but generic over the state
//! dimension so the optimiser stays monomorphised: the runtime's optimiser and the tracking
//! experiment both take it from the system, not from its name.
use crate::loss::{CarLoss, SquaredEuclidean, TerminalLoss};
use aura_model::{State, System};

/// A planar pose system (car, pushing): (‖Δxy‖ + w·|wrap Δθ|)²; every other system: squared
/// Euclidean distance (reference). The system says which ([`System::planar_angle_weight`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SystemLoss {
    Car(CarLoss),
    Euclidean,
}

impl SystemLoss {
    pub fn for_system<const NX: usize, const NU: usize, S: System<NX, NU>>(system: &S) -> Self {
        match system.planar_angle_weight() {
            Some(angle_weight) if NX >= 3 => SystemLoss::Car(CarLoss { angle_weight }),
            _ => SystemLoss::Euclidean,
        }
    }
}

fn to3<const NX: usize>(x: &State<NX>) -> State<3> {
    State::<3>::new(x[0], x[1], x[2])
}

impl<const NX: usize> TerminalLoss<NX> for SystemLoss {
    fn value(&self, end: &State<NX>, target: &State<NX>) -> f64 {
        match self {
            SystemLoss::Car(l) => l.value(&to3(end), &to3(target)),
            SystemLoss::Euclidean => TerminalLoss::<NX>::value(&SquaredEuclidean, end, target),
        }
    }

    fn value_and_gradient(&self, end: &State<NX>, target: &State<NX>) -> (f64, State<NX>) {
        match self {
            SystemLoss::Car(l) => {
                let (v, g) = l.value_and_gradient(&to3(end), &to3(target));
                let mut out = State::<NX>::zeros();
                out[0] = g[0];
                out[1] = g[1];
                out[2] = g[2];
                (v, out)
            }
            SystemLoss::Euclidean => SquaredEuclidean.value_and_gradient(end, target),
        }
    }
}
