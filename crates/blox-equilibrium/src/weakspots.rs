//! The weak-spot map's content: every block's colour from its margin, and the scale
//! those colours are read on. This crate only says what is weak; the picture (an
//! iso render under the colour bar) is drawn by
//! `blox_render::render_iso_with_color_bar`.
//!
//! Colour scale (load factor lambda, see [`crate::analysis`]): red at 0, orange at
//! 0.1, yellow at 0.2, green from [`SCALE_TOP`] = 0.3 up (a block on another block
//! slides at 0.25 with the paper's friction, so green means "only friction limits
//! it"); purple: the block itself cannot be balanced at some step; grey: unknown
//! (solver failure, its group unbalanced by another block, or margins not
//! computed). The bar is labelled 0, .1, .2, .3+ ([`SCALE_TICKS`]) with swatches
//! "!" (unbalanced) and "?" (unknown) beside it ([`OFF_SCALE`]).

use crate::analysis::{BlockMargin, EquilibriumReport, LimitMode};

/// Margins from this up are drawn in full green.
pub const SCALE_TOP: f64 = 0.3;

const STOPS: [(f64, [f32; 3]); 4] = [
    (0.0, [0.85, 0.10, 0.10]),
    (0.1, [0.96, 0.55, 0.10]),
    (0.2, [0.95, 0.85, 0.20]),
    (SCALE_TOP, [0.20, 0.70, 0.30]),
];
/// A block whose group cannot be balanced.
pub const UNBALANCED_COLOR: [f32; 3] = [0.50, 0.10, 0.55];
/// No margin known.
pub const UNKNOWN_COLOR: [f32; 3] = [0.60, 0.60, 0.60];

/// The colour of a margin on the scale (piecewise linear between the stops).
pub fn scale_color(v: f64) -> [f32; 3] {
    let v = v.clamp(0.0, SCALE_TOP);
    if v >= SCALE_TOP {
        return STOPS[STOPS.len() - 1].1;
    }
    for w in STOPS.windows(2) {
        let ((a, ca), (b, cb)) = (w[0], w[1]);
        if v <= b {
            let t = ((v - a) / (b - a)) as f32;
            return [
                ca[0] + t * (cb[0] - ca[0]),
                ca[1] + t * (cb[1] - ca[1]),
                ca[2] + t * (cb[2] - ca[2]),
            ];
        }
    }
    STOPS[STOPS.len() - 1].1
}

/// The colour of a block's margin: the scale, purple when unbalanced, grey when
/// unknown.
pub fn margin_color(m: Option<&BlockMargin>) -> [f32; 3] {
    match m {
        Some(m) if m.mode == LimitMode::Unbalanced => UNBALANCED_COLOR,
        Some(BlockMargin {
            margin: Some(v), ..
        }) => scale_color(*v),
        _ => UNKNOWN_COLOR,
    }
}

/// One colour per block, from its construction margin when the report has it, else
/// its final margin.
pub fn weak_spot_colors(report: &EquilibriumReport) -> Vec<[f32; 3]> {
    report
        .blocks
        .iter()
        .map(|b| margin_color(b.weakest()))
        .collect()
}

/// The scale's labelled ticks: (margin, label).
pub const SCALE_TICKS: [(f64, &str); 4] =
    [(0.0, "0"), (0.1, ".1"), (0.2, ".2"), (SCALE_TOP, ".3+")];

/// The colours off the scale, with their labels.
pub const OFF_SCALE: [([f32; 3], &str); 2] = [(UNBALANCED_COLOR, "!"), (UNKNOWN_COLOR, "?")];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scale_runs_from_red_to_green_and_clamps() {
        assert_eq!(scale_color(0.0), STOPS[0].1);
        assert_eq!(scale_color(-1.0), STOPS[0].1);
        assert_eq!(scale_color(0.3), STOPS[3].1);
        assert_eq!(scale_color(5.0), STOPS[3].1);
        let mid = scale_color(0.05);
        assert!(mid[1] > STOPS[0].1[1] && mid[1] < STOPS[1].1[1]);
    }
}
