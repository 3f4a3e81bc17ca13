//! The node registry and the tree builder (from BT.CPP v4 XML).
//!
//! May depend on: skills::bt (the nodes, the blackboard, the XML reader).

use super::xml::{self, TreeDef, XNode};
use super::{
    testing::Scripted, Blackboard, BtError, Clock, Delay, Fallback, ForceFailure, ForceSuccess,
    Inverter, Location, Node, NodeKind, NodeRef, Parallel, Param, Ports, ReactiveFallback,
    ReactiveSequence, Repeat, RetryUntilSuccessful, RunOnce, Sequence, SequenceWithMemory,
    Stateful, StatefulAction, Status, SubTree, SyncAction, Timeout, Tree,
};
use std::collections::BTreeMap;
use std::rc::Rc;
use std::time::Duration;

/// What a builder gets: the instance name, its ports (on the right blackboard scope) and its
/// already built children.
pub struct BuildArgs {
    /// Instance name (`name` attribute, else the ID).
    pub name: String,
    /// The node's ports.
    pub ports: Ports,
    /// The children, in order.
    pub children: Vec<NodeRef>,
}

impl BuildArgs {
    fn first_child(&mut self) -> Result<NodeRef, BtError> {
        if self.children.is_empty() {
            return Err(BtError::Logic(format!("`{}` needs a child", self.name)));
        }
        Ok(self.children.remove(0))
    }
}

/// Builds a node from its [`BuildArgs`].
pub type Builder = Rc<dyn Fn(BuildArgs) -> Result<Box<dyn Node>, BtError>>;

/// A registered node type: its kind (which fixes the number of children), its declared ports
/// (`None`: any attribute is accepted) and its builder.
#[derive(Clone)]
pub struct Registration {
    /// Leaf, decorator or control.
    pub kind: NodeKind,
    /// Declared port names; other attributes are rejected with their location.
    pub ports: Option<Vec<String>>,
    /// The builder.
    pub builder: Builder,
}

impl Registration {
    /// A registration.
    pub fn new(
        kind: NodeKind,
        ports: Option<&[&str]>,
        builder: impl Fn(BuildArgs) -> Result<Box<dyn Node>, BtError> + 'static,
    ) -> Self {
        Registration {
            kind,
            ports: ports.map(|p| p.iter().map(|s| s.to_string()).collect()),
            builder: Rc::new(builder),
        }
    }
}

/// The registry of node builders by name, the registered XML trees, and substitution rules.
///
/// ```
/// use shelfbot::skills::bt::{Factory, Blackboard, ManualClock, Status, NodeKind, Registration, testing::Scripted};
/// use std::rc::Rc;
/// let mut f = Factory::with_builtins();
/// f.register_condition("IsReady", &["flag"], |p| p.get::<bool>("flag"));
/// f.register_xml("t.xml", r#"<root BTCPP_format="4"><BehaviorTree ID="T">
///     <Fallback><IsReady flag="false"/><Pick/></Fallback></BehaviorTree></root>"#).unwrap_err();
/// // `Pick` is unknown; substitute a scripted node for it:
/// f.substitute("Pick", Registration::new(NodeKind::Action, None, |_| Ok(Box::new(Scripted::new([Status::Success])))));
/// f.register_xml("t.xml", r#"<root BTCPP_format="4"><BehaviorTree ID="T">
///     <Fallback><IsReady flag="false"/><Pick/></Fallback></BehaviorTree></root>"#).unwrap();
/// let mut t = f.create_tree("T", Blackboard::new(), Rc::new(ManualClock::default())).unwrap();
/// assert_eq!(t.tick_once().unwrap(), Status::Success);
/// ```
#[derive(Clone, Default)]
pub struct Factory {
    regs: BTreeMap<String, Registration>,
    subs: BTreeMap<String, Registration>,
    trees: BTreeMap<String, TreeDef>,
    main: Option<String>,
}

fn located(at: &Location, e: BtError) -> BtError {
    match e {
        e @ (BtError::Xml { .. } | BtError::Invalid { .. } | BtError::UnknownNode { .. }) => e,
        other => BtError::Invalid {
            at: at.clone(),
            message: other.to_string(),
        },
    }
}

