//! A fixed-size vector for states and controls: fixed messages, no allocation, any system
//! of up to [`MAX_DIM`] dimensions.
use iceoryx2::prelude::ZeroCopySend;

/// The largest state or control dimension a message can carry.
pub const MAX_DIM: usize = 8;

/// Up to [`MAX_DIM`] numbers; `dim` says how many are used (the rest are zero).
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("AuraVector")]
pub struct Vector {
    pub dim: u32,
    pub _pad: u32,
    pub v: [f64; MAX_DIM],
}

impl Default for Vector {
    fn default() -> Self {
        Vector { dim: 0, _pad: 0, v: [0.0; MAX_DIM] }
    }
}

impl Vector {
    /// The vector holding `values`; panics beyond [`MAX_DIM`] (a programming error: systems
    /// are checked against it when a scenario is loaded).
    pub fn from_slice(values: &[f64]) -> Self {
        assert!(values.len() <= MAX_DIM, "vector of {} > {MAX_DIM} numbers", values.len());
        let mut out = Vector { dim: values.len() as u32, ..Vector::default() };
        out.v[..values.len()].copy_from_slice(values);
        out
    }

    /// The used numbers (an out-of-range `dim` from a foreign sender is clipped; check
    /// [`Vector::check`] first where the sender is not trusted).
    pub fn as_slice(&self) -> &[f64] {
        &self.v[..(self.dim as usize).min(MAX_DIM)]
    }

    /// Whether this vector has exactly `dim` numbers, all finite; the reason if not.
    pub fn check(&self, dim: usize) -> Result<(), String> {
        if self.dim as usize != dim {
            return Err(format!("expected {dim} numbers, got dimension {}", self.dim));
        }
        match self.as_slice().iter().position(|x| !x.is_finite()) {
            Some(i) => Err(format!("component {i} is {}", self.v[i])),
            None => Ok(()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_checks() {
        let v = Vector::from_slice(&[1.0, 2.0, 3.0]);
        assert_eq!(v.as_slice(), &[1.0, 2.0, 3.0]);
        assert!(v.check(3).is_ok());
        assert!(v.check(6).unwrap_err().contains("dimension 3"));
        let mut n = v;
        n.v[1] = f64::NAN;
        assert!(n.check(3).unwrap_err().contains("component 1"));
        let mut wild = v;
        wild.dim = 1000;
        assert_eq!(wild.as_slice().len(), MAX_DIM);
    }
}
