//! Between the models' fixed-dimension vectors and the bus's fixed-size [`Vector`].
use aura_bus::Vector;
use nalgebra::SVector;

pub fn to_bus<const N: usize>(x: &SVector<f64, N>) -> Vector {
    Vector::from_slice(x.as_slice())
}

/// The first `N` numbers of `v` (check its dimension first where the sender is not trusted).
pub fn from_bus<const N: usize>(v: &Vector) -> SVector<f64, N> {
    SVector::<f64, N>::from_column_slice(&v.v[..N])
}