/// A literal port is checked now (so load errors are located); a `{key}` port is read when
/// the node starts.
fn param<T: super::PortType>(ports: &Ports, port: &str) -> Result<Param<T>, BtError> {
    let raw = ports
        .raw(port)
        .ok_or_else(|| BtError::MissingPort(port.to_string()))?;
    if raw.trim().starts_with('{') {
        Ok(Param::port(ports.clone(), port))
    } else {
        ports.get::<T>(port).map(Param::Value)
    }
}

fn ms(ports: &Ports, port: &str) -> Result<Duration, BtError> {
    let v: u64 = ports.get(port)?;
    Ok(Duration::from_millis(v))
}

/// A stateful wait on the injected clock (`Sleep msec=".."`).
struct Sleep {
    until: Duration,
}

impl StatefulAction for Sleep {
    fn on_start(&mut self, ports: &Ports, now: Duration) -> Result<Status, BtError> {
        self.until = now.saturating_add(ms(ports, "msec")?);
        Ok(if now >= self.until {
            Status::Success
        } else {
            Status::Running
        })
    }
    fn on_running(&mut self, _ports: &Ports, now: Duration) -> Result<Status, BtError> {
        Ok(if now >= self.until {
            Status::Success
        } else {
            Status::Running
        })
    }
    fn on_halted(&mut self, _ports: &Ports) {}
}

impl Factory {
    /// An empty factory (no node types at all).
    pub fn new() -> Self {
        Self::default()
    }

    /// A factory with the built-in control nodes, decorators, `AlwaysSuccess`,
    /// `AlwaysFailure`, `SetBlackboard`, `Sleep` and [`Scripted`] (`script="R,R,S"`).
    pub fn with_builtins() -> Self {
        let mut f = Self::new();
        f.register_controls();
        f.register_decorators();
        f.register_leaves();
        f
    }

    /// The built-in control nodes: the sequences, the fallbacks, `Parallel`.
    fn register_controls(&mut self) {
        let f = self;
        let ctl = |f: &mut Factory, id: &str, make: fn(Vec<NodeRef>) -> Box<dyn Node>| {
            f.register(
                id,
                Registration::new(NodeKind::Control, Some(&[]), move |a| Ok(make(a.children))),
            );
        };
        ctl(f, "Sequence", |c| Box::new(Sequence::new(c)));
        ctl(f, "SequenceWithMemory", |c| {
            Box::new(SequenceWithMemory::new(c))
        });
        ctl(f, "ReactiveSequence", |c| {
            Box::new(ReactiveSequence::new(c))
        });
        ctl(f, "Fallback", |c| Box::new(Fallback::new(c)));
        ctl(f, "ReactiveFallback", |c| {
            Box::new(ReactiveFallback::new(c))
        });
        f.register(
            "Parallel",
            Registration::new(
                NodeKind::Control,
                Some(&["success_count", "failure_count"]),
                |a| {
                    let s = a.ports.get_or("success_count", -1i64)?;
                    let fl = a.ports.get_or("failure_count", 1i64)?;
                    Ok(Box::new(Parallel::new(a.children, s, fl)))
                },
            ),
        );
    }

