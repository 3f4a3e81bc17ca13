//! Pascal VOC box annotations: one XML file per image (`<size>`, `<object><name>` and
//! `<bndbox>` xmin ymin xmax ymax, 1-based inclusive pixels), and a data folder in the
//! Freiburg layout (`annotations/<class>/<NAME>.xml` next to `images/<class>/<NAME>.jpg`) or
//! the VOC one (`Annotations/*.xml`, `JPEGImages/*.jpg`).
//!
//! Errors name the file and the line and column of the offending element.
//!
//! May depend on: (inside perception) error, shelf; external crates roxmltree.

use std::path::{Path, PathBuf};

use super::error::PerceptionError;
use super::shelf::BBox;

/// One annotated object.
#[derive(Debug, Clone, PartialEq)]
pub struct VocObject {
    /// `<name>` (the product class).
    pub class: String,
    /// The box in 0-based pixels, clipped to the image.
    pub bbox: BBox,
}

/// One annotation file.
#[derive(Debug, Clone, PartialEq)]
pub struct VocAnnotation {
    /// `<filename>` (may be empty).
    pub filename: String,
    /// `<size><width>` (0 when absent).
    pub width: u32,
    /// `<size><height>` (0 when absent).
    pub height: u32,
    /// The objects, in file order.
    pub objects: Vec<VocObject>,
}

/// An image of a data folder with its annotation.
#[derive(Debug, Clone, PartialEq)]
pub struct VocImage {
    /// The image file.
    pub image: PathBuf,
    /// The annotation file.
    pub annotation: PathBuf,
    /// The image's class: its folder under `annotations/` in the Freiburg layout, else the
    /// first object's class (`""` without objects).
    pub class: String,
    /// The parsed annotation.
    pub voc: VocAnnotation,
}

fn located(
    origin: &Path,
    doc: &roxmltree::Document<'_>,
    node: roxmltree::Node<'_, '_>,
    what: &str,
) -> PerceptionError {
    let pos = doc.text_pos_at(node.range().start);
    PerceptionError::Dataset(format!(
        "{}:{}:{}: {what}",
        origin.display(),
        pos.row,
        pos.col
    ))
}

fn child<'a, 'i>(node: roxmltree::Node<'a, 'i>, name: &str) -> Option<roxmltree::Node<'a, 'i>> {
    node.children().find(|c| c.has_tag_name(name))
}

fn text_of<'a>(node: roxmltree::Node<'a, '_>) -> &'a str {
    node.text().unwrap_or("").trim()
}

/// A non-negative number (VOC files sometimes write `12.0`).
fn number(
    origin: &Path,
    doc: &roxmltree::Document<'_>,
    parent: roxmltree::Node<'_, '_>,
    name: &str,
) -> Result<u32, PerceptionError> {
    let node = child(parent, name).ok_or_else(|| {
        located(
            origin,
            doc,
            parent,
            &format!("<{}> without <{name}>", parent.tag_name().name()),
        )
    })?;
    let t = text_of(node);
    match t.parse::<f64>() {
        Ok(v) if v.is_finite() && (0.0..=1e6).contains(&v) => Ok(v.round() as u32),
        _ => Err(located(
            origin,
            doc,
            node,
            &format!("<{name}> is `{t}`, not a pixel coordinate"),
        )),
    }
}

