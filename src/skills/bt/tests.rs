//! Engine tests: child states after each tick, halt-before-start (BT.CPP #1031), XML.

use super::testing::{ScriptHandle, Scripted, Trace};
use super::*;
use std::rc::Rc;
use std::time::Duration;

use NodeState::{Failure as F, Idle as I, Running as R, Success as S};

struct Kit {
    uid: usize,
}

impl Kit {
    fn new() -> Self {
        Kit { uid: 1 }
    }
    fn node(&mut self, name: &str, n: impl Node + 'static) -> NodeRef {
        self.uid += 1;
        NodeRef::new(self.uid, name, name, name, Box::new(n))
    }
    fn act(&mut self, name: &str, script: &[Status]) -> (NodeRef, ScriptHandle) {
        let s = Scripted::new(script.iter().copied());
        let h = s.handle();
        (self.node(name, s), h)
    }
    fn cond(&mut self, name: &str, script: &[Status]) -> (NodeRef, ScriptHandle) {
        let s = Scripted::condition(script.iter().copied());
        let h = s.handle();
        (self.node(name, s), h)
    }
}

fn tree(root: NodeRef) -> Tree {
    Tree::new(root, Rc::new(ManualClock::default()))
}

fn states(t: &Tree, names: &[&str]) -> Vec<NodeState> {
    names
        .iter()
        .map(|n| t.state(n).unwrap_or_else(|| panic!("no node {n}")))
        .collect()
}

use Status::{Failure as SF, Running as SR, Success as SS};

#[test]
fn sequence_child_states_after_each_tick() {
    let mut k = Kit::new();
    let (a, ha) = k.act("A", &[SS]);
    let (b, _) = k.act("B", &[SR, SS]);
    let (c, _) = k.act("C", &[SR, SF]);
    let root = k.node("Seq", Sequence::new(vec![a, b, c]));
    let mut t = tree(root);
    assert_eq!(t.tick_once().unwrap(), SR);
    assert_eq!(states(&t, &["Seq", "A", "B", "C"]), [R, S, R, I]);
    assert_eq!(t.tick_once().unwrap(), SR);
    assert_eq!(states(&t, &["Seq", "A", "B", "C"]), [R, S, S, R]);
    assert_eq!(
        ha.ticks(),
        1,
        "a Sequence does not re-tick finished children"
    );
    assert_eq!(t.tick_once().unwrap(), SF);
    assert_eq!(states(&t, &["Seq", "A", "B", "C"]), [F, I, I, I]);
    // After a failure the sequence starts over (B and C repeat their last status).
    assert_eq!(t.tick_once().unwrap(), SF);
    assert_eq!(ha.ticks(), 2);
}

#[test]
fn sequence_with_memory_retries_the_failed_child_only() {
    let mut k = Kit::new();
    let (a, ha) = k.act("A", &[SS]);
    let (b, hb) = k.act("B", &[SF, SS]);
    let root = k.node("Seq", SequenceWithMemory::new(vec![a, b]));
    let mut t = tree(root);
    assert_eq!(t.tick_once().unwrap(), SF);
    assert_eq!(states(&t, &["Seq", "A", "B"]), [F, S, I]);
    assert_eq!(t.tick_once().unwrap(), SS);
    assert_eq!(states(&t, &["Seq", "A", "B"]), [S, I, I]);
    assert_eq!((ha.ticks(), hb.ticks()), (1, 2));
}

#[test]
fn reactive_sequence_rechecks_conditions_and_halts_on_failure() {
    let mut k = Kit::new();
    let (c, hc) = k.cond("C", &[SS, SS, SF]);
    let (a, ha) = k.act("A", &[SR]);
    let root = k.node("RS", ReactiveSequence::new(vec![c, a]));
    let mut t = tree(root);
    // The condition passed, then was reset when A ran (BT.CPP v4 halts the other children).
    assert_eq!(t.tick_once().unwrap(), SR);
    assert_eq!(states(&t, &["RS", "C", "A"]), [R, I, R]);
    assert_eq!(t.tick_once().unwrap(), SR);
    assert_eq!(states(&t, &["RS", "C", "A"]), [R, I, R]);
    assert_eq!(hc.ticks(), 2);
    assert_eq!(ha.starts(), 1, "the running action is not restarted");
    assert_eq!(t.tick_once().unwrap(), SF);
    assert_eq!(states(&t, &["RS", "C", "A"]), [F, I, I]);
    assert_eq!(ha.halts(), 1);
}