    /// The built-in decorators.
    fn register_decorators(&mut self) {
        let f = self;
        let dec = |f: &mut Factory, id: &str, make: fn(NodeRef) -> Box<dyn Node>| {
            f.register(
                id,
                Registration::new(NodeKind::Decorator, Some(&[]), move |mut a| {
                    Ok(make(a.first_child()?))
                }),
            );
        };
        dec(f, "Inverter", |c| Box::new(Inverter::new(c)));
        dec(f, "ForceSuccess", |c| Box::new(ForceSuccess::new(c)));
        dec(f, "ForceFailure", |c| Box::new(ForceFailure::new(c)));
        f.register(
            "RetryUntilSuccessful",
            Registration::new(NodeKind::Decorator, Some(&["num_attempts"]), |mut a| {
                let n = param::<i64>(&a.ports, "num_attempts")?;
                Ok(Box::new(RetryUntilSuccessful::new(a.first_child()?, n)))
            }),
        );
        f.register(
            "Repeat",
            Registration::new(NodeKind::Decorator, Some(&["num_cycles"]), |mut a| {
                let n = param::<i64>(&a.ports, "num_cycles")?;
                Ok(Box::new(Repeat::new(a.first_child()?, n)))
            }),
        );
        f.register(
            "Timeout",
            Registration::new(NodeKind::Decorator, Some(&["msec"]), |mut a| {
                let d = param::<Duration>(&a.ports, "msec")?;
                Ok(Box::new(Timeout::new(a.first_child()?, d)))
            }),
        );
        f.register(
            "Delay",
            Registration::new(NodeKind::Decorator, Some(&["delay_msec"]), |mut a| {
                let d = param::<Duration>(&a.ports, "delay_msec")?;
                Ok(Box::new(Delay::new(a.first_child()?, d)))
            }),
        );
        f.register(
            "RunOnce",
            Registration::new(NodeKind::Decorator, Some(&["then_skip"]), |mut a| {
                let skip = a.ports.get_or("then_skip", true)?;
                Ok(Box::new(RunOnce::new(a.first_child()?, skip)))
            }),
        );
    }

    /// The built-in leaves: `AlwaysSuccess`, `AlwaysFailure`, `SetBlackboard`, `Sleep`,
    /// `Scripted`.
    fn register_leaves(&mut self) {
        let f = self;
        f.register_sync_action("AlwaysSuccess", &[], |_| Ok(Status::Success));
        f.register_sync_action("AlwaysFailure", &[], |_| Ok(Status::Failure));
        f.register_sync_action("SetBlackboard", &["value", "output_key"], |p| {
            let key = p
                .raw("output_key")
                .ok_or_else(|| BtError::MissingPort("output_key".into()))?;
            let key = key
                .trim()
                .trim_start_matches('{')
                .trim_end_matches('}')
                .to_string();
            let value: String = p.get("value")?;
            p.blackboard().set_text(&key, &value);
            Ok(Status::Success)
        });
        f.register_stateful("Sleep", &["msec"], |_| {
            Ok(Sleep {
                until: Duration::ZERO,
            })
        });
        f.register(
            "Scripted",
            Registration::new(NodeKind::Action, Some(&["script"]), |a| {
                let text: String = a.ports.get_or("script", String::from("S"))?;
                let script = Scripted::parse_script(&text).map_err(|reason| BtError::BadPort {
                    port: "script".into(),
                    value: text.clone(),
                    ty: "status script",
                    reason,
                })?;
                Ok(Box::new(Scripted::new(script)))
            }),
        );
    }

    /// Registers (or replaces) a node type.
    pub fn register(&mut self, id: &str, reg: Registration) {
        self.regs.insert(id.to_string(), reg);
    }

    /// Whether `id` is registered.
    pub fn is_registered(&self, id: &str) -> bool {
        self.regs.contains_key(id)
    }

