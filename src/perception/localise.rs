//! Classical product localisation: background subtraction, rows by horizontal projection
//! profile, products by connected components within each row.
//!
//! 1. The wall colour is the mean of the most frequent colour bin (5 bits per channel).
//! 2. Image rows that are uniform (at least 97 % of pixels within the tolerance of the row's
//!    median colour) in a colour other than the wall's are shelf boards: background.
//! 3. Foreground = not within the tolerance of the wall colour (max channel difference) and
//!    not in a uniform row.
//! 4. Shelf rows = runs of image rows whose foreground count is at least 2 % of the width.
//! 5. Products = 8-connected foreground components inside a shelf row, small ones dropped,
//!    components that overlap horizontally merged (a photo with wall-coloured parts stays one
//!    box).
//!
//! May depend on: (inside perception) encoder, error, shelf; external crates image.

use image::RgbImage;

use super::encoder::check_nonempty;
use super::error::PerceptionError;
use super::shelf::BBox;

/// Detector parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClassicalParams {
    /// Max channel difference for "same colour".
    pub tolerance: u8,
    /// Minimum product width and height in pixels.
    pub min_side: u32,
}

impl Default for ClassicalParams {
    fn default() -> Self {
        ClassicalParams {
            tolerance: 36,
            min_side: 8,
        }
    }
}

fn close(a: [u8; 3], b: [u8; 3], tol: u8) -> bool {
    (0..3).all(|c| a[c].abs_diff(b[c]) <= tol)
}

fn bin(p: &[u8]) -> usize {
    (usize::from(p[0] >> 3) << 10) | (usize::from(p[1] >> 3) << 5) | usize::from(p[2] >> 3)
}

fn px(p: &[u8]) -> [u8; 3] {
    [p[0], p[1], p[2]]
}

fn wall_colour(img: &RgbImage) -> [u8; 3] {
    let raw: &[u8] = img.as_raw();
    let mut bins = vec![0u32; 1 << 15];
    for p in raw.chunks_exact(3) {
        bins[bin(p)] += 1;
    }
    let best = bins
        .iter()
        .enumerate()
        .max_by_key(|(_, c)| **c)
        .map_or(0, |(k, _)| k);
    let mut sum = [0u64; 3];
    let mut n = 0u64;
    for p in raw.chunks_exact(3) {
        if bin(p) == best {
            for (s, v) in sum.iter_mut().zip(p) {
                *s += u64::from(*v);
            }
            n += 1;
        }
    }
    let n = n.max(1);
    [(sum[0] / n) as u8, (sum[1] / n) as u8, (sum[2] / n) as u8]
}

/// The foreground mask (row-major, `true` = product pixel).
pub fn foreground_mask(img: &RgbImage, params: &ClassicalParams) -> Vec<bool> {
    let (w, h) = (img.width() as usize, img.height() as usize);
    let wall = wall_colour(img);
    let tol = params.tolerance;
    let mut mask = vec![false; w * h];
    if w == 0 {
        return mask;
    }
    let raw: &[u8] = img.as_raw();
    let mut chan = vec![0u8; w];
    for (y, line) in raw.chunks_exact(w * 3).enumerate().take(h) {
        // Row median colour, channel by channel.
        let mut med = [0u8; 3];
        for (c, m) in med.iter_mut().enumerate() {
            for (v, p) in chan.iter_mut().zip(line.chunks_exact(3)) {
                *v = p[c];
            }
            chan.sort_unstable();
            *m = chan[w / 2];
        }
        let uniform = line
            .chunks_exact(3)
            .filter(|p| close(px(p), med, tol))
            .count()
            * 100
            >= w * 97;
        // A uniform row in a colour other than the wall's is a shelf board: background. (A row
        // that is mostly wall still keeps its few product pixels, e.g. the top of a cap.)
        if uniform && !close(med, wall, tol) {
            continue;
        }
        for (m, p) in mask[y * w..(y + 1) * w]
            .iter_mut()
            .zip(line.chunks_exact(3))
        {
            *m = !close(px(p), wall, tol);
        }
    }
    mask
}

fn find(parent: &mut [usize], mut i: usize) -> usize {
    while parent[i] != i {
        parent[i] = parent[parent[i]];
        i = parent[i];
    }
    i
}

/// Finds products, grouped in shelf rows (top first, each left to right).
pub fn classical_detect(
    img: &RgbImage,
    params: &ClassicalParams,
) -> Result<Vec<Vec<BBox>>, PerceptionError> {
    check_nonempty(img)?;
    let (w, h) = (img.width() as usize, img.height() as usize);
    let mask = foreground_mask(img, params);
    Ok(rows_from_mask(&mask, w, h, params.min_side))
}