#[test]
fn fallback_child_states_after_each_tick() {
    let mut k = Kit::new();
    let (a, ha) = k.act("A", &[SF]);
    let (b, _) = k.act("B", &[SR, SS]);
    let root = k.node("FB", Fallback::new(vec![a, b]));
    let mut t = tree(root);
    assert_eq!(t.tick_once().unwrap(), SR);
    assert_eq!(states(&t, &["FB", "A", "B"]), [R, F, R]);
    assert_eq!(t.tick_once().unwrap(), SS);
    assert_eq!(states(&t, &["FB", "A", "B"]), [S, I, I]);
    assert_eq!(ha.ticks(), 1);
}

#[test]
fn reactive_fallback_child_states_after_each_tick() {
    let mut k = Kit::new();
    let (c, _) = k.cond("C", &[SF, SF, SS]);
    let (a, ha) = k.act("A", &[SR]);
    let root = k.node("RF", ReactiveFallback::new(vec![c, a]));
    let mut t = tree(root);
    assert_eq!(t.tick_once().unwrap(), SR);
    assert_eq!(states(&t, &["RF", "C", "A"]), [R, I, R]);
    assert_eq!(t.tick_once().unwrap(), SR);
    assert_eq!(states(&t, &["RF", "C", "A"]), [R, I, R]);
    assert_eq!(t.tick_once().unwrap(), SS);
    assert_eq!(states(&t, &["RF", "C", "A"]), [S, I, I]);
    assert_eq!((ha.starts(), ha.halts()), (1, 1));
}

#[test]
fn parallel_thresholds_and_child_states() {
    let mut k = Kit::new();
    let (a, _) = k.act("A", &[SR, SS]);
    let (b, hb) = k.act("B", &[SS]);
    let (c, hc) = k.act("C", &[SR]);
    let root = k.node("P", Parallel::new(vec![a, b, c], 2, 1));
    let mut t = tree(root);
    assert_eq!(t.tick_once().unwrap(), SR);
    assert_eq!(states(&t, &["P", "A", "B", "C"]), [R, R, S, R]);
    assert_eq!(t.tick_once().unwrap(), SS);
    assert_eq!(states(&t, &["P", "A", "B", "C"]), [S, I, I, I]);
    assert_eq!(hb.ticks(), 1, "a finished child is not ticked again");
    assert_eq!(hc.halts(), 1, "the still-running child is halted");

    // failure threshold 1: the first failure fails the node and halts the rest.
    let mut k = Kit::new();
    let (a, _) = k.act("A", &[SR, SF]);
    let (b, hb) = k.act("B", &[SR]);
    let root = k.node("P", Parallel::new(vec![a, b], -1, 1));
    let mut t = tree(root);
    assert_eq!(t.tick_once().unwrap(), SR);
    assert_eq!(states(&t, &["A", "B"]), [R, R]);
    assert_eq!(t.tick_once().unwrap(), SF);
    assert_eq!(states(&t, &["P", "A", "B"]), [F, I, I]);
    assert_eq!(hb.halts(), 1);

    // success impossible: 2 of 3 needed, 2 failed (failure threshold 3 not reached).
    let mut k = Kit::new();
    let (a, _) = k.act("A", &[SF]);
    let (b, _) = k.act("B", &[SF]);
    let (c, hc) = k.act("C", &[SR]);
    let root = k.node("P", Parallel::new(vec![a, b, c], 2, 3));
    let mut t = tree(root);
    assert_eq!(t.tick_once().unwrap(), SF);
    assert_eq!(hc.halts(), 1);
}

