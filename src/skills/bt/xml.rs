//! BehaviorTree.CPP v4 XML, read into an owned, located form.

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
    if root.tag_name().name() != "root" {
        return Err(invalid(
            root_at,
            format!(
                "the document element must be <root>, found <{}>",
                root.tag_name().name()
            ),
        ));
    }
    match root.attribute("BTCPP_format") {
        Some("4") => {}
        Some(other) => {
            return Err(invalid(
                root_at,
                format!("BTCPP_format=\"{other}\" is not supported (only \"4\")"),
            ))
        }
        None => {
            return Err(invalid(
                root_at,
                "<root> needs BTCPP_format=\"4\" (only BehaviorTree.CPP v4 XML is read)",
            ))
        }
    }
    let mut trees = Vec::new();
    let bt_count = root
        .children()
        .filter(|c| c.is_element() && c.tag_name().name() == "BehaviorTree")
        .count();
    for child in root.children() {
        if child.is_text() {
            if let Some(t) = child.text() {
                if !t.trim().is_empty() {
                    return Err(invalid(
                        loc(&doc, source, child.range().start),
                        "unexpected text in <root>",
                    ));
                }
            }
            continue;
        }
        if !child.is_element() {
            continue;
        }
        let at = loc(&doc, source, child.range().start);
        match child.tag_name().name() {
            "BehaviorTree" => {
                let id = match child.attribute("ID") {
                    Some(id) if !id.trim().is_empty() => id.to_string(),
                    _ if bt_count == 1 => "MainTree".to_string(),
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
                if trees.iter().any(|t: &TreeDef| t.id == id) {
                    return Err(invalid(at, format!("tree `{id}` is defined twice")));
                }
                trees.push(TreeDef {
                    id,
                    root: convert(&doc, source, elems[0]),
                    at,
                });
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