/// Parses one VOC annotation; `origin` names the file in errors.
///
/// ```
/// use shelfbot::perception::voc::parse_voc;
/// let xml = "<annotation><filename>a.jpg</filename><size><width>224</width><height>224</height></size>\
///     <object><name>jam</name><bndbox><xmin>1</xmin><ymin>11</ymin><xmax>100</xmax><ymax>224</ymax></bndbox></object>\
///     </annotation>";
/// let a = parse_voc(xml, "a.xml".as_ref()).unwrap();
/// assert_eq!(a.objects[0].class, "jam");
/// assert_eq!((a.objects[0].bbox.x, a.objects[0].bbox.y, a.objects[0].bbox.w, a.objects[0].bbox.h), (0, 10, 100, 214));
/// let e = parse_voc("<annotation><object><name>x</name></object></annotation>", "b.xml".as_ref()).unwrap_err();
/// assert!(e.to_string().contains("b.xml:1:"), "{e}");
/// ```
pub fn parse_voc(text: &str, origin: &Path) -> Result<VocAnnotation, PerceptionError> {
    let doc = roxmltree::Document::parse(text).map_err(|e| {
        let p = e.pos();
        PerceptionError::Dataset(format!(
            "{}:{}:{}: not XML: {e}",
            origin.display(),
            p.row,
            p.col
        ))
    })?;
    let root = doc.root_element();
    if !root.has_tag_name("annotation") {
        return Err(located(
            origin,
            &doc,
            root,
            &format!(
                "root element <{}>, expected <annotation>",
                root.tag_name().name()
            ),
        ));
    }
    let filename = child(root, "filename")
        .map(text_of)
        .unwrap_or("")
        .to_string();
    let (width, height) = match child(root, "size") {
        Some(s) => (
            number(origin, &doc, s, "width")?,
            number(origin, &doc, s, "height")?,
        ),
        None => (0, 0),
    };
    let mut objects = Vec::new();
    for obj in root.children().filter(|c| c.has_tag_name("object")) {
        let class = child(obj, "name").map(text_of).unwrap_or("").to_string();
        let bb = child(obj, "bndbox")
            .ok_or_else(|| located(origin, &doc, obj, "<object> without <bndbox>"))?;
        let [x0, y0, x1, y1] = [
            number(origin, &doc, bb, "xmin")?,
            number(origin, &doc, bb, "ymin")?,
            number(origin, &doc, bb, "xmax")?,
            number(origin, &doc, bb, "ymax")?,
        ];
        if x1 < x0 || y1 < y0 {
            return Err(located(
                origin,
                &doc,
                bb,
                &format!("box ({x0},{y0})-({x1},{y1}) has max below min"),
            ));
        }
        // 1-based inclusive corners to a 0-based box, clipped to the image when its size is known
        let (x, y) = (x0.saturating_sub(1), y0.saturating_sub(1));
        let mut w = x1 - x + u32::from(x0 == 0);
        let mut h = y1 - y + u32::from(y0 == 0);
        if width > 0 {
            w = w.min(width.saturating_sub(x));
        }
        if height > 0 {
            h = h.min(height.saturating_sub(y));
        }
        if w == 0 || h == 0 {
            continue;
        }
        objects.push(VocObject {
            class,
            bbox: BBox { x, y, w, h },
        });
    }
    Ok(VocAnnotation {
        filename,
        width,
        height,
        objects,
    })
}

fn xml_files(dir: &Path, out: &mut Vec<PathBuf>) -> Result<(), PerceptionError> {
    let entries = std::fs::read_dir(dir).map_err(|e| PerceptionError::io(dir, e))?;
    for e in entries {
        let p = e.map_err(|e| PerceptionError::io(dir, e))?.path();
        if p.is_dir() {
            xml_files(&p, out)?;
        } else if p.extension().is_some_and(|x| x == "xml") {
            out.push(p);
        }
    }
    Ok(())
}

