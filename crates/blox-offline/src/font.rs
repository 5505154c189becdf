//! The block font: letters and digits as 5-row bitmaps whose cells are 25 mm, the
//! side of the printed blocks, so a stroke is one block thick.
//!
//! A glyph is only a silhouette: the fit builds it like any other, so the strokes
//! the blocks can hold up under gravity are built (the U is a bar and two posts) and
//! the ones they cannot (the free arm of a C or an F) are approximated as well as
//! stability allows. Words are glyphs side by side with a one-cell gap.

use crate::OfflineError;
use crate::icon::Attribution;
use crate::raster::Silhouette;

/// Edge of one font cell (mm).
pub const CELL_MM: f64 = 25.0;
/// Raster pixels per cell (2.5 mm each).
const PX_PER_CELL: usize = 10;
/// Longest text the font lays out.
pub const MAX_TEXT_CHARS: usize = 12;

/// Rows top to bottom; `X` is a filled cell.
fn glyph(c: char) -> Option<&'static [&'static str; 5]> {
    Some(match c {
        'A' => &[".XX.", "X..X", "XXXX", "X..X", "X..X"],
        'B' => &["XXX.", "X..X", "XXX.", "X..X", "XXX."],
        'C' => &[".XXX", "X...", "X...", "X...", ".XXX"],
        'D' => &["XXX.", "X..X", "X..X", "X..X", "XXX."],
        'E' => &["XXXX", "X...", "XXX.", "X...", "XXXX"],
        'F' => &["XXXX", "X...", "XXX.", "X...", "X..."],
        'G' => &[".XXX", "X...", "X.XX", "X..X", ".XXX"],
        'H' => &["X..X", "X..X", "XXXX", "X..X", "X..X"],
        'I' => &["XXX", ".X.", ".X.", ".X.", "XXX"],
        'J' => &["..XX", "...X", "...X", "X..X", ".XX."],
        'K' => &["X..X", "X.X.", "XX..", "X.X.", "X..X"],
        'L' => &["X...", "X...", "X...", "X...", "XXXX"],
        'M' => &["X...X", "XX.XX", "X.X.X", "X...X", "X...X"],
        'N' => &["X..X", "XX.X", "X.XX", "X..X", "X..X"],
        'O' => &["XXXX", "X..X", "X..X", "X..X", "XXXX"],
        'P' => &["XXX.", "X..X", "XXX.", "X...", "X..."],
        'Q' => &[".XX.", "X..X", "X..X", "X.XX", ".XXX"],
        'R' => &["XXX.", "X..X", "XXX.", "X.X.", "X..X"],
        'S' => &[".XXX", "X...", ".XX.", "...X", "XXX."],
        'T' => &["XXX", ".X.", ".X.", ".X.", ".X."],
        'U' => &["X..X", "X..X", "X..X", "X..X", "XXXX"],
        'V' => &["X...X", "X...X", ".X.X.", ".X.X.", "..X.."],
        'W' => &["X...X", "X...X", "X.X.X", "XX.XX", "X...X"],
        'X' => &["X...X", ".X.X.", "..X..", ".X.X.", "X...X"],
        'Y' => &["X...X", ".X.X.", "..X..", "..X..", "..X.."],
        'Z' => &["XXXX", "...X", "..X.", ".X..", "XXXX"],
        '0' => &["XXX", "X.X", "X.X", "X.X", "XXX"],
        '1' => &["XX.", ".X.", ".X.", ".X.", "XXX"],
        '2' => &["XXX.", "...X", ".XX.", "X...", "XXXX"],
        '3' => &["XXX.", "...X", ".XX.", "...X", "XXX."],
        '4' => &["X..X", "X..X", "XXXX", "...X", "...X"],
        '5' => &["XXXX", "X...", "XXX.", "...X", "XXX."],
        '6' => &[".XX.", "X...", "XXX.", "X..X", ".XX."],
        '7' => &["XXXX", "...X", "..X.", ".X..", ".X.."],
        '8' => &[".XX.", "X..X", ".XX.", "X..X", ".XX."],
        '9' => &[".XX.", "X..X", ".XXX", "...X", ".XX."],
        _ => return None,
    })
}

