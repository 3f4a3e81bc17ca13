//! Shelf images for scenarios: a renderer that composes rows of products (procedural packages,
//! or photos from a Grocery-Store-style dataset) on a wall with shelf boards, under lighting
//! noise, and returns the image with its ground-truth boxes.
//!
//! May depend on: (inside perception) dataset, encoder, error; external crates image, rand,
//! rand_pcg, serde.

use std::collections::HashMap;
use std::path::PathBuf;

use image::{imageops::FilterType, Rgb, RgbImage};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;
use serde::{Deserialize, Serialize};

use super::dataset::Dataset;
/// Re-exported from [`super::encoder`], where it lives (so `dataset` need not use `shelf`).
pub use super::encoder::load_rgb;
use super::error::PerceptionError;

/// An axis-aligned box in pixels.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct BBox {
    /// Left.
    pub x: u32,
    /// Top.
    pub y: u32,
    /// Width.
    pub w: u32,
    /// Height.
    pub h: u32,
}

impl BBox {
    /// Intersection over union.
    pub fn iou(&self, o: &BBox) -> f64 {
        let x0 = self.x.max(o.x);
        let y0 = self.y.max(o.y);
        let x1 = (self.x + self.w).min(o.x + o.w);
        let y1 = (self.y + self.h).min(o.y + o.h);
        if x1 <= x0 || y1 <= y0 {
            return 0.0;
        }
        let inter = f64::from(x1 - x0) * f64::from(y1 - y0);
        let union = f64::from(self.w) * f64::from(self.h) + f64::from(o.w) * f64::from(o.h) - inter;
        if union <= 0.0 {
            0.0
        } else {
            inter / union
        }
    }

    /// Horizontal centre.
    pub fn cx(&self) -> f64 {
        f64::from(self.x) + f64::from(self.w) / 2.0
    }
}

/// How one product looks.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum Appearance {
    /// A drawn package: `group` picks the label pattern, `colour` the base colour (RGB).
    Procedural {
        /// Product group (same group, same pattern).
        group: String,
        /// Base colour.
        colour: [u8; 3],
    },
    /// A photo of fine class `class` (as named in `classes.csv`) from the dataset at `root`
    /// (a folder laid out like `../shared/data/grocery`). `variant` picks the photo; without it
    /// every facing of a class in one shelf uses the same photo, as on a real shelf.
    Dataset {
        /// Dataset folder.
        root: PathBuf,
        /// Fine class name, e.g. `Oatly-Oat-Milk`.
        class: String,
        /// Which photo of the class (any number; taken modulo the class size).
        #[serde(default)]
        variant: Option<u64>,
    },
}

impl Appearance {
    /// A photo of `class` from the dataset at `data` when both are given, else the drawn
    /// package of `group` in `colour` (the rule every scene renderer uses).
    ///
    /// ```
    /// use shelfbot::perception::Appearance;
    /// let a = Appearance::photo_or_drawn(None, Some(std::path::Path::new("d")), "juice", [1, 2, 3]);
    /// assert!(matches!(a, Appearance::Procedural { .. }));
    /// ```
    pub fn photo_or_drawn(
        class: Option<&str>,
        data: Option<&std::path::Path>,
        group: &str,
        colour: [u8; 3],
    ) -> Self {
        match (class, data) {
            (Some(class), Some(root)) => Appearance::Dataset {
                root: root.to_path_buf(),
                class: class.to_string(),
                variant: None,
            },
            _ => Appearance::Procedural {
                group: group.to_string(),
                colour,
            },
        }
    }
}

/// One slot: the item's id and appearance; `None` appearance is an empty slot.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SlotSpec {
    /// Item id (reported back in the boxes).
    pub item_id: String,
    /// What the item looks like.
    pub appearance: Appearance,
}

/// One shelf row, left to right.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct RowSpec {
    /// Slots.
    pub slots: Vec<SlotSpec>,
}

fn default_seed() -> u64 {
    1
}
fn default_item() -> [u32; 2] {
    [64, 96]
}
fn default_noise() -> f32 {
    3.0
}