    /// Registers a stateful (asynchronous) action built by `make` for each instance.
    pub fn register_stateful<A: StatefulAction + 'static>(
        &mut self,
        id: &str,
        ports: &[&str],
        make: impl Fn(&Ports) -> Result<A, BtError> + 'static,
    ) {
        self.register(
            id,
            Registration::new(NodeKind::Action, Some(ports), move |a| {
                let action = make(&a.ports)?;
                Ok(Box::new(Stateful::new(action, a.ports)))
            }),
        );
    }

    /// Registers a synchronous action; `f` is shared by all instances.
    pub fn register_sync_action(
        &mut self,
        id: &str,
        ports: &[&str],
        f: impl Fn(&Ports) -> Result<Status, BtError> + 'static,
    ) {
        let f = Rc::new(f);
        self.register(
            id,
            Registration::new(NodeKind::SyncAction, Some(ports), move |a| {
                let f = f.clone();
                Ok(Box::new(SyncAction::new(a.ports, move |p| f(p))))
            }),
        );
    }

    /// Registers a condition; `f` is shared by all instances.
    pub fn register_condition(
        &mut self,
        id: &str,
        ports: &[&str],
        f: impl Fn(&Ports) -> Result<bool, BtError> + 'static,
    ) {
        let f = Rc::new(f);
        self.register(
            id,
            Registration::new(NodeKind::Condition, Some(ports), move |a| {
                let f = f.clone();
                Ok(Box::new(super::Condition::new(a.ports, move |p| f(p))))
            }),
        );
    }

    /// Builds nodes whose instance name or ID is `name_or_id` with `reg` instead (BT.CPP
    /// substitution rules: fault injection, test doubles). A name match wins over an ID match.
    pub fn substitute(&mut self, name_or_id: &str, reg: Registration) {
        self.subs.insert(name_or_id.to_string(), reg);
    }

    /// Removes all substitution rules.
    pub fn clear_substitutions(&mut self) {
        self.subs.clear();
    }

    /// Parses BT.CPP v4 XML and registers its trees. Nothing is registered on error; every
    /// tree is built once (with a scratch blackboard) so unknown nodes, bad ports and wrong
    /// child counts are reported here, with their location.
    pub fn register_xml(&mut self, source: &str, text: &str) -> Result<(), BtError> {
        let file = xml::parse(source, text)?;
        let mut next = self.clone();
        for t in &file.trees {
            if next.trees.contains_key(&t.id) {
                return Err(BtError::Invalid {
                    at: t.at.clone(),
                    message: format!("tree `{}` is already registered", t.id),
                });
            }
            next.trees.insert(t.id.clone(), t.clone());
        }
        for t in &file.trees {
            let mut uid = 0;
            next.build_tree_root(&t.id, &Blackboard::new(), "", &mut uid, &mut Vec::new())?;
        }
        if let Some(m) = &file.main {
            if !next.trees.contains_key(m) {
                return Err(BtError::UnknownTree(m.clone()));
            }
            next.main = Some(m.clone());
        }
        *self = next;
        Ok(())
    }

    /// Registers several XML files (`(source, text)`) whose trees may use each other's
    /// subtrees, in whatever order they resolve: every file that fails once the others are in
    /// gives its error, with its index in `files` (in file order); the files that load stay
    /// registered.
    ///
    /// ```
    /// use shelfbot::skills::bt::Factory;
    /// let mut f = Factory::with_builtins();
    /// let uses = r#"<root BTCPP_format="4"><BehaviorTree ID="a"><SubTree ID="b"/></BehaviorTree></root>"#;
    /// let used = r#"<root BTCPP_format="4"><BehaviorTree ID="b"><AlwaysSuccess/></BehaviorTree></root>"#;
    /// assert!(f.register_xml_files(&[("a.xml", uses), ("b.xml", used)]).is_empty());
    /// assert_eq!(f.tree_ids(), ["a", "b"]);
    /// ```
    pub fn register_xml_files(&mut self, files: &[(&str, &str)]) -> Vec<(usize, BtError)> {
        let mut left: Vec<usize> = (0..files.len()).collect();
        loop {
            let before = left.len();
            let mut errors = Vec::new();
            left.retain(|&i| match self.register_xml(files[i].0, files[i].1) {
                Ok(()) => false,
                Err(e) => {
                    errors.push((i, e));
                    true
                }
            });
            if left.is_empty() || left.len() == before {
                return errors;
            }
        }
    }

    /// The IDs of the registered trees, sorted.
    pub fn tree_ids(&self) -> Vec<String> {
        self.trees.keys().cloned().collect()
    }

    /// Builds tree `id` over `blackboard`, timed by `clock`.
    pub fn create_tree(
        &self,
        id: &str,
        blackboard: Blackboard,
        clock: Rc<dyn Clock>,
    ) -> Result<Tree, BtError> {
        let mut uid = 0;
        let root = self.build_tree_root(id, &blackboard, "", &mut uid, &mut Vec::new())?;
        Ok(Tree::with_blackboard(root, clock, blackboard))
    }

    /// Builds the main tree: `main_tree_to_execute`, or the only registered tree.
    pub fn create_main_tree(
        &self,
        blackboard: Blackboard,
        clock: Rc<dyn Clock>,
    ) -> Result<Tree, BtError> {
        let id = match (&self.main, self.trees.len()) {
            (Some(m), _) => m.clone(),
            (None, 1) => self.trees.keys().next().cloned().unwrap_or_default(),
            _ => {
                return Err(BtError::UnknownTree(
                    "(no main_tree_to_execute and more than one tree)".into(),
                ))
            }
        };
        self.create_tree(&id, blackboard, clock)
    }

    fn build_tree_root(
        &self,
        id: &str,
        bb: &Blackboard,
        prefix: &str,
        uid: &mut usize,
        stack: &mut Vec<String>,
    ) -> Result<NodeRef, BtError> {
        let def = self
            .trees
            .get(id)
            .ok_or_else(|| BtError::UnknownTree(id.to_string()))?;
        if stack.iter().any(|s| s == id) {
            return Err(BtError::Invalid {
                at: def.at.clone(),
                message: format!(
                    "tree `{id}` includes itself ({} -> {id})",
                    stack.join(" -> ")
                ),
            });
        }
        stack.push(id.to_string());
        let path = if prefix.is_empty() {
            id.to_string()
        } else {
            prefix.to_string()
        };
        let r = self.build_node(&def.root, bb, &path, uid, stack);
        stack.pop();
        r
    }

    fn build_node(
        &self,
        x: &XNode,
        bb: &Blackboard,
        parent_path: &str,
        uid: &mut usize,
        stack: &mut Vec<String>,
    ) -> Result<NodeRef, BtError> {
        let generic = matches!(
            x.tag.as_str(),
            "Action" | "Condition" | "Control" | "Decorator"
        );
        let id = if generic || x.tag == "SubTree" {
            match x.attr("ID") {
                Some(id) => id.to_string(),
                None => {
                    return Err(BtError::Invalid {
                        at: x.at.clone(),
                        message: format!("<{}> needs an ID attribute", x.tag),
                    })
                }
            }
        } else {
            x.tag.clone()
        };
        let name = x.attr("name").unwrap_or(&id).to_string();
        let path = format!("{parent_path}/{name}");
        let my_uid = *uid;
        *uid += 1;

        if x.tag == "SubTree" {
            return self.build_subtree(x, &id, &name, &path, my_uid, bb, uid, stack);
        }

        let reg = self
            .subs
            .get(&name)
            .or_else(|| self.subs.get(&id))
            .or_else(|| self.regs.get(&id))
            .ok_or_else(|| BtError::UnknownNode {
                at: x.at.clone(),
                id: id.clone(),
            })?;
        let substituted = self.subs.contains_key(&name) || self.subs.contains_key(&id);

        let (raw, skip_if) = attributes(x, &id, generic, reg, substituted)?;
        let n = x.children.len();
        check_children(x, &id, reg.kind, substituted)?;
        let mut children = Vec::with_capacity(n);
        if !(substituted && reg.kind.is_leaf()) {
            for c in &x.children {
                children.push(self.build_node(c, bb, &path, uid, stack)?);
            }
        }
        let ports = Ports::new(raw, bb.clone());
        let node = (reg.builder)(BuildArgs {
            name: name.clone(),
            ports: ports.clone(),
            children,
        })
        .map_err(|e| located(&x.at, e))?;
        let nr = NodeRef::new(my_uid, &name, &id, &path, node);
        if let Some(s) = skip_if {
            nr.set_skip_if(ports, s);
        }
        Ok(nr)
    }

    #[allow(clippy::too_many_arguments)]
    fn build_subtree(
        &self,
        x: &XNode,
        id: &str,
        name: &str,
        path: &str,
        my_uid: usize,
        bb: &Blackboard,
        uid: &mut usize,
        stack: &mut Vec<String>,
    ) -> Result<NodeRef, BtError> {
        if !x.children.is_empty() {
            return Err(BtError::Invalid {
                at: x.at.clone(),
                message: format!("<SubTree ID=\"{id}\"> takes no children"),
            });
        }
        if !self.trees.contains_key(id) {
            return Err(BtError::Invalid {
                at: x.at.clone(),
                message: format!("unknown tree `{id}` in <SubTree>"),
            });
        }
        let mut remap = BTreeMap::new();
        let mut literals = Vec::new();
        let mut autoremap = false;
        for (k, v, at) in &x.attrs {
            match k.as_str() {
                "ID" | "name" => {}
                "_autoremap" => {
                    autoremap = bool::from_port_str_located(v, at)?;
                }
                k if k.starts_with('_') => {
                    return Err(BtError::Invalid {
                        at: at.clone(),
                        message: format!("unsupported attribute `{k}` on <SubTree>"),
                    })
                }
                k => {
                    let t = v.trim();
                    match t.strip_prefix('{').and_then(|s| s.strip_suffix('}')) {
                        Some("=") => {
                            remap.insert(k.to_string(), k.to_string());
                        }
                        Some(parent_key) => {
                            remap.insert(k.to_string(), parent_key.to_string());
                        }
                        None => literals.push((k.to_string(), v.clone())),
                    }
                }
            }
        }
        let child_bb = bb.child(remap, autoremap);
        for (k, v) in literals {
            child_bb.set_text(&k, &v);
        }
        let root = self
            .build_tree_root(id, &child_bb, path, uid, stack)
            .map_err(|e| match e {
                BtError::UnknownTree(t) => BtError::Invalid {
                    at: x.at.clone(),
                    message: format!("unknown tree `{t}`"),
                },
                other => other,
            })?;
        Ok(NodeRef::new(
            my_uid,
            name,
            "SubTree",
            path,
            Box::new(SubTree::new(id, root)),
        ))
    }
}

