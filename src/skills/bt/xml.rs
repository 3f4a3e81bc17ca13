//! BehaviorTree.CPP v4 XML, read into an owned, located form.
//!
//! May depend on: skills::bt (errors, locations).

use super::{BtError, Location};

/// One XML element: tag, attributes (with the location of each) and element children.
#[derive(Debug, Clone)]
pub(crate) struct XNode {
    pub tag: String,
    pub attrs: Vec<(String, String, Location)>,
    pub children: Vec<XNode>,
    pub at: Location,
}

impl XNode {
    pub fn attr(&self, name: &str) -> Option<&str> {
        self.attrs
            .iter()
            .find(|(k, _, _)| k == name)
            .map(|(_, v, _)| v.as_str())
    }
}

/// A `<BehaviorTree ID=..>` definition.
#[derive(Debug, Clone)]
pub(crate) struct TreeDef {
    pub id: String,
    pub root: XNode,
    pub at: Location,
}

/// A parsed file: its trees and its `main_tree_to_execute`.
#[derive(Debug)]
pub(crate) struct XmlFile {
    pub trees: Vec<TreeDef>,
    pub main: Option<String>,
}

fn loc(doc: &roxmltree::Document<'_>, source: &str, pos: usize) -> Location {
    let p = doc.text_pos_at(pos);
    Location {
        source: source.to_string(),
        line: p.row,
        column: p.col,
    }
}

fn invalid(at: Location, message: impl Into<String>) -> BtError {
    BtError::Invalid {
        at,
        message: message.into(),
    }
}

fn convert(doc: &roxmltree::Document<'_>, source: &str, n: roxmltree::Node<'_, '_>) -> XNode {
    let attrs = n
        .attributes()
        .map(|a| {
            (
                a.name().to_string(),
                a.value().to_string(),
                loc(doc, source, a.range().start),
            )
        })
        .collect();
    XNode {
        tag: n.tag_name().name().to_string(),
        attrs,
        children: n
            .children()
            .filter(|c| c.is_element())
            .map(|c| convert(doc, source, c))
            .collect(),
        at: loc(doc, source, n.range().start),
    }
}

/// Parses BT.CPP v4 XML text. Errors carry `source:line:column`.
pub(crate) fn parse(source: &str, text: &str) -> Result<XmlFile, BtError> {
    let doc = roxmltree::Document::parse(text).map_err(|e| {
        let p = e.pos();
        BtError::Xml {
            at: Location {
                source: source.to_string(),
                line: p.row,
                column: p.col,
            },
            message: e.to_string(),
        }
    })?;
    let root = doc.root_element();
    let root_at = loc(&doc, source, root.range().start);
    check_root(root, &root_at)?;
    let mut trees = Vec::new();
    let bt_count = root
        .children()
        .filter(|c| c.is_element() && c.tag_name().name() == "BehaviorTree")
        .count();
    for child in root.children() {
        if child.is_text() {
            if let Some(t) = child.text()
                && !t.trim().is_empty()
            {
                return Err(invalid(
                    loc(&doc, source, child.range().start),
                    "unexpected text in <root>",
                ));
            }
            continue;
        }
        if !child.is_element() {
            continue;
        }
        let at = loc(&doc, source, child.range().start);
        match child.tag_name().name() {
            "BehaviorTree" => {
                let def = tree_def(&doc, source, child, at, bt_count == 1)?;
                if trees.iter().any(|t: &TreeDef| t.id == def.id) {
                    return Err(invalid(
                        def.at,
                        format!("tree `{}` is defined twice", def.id),
                    ));
                }
                trees.push(def);
            }
            "TreeNodesModel" => {}
            "include" => {
                return Err(invalid(
                    at,
                    "<include> is not supported; register each file with the factory",
                ))
            }
            other => {
                return Err(invalid(
                    at,
                    format!("unexpected <{other}> in <root> (expected <BehaviorTree>)"),
                ))
            }
        }
    }
    if trees.is_empty() {
        return Err(invalid(root_at, "no <BehaviorTree> in the document"));
    }
    Ok(XmlFile {
        trees,
        main: root.attribute("main_tree_to_execute").map(str::to_string),
    })
}

/// The document element must be `<root BTCPP_format="4">`.
fn check_root(root: roxmltree::Node<'_, '_>, root_at: &Location) -> Result<(), BtError> {
    if root.tag_name().name() != "root" {
        return Err(invalid(
            root_at.clone(),
            format!(
                "the document element must be <root>, found <{}>",
                root.tag_name().name()
            ),
        ));
    }
    match root.attribute("BTCPP_format") {
        Some("4") => Ok(()),
        Some(other) => Err(invalid(
            root_at.clone(),
            format!("BTCPP_format=\"{other}\" is not supported (only \"4\")"),
        )),
        None => Err(invalid(
            root_at.clone(),
            "<root> needs BTCPP_format=\"4\" (only BehaviorTree.CPP v4 XML is read)",
        )),
    }
}

/// One `<BehaviorTree>` at `at`: its ID (`MainTree` when it is the only one and has none) and
/// its one root node.
fn tree_def(
    doc: &roxmltree::Document<'_>,
    source: &str,
    child: roxmltree::Node<'_, '_>,
    at: Location,
    only: bool,
) -> Result<TreeDef, BtError> {
    let id = match child.attribute("ID") {
        Some(id) if !id.trim().is_empty() => id.to_string(),
        _ if only => "MainTree".to_string(),
        _ => return Err(invalid(at, "<BehaviorTree> needs an ID attribute")),
    };
    let elems: Vec<_> = child.children().filter(|c| c.is_element()).collect();
    if elems.len() != 1 {
        return Err(invalid(
            at,
            format!(
                "<BehaviorTree ID=\"{id}\"> must have exactly one root node, found {}",
                elems.len()
            ),
        ));
    }
    Ok(TreeDef {
        id,
        root: convert(doc, source, elems[0]),
        at,
    })
}