/// A shelf to render, top row first.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShelfSpec {
    /// Rows, top first.
    pub rows: Vec<RowSpec>,
    /// Seed for jitter and noise (same spec and seed, same image).
    #[serde(default = "default_seed")]
    pub seed: u64,
    /// Nominal product size `[w, h]` in pixels.
    #[serde(default = "default_item")]
    pub item_size: [u32; 2],
    /// Standard deviation of the per-pixel lighting noise (0-255 scale).
    #[serde(default = "default_noise")]
    pub noise: f32,
}

impl ShelfSpec {
    /// A spec with default size, seed and noise.
    pub fn new(rows: Vec<RowSpec>) -> Self {
        ShelfSpec {
            rows,
            seed: default_seed(),
            item_size: default_item(),
            noise: default_noise(),
        }
    }
}

/// A ground-truth box.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BoxGt {
    /// Item id from the spec.
    pub item_id: String,
    /// Where it is.
    pub bbox: BBox,
}

/// A row's ground truth, left to right.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct RowGt {
    /// Boxes.
    pub boxes: Vec<BoxGt>,
}

/// A rendered shelf.
#[derive(Debug, Clone)]
pub struct RenderedShelf {
    /// The picture.
    pub image: RgbImage,
    /// Ground truth, top row first.
    pub rows: Vec<RowGt>,
}

const MARGIN: u32 = 16;
const GAP: u32 = 14;
const TOP_GAP: u32 = 14;
const BOARD: u32 = 10;
/// Wall colour (light beige).
pub const WALL: [u8; 3] = [206, 201, 190];
/// Shelf board colour (wood).
pub const BOARD_COLOUR: [u8; 3] = [112, 84, 58];

fn hash(s: &str) -> u64 {
    // FNV-1a: stable across runs and platforms.
    s.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    })
}

fn gauss(rng: &mut Pcg64) -> f32 {
    let u1: f32 = rng.random_range(1e-7f32..1.0);
    let u2: f32 = rng.random::<f32>();
    (-2.0 * u1.ln()).sqrt() * (std::f32::consts::TAU * u2).cos()
}

fn mix(a: [u8; 3], b: [u8; 3], t: f32) -> [u8; 3] {
    let f = |x: u8, y: u8| {
        (f32::from(x) * (1.0 - t) + f32::from(y) * t)
            .round()
            .clamp(0.0, 255.0) as u8
    };
    [f(a[0], b[0]), f(a[1], b[1]), f(a[2], b[2])]
}

/// Draws a procedural package of `w x h`: base colour, a label band and stripes chosen by the
/// group, a darker outline.
fn procedural(group: &str, colour: [u8; 3], w: u32, h: u32) -> RgbImage {
    let g = hash(group);
    let label_top = 0.25 + 0.3 * ((g & 0xff) as f32 / 255.0);
    let label_h = 0.15 + 0.2 * (((g >> 8) & 0xff) as f32 / 255.0);
    let stripes = 1 + ((g >> 16) % 4) as u32;
    let label_col = [
        ((g >> 24) & 0xff) as u8,
        ((g >> 32) & 0xff) as u8,
        ((g >> 40) & 0xff) as u8,
    ];
    let label_col = mix(label_col, [255, 255, 255], 0.35);
    let cap = ((g >> 48) % 3) as u32; // 0 flat, 1 narrow cap, 2 rounded shoulders
    let dark = mix(colour, [0, 0, 0], 0.55);
    RgbImage::from_fn(w, h, |x, y| {
        let fx = x as f32 / w as f32;
        let fy = y as f32 / h as f32;
        // Cap region: above 12% height only the middle (cap 1) or shoulders (cap 2) are drawn,
        // and the rest stays transparent-looking (wall colour).
        if fy < 0.12 {
            let inside = match cap {
                1 => (0.3..0.7).contains(&fx),
                2 => (fx - 0.5).abs() < 0.5 - (0.12 - fy) * 2.5,
                _ => true,
            };
            if !inside {
                return Rgb(WALL);
            }
            if cap == 1 {
                return Rgb(dark);
            }
        }
        if x < 2 || y < 2 || x + 2 >= w || y + 2 >= h {
            return Rgb(dark);
        }
        if fy >= label_top && fy < label_top + label_h {
            let band = ((fx * (2 * stripes) as f32) as u32).is_multiple_of(2);
            return Rgb(if band {
                label_col
            } else {
                mix(label_col, dark, 0.5)
            });
        }
        // A gentle vertical shading of the base.
        Rgb(mix(colour, [0, 0, 0], 0.12 * fy))
    })
}