/// Every annotated image of a data folder (Freiburg layout `annotations/` + `images/`, or VOC
/// `Annotations/` + `JPEGImages/`), sorted by annotation path. An annotation whose image is
/// missing is an error naming both.
///
/// ```no_run
/// let images = shelfbot::perception::voc::load_voc_dir("../shared/data/freiburg-boxes".as_ref())?;
/// assert!(images.iter().all(|i| !i.voc.objects.is_empty()));
/// # Ok::<(), shelfbot::perception::PerceptionError>(())
/// ```
pub fn load_voc_dir(dir: &Path) -> Result<Vec<VocImage>, PerceptionError> {
    let (ann, img) = if dir.join("annotations").is_dir() {
        (dir.join("annotations"), dir.join("images"))
    } else if dir.join("Annotations").is_dir() {
        (dir.join("Annotations"), dir.join("JPEGImages"))
    } else {
        return Err(PerceptionError::Dataset(format!(
            "{}: no annotations/ (or Annotations/) folder of Pascal VOC files",
            dir.display()
        )));
    };
    let mut files = Vec::new();
    xml_files(&ann, &mut files)?;
    files.sort();
    let mut out = Vec::with_capacity(files.len());
    for f in files {
        let text = std::fs::read_to_string(&f).map_err(|e| PerceptionError::io(&f, e))?;
        let voc = parse_voc(&text, &f)?;
        let rel = f.strip_prefix(&ann).unwrap_or(&f);
        let sub = rel.parent().unwrap_or(Path::new(""));
        let stem = f.file_stem().unwrap_or_default();
        let named = (!voc.filename.is_empty()).then(|| img.join(sub).join(&voc.filename));
        let image = named
            .filter(|p| p.is_file())
            .or_else(|| {
                ["jpg", "jpeg", "png", "JPG", "PNG"]
                    .iter()
                    .map(|x| img.join(sub).join(stem).with_extension(x))
                    .find(|p| p.is_file())
            })
            .ok_or_else(|| {
                PerceptionError::Dataset(format!(
                    "{}: no image for it under {}",
                    f.display(),
                    img.join(sub).display()
                ))
            })?;
        let class = match sub.components().next() {
            Some(c) => c.as_os_str().to_string_lossy().into_owned(),
            None => voc
                .objects
                .first()
                .map(|o| o.class.clone())
                .unwrap_or_default(),
        };
        out.push(VocImage {
            image,
            annotation: f,
            class,
            voc,
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn bad_numbers_and_boxes_are_located() {
        let xml = "<annotation>\n<object><name>a</name><bndbox>\n<xmin>zz</xmin><ymin>1</ymin><xmax>3</xmax><ymax>4</ymax></bndbox></object></annotation>";
        let e = parse_voc(xml, Path::new("f.xml")).unwrap_err().to_string();
        assert!(e.contains("f.xml:3:1") && e.contains("zz"), "{e}");
        let xml = "<annotation><object><name>a</name><bndbox><xmin>9</xmin><ymin>1</ymin><xmax>3</xmax><ymax>4</ymax></bndbox></object></annotation>";
        let e = parse_voc(xml, Path::new("f.xml")).unwrap_err().to_string();
        assert!(e.contains("max below min"), "{e}");
        let e = parse_voc("<svg/>", Path::new("f.xml"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("expected <annotation>"), "{e}");
        let e = parse_voc("<annotation>", Path::new("f.xml"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("not XML"), "{e}");
    }

    #[test]
    fn boxes_are_clipped_to_the_image() {
        let xml = "<annotation><size><width>50</width><height>40</height></size><object><name>a</name><bndbox><xmin>0</xmin><ymin>0</ymin><xmax>80</xmax><ymax>40</ymax></bndbox></object></annotation>";
        let a = parse_voc(xml, Path::new("f.xml")).unwrap();
        assert_eq!(
            a.objects[0].bbox,
            BBox {
                x: 0,
                y: 0,
                w: 50,
                h: 40
            }
        );
    }

    proptest! {
        #[test]
        fn any_text_parses_or_errors_without_panic(s in ".{0,200}") {
            let _ = parse_voc(&s, Path::new("p.xml"));
        }

        #[test]
        fn boxes_round_trip(x0 in 1u32..500, y0 in 1u32..500, w in 1u32..300, h in 1u32..300) {
            let xml = format!(
                "<annotation><object><name>p</name><bndbox><xmin>{x0}</xmin><ymin>{y0}</ymin>\
                 <xmax>{}</xmax><ymax>{}</ymax></bndbox></object></annotation>",
                x0 + w - 1, y0 + h - 1
            );
            let a = parse_voc(&xml, Path::new("p.xml")).unwrap();
            prop_assert_eq!(a.objects[0].bbox, BBox { x: x0 - 1, y: y0 - 1, w, h });
        }
    }
}
