//! The optimiser's terminal loss for the scene's system, chosen at run time but generic over
//! the state dimension so the optimiser stays monomorphised.
use aura_model::{State, System};
use aura_optimise::{CarLoss, SquaredEuclidean, TerminalLoss};

/// A planar pose system (car, pushing): (‖Δxy‖ + w·|wrap Δθ|)²; every other system: squared
/// Euclidean distance (reference). The system says which ([`System::planar_angle_weight`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SceneLoss {
    Car(CarLoss),
    Euclidean,
}

impl SceneLoss {
    pub fn for_system<const NX: usize, const NU: usize, S: System<NX, NU>>(system: &S) -> Self {
        match system.planar_angle_weight() {
            Some(angle_weight) if NX >= 3 => SceneLoss::Car(CarLoss { angle_weight }),
            _ => SceneLoss::Euclidean,
        }
    }
}

fn to3<const NX: usize>(x: &State<NX>) -> State<3> {
    State::<3>::new(x[0], x[1], x[2])
}

impl<const NX: usize> TerminalLoss<NX> for SceneLoss {
    fn value(&self, end: &State<NX>, target: &State<NX>) -> f64 {
        match self {
            SceneLoss::Car(l) => l.value(&to3(end), &to3(target)),
            SceneLoss::Euclidean => TerminalLoss::<NX>::value(&SquaredEuclidean, end, target),
        }
    }

    fn value_and_gradient(&self, end: &State<NX>, target: &State<NX>) -> (f64, State<NX>) {
        match self {
            SceneLoss::Car(l) => {
                let (v, g) = l.value_and_gradient(&to3(end), &to3(target));
                let mut out = State::<NX>::zeros();
                out[0] = g[0];
                out[1] = g[1];
                out[2] = g[2];
                (v, out)
            }
            SceneLoss::Euclidean => SquaredEuclidean.value_and_gradient(end, target),
        }
    }
}