/// Dataset folders and photos already read while rendering one shelf.
#[derive(Default)]
struct PhotoCache {
    datasets: HashMap<PathBuf, Dataset>,
    photos: HashMap<(PathBuf, String, u64), RgbImage>,
}

/// The `w x h` picture of one product (procedural, or the dataset photo resized).
fn sprite(
    appearance: &Appearance,
    w: u32,
    h: u32,
    seed: u64,
    cache: &mut PhotoCache,
) -> Result<RgbImage, PerceptionError> {
    match appearance {
        Appearance::Procedural { group, colour } => Ok(procedural(group, *colour, w, h)),
        Appearance::Dataset {
            root,
            class,
            variant,
        } => {
            let v = variant.unwrap_or_else(|| seed ^ hash(class));
            let key = (root.clone(), class.clone(), v);
            if !cache.photos.contains_key(&key) {
                if !cache.datasets.contains_key(root) {
                    cache.datasets.insert(root.clone(), Dataset::open(root)?);
                }
                let ds = cache
                    .datasets
                    .get(root)
                    .ok_or_else(|| PerceptionError::Dataset("dataset cache".into()))?;
                let p = ds.photo_of_class(class, v)?;
                cache.photos.insert(key.clone(), load_rgb(&p)?);
            }
            let photo = cache
                .photos
                .get(&key)
                .ok_or_else(|| PerceptionError::Dataset("photo cache".into()))?;
            Ok(image::imageops::resize(photo, w, h, FilterType::Triangle))
        }
    }
}

/// Renders the shelf. Dataset photos are read from disk (an error names a missing class or an
/// unreadable file); procedural items need nothing.
pub fn render_shelf(spec: &ShelfSpec) -> Result<RenderedShelf, PerceptionError> {
    let [iw, ih] = spec.item_size;
    if iw < 8 || ih < 8 || iw > 2048 || ih > 2048 {
        return Err(PerceptionError::Spec(format!(
            "item_size {iw}x{ih}: each side must be 8..=2048"
        )));
    }
    check_rows_and_noise(spec.rows.len(), spec.noise)?;
    let mut rng = Pcg64::seed_from_u64(spec.seed);
    let max_slots = widest(spec.rows.iter().map(|r| r.slots.len()));
    let jitter = (iw / 10).max(1);
    let width = 2 * MARGIN + max_slots * (iw + jitter + GAP);
    let row_h = TOP_GAP + ih + BOARD;
    let height = MARGIN + spec.rows.len() as u32 * row_h + MARGIN;
    let mut img = wall(width, height);
    let mut cache = PhotoCache::default();
    let mut rows = Vec::with_capacity(spec.rows.len());
    for (r, row) in spec.rows.iter().enumerate() {
        let top = MARGIN + r as u32 * row_h;
        let board_y = top + TOP_GAP + ih;
        draw_board(&mut img, board_y);
        let mut x = MARGIN;
        let mut gt = RowGt::default();
        for slot in &row.slots {
            let w = iw - jitter / 2 + rng.random_range(0..=jitter);
            let h = ih - rng.random_range(0..=(ih / 10).max(1));
            let y = board_y - h;
            let sprite = sprite(&slot.appearance, w, h, spec.seed, &mut cache)?;
            blit(&mut img, &sprite, (x, y), rng.random::<f32>());
            gt.boxes.push(BoxGt {
                item_id: slot.item_id.clone(),
                bbox: BBox { x, y, w, h },
            });
            x += w + GAP;
        }
        rows.push(gt);
    }
    light(&mut img, &mut rng, spec.noise);
    Ok(RenderedShelf { image: img, rows })
}

/// One product placed in a slot of a [`ShelfLayout`].
#[derive(Debug, Clone, PartialEq)]
pub struct PlacedItem {
    /// Item id (reported back in the ground-truth boxes).
    pub item_id: String,
    /// What the item looks like.
    pub appearance: Appearance,
    /// Upright size `[w, h]` in pixels (before the small per-item jitter).
    pub size: [u32; 2],
    /// Fallen over: drawn rotated 90° in the image plane, box width and height swapped.
    pub lying: bool,
}