trait LocatedBool {
    fn from_port_str_located(v: &str, at: &Location) -> Result<bool, BtError>;
}

impl LocatedBool for bool {
    fn from_port_str_located(v: &str, at: &Location) -> Result<bool, BtError> {
        <bool as super::PortType>::from_port_str(v).map_err(|m| BtError::Invalid {
            at: at.clone(),
            message: format!("_autoremap: {m}"),
        })
    }
}

/// A node's ports from its XML attributes (`name`, a generic node's `ID` and `_skipIf` aside),
/// each checked against the declared ports (unless the node is substituted), and its
/// `_skipIf` condition.
fn attributes(
    x: &XNode,
    id: &str,
    generic: bool,
    reg: &Registration,
    substituted: bool,
) -> Result<(BTreeMap<String, String>, Option<String>), BtError> {
    let mut raw = BTreeMap::new();
    let mut skip_if = None;
    for (k, v, at) in &x.attrs {
        match k.as_str() {
            "name" => {}
            "ID" if generic => {}
            "_skipIf" => skip_if = Some(v.clone()),
            k if k.starts_with('_') => {
                return Err(BtError::Invalid {
                    at: at.clone(),
                    message: format!("unsupported attribute `{k}` (only `_skipIf`)"),
                })
            }
            k => {
                if let (Some(ports), false) = (&reg.ports, substituted)
                    && !ports.iter().any(|p| p == k)
                {
                    return Err(BtError::Invalid {
                        at: at.clone(),
                        message: format!(
                            "`{id}` has no port `{k}` (ports: {})",
                            if ports.is_empty() {
                                "none".to_string()
                            } else {
                                ports.join(", ")
                            }
                        ),
                    });
                }
                raw.insert(k.to_string(), v.clone());
            }
        }
    }
    Ok((raw, skip_if))
}

/// The number of children must fit the node's kind (a substituted leaf keeps the children
/// of what it stands in for).
fn check_children(x: &XNode, id: &str, kind: NodeKind, substituted: bool) -> Result<(), BtError> {
    let n = x.children.len();
    let ok = match kind {
        NodeKind::Action | NodeKind::SyncAction | NodeKind::Condition => n == 0 || substituted,
        NodeKind::Decorator => n == 1,
        NodeKind::Control => n >= 1,
        NodeKind::SubTree => n == 0,
    };
    if ok {
        return Ok(());
    }
    let want = match kind {
        NodeKind::Decorator => "exactly one child",
        NodeKind::Control => "at least one child",
        _ => "no children",
    };
    Err(BtError::Invalid {
        at: x.at.clone(),
        message: format!("`{id}` takes {want}, found {n}"),
    })
}