/// Steps 4 and 5 of the classical detector on any foreground mask (row-major, `w x h`,
/// `true` = product pixel): shelf rows by horizontal projection profile, products by
/// 8-connected components within each row (components smaller than `min_side x min_side / 2`
/// pixels dropped, horizontally overlapping ones merged, boxes narrower or lower than
/// `min_side` dropped). Rows top first, boxes left to right; a mask of the wrong length or
/// with no foreground gives no rows.
///
/// ```
/// use shelfbot::perception::localise::rows_from_mask;
/// let (w, h) = (40, 20);
/// let mut mask = vec![false; w * h];
/// for y in 4..16 {
///     for x in (2..12).chain(20..32) {
///         mask[y * w + x] = true;
///     }
/// }
/// let rows = rows_from_mask(&mask, w, h, 8);
/// assert_eq!(rows.len(), 1);
/// assert_eq!(rows[0].len(), 2);
/// assert_eq!((rows[0][1].x, rows[0][1].w, rows[0][1].h), (20, 12, 12));
/// ```
pub fn rows_from_mask(mask: &[bool], w: usize, h: usize, min_side: u32) -> Vec<Vec<BBox>> {
    if w == 0 || h == 0 || mask.len() != w * h {
        return Vec::new();
    }
    let mut rows = Vec::new();
    for (y0, y1) in row_bands(mask, w, h, min_side) {
        let min_area = (min_side * min_side / 2) as usize;
        let mut boxes: Vec<(usize, usize, usize, usize)> = band_components(mask, w, y0, y1)
            .into_iter()
            .filter(|c| c.4 >= min_area)
            .map(|c| (c.0, c.1, c.2, c.3))
            .collect();
        boxes.sort_by_key(|b| b.0);
        let row: Vec<BBox> = merge_overlapping(boxes)
            .into_iter()
            .map(|(x0, y0, x1, y1)| BBox {
                x: x0 as u32,
                y: y0 as u32,
                w: (x1 - x0 + 1) as u32,
                h: (y1 - y0 + 1) as u32,
            })
            .filter(|b| b.w >= min_side && b.h >= min_side)
            .collect();
        if !row.is_empty() {
            rows.push(row);
        }
    }
    rows
}

/// Horizontal bands `[y0, y1)` of at least `min_side` pixel rows, each with at least
/// `max(3, w / 50)` foreground pixels.
fn row_bands(mask: &[bool], w: usize, h: usize, min_side: u32) -> Vec<(usize, usize)> {
    let min_count = (w / 50).max(3);
    let counts: Vec<usize> = (0..h)
        .map(|y| mask[y * w..(y + 1) * w].iter().filter(|&&m| m).count())
        .collect();
    let mut bands = Vec::new();
    let mut y = 0;
    while y < h {
        if counts[y] >= min_count {
            let start = y;
            while y < h && counts[y] >= min_count {
                y += 1;
            }
            if y - start >= min_side as usize {
                bands.push((start, y));
            }
        } else {
            y += 1;
        }
    }
    bands
}

/// The 8-connected components of a band's foreground as `(x0, y0, x1, y1, area)`
/// (inclusive corners), in no particular order.
fn band_components(
    mask: &[bool],
    w: usize,
    y0: usize,
    y1: usize,
) -> Vec<(usize, usize, usize, usize, usize)> {
    let idx = |x: usize, y: usize| (y - y0) * w + x;
    let mut parent: Vec<usize> = (0..w * (y1 - y0)).collect();
    for y in y0..y1 {
        for x in 0..w {
            if !mask[y * w + x] {
                continue;
            }
            let i = idx(x, y);
            let join = |j: usize, parent: &mut Vec<usize>| {
                let (a, b) = (find(parent, i), find(parent, j));
                if a != b {
                    parent[a.max(b)] = a.min(b);
                }
            };
            if x > 0 && mask[y * w + x - 1] {
                join(idx(x - 1, y), &mut parent);
            }
            if y > y0 {
                for dx in [-1i64, 0, 1] {
                    let nx = x as i64 + dx;
                    if nx >= 0 && (nx as usize) < w && mask[(y - 1) * w + nx as usize] {
                        join(idx(nx as usize, y - 1), &mut parent);
                    }
                }
            }
        }
    }
    let mut comps: std::collections::HashMap<usize, (usize, usize, usize, usize, usize)> =
        std::collections::HashMap::new();
    for y in y0..y1 {
        for x in 0..w {
            if mask[y * w + x] {
                let r = find(&mut parent, idx(x, y));
                let e = comps.entry(r).or_insert((x, y, x, y, 0));
                e.0 = e.0.min(x);
                e.1 = e.1.min(y);
                e.2 = e.2.max(x);
                e.3 = e.3.max(y);
                e.4 += 1;
            }
        }
    }
    comps.into_values().collect()
}

/// Boxes sorted by left edge, merged where one starts at most 2 px after the previous ends.
fn merge_overlapping(
    boxes: Vec<(usize, usize, usize, usize)>,
) -> Vec<(usize, usize, usize, usize)> {
    let mut merged: Vec<(usize, usize, usize, usize)> = Vec::new();
    for b in boxes {
        match merged.last_mut() {
            Some(m) if b.0 <= m.2 + 2 => {
                m.1 = m.1.min(b.1);
                m.2 = m.2.max(b.2);
                m.3 = m.3.max(b.3);
            }
            _ => merged.push(b),
        }
    }
    merged
}