/// A shelf row at a fixed slot pitch: `None` slots stay empty (a gap in the image).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct LayoutRow {
    /// Slots, left to right.
    pub slots: Vec<Option<PlacedItem>>,
}

/// Rows of slots to render, top row first. Unlike [`ShelfSpec`] (items packed left to right),
/// every slot has a fixed place, so an empty slot is a gap and a detected box can be mapped
/// back to its slot by its position along the row.
#[derive(Debug, Clone, PartialEq)]
pub struct ShelfLayout {
    /// Rows, top first.
    pub rows: Vec<LayoutRow>,
    /// Seed for jitter and noise (same layout and seed, same image).
    pub seed: u64,
    /// Standard deviation of the per-pixel lighting noise (0-255 scale).
    pub noise: f32,
    /// Minimum slot pitch in pixels (the pitch is at least the largest item extent, upright or
    /// lying, plus a gap, so that neighbours never touch).
    pub min_pitch: u32,
}

/// Where a rendered layout row lies in the image.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct RowGeometry {
    /// Top of the row's space (below the board above).
    pub top: u32,
    /// First pixel row of the row's board (products stand on it).
    pub board_y: u32,
    /// Board thickness.
    pub board_h: u32,
    /// Left edge of slot 0.
    pub x0: u32,
    /// Slot pitch.
    pub pitch: u32,
    /// Number of slots.
    pub slots: usize,
}

impl RowGeometry {
    /// Whether the pixel row `y` belongs to this shelf row (its space or its board).
    pub fn contains_y(&self, y: f64) -> bool {
        y >= f64::from(self.top) && y < f64::from(self.board_y + self.board_h)
    }

    /// The slot whose centre is nearest the horizontal position `x`, if `x` lies on the row.
    pub fn slot_at(&self, x: f64) -> Option<usize> {
        let rel = (x - f64::from(self.x0)) / f64::from(self.pitch);
        if rel < 0.0 || rel >= self.slots as f64 {
            return None;
        }
        Some((rel.floor() as usize).min(self.slots.saturating_sub(1)))
    }
}

/// A rendered [`ShelfLayout`].
#[derive(Debug, Clone)]
pub struct RenderedLayout {
    /// The picture.
    pub image: RgbImage,
    /// Geometry of each layout row, top first.
    pub rows: Vec<RowGeometry>,
    /// Ground-truth boxes of each row as `(slot, box)` (lying items with their lying box).
    pub ground_truth: Vec<Vec<(usize, BoxGt)>>,
}

/// Renders a [`ShelfLayout`]: every row on its own board, products standing on the board at the
/// centre of their slot (with a little jitter), lying products rotated 90°, then lighting gain
/// and noise as [`render_shelf`].
///
/// ```
/// use shelfbot::perception::shelf::{render_layout, LayoutRow, PlacedItem, ShelfLayout};
/// use shelfbot::perception::Appearance;
/// let item = |id: &str, lying| Some(PlacedItem {
///     item_id: id.into(),
///     appearance: Appearance::Procedural { group: "juice".into(), colour: [236, 140, 30] },
///     size: [45, 96],
///     lying,
/// });
/// let layout = ShelfLayout {
///     rows: vec![LayoutRow { slots: vec![item("j1", false), None, item("j2", true)] }],
///     seed: 1,
///     noise: 3.0,
///     min_pitch: 64,
/// };
/// let shelf = render_layout(&layout).unwrap();
/// let boxes = &shelf.ground_truth[0];
/// assert_eq!(boxes.len(), 2);
/// assert_eq!(boxes[1].0, 2); // j2 is in slot 2
/// assert!(boxes[1].1.bbox.w > boxes[1].1.bbox.h); // lying
/// ```
pub fn render_layout(layout: &ShelfLayout) -> Result<RenderedLayout, PerceptionError> {
    check_layout(layout)?;
    let mut rng = Pcg64::seed_from_u64(layout.seed);
    let frame = Frame::of(layout);
    let mut img = RgbImage::from_fn(frame.width, frame.height, |_, y| {
        Rgb(mix(
            WALL,
            [150, 150, 150],
            0.08 * y as f32 / frame.height as f32,
        ))
    });
    let mut cache = PhotoCache::default();
    let mut geometry = Vec::with_capacity(layout.rows.len());
    let mut ground_truth = Vec::with_capacity(layout.rows.len());
    let mut top = MARGIN;
    for (row, space) in layout.rows.iter().zip(&frame.row_space) {
        let board_y = top + TOP_GAP + space;
        draw_board(&mut img, board_y);
        let mut gt = Vec::new();
        for (s, slot) in row.slots.iter().enumerate() {
            let Some(it) = slot else { continue };
            let place = Placement {
                slot: s,
                board_y,
                frame: &frame,
                seed: layout.seed,
            };
            gt.push((s, draw_item(&mut img, it, &place, &mut rng, &mut cache)?));
        }
        geometry.push(RowGeometry {
            top,
            board_y,
            board_h: BOARD,
            x0: MARGIN,
            pitch: frame.pitch,
            slots: row.slots.len(),
        });
        ground_truth.push(gt);
        top = board_y + BOARD;
    }
    light(&mut img, &mut rng, layout.noise);
    Ok(RenderedLayout {
        image: img,
        rows: geometry,
        ground_truth,
    })
}