/// BT.CPP #1031: ReactiveSequence [Fallback[C, A], B]. B runs while C holds; when C fails the
/// fallback starts A — B must be halted *before* A starts.
#[test]
fn halt_before_start_reactive_sequence() {
    let trace: Trace = Default::default();
    let mut k = Kit::new();
    let (c, _) = k.cond("C", &[SS, SF]);
    let a = k.node("A", Scripted::new([SR]).traced("A", &trace));
    let b = k.node("B", Scripted::new([SR]).traced("B", &trace));
    let fb = k.node("FB", Fallback::new(vec![c, a]));
    let root = k.node("RS", ReactiveSequence::new(vec![fb, b]));
    let mut t = tree(root);
    assert_eq!(t.tick_once().unwrap(), SR);
    assert_eq!(states(&t, &["FB", "A", "B"]), [I, I, R]);
    assert_eq!(t.tick_once().unwrap(), SR);
    assert_eq!(states(&t, &["FB", "A", "B"]), [R, R, I]);
    assert_eq!(*trace.borrow(), ["start:B", "halt:B", "start:A"]);
    // The status log shows the same order: B leaves RUNNING before A enters it.
    let log = t.log().transitions();
    let b_idle = log
        .iter()
        .position(|x| x.name == "B" && x.from == R && x.to == I)
        .unwrap();
    let a_run = log.iter().position(|x| x.name == "A" && x.to == R).unwrap();
    assert!(b_idle < a_run, "{log:#?}");
    // Never two running children.
    let running = [t.state("FB").unwrap(), t.state("B").unwrap()]
        .iter()
        .filter(|s| **s == R)
        .count();
    assert_eq!(running, 1);
}

/// ReactiveFallback [Sequence[C, A], B]: B runs while C fails; when C holds, A starts — and
/// B is halted first.
#[test]
fn halt_before_start_reactive_fallback() {
    let trace: Trace = Default::default();
    let mut k = Kit::new();
    let (c, _) = k.cond("C", &[SF, SS]);
    let a = k.node("A", Scripted::new([SR]).traced("A", &trace));
    let b = k.node("B", Scripted::new([SR]).traced("B", &trace));
    let seq = k.node("Seq", Sequence::new(vec![c, a]));
    let root = k.node("RF", ReactiveFallback::new(vec![seq, b]));
    let mut t = tree(root);
    assert_eq!(t.tick_once().unwrap(), SR);
    assert_eq!(states(&t, &["Seq", "A", "B"]), [I, I, R]);
    assert_eq!(t.tick_once().unwrap(), SR);
    assert_eq!(states(&t, &["Seq", "A", "B"]), [R, R, I]);
    assert_eq!(*trace.borrow(), ["start:B", "halt:B", "start:A"]);
    assert_eq!(t.counters("B").unwrap().halts, 1);
}

/// Halt-before-start also holds when the new action starts deep inside nested reactive nodes:
/// every pending halt of every enclosing reactive node fires first.
#[test]
fn halt_before_start_nested() {
    let trace: Trace = Default::default();
    let mut k = Kit::new();
    let (c, _) = k.cond("C", &[SS, SF]);
    let a = k.node("A", Scripted::new([SR]).traced("A", &trace));
    let b = k.node("B", Scripted::new([SR]).traced("B", &trace));
    let fb = k.node("FB", Fallback::new(vec![c, a]));
    let inner = k.node("Inner", ReactiveSequence::new(vec![fb]));
    let outer = k.node("Outer", ReactiveSequence::new(vec![inner, b]));
    let mut t = tree(outer);
    t.tick_once().unwrap();
    t.tick_once().unwrap();
    assert_eq!(*trace.borrow(), ["start:B", "halt:B", "start:A"]);
}

/// When the earlier child succeeds without starting anything, the running child keeps running.
#[test]
fn reactive_sequence_does_not_halt_without_a_start() {
    let mut k = Kit::new();
    let (c, _) = k.cond("C", &[SS]);
    let (b, hb) = k.act("B", &[SR]);
    let inner = k.node("SyncSeq", Sequence::new(vec![c]));
    let root = k.node("RS", ReactiveSequence::new(vec![inner, b]));
    let mut t = tree(root);
    for _ in 0..3 {
        assert_eq!(t.tick_once().unwrap(), SR);
    }
    assert_eq!((hb.starts(), hb.halts()), (1, 0));
}

