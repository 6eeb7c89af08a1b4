//! The pushes a model learns from: `face,side,distance,dx,dy,dtheta` per line (the control
//! and the object-frame SE(2) change it caused), as written by
//! `services/mujoco/generate_pushes.py`.
use nalgebra::DMatrix;
use rand::seq::SliceRandom;
use rand::SeedableRng;
use std::path::Path;

/// The columns, in order.
pub const COLUMNS: [&str; 6] = ["face", "side", "distance", "dx", "dy", "dtheta"];

/// The push faces, as fractions of a turn of the face's outward normal from the object's +x.
pub const FACES: [f64; 4] = [0.0, 0.25, 0.5, 0.75];
/// The contact point's offset along the face, as a fraction of its length.
pub const SIDE: (f64, f64) = (-0.4, 0.4);
/// The pusher's travel after contact, metres.
pub const DISTANCE: (f64, f64) = (0.0, 0.13);

/// One push: its control and the object's SE(2) change in its initial frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Push {
    pub face: f64,
    pub side: f64,
    pub distance: f64,
    pub dx: f64,
    pub dy: f64,
    pub dtheta: f64,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Dataset {
    pub pushes: Vec<Push>,
}

impl Dataset {
    /// Reads and checks the CSV: its header, six finite numbers per line, the control in
    /// range. Errors name the file, the line and the field.
    pub fn load(path: &Path) -> Result<Self, String> {
        let at = |line: usize, why: String| format!("{} line {line}: {why}", path.display());
        let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
        let mut reader = csv::ReaderBuilder::new()
            .has_headers(false)
            .flexible(true)
            .trim(csv::Trim::All)
            .from_reader(text.as_bytes());
        let mut records = reader.records();
        let header = COLUMNS.join(",");
        match records.next() {
            Some(Ok(h)) if h.iter().eq(COLUMNS) => {}
            other => {
                let got =
                    other.and_then(Result::ok).map(|h| h.iter().collect::<Vec<_>>().join(",")).unwrap_or_default();
                return Err(at(1, format!("the header must be `{header}`, got `{got}`")));
            }
        }
        let mut pushes = Vec::new();
        for record in records {
            let v = record.map_err(|e| format!("{}: {e}", path.display()))?;
            if v.iter().all(str::is_empty) {
                continue;
            }
            let n = v.position().map_or(0, |p| p.line() as usize);
            if v.len() != 6 {
                return Err(at(n, format!("expected 6 fields, got {}", v.len())));
            }
            let mut x = [0.0; 6];
            for (k, (s, name)) in v.iter().zip(COLUMNS).enumerate() {
                x[k] = s
                    .parse::<f64>()
                    .ok()
                    .filter(|f| f.is_finite())
                    .ok_or_else(|| at(n, format!("field `{name}`: `{s}` is not a finite number")))?;
            }
            let p = Push { face: x[0], side: x[1], distance: x[2], dx: x[3], dy: x[4], dtheta: x[5] };
            if !FACES.iter().any(|f| (f - p.face).abs() < 1e-9) {
                return Err(at(n, format!("field `face`: {} is not one of {FACES:?}", p.face)));
            }
            let tol = 1e-9;
            if p.side < SIDE.0 - tol || p.side > SIDE.1 + tol {
                return Err(at(n, format!("field `side`: {} is outside [{}, {}]", p.side, SIDE.0, SIDE.1)));
            }
            if p.distance < DISTANCE.0 - tol || p.distance > DISTANCE.1 + tol {
                return Err(at(
                    n,
                    format!("field `distance`: {} is outside [{}, {}] m", p.distance, DISTANCE.0, DISTANCE.1),
                ));
            }
            pushes.push(p);
        }
        if pushes.is_empty() {
            return Err(format!("{}: no pushes", path.display()));
        }
        Ok(Dataset { pushes })
    }