/// A layout's rows, noise and item sizes in range, or the error naming what is not.
fn check_layout(layout: &ShelfLayout) -> Result<(), PerceptionError> {
    check_rows_and_noise(layout.rows.len(), layout.noise)?;
    for it in layout.rows.iter().flat_map(|r| r.slots.iter().flatten()) {
        let [w, h] = it.size;
        if !(8..=1024).contains(&w) || !(8..=1024).contains(&h) {
            return Err(PerceptionError::Spec(format!(
                "item {} size {w}x{h}: each side must be 8..=1024",
                it.item_id
            )));
        }
    }
    Ok(())
}

/// The image frame of a layout: slot pitch, image size, each row's space above its board.
struct Frame {
    pitch: u32,
    width: u32,
    height: u32,
    row_space: Vec<u32>,
}

impl Frame {
    fn of(layout: &ShelfLayout) -> Self {
        let items = || layout.rows.iter().flat_map(|r| r.slots.iter().flatten());
        let max_extent = items()
            .map(|it| it.size[0].max(it.size[1]) + it.size[0] / 10 + 1)
            .max()
            .unwrap_or(8);
        let pitch = layout.min_pitch.max(max_extent + GAP);
        let max_slots = widest(layout.rows.iter().map(|r| r.slots.len()));
        let width = 2 * MARGIN + max_slots * pitch;
        // Each row is as tall as its tallest standing item (or the tallest item overall when
        // empty).
        let tallest = items().map(|it| it.size[1]).max().unwrap_or(8);
        let row_space: Vec<u32> = layout
            .rows
            .iter()
            .map(|r| {
                r.slots
                    .iter()
                    .flatten()
                    .map(|it| if it.lying { it.size[0] } else { it.size[1] })
                    .max()
                    .unwrap_or(tallest)
            })
            .collect();
        let height = MARGIN + row_space.iter().map(|h| TOP_GAP + h + BOARD).sum::<u32>() + MARGIN;
        Frame {
            pitch,
            width,
            height,
            row_space,
        }
    }
}

/// Where one item goes: its slot on the row whose board starts at `board_y`.
struct Placement<'a> {
    slot: usize,
    board_y: u32,
    frame: &'a Frame,
    seed: u64,
}

/// Draws one item standing on its board at its slot's centre (size and position jittered,
/// a lighting gain), rotated when lying; returns its box.
fn draw_item(
    img: &mut RgbImage,
    it: &PlacedItem,
    place: &Placement<'_>,
    rng: &mut Pcg64,
    cache: &mut PhotoCache,
) -> Result<BoxGt, PerceptionError> {
    let [iw, ih] = it.size;
    let jitter = (iw / 10).max(1);
    let w = iw - jitter / 2 + rng.random_range(0..=jitter);
    let h = ih - rng.random_range(0..=(ih / 10).max(1));
    let dx: i64 = rng.random_range(-(i64::from(GAP) / 3)..=i64::from(GAP) / 3);
    let upright = sprite(&it.appearance, w, h, place.seed, cache)?;
    let sprite = if it.lying {
        image::imageops::rotate90(&upright)
    } else {
        upright
    };
    let (sw, sh) = sprite.dimensions();
    let pitch = i64::from(place.frame.pitch);
    let centre = i64::from(MARGIN) + place.slot as i64 * pitch + pitch / 2;
    let x = (centre - i64::from(sw) / 2 + dx).clamp(0, i64::from(place.frame.width - sw)) as u32;
    let y = place.board_y - sh;
    blit(img, &sprite, (x, y), rng.random::<f32>());
    Ok(BoxGt {
        item_id: it.item_id.clone(),
        bbox: BBox { x, y, w: sw, h: sh },
    })
}

