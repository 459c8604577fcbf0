//! A perceptually uniform colormap: viridis (van der Walt and Smith, the
//! matplotlib default), as 11 anchor colours interpolated linearly. Its
//! lightness rises monotonically from dark purple to yellow, so the order
//! of values reads the same in colour, in grey and for colour-blind readers.

/// The viridis colours at 0, 0.1, ..., 1 (sRGB).
const VIRIDIS: [[u8; 3]; 11] = [
    [68, 1, 84],
    [72, 36, 117],
    [65, 68, 135],
    [53, 95, 141],
    [42, 120, 142],
    [33, 145, 140],
    [34, 168, 132],
    [68, 191, 112],
    [122, 209, 81],
    [189, 223, 38],
    [253, 231, 37],
];

/// The viridis colour of `v` in [0, 1] (clamped; NaN gives the colour of 0).
pub fn viridis(v: f64) -> [u8; 3] {
    let v = if v.is_nan() { 0.0 } else { v.clamp(0.0, 1.0) };
    let x = v * (VIRIDIS.len() - 1) as f64;
    let i = (x.floor() as usize).min(VIRIDIS.len() - 2);
    let f = x - i as f64;
    let (a, b) = (VIRIDIS[i], VIRIDIS[i + 1]);
    [0, 1, 2].map(|k| (f64::from(a[k]) + f * (f64::from(b[k]) - f64::from(a[k]))).round() as u8)
}

/// CIE L* lightness (0 black … 100 white) of an sRGB colour.
pub fn lightness(c: [u8; 3]) -> f64 {
    let lin = |u: u8| {
        let s = f64::from(u) / 255.0;
        if s <= 0.04045 {
            s / 12.92
        } else {
            ((s + 0.055) / 1.055).powf(2.4)
        }
    };
    let y = 0.2126 * lin(c[0]) + 0.7152 * lin(c[1]) + 0.0722 * lin(c[2]);
    if y > 216.0 / 24389.0 {
        116.0 * y.cbrt() - 16.0
    } else {
        y * 24389.0 / 27.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn viridis_rises_monotonically_in_lightness() {
        let l: Vec<f64> = (0..=255)
            .map(|k| lightness(viridis(k as f64 / 255.0)))
            .collect();
        for w in l.windows(2) {
            // (Rounding to 8-bit channels can cost a few thousandths.)
            assert!(w[1] >= w[0] - 0.01, "{} then {}", w[0], w[1]);
        }
        // From dark to light, roughly evenly (no flat stretches).
        assert!(l[0] < 20.0 && l[255] > 85.0, "{} … {}", l[0], l[255]);
        let steps: Vec<f64> = (0..10)
            .map(|k| l[(k + 1) * 255 / 10] - l[k * 255 / 10])
            .collect();
        assert!(steps.iter().all(|s| *s > 4.0), "{steps:?}");
    }

    #[test]
    fn viridis_clamps_and_ends_at_its_anchors() {
        assert_eq!(viridis(0.0), [68, 1, 84]);
        assert_eq!(viridis(1.0), [253, 231, 37]);
        assert_eq!(viridis(-3.0), viridis(0.0));
        assert_eq!(viridis(7.0), viridis(1.0));
        assert_eq!(viridis(f64::NAN), viridis(0.0));
    }
}