#[test]
fn sync_node_returning_running_is_a_logic_error() {
    let mut k = Kit::new();
    let (c, _) = k.cond("C", &[SR]);
    let mut t = tree(c);
    let e = t.tick_once().unwrap_err();
    assert!(matches!(e, BtError::Logic(_)), "{e}");
}

#[test]
fn decorators_child_states() {
    // Retry: one attempt per tick, child reset between attempts.
    let mut k = Kit::new();
    let (a, ha) = k.act("A", &[SF]);
    let root = k.node("Retry", RetryUntilSuccessful::new(a, 3));
    let mut t = tree(root);
    assert_eq!(t.tick_once().unwrap(), SR);
    assert_eq!(states(&t, &["Retry", "A"]), [R, I]);
    assert_eq!(t.tick_once().unwrap(), SR);
    assert_eq!(t.tick_once().unwrap(), SF);
    assert_eq!(ha.ticks(), 3);

    // Repeat stops at the first failure.
    let mut k = Kit::new();
    let (a, ha) = k.act("A", &[SS, SF]);
    let root = k.node("Rep", Repeat::new(a, 5));
    let mut t = tree(root);
    assert_eq!(t.tick_while_running(10).unwrap(), SF);
    assert_eq!(ha.ticks(), 2);

    // Timeout halts a child that overruns.
    let clock = Rc::new(ManualClock::default());
    let mut k = Kit::new();
    let (a, ha) = k.act("A", &[SR]);
    let root = k.node("TO", Timeout::new(a, Duration::from_millis(30)));
    let mut t = Tree::new(root, clock.clone());
    assert_eq!(t.tick_once().unwrap(), SR);
    clock.advance(Duration::from_millis(20));
    assert_eq!(t.tick_once().unwrap(), SR);
    assert_eq!(states(&t, &["TO", "A"]), [R, R]);
    clock.advance(Duration::from_millis(10));
    assert_eq!(t.tick_once().unwrap(), SF);
    assert_eq!(states(&t, &["TO", "A"]), [F, I]);
    assert_eq!(ha.halts(), 1);

    // Delay does not tick the child before the delay is over.
    let clock = Rc::new(ManualClock::default());
    let mut k = Kit::new();
    let (a, ha) = k.act("A", &[SS]);
    let root = k.node("D", Delay::new(a, Duration::from_millis(10)));
    let mut t = Tree::new(root, clock.clone());
    assert_eq!(t.tick_once().unwrap(), SR);
    assert_eq!(ha.ticks(), 0);
    clock.advance(Duration::from_millis(10));
    assert_eq!(t.tick_once().unwrap(), SS);
    assert_eq!(ha.ticks(), 1);

    // RunOnce, then its remembered result when then_skip is false.
    let mut k = Kit::new();
    let (a, ha) = k.act("A", &[SF, SS]);
    let root = k.node("O", RunOnce::new(a, false));
    let mut t = tree(root);
    assert_eq!(t.tick_once().unwrap(), SF);
    assert_eq!(t.tick_once().unwrap(), SF);
    assert_eq!(ha.ticks(), 1);

    // Inverter / ForceSuccess / ForceFailure pass Running through.
    let mut k = Kit::new();
    let (a, _) = k.act("A", &[SR, SS]);
    let root = k.node("Inv", Inverter::new(a));
    let mut t = tree(root);
    assert_eq!(t.tick_once().unwrap(), SR);
    assert_eq!(states(&t, &["Inv", "A"]), [R, R]);
    assert_eq!(t.tick_once().unwrap(), SF);
    assert_eq!(states(&t, &["Inv", "A"]), [F, I]);
}

