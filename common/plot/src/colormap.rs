//! A sequential colour scale for heat maps: viridis (perceptually uniform, colour-blind
//! friendly, readable in greyscale), interpolated linearly from five of its stops.

/// Viridis at 0, ¼, ½, ¾ and 1.
const VIRIDIS: [[f64; 3]; 5] =
    [[68.0, 1.0, 84.0], [59.0, 82.0, 139.0], [33.0, 145.0, 140.0], [94.0, 201.0, 98.0], [253.0, 231.0, 37.0]];

/// The colour at `t` in [0, 1] (clamped; NaN reads as 0), as RGB in 0..=255.
pub(crate) fn viridis(t: f64) -> [f64; 3] {
    let t = if t.is_nan() { 0.0 } else { t.clamp(0.0, 1.0) };
    let f = t * (VIRIDIS.len() - 1) as f64;
    let i = (f.floor() as usize).min(VIRIDIS.len() - 2);
    let u = f - i as f64;
    let (a, b) = (VIRIDIS[i], VIRIDIS[i + 1]);
    [0, 1, 2].map(|k| a[k] + u * (b[k] - a[k]))
}

/// `#rrggbb` of an RGB colour.
pub(crate) fn hex(rgb: [f64; 3]) -> String {
    let [r, g, b] = rgb.map(|v| v.round().clamp(0.0, 255.0) as u8);
    format!("#{r:02x}{g:02x}{b:02x}")
}

/// Dark or white text, whichever reads better on the fill `rgb` (by its luma).
pub(crate) fn ink_on(rgb: [f64; 3]) -> &'static str {
    let luma = 0.2126 * rgb[0] + 0.7152 * rgb[1] + 0.0722 * rgb[2];
    if luma > 128.0 {
        "#222"
    } else {
        "white"
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scale_hits_its_stops_and_clamps() {
        assert_eq!(hex(viridis(0.0)), "#440154");
        assert_eq!(hex(viridis(0.5)), "#21918c");
        assert_eq!(hex(viridis(1.0)), "#fde725");
        assert_eq!(hex(viridis(2.0)), "#fde725");
        assert_eq!(hex(viridis(f64::NAN)), "#440154");
        assert_eq!(hex(viridis(0.125)), "#402a70");
        assert_eq!(ink_on(viridis(0.0)), "white");
        assert_eq!(ink_on(viridis(1.0)), "#222");
    }
}