/// Whether the font has `c` (letters in either case, digits, spaces).
pub fn has_char(c: char) -> bool {
    c == ' ' || glyph(c.to_ascii_uppercase()).is_some()
}

/// The cells of `text` (upper-cased) as rows of booleans, top row first.
pub fn cells(text: &str) -> Result<Vec<Vec<bool>>, OfflineError> {
    let text = text.trim();
    if text.is_empty() {
        return Err(OfflineError::NoText);
    }
    if text.chars().count() > MAX_TEXT_CHARS {
        return Err(OfflineError::TextTooLong {
            text: text.to_owned(),
            max: MAX_TEXT_CHARS,
        });
    }
    let mut rows: Vec<Vec<bool>> = vec![Vec::new(); 5];
    for (i, c) in text.chars().enumerate() {
        if i > 0 {
            for r in rows.iter_mut() {
                r.push(false);
            }
        }
        if c == ' ' {
            for r in rows.iter_mut() {
                r.push(false);
            }
            continue;
        }
        let g = glyph(c.to_ascii_uppercase()).ok_or(OfflineError::NotInFont(c))?;
        for (r, line) in rows.iter_mut().zip(g.iter()) {
            r.extend(line.chars().map(|ch| ch == 'X'));
        }
    }
    Ok(rows)
}

/// `text` in the block font as a silhouette at its fixed scale (25 mm cells).
pub fn text_silhouette(text: &str, label: &str) -> Result<Silhouette, OfflineError> {
    let rows = cells(text)?;
    let cw = rows[0].len();
    let (w, h) = (cw * PX_PER_CELL, 5 * PX_PER_CELL);
    let mut mask = vec![false; w * h];
    for (r, row) in rows.iter().enumerate() {
        for (c, &on) in row.iter().enumerate() {
            if !on {
                continue;
            }
            for y in r * PX_PER_CELL..(r + 1) * PX_PER_CELL {
                for x in c * PX_PER_CELL..(c + 1) * PX_PER_CELL {
                    mask[y * w + x] = true;
                }
            }
        }
    }
    let s = Silhouette {
        width: w,
        height: h,
        mask,
        colors: None,
        fixed_mm_per_px: Some(CELL_MM / PX_PER_CELL as f64),
        attribution: Attribution::block_font(),
        label: label.to_owned(),
    };
    // Leading/trailing blank columns (a space) are cut away; the height stays 5 cells
    // only if the bottom row is used, which every glyph does.
    crate::raster::crop(s).ok_or_else(|| OfflineError::NoVisibleCharacters(text.to_owned()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_letter_and_digit_is_five_rows_and_touches_the_ground() {
        for c in ('A'..='Z').chain('0'..='9') {
            let g = glyph(c).unwrap();
            let w = g[0].len();
            assert!(g.iter().all(|r| r.len() == w), "{c}: ragged rows");
            assert!(g[4].contains('X'), "{c}: nothing on the bottom row");
            assert!(g[0].contains('X'), "{c}: nothing on the top row");
        }
    }

    #[test]
    fn the_u_is_two_posts_and_a_bottom_bar() {
        let s = text_silhouette("u", "letter U").unwrap();
        assert_eq!((s.width, s.height), (40, 50));
        assert_eq!(s.fixed_mm_per_px, Some(2.5));
        // Posts: the outer columns are full; the inside is empty above the bar.
        for y in 0..50 {
            assert!(s.at(0, y) && s.at(39, y));
        }
        assert!(!s.at(20, 10) && s.at(20, 45));
    }

    #[test]
    fn words_are_spaced_and_bad_characters_named() {
        let s = text_silhouette("HI", "HI").unwrap();
        assert_eq!(s.width, (4 + 1 + 3) * 10);
        assert!(
            text_silhouette("a?", "x")
                .unwrap_err()
                .to_string()
                .contains("'?'")
        );
        assert!(text_silhouette("ABCDEFGHIJKLMN", "x").is_err());
    }
}