#[test]
fn halting_a_tree_calls_on_halted_once_through_the_stateful_adapter() {
    #[derive(Default)]
    struct Probe {
        log: Rc<std::cell::RefCell<Vec<&'static str>>>,
    }
    impl StatefulAction for Probe {
        fn on_start(&mut self, _p: &Ports, _n: Duration) -> Result<Status, BtError> {
            self.log.borrow_mut().push("start");
            Ok(SR)
        }
        fn on_running(&mut self, _p: &Ports, _n: Duration) -> Result<Status, BtError> {
            self.log.borrow_mut().push("running");
            Ok(SR)
        }
        fn on_halted(&mut self, _p: &Ports) {
            self.log.borrow_mut().push("halted");
        }
    }
    let p = Probe::default();
    let log = p.log.clone();
    let mut k = Kit::new();
    let a = k.node("A", Stateful::new(p, Ports::default()));
    let root = k.node("Seq", Sequence::new(vec![a]));
    let mut t = tree(root);
    t.tick_once().unwrap();
    t.tick_once().unwrap();
    t.halt();
    t.halt();
    assert_eq!(*log.borrow(), ["start", "running", "halted"]);
    assert_eq!(states(&t, &["Seq", "A"]), [I, I]);
}

#[test]
fn typed_blackboard_reports_type_mismatch_and_missing_keys() {
    const N: Key<u32> = Key::new("n");
    let bb = Blackboard::new();
    assert!(matches!(bb.get(&N), Err(BtError::MissingKey(_))));
    bb.set_named("n", "three".to_string());
    assert!(matches!(bb.get(&N), Err(BtError::KeyType { .. })));
    bb.set_text("n", "3");
    assert_eq!(bb.get(&N).unwrap(), 3);
    bb.set(&N, 4);
    assert_eq!(bb.get(&N).unwrap(), 4);
    let auto = bb.child(Default::default(), true);
    assert_eq!(auto.get(&N).unwrap(), 4);
    let isolated = bb.child(Default::default(), false);
    assert!(isolated.get(&N).is_err());
}

const XML: &str = r#"<?xml version="1.0"?>
<root BTCPP_format="4" main_tree_to_execute="Main">
  <BehaviorTree ID="Main">
    <Sequence name="main_seq">
      <SetBlackboard value="shelf-2" output_key="target"/>
      <SubTree ID="Fetch" name="fetch" where="{target}" tries="2" result="{picked}"/>
      <RunOnce><AlwaysSuccess name="once"/></RunOnce>
      <Parallel success_count="2" failure_count="1">
        <Scripted name="p1" script="R,S"/>
        <Scripted name="p2" script="S"/>
      </Parallel>
    </Sequence>
  </BehaviorTree>

  <BehaviorTree ID="Fetch">
    <ReactiveSequence>
      <Inverter><AlwaysFailure/></Inverter>
      <Timeout msec="1000">
        <RetryUntilSuccessful num_attempts="{tries}">
          <GoTo goal="{where}" reached="{result}"/>
        </RetryUntilSuccessful>
      </Timeout>
    </ReactiveSequence>
  </BehaviorTree>
</root>
"#;

/// A stateful action that "drives" for two ticks, fails its first attempt, and writes where it
/// arrived to an output port.
struct GoTo {
    attempts: Rc<std::cell::Cell<u32>>,
    ticks: u32,
}

impl StatefulAction for GoTo {
    fn on_start(&mut self, _p: &Ports, _n: Duration) -> Result<Status, BtError> {
        self.attempts.set(self.attempts.get() + 1);
        self.ticks = 0;
        Ok(SR)
    }
    fn on_running(&mut self, p: &Ports, _n: Duration) -> Result<Status, BtError> {
        self.ticks += 1;
        if self.ticks < 2 {
            return Ok(SR);
        }
        if self.attempts.get() < 2 {
            return Ok(SF);
        }
        let goal: String = p.get("goal")?;
        p.set("reached", format!("at {goal}"))?;
        Ok(SS)
    }
    fn on_halted(&mut self, _p: &Ports) {}
}

fn factory_with_goto(attempts: Rc<std::cell::Cell<u32>>) -> Factory {
    let mut f = Factory::with_builtins();
    f.register_stateful("GoTo", &["goal", "reached"], move |_| {
        Ok(GoTo {
            attempts: attempts.clone(),
            ticks: 0,
        })
    });
    f
}