    /// A seeded shuffle split: (training, validation) with `fraction` of the pushes in
    /// validation (at least one of each when there are two or more).
    pub fn split(&self, fraction: f64, seed: u64) -> (Dataset, Dataset) {
        let mut order: Vec<usize> = (0..self.pushes.len()).collect();
        order.shuffle(&mut rand_chacha::ChaCha8Rng::seed_from_u64(seed));
        let n = self.pushes.len();
        let v = ((n as f64 * fraction).round() as usize).clamp(usize::from(n > 1), n.saturating_sub(1).max(1));
        let pick = |ids: &[usize]| Dataset { pushes: ids.iter().map(|&i| self.pushes[i]).collect() };
        (pick(&order[v..]), pick(&order[..v]))
    }

    /// The controls, 3 × n (face, side, distance).
    pub fn inputs(&self) -> DMatrix<f64> {
        DMatrix::from_fn(3, self.pushes.len(), |r, k| {
            let p = &self.pushes[k];
            [p.face, p.side, p.distance][r]
        })
    }

    /// The SE(2) changes, 3 × n (dx, dy, dθ).
    pub fn outputs(&self) -> DMatrix<f64> {
        DMatrix::from_fn(3, self.pushes.len(), |r, k| {
            let p = &self.pushes[k];
            [p.dx, p.dy, p.dtheta][r]
        })
    }

    /// Mean ‖(dx, dy)‖: the scale a model's error is judged against.
    pub fn mean_displacement(&self) -> f64 {
        self.pushes.iter().map(|p| p.dx.hypot(p.dy)).sum::<f64>() / self.pushes.len().max(1) as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write(name: &str, text: &str) -> std::path::PathBuf {
        let dir = std::env::temp_dir().join(format!("aura-pushes-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p
    }

    #[test]
    fn reads_pushes_and_refuses_bad_lines_by_line_and_field() {
        let h = COLUMNS.join(",");
        let ok = write("ok.csv", &format!("{h}\n0.25,0.1,0.05,0.01,0.02,0.1\n0,0,0,0,0,0\n"));
        let d = Dataset::load(&ok).unwrap();
        assert_eq!(d.pushes.len(), 2);
        assert!((d.mean_displacement() - 0.5 * 0.01f64.hypot(0.02)).abs() < 1e-15);
        for (text, says) in [
            ("a,b\n", "line 1: the header"),
            (&format!("{h}\n0.3,0,0,0,0,0\n") as &str, "line 2: field `face`"),
            (&format!("{h}\n0,0.5,0,0,0,0\n"), "line 2: field `side`"),
            (&format!("{h}\n0,0,0.2,0,0,0\n"), "line 2: field `distance`"),
            (&format!("{h}\n0,0,0,NaN,0,0\n"), "line 2: field `dx`"),
            (&format!("{h}\n0,0,0,0,0\n"), "line 2: expected 6 fields"),
            (&format!("{h}\n"), "no pushes"),
        ] {
            let e = Dataset::load(&write("bad.csv", text)).unwrap_err();
            assert!(e.contains(says) && e.contains("bad.csv"), "{e}");
        }
    }

    #[test]
    fn the_split_is_seeded_and_disjoint() {
        let d = Dataset {
            pushes: (0..10)
                .map(|i| Push { face: 0.0, side: 0.0, distance: 0.0, dx: i as f64, dy: 0.0, dtheta: 0.0 })
                .collect(),
        };
        let (t, v) = d.split(0.2, 7);
        assert_eq!((t.pushes.len(), v.pushes.len()), (8, 2));
        assert_eq!(d.split(0.2, 7), (t.clone(), v.clone()));
        let mut all: Vec<f64> = t.pushes.iter().chain(&v.pushes).map(|p| p.dx).collect();
        all.sort_by(f64::total_cmp);
        assert_eq!(all, (0..10).map(|i| i as f64).collect::<Vec<_>>());
    }
}
