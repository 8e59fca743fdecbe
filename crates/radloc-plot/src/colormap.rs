//! Colour maps and categorical palettes, all safe for colour-vision
//! deficiencies.
//!
//! * [`viridis`]: matplotlib's viridis (van der Walt, Smith and Firing, CC0),
//!   33 evenly spaced samples of the 256-entry table, interpolated linearly
//!   (at most 2/255 from the full table). Used for count-rate heatmaps.
//! * [`blues`]: ColorBrewer's sequential "Blues" (Brewer, Apache-2.0 style
//!   licence), used for sample counts on the map.
//! * [`OKABE_ITO`]: the Okabe–Ito categorical palette (Okabe & Ito 2008), used
//!   for series, planners and planner modes.

use plotters::style::RGBColor;

const VIRIDIS: [[u8; 3]; 33] = [
    [68, 1, 84],
    [71, 13, 96],
    [72, 24, 106],
    [72, 35, 116],
    [71, 45, 123],
    [69, 54, 129],
    [66, 64, 134],
    [63, 73, 137],
    [59, 82, 139],
    [55, 90, 141],
    [51, 99, 141],
    [47, 106, 142],
    [44, 114, 142],
    [41, 122, 142],
    [38, 129, 142],
    [35, 137, 142],
    [33, 144, 140],
    [31, 152, 139],
    [31, 159, 136],
    [33, 166, 133],
    [40, 174, 128],
    [49, 181, 123],
    [62, 188, 116],
    [76, 194, 108],
    [93, 201, 99],
    [110, 206, 88],
    [130, 211, 76],
    [150, 216, 63],
    [171, 220, 50],
    [192, 223, 36],
    [213, 226, 26],
    [234, 229, 26],
    [253, 231, 37],
];

const BLUES: [[u8; 3]; 9] = [
    [247, 251, 255],
    [222, 235, 247],
    [198, 219, 239],
    [158, 202, 225],
    [107, 174, 214],
    [66, 146, 198],
    [33, 113, 181],
    [8, 81, 156],
    [8, 48, 107],
];

fn interpolate(table: &[[u8; 3]], t: f64) -> [u8; 3] {
    let t = if t.is_nan() { 0.0 } else { t.clamp(0.0, 1.0) };
    let x = t * (table.len() - 1) as f64;
    let i = (x.floor() as usize).min(table.len() - 2);
    let f = x - i as f64;
    let (a, b) = (table[i], table[i + 1]);
    let mix = |k: usize| (a[k] as f64 + (b[k] as f64 - a[k] as f64) * f).round() as u8;
    [mix(0), mix(1), mix(2)]
}

/// Viridis at `t` ∈ [0, 1] (clamped; NaN gives the low end).
pub fn viridis(t: f64) -> RGBColor {
    let [r, g, b] = interpolate(&VIRIDIS, t);
    RGBColor(r, g, b)
}

/// ColorBrewer Blues at `t` ∈ [0, 1] (clamped): near-white to dark blue.
pub fn blues(t: f64) -> RGBColor {
    let [r, g, b] = interpolate(&BLUES, t);
    RGBColor(r, g, b)
}

/// The Okabe–Ito palette without black and without yellow (too light on
/// white), in the order series take them.
pub const OKABE_ITO: [RGBColor; 6] = [
    RGBColor(0, 114, 178),   // blue
    RGBColor(230, 159, 0),   // orange
    RGBColor(0, 158, 115),   // bluish green
    RGBColor(213, 94, 0),    // vermillion
    RGBColor(204, 121, 167), // reddish purple
    RGBColor(86, 180, 233),  // sky blue
];

/// The colour of series `i` (cycles through [`OKABE_ITO`]).
pub fn series_colour(i: usize) -> RGBColor {
    OKABE_ITO[i % OKABE_ITO.len()]
}

/// Relative luminance (0 black … 1 white), to pick a readable text colour.
pub(crate) fn luminance(c: RGBColor) -> f64 {
    let lin = |v: u8| {
        let v = v as f64 / 255.0;
        if v <= 0.04045 {
            v / 12.92
        } else {
            ((v + 0.055) / 1.055).powf(2.4)
        }
    };
    0.2126 * lin(c.0) + 0.7152 * lin(c.1) + 0.0722 * lin(c.2)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn viridis_ends_and_middle_match_matplotlib() {
        // matplotlib: entry 0 = (0.267004, 0.004874, 0.329415),
        // entry 255 = (0.993248, 0.906157, 0.143936),
        // entry 128 = (0.127568, 0.566949, 0.550556).
        assert_eq!(viridis(0.0), RGBColor(68, 1, 84));
        assert_eq!(viridis(1.0), RGBColor(253, 231, 37));
        let m = viridis(128.0 / 255.0);
        let want = [32.5, 144.6, 140.4];
        for (got, want) in [m.0, m.1, m.2].into_iter().zip(want) {
            assert!((got as f64 - want).abs() <= 2.0, "{m:?}");
        }
    }

    #[test]
    fn viridis_is_monotone_in_luminance() {
        let mut last = -1.0;
        for k in 0..=100 {
            let l = luminance(viridis(k as f64 / 100.0));
            assert!(l > last, "luminance falls at {k}");
            last = l;
        }
    }

    #[test]
    fn clamps_out_of_range() {
        assert_eq!(viridis(-3.0), viridis(0.0));
        assert_eq!(viridis(7.0), viridis(1.0));
        assert_eq!(viridis(f64::NAN), viridis(0.0));
        assert_eq!(blues(2.0), RGBColor(8, 48, 107));
    }
}