fn run_xml_tree() -> (Tree, Status, u32) {
    let attempts = Rc::new(std::cell::Cell::new(0));
    let mut f = factory_with_goto(attempts.clone());
    f.register_xml("fetch.xml", XML).unwrap();
    assert_eq!(f.tree_ids(), ["Fetch", "Main"]);
    let clock = Rc::new(ManualClock::default());
    let mut t = f
        .create_main_tree(Blackboard::new(), clock.clone())
        .unwrap();
    let c = clock.clone();
    let s = t
        .tick_until_done(50, move |_| c.advance(Duration::from_millis(10)))
        .unwrap();
    (t, s, attempts.get())
}

#[test]
fn xml_tree_loads_and_runs_with_subtree_remapping() {
    let (t, s, attempts) = run_xml_tree();
    assert_eq!(s, SS);
    assert_eq!(
        attempts, 2,
        "RetryUntilSuccessful retried the failed GoTo once"
    );
    // The SubTree wrote `result`, remapped to the parent's `picked`.
    assert_eq!(
        t.blackboard().get_named::<String>("picked").unwrap(),
        "at shelf-2"
    );
    assert_eq!(
        t.blackboard().get_named::<String>("target").unwrap(),
        "shelf-2"
    );
    // Paths go through the SubTree.
    let goto = t.node("GoTo").unwrap();
    assert_eq!(
        goto.path(),
        "Main/main_seq/fetch/ReactiveSequence/Timeout/RetryUntilSuccessful/GoTo"
    );
    let c = t.counters("GoTo").unwrap();
    assert_eq!((c.success, c.failure), (1, 1));
    assert_eq!(t.counters("p2").unwrap().ticks, 1);
    // Every state change is in the JSON-lines log, in order, and parses back.
    let jsonl = t.log().to_jsonl();
    let parsed: Vec<Transition> = jsonl
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(parsed.len(), t.log().transitions().len());
    assert!(parsed.windows(2).all(|w| w[0].seq + 1 == w[1].seq));
    assert!(parsed
        .iter()
        .any(|x| x.path.ends_with("/GoTo") && x.to == S));
    assert_eq!(parsed.last().unwrap().to, S);
    assert_eq!(parsed.last().unwrap().path, "Main/main_seq");
}

#[test]
fn same_tree_twice_gives_the_same_log() {
    let (a, _, _) = run_xml_tree();
    let (b, _, _) = run_xml_tree();
    assert_eq!(a.log().to_jsonl(), b.log().to_jsonl());
    assert!(!a.log().to_jsonl().is_empty());
}

#[test]
fn jsonl_sink_streams_every_transition() {
    #[derive(Clone, Default)]
    struct Buf(Rc<std::cell::RefCell<Vec<u8>>>);
    impl std::io::Write for Buf {
        fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
            self.0.borrow_mut().extend_from_slice(b);
            Ok(b.len())
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }
    let buf = Buf::default();
    let mut k = Kit::new();
    let (a, _) = k.act("A", &[SR, SS]);
    let mut t = tree(a);
    t.log_mut().add_jsonl_writer(buf.clone());
    t.tick_while_running(5).unwrap();
    let text = String::from_utf8(buf.0.borrow().clone()).unwrap();
    assert_eq!(text, t.log().to_jsonl());
    assert_eq!(text.lines().count(), 2, "{text}");
}

fn load_err(xml: &str) -> BtError {
    let mut f = Factory::with_builtins();
    f.register_xml("bad.xml", xml).unwrap_err()
}

fn at_of(e: &BtError) -> (u32, u32) {
    match e {
        BtError::Xml { at, .. } | BtError::Invalid { at, .. } | BtError::UnknownNode { at, .. } => {
            (at.line, at.column)
        }
        other => panic!("no location in {other:?}"),
    }
}