/// The most slots of any row (at least 1).
fn widest(slots_per_row: impl Iterator<Item = usize>) -> u32 {
    slots_per_row.max().unwrap_or(0).max(1) as u32
}

/// The empty wall behind the shelves, a little darker towards the floor.
fn wall(width: u32, height: u32) -> RgbImage {
    RgbImage::from_fn(width, height, |_, y| {
        Rgb(mix(WALL, [150, 150, 150], 0.08 * y as f32 / height as f32))
    })
}

/// A board across the whole image from pixel row `board_y`.
fn draw_board(img: &mut RgbImage, board_y: u32) {
    for y in board_y..board_y + BOARD {
        for x in 0..img.width() {
            img.put_pixel(x, y, Rgb(BOARD_COLOUR));
        }
    }
}

/// Pastes a sprite with its top-left at `(x, y)`, its wall-coloured pixels left out
/// (procedural transparency), at the lighting gain `1 + 0.06 (u - 0.5)` for `u` in 0..1.
fn blit(img: &mut RgbImage, sprite: &RgbImage, (x, y): (u32, u32), u: f32) {
    let gain = 1.0 + 0.06 * (u - 0.5);
    for (sx, sy, p) in sprite.enumerate_pixels() {
        if p.0 == WALL {
            continue;
        }
        let q = p.0.map(|c| (f32::from(c) * gain).clamp(0.0, 255.0) as u8);
        img.put_pixel(x + sx, y + sy, Rgb(q));
    }
}

/// At least one row, and noise in 0..=64.
fn check_rows_and_noise(rows: usize, noise: f32) -> Result<(), PerceptionError> {
    if rows == 0 {
        return Err(PerceptionError::Spec(
            "a shelf needs at least one row".into(),
        ));
    }
    if !(0.0..=64.0).contains(&noise) {
        return Err(PerceptionError::Spec(format!(
            "noise {noise} outside 0..=64"
        )));
    }
    Ok(())
}

/// Crops `bbox` out of `img`, checking it lies inside.
pub fn crop(img: &RgbImage, bbox: &BBox, index: usize) -> Result<RgbImage, PerceptionError> {
    let inside = bbox.w > 0
        && bbox.h > 0
        && bbox.x.checked_add(bbox.w).is_some_and(|r| r <= img.width())
        && bbox
            .y
            .checked_add(bbox.h)
            .is_some_and(|b| b <= img.height());
    if !inside {
        return Err(PerceptionError::BadBox {
            index,
            x: bbox.x,
            y: bbox.y,
            w: bbox.w,
            h: bbox.h,
            width: img.width(),
            height: img.height(),
        });
    }
    Ok(image::imageops::crop_imm(img, bbox.x, bbox.y, bbox.w, bbox.h).to_image())
}

/// Lighting: a soft left-to-right gain and per-pixel Gaussian noise (row slices, so the loop is
/// cheap even in an unoptimised build).
fn light(img: &mut RgbImage, rng: &mut Pcg64, sigma: f32) {
    let width = img.width() as usize;
    let (g0, g1) = (
        0.96 + 0.04 * rng.random::<f32>(),
        0.96 + 0.04 * rng.random::<f32>(),
    );
    let gains: Vec<f32> = (0..width)
        .map(|x| {
            let t = x as f32 / width as f32;
            g0 * (1.0 - t) + g1 * t
        })
        .collect();
    let buf: &mut [u8] = img;
    for row in buf.chunks_exact_mut(width * 3) {
        for (px, gain) in row.chunks_exact_mut(3).zip(&gains) {
            let n = if sigma > 0.0 { sigma * gauss(rng) } else { 0.0 };
            for c in px.iter_mut() {
                *c = (f32::from(*c) * gain + n).round().clamp(0.0, 255.0) as u8;
            }
        }
    }
}