#[test]
fn malformed_xml_is_rejected_with_line_and_column() {
    // Line 4: the end tag does not match <Sequence>.
    let e = load_err(
        "<root BTCPP_format=\"4\">\n  <BehaviorTree ID=\"T\">\n    <Sequence>\n      <AlwaysSuccess/></Fallback>\n  </BehaviorTree>\n</root>\n",
    );
    assert!(matches!(e, BtError::Xml { .. }), "{e}");
    let (line, col) = at_of(&e);
    assert_eq!(line, 4, "{e}");
    assert!(col > 1, "{e}");
    assert!(e.to_string().starts_with("bad.xml:4:"), "{e}");
}

#[test]
fn invalid_trees_are_rejected_with_line_and_column() {
    // Unknown node: the location of its start tag.
    let e = load_err(
        "<root BTCPP_format=\"4\">\n<BehaviorTree ID=\"T\">\n  <Sequence>\n    <Teleport/>\n  </Sequence>\n</BehaviorTree>\n</root>",
    );
    assert!(
        matches!(&e, BtError::UnknownNode { id, .. } if id == "Teleport"),
        "{e}"
    );
    assert_eq!(at_of(&e), (4, 5));

    // Unknown port: the location of the attribute.
    let e = load_err(
        "<root BTCPP_format=\"4\">\n<BehaviorTree ID=\"T\">\n  <Timeout msec=\"5\" msecs=\"6\"><AlwaysSuccess/></Timeout>\n</BehaviorTree>\n</root>",
    );
    assert_eq!(at_of(&e), (3, 21), "{e}");
    assert!(e.to_string().contains("no port `msecs`"), "{e}");

    // A decorator with two children.
    let e = load_err(
        "<root BTCPP_format=\"4\">\n<BehaviorTree ID=\"T\">\n <Inverter>\n  <AlwaysSuccess/>\n  <AlwaysSuccess/>\n </Inverter>\n</BehaviorTree>\n</root>",
    );
    assert_eq!(at_of(&e), (3, 2), "{e}");

    // A bad port value.
    let e = load_err(
        "<root BTCPP_format=\"4\">\n<BehaviorTree ID=\"T\">\n<Repeat num_cycles=\"many\"><AlwaysSuccess/></Repeat>\n</BehaviorTree>\n</root>",
    );
    assert_eq!(at_of(&e), (3, 1), "{e}");

    // Wrong format version, and a SubTree that includes itself.
    let e = load_err(
        "<root BTCPP_format=\"3\"><BehaviorTree ID=\"T\"><AlwaysSuccess/></BehaviorTree></root>",
    );
    assert_eq!(at_of(&e), (1, 1));
    let e = load_err(
        "<root BTCPP_format=\"4\">\n<BehaviorTree ID=\"T\">\n  <Sequence><SubTree ID=\"T\"/></Sequence>\n</BehaviorTree>\n</root>",
    );
    assert!(e.to_string().contains("includes itself"), "{e}");
}

#[test]
fn skip_if_skips_and_substitution_swaps_nodes_by_name() {
    let xml = r#"<root BTCPP_format="4"><BehaviorTree ID="T">
        <Sequence>
          <Scripted name="maybe" script="F" _skipIf="{skip}"/>
          <Scripted name="pick" script="S"/>
        </Sequence></BehaviorTree></root>"#;
    let mut f = Factory::with_builtins();
    f.register_xml("t.xml", xml).unwrap();
    let bb = Blackboard::new();
    bb.set_named("skip", true);
    let mut t = f
        .create_tree("T", bb.clone(), Rc::new(ManualClock::default()))
        .unwrap();
    assert_eq!(t.tick_once().unwrap(), SS);
    assert_eq!(t.counters("maybe").unwrap().skipped, 1);
    bb.set_named("skip", false);
    assert_eq!(t.tick_once().unwrap(), SF);

    // Fault injection: swap `pick` for a failing scripted node.
    f.substitute(
        "pick",
        Registration::new(NodeKind::Action, None, |_| {
            Ok(Box::new(Scripted::new([Status::Failure])))
        }),
    );
    bb.set_named("skip", true);
    let mut t = f
        .create_tree("T", bb, Rc::new(ManualClock::default()))
        .unwrap();
    assert_eq!(t.tick_once().unwrap(), SF);
}
