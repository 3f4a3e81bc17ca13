//! Search engines over a [`GroundTask`]: one eager best-first engine (A*, weighted A*, greedy
//! are configurations of it) and lazy greedy best-first search with preferred operators.
//! Every engine fills the same [`SearchStats`] and checks an injected deadline, cancel token and
//! memory limit.
//!
//! May depend on: `planner::heuristic` (the evaluator trait), `planner::ground`,
//! `planner::state`.

use super::ground::GroundTask;
use super::heuristic::{Estimate, Heuristic};
use super::state::StateSpace;
use std::cmp::Ordering;
use std::collections::BinaryHeap;
use std::sync::atomic::{AtomicBool, Ordering as AtOrd};
use std::sync::Arc;
use std::time::Instant;

/// Uniform search statistics, printed the same way for every engine.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SearchStats {
    /// States expanded.
    pub expanded: u64,
    /// Successor states generated.
    pub generated: u64,
    /// Heuristic evaluations.
    pub evaluated: u64,
    /// Steps of the plan (0 without a plan).
    pub plan_length: usize,
    /// Cost of the plan (0 without a plan).
    pub cost: f64,
    /// Parsing-to-ground-task time in milliseconds.
    pub translate_ms: f64,
    /// Ground operators of the task searched.
    #[serde(default)]
    pub ground_ops: usize,
    /// Search time in milliseconds.
    pub search_ms: f64,
    /// Peak resident memory of the process in KiB (0 where unknown).
    pub peak_memory_kb: u64,
    /// Every plan the search found, in order, each cheaper than the one before or as cheap
    /// and shorter (one entry
    /// for a search that stops at its first plan; several for the anytime search).
    #[serde(default)]
    pub improvements: Vec<Improvement>,
    /// Whether the final plan is proven optimal (found by A* with an admissible heuristic,
    /// or no cheaper plan exists below it).
    #[serde(default)]
    pub proven_optimal: bool,
    /// The longest run of expansions without a new best heuristic value in a lazy greedy
    /// search (what [`Limits::stall_expansions`] is compared with; 0 for eager engines).
    #[serde(default)]
    pub longest_stall: u64,
}

/// One plan found during a search: which configuration found it, its cost and when.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Improvement {
    /// The configuration that found it (`lazy-gbfs(ff+lmcount)`, `wastar(ff, w=3)`, ...).
    pub config: String,
    /// The plan's cost.
    pub cost: f64,
    /// Steps of the plan.
    pub length: usize,
    /// Milliseconds since the planning call began (grounding included).
    pub at_ms: f64,
}

impl SearchStats {
    /// The cost of the first plan found (0 without a plan).
    pub fn first_cost(&self) -> f64 {
        self.improvements.first().map_or(self.cost, |i| i.cost)
    }
}

impl std::fmt::Display for SearchStats {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(f, "; expanded:       {}", self.expanded)?;
        writeln!(f, "; generated:      {}", self.generated)?;
        writeln!(f, "; evaluated:      {}", self.evaluated)?;
        writeln!(f, "; plan length:    {}", self.plan_length)?;
        writeln!(f, "; cost:           {}", self.cost)?;
        writeln!(f, "; ground ops:     {}", self.ground_ops)?;
        writeln!(f, "; translate time: {:.1} ms", self.translate_ms)?;
        writeln!(f, "; search time:    {:.1} ms", self.search_ms)?;
        if let Some(last) = self.improvements.last() {
            writeln!(f, "; found by:       {}", last.config)?;
        }
        if self.improvements.len() > 1 {
            writeln!(
                f,
                "; improvements:   {} (first cost {}, final cost {})",
                self.improvements.len() - 1,
                self.first_cost(),
                self.cost
            )?;
        }
        if self.plan_length > 0 || self.cost > 0.0 {
            writeln!(
                f,
                "; optimal:        {}",
                if self.proven_optimal {
                    "proven"
                } else {
                    "not proven"
                }
            )?;
        }
        write!(f, "; peak memory:    {} KB", self.peak_memory_kb)
    }
}

/// Peak resident memory (`VmHWM`) of this process in KiB; 0 where unavailable.
pub fn peak_memory_kb() -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmHWM:"))
                .and_then(|l| l.split_whitespace().nth(1).and_then(|v| v.parse().ok()))
        })
        .unwrap_or(0)
}

/// A cooperative cancel token, shared between the caller and a running search.
///
/// ```
/// let t = shelfbot::planner::CancelToken::new();
/// let t2 = t.clone();
/// t2.cancel();
/// assert!(t.is_cancelled());
/// ```
#[derive(Debug, Clone, Default)]
pub struct CancelToken(Arc<AtomicBool>);

impl CancelToken {
    /// A fresh, not cancelled token.
    pub fn new() -> Self {
        Self::default()
    }
    /// Asks the search to stop (it returns `LimitReached`).
    pub fn cancel(&self) {
        self.0.store(true, AtOrd::Relaxed)
    }
    /// Whether [`cancel`](Self::cancel) was called.
    pub fn is_cancelled(&self) -> bool {
        self.0.load(AtOrd::Relaxed)
    }
}

/// What stops a search early.
#[derive(Debug, Clone, Default)]
pub struct Limits {
    /// Wall-clock deadline.
    pub deadline: Option<Instant>,
    /// Memory budget for the search's own data, in bytes.
    pub memory_bytes: Option<usize>,
    /// Cancel token.
    pub cancel: Option<CancelToken>,
    /// Lazy greedy search: give up with [`SearchOutcome::Stalled`] after this many expansions
    /// in a row without a new best value of any heuristic (counted in expansions, not time,
    /// so that it is deterministic). `None`: never; eager engines ignore it.
    pub stall_expansions: Option<u64>,
    /// Lazy greedy search: also give up with [`SearchOutcome::Stalled`] after this much
    /// wall-clock time without a new best value (for tasks whose evaluations are so slow
    /// that `stall_expansions` is never reached; not deterministic). `None`: never.
    pub stall_time: Option<std::time::Duration>,
}

/// The result of a search on a ground task.
#[derive(Debug, Clone, PartialEq)]
pub enum SearchOutcome {
    /// Operator indices of a plan.
    Plan(Vec<u32>),
    /// The search space was exhausted.
    Unsolvable,
    /// Time, memory or cancellation.
    LimitReached,
    /// No heuristic progress for [`Limits::stall_expansions`] expansions (lazy greedy search).
    Stalled,
}

/// Stores states compactly and maps them to ids.
struct Registry {
    words: usize,
    data: Vec<u64>,
    table: hashbrown::HashTable<u32>,
}

fn hash_words(w: &[u64]) -> u64 {
    let mut h: u64 = 0xcbf29ce484222325;
    for &x in w {
        h = (h.rotate_left(5) ^ x).wrapping_mul(0x517cc1b727220a95);
    }
    h ^ (h >> 29)
}

impl Registry {
    fn new(words: usize) -> Self {
        Registry {
            words,
            data: Vec::new(),
            table: hashbrown::HashTable::new(),
        }
    }
    fn get(&self, id: u32) -> &[u64] {
        let s = id as usize * self.words;
        &self.data[s..s + self.words]
    }
    /// Returns (id, is_new).
    fn insert(&mut self, s: &[u64]) -> (u32, bool) {
        let h = hash_words(s);
        let words = self.words;
        let data = &self.data;
        if let Some(&id) = self.table.find(h, |&id| {
            &data[id as usize * words..(id as usize + 1) * words] == s
        }) {
            return (id, false);
        }
        let id = (self.data.len() / self.words) as u32;
        self.data.extend_from_slice(s);
        let data = &self.data;
        self.table.insert_unique(h, id, |&id| {
            hash_words(&data[id as usize * words..(id as usize + 1) * words])
        });
        (id, true)
    }
    fn len(&self) -> usize {
        self.data.len() / self.words
    }
    fn bytes(&self) -> usize {
        self.data.capacity() * 8 + self.table.capacity() * 8
    }
}

#[derive(Clone, Copy)]
struct Node {
    parent: u32,
    op: u32,
    g: f64,
    h: f64,
    closed: bool,
}

#[derive(PartialEq)]
struct Entry {
    f: f64,
    h: f64,
    order: u64,
    id: u32,
    g: f64,
}

impl Eq for Entry {}

impl Ord for Entry {
    fn cmp(&self, o: &Self) -> Ordering {
        // BinaryHeap is a max-heap: reverse for min f, then min h, then LIFO order
        o.f.total_cmp(&self.f)
            .then(o.h.total_cmp(&self.h))
            .then(self.order.cmp(&o.order))
    }
}

impl PartialOrd for Entry {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}

fn extract(nodes: &[Node], mut id: u32) -> Vec<u32> {
    let mut ops = Vec::new();
    while nodes[id as usize].parent != u32::MAX {
        ops.push(nodes[id as usize].op);
        id = nodes[id as usize].parent;
    }
    ops.reverse();
    ops
}

struct Checker<'l> {
    limits: &'l Limits,
    tick: u32,
}

impl Checker<'_> {
    /// Whether the deadline has passed or the caller cancelled (read before every heuristic
    /// evaluation of an eager expansion: one expansion evaluates every successor).
    fn expired(&self) -> bool {
        self.limits.deadline.is_some_and(|d| Instant::now() >= d)
            || self
                .limits
                .cancel
                .as_ref()
                .is_some_and(|c| c.is_cancelled())
    }

    /// Called once per expansion. The clock and the cancel token are read every time (an
    /// expansion with an expensive heuristic on a large task takes milliseconds, so counting
    /// expansions would overrun a deadline by seconds); the memory estimate every 256th.
    fn stop(&mut self, bytes: impl FnOnce() -> usize) -> bool {
        self.tick = self.tick.wrapping_add(1);
        if let Some(d) = self.limits.deadline
            && Instant::now() >= d
        {
            return true;
        }
        if let Some(c) = &self.limits.cancel
            && c.is_cancelled()
        {
            return true;
        }
        if self.tick & 255 != 0 {
            return false;
        }
        if let Some(m) = self.limits.memory_bytes
            && bytes() > m
        {
            return true;
        }
        false
    }
}

/// Eager best-first search with priority `wg * g + wh * h` (A*: 1, 1; weighted A*: 1, w;
/// greedy: 0, 1). With `reopen`, closed states reached more cheaply are expanded again.
pub fn eager(
    task: &GroundTask,
    h: &mut dyn Heuristic,
    wg: f64,
    wh: f64,
    reopen: bool,
    limits: &Limits,
    stats: &mut SearchStats,
) -> SearchOutcome {
    eager_bounded(task, h, wg, wh, reopen, f64::INFINITY, limits, stats)
}

/// Whether a node with cost so far `g` and estimate `h` can still lead to a plan cheaper
/// than `bound`: `g + h < bound` for an admissible `h`, `g < bound` otherwise (costs are
/// never negative). A small tolerance keeps sums of fractional costs from passing as
/// improvements.
fn within_bound(g: f64, h: f64, admissible: bool, bound: f64) -> bool {
    if bound == f64::INFINITY {
        return true;
    }
    let lower = if admissible { g + h } else { g };
    lower < bound - 1e-6 * bound.abs().max(1.0)
}

/// [`eager`] that only looks for plans cheaper than `bound` (as Fast Downward's `bound=`):
/// successors that cannot lead to one are never queued, so a run that exhausts the space
/// proves that no plan cheaper than `bound` exists ([`SearchOutcome::Unsolvable`]).
#[allow(clippy::too_many_arguments)]
pub fn eager_bounded(
    task: &GroundTask,
    h: &mut dyn Heuristic,
    wg: f64,
    wh: f64,
    reopen: bool,
    bound: f64,
    limits: &Limits,
    stats: &mut SearchStats,
) -> SearchOutcome {
    let space = StateSpace::new(task);
    let mut s = Eager {
        admissible: h.properties().admissible,
        reg: Registry::new(space.words),
        nodes: Vec::new(),
        open: BinaryHeap::new(),
        paths: PathStore::new([h.path_words()]),
        order: 0,
        wg,
        wh,
        reopen,
        bound,
    };
    let init = space.initial(task);
    if !s.push_root(h, &init, stats) {
        return SearchOutcome::Unsolvable;
    }
    let mut succ = vec![0u64; space.words];
    let mut app = Vec::new();
    let mut state = vec![0u64; space.words];
    let mut check = Checker { limits, tick: 0 };
    while let Some(e) = s.open.pop() {
        let id = e.id;
        let n = s.nodes[id as usize];
        if e.g > n.g || (n.closed && !reopen) {
            continue;
        }
        if n.closed && e.g >= n.g {
            continue;
        }
        s.nodes[id as usize].closed = true;
        state.copy_from_slice(s.reg.get(id));
        if space.is_goal(task, &state) {
            return SearchOutcome::Plan(extract(&s.nodes, id));
        }
        if check.stop(|| s.bytes()) {
            return SearchOutcome::LimitReached;
        }
        stats.expanded += 1;
        app.clear();
        space.applicable_ops(task, &state, &mut app);
        for &o in &app {
            let op = &task.ops[o as usize];
            space.apply_into(task, &state, op, &mut succ);
            stats.generated += 1;
            let g = n.g + op.cost;
            match s.successor(h, id, o, g, &succ, &check, stats) {
                Successor::Limit => return SearchOutcome::LimitReached,
                Successor::Skip => {}
                Successor::Queue(sid, hv) => s.queue(sid, g, hv),
            }
        }
    }
    SearchOutcome::Unsolvable
}

/// The open list, nodes and states of one eager search.
struct Eager {
    admissible: bool,
    reg: Registry,
    nodes: Vec<Node>,
    open: BinaryHeap<Entry>,
    paths: PathStore,
    order: u64,
    wg: f64,
    wh: f64,
    reopen: bool,
    bound: f64,
}

/// What becomes of a generated successor.
enum Successor {
    /// The time is up or the caller cancelled.
    Limit,
    /// Not queued (a dead end, no cheaper path, closed, or outside the bound).
    Skip,
    /// Queued with this node and estimate.
    Queue(u32, f64),
}

impl Eager {
    /// Evaluates and queues the initial state; false when it is a dead end or outside the
    /// bound.
    fn push_root(&mut self, h: &mut dyn Heuristic, init: &[u64], stats: &mut SearchStats) -> bool {
        let (root, _) = self.reg.insert(init);
        self.paths
            .push(u32::MAX, |_, _, out| h.init_path(init, out));
        stats.evaluated += 1;
        let h0 = match eval(h, init, &self.paths, root, 0, None) {
            Estimate::DeadEnd => return false,
            Estimate::Value(v) if !within_bound(0.0, v, self.admissible, self.bound) => {
                return false
            }
            Estimate::Value(v) => v,
        };
        self.nodes.push(Node {
            parent: u32::MAX,
            op: u32::MAX,
            g: 0.0,
            h: h0,
            closed: false,
        });
        self.open.push(Entry {
            f: self.wh * h0,
            h: h0,
            order: self.order,
            id: root,
            g: 0.0,
        });
        true
    }

    /// Registers the successor `succ` of node `id` by operator `o` at cost `g`: a new state
    /// is evaluated, a known one gets the cheaper path.
    #[allow(clippy::too_many_arguments)]
    fn successor(
        &mut self,
        h: &mut dyn Heuristic,
        id: u32,
        o: u32,
        g: f64,
        succ: &[u64],
        check: &Checker<'_>,
        stats: &mut SearchStats,
    ) -> Successor {
        let (sid, new) = self.reg.insert(succ);
        let hv = if new {
            if check.expired() {
                return Successor::Limit;
            }
            stats.evaluated += 1;
            self.paths.push(id, |_, parent, out| {
                if let Some(p) = parent {
                    h.progress_path(p, succ, out)
                }
            });
            let (hv, closed) = match eval(h, succ, &self.paths, sid, 0, None) {
                Estimate::DeadEnd => (f64::INFINITY, true),
                Estimate::Value(v) => (v, false),
            };
            self.nodes.push(Node {
                parent: id,
                op: o,
                g,
                h: hv,
                closed,
            });
            if closed {
                return Successor::Skip;
            }
            hv
        } else {
            let m = &mut self.nodes[sid as usize];
            if !m.h.is_finite() || g >= m.g {
                return Successor::Skip;
            }
            if m.closed && !self.reopen {
                return Successor::Skip;
            }
            m.g = g;
            m.parent = id;
            m.op = o;
            m.h
        };
        if !within_bound(g, hv, self.admissible, self.bound) {
            // recorded (a cheaper path may still reach it), never queued at this cost
            return Successor::Skip;
        }
        Successor::Queue(sid, hv)
    }

    /// Queues node `sid` with cost `g` and estimate `hv`.
    fn queue(&mut self, sid: u32, g: f64, hv: f64) {
        self.order += 1;
        self.open.push(Entry {
            f: self.wg * g + self.wh * hv,
            h: hv,
            order: self.order,
            id: sid,
            g,
        });
    }

    /// The memory the search holds, roughly.
    fn bytes(&self) -> usize {
        self.reg.bytes() + self.nodes.capacity() * 40 + self.paths.bytes() + self.open.len() * 40
    }
}

#[derive(PartialEq, Eq, Clone, Copy)]
struct LazyEntry {
    h: u64,
    /// insertion counter, negated for LIFO tie-breaking
    order: i64,
    parent: u32,
    op: u32,
}

impl Ord for LazyEntry {
    fn cmp(&self, o: &Self) -> Ordering {
        // min h first, then the smaller `order` (FIFO, or LIFO when orders are negated)
        o.h.cmp(&self.h).then(o.order.cmp(&self.order))
    }
}

impl PartialOrd for LazyEntry {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}

/// Lazy greedy best-first search with preferred operators and a boosted preferred queue
/// (Fast Downward's `lazy_greedy([h], preferred=[h], boost=1000)`). Ties between entries of
/// equal `h` go first-in-first-out, or last-in-first-out with `lifo` (deeper first: faster on
/// large unit-cost tasks such as satellite, at some cost in plan quality).
pub fn lazy_greedy(
    task: &GroundTask,
    h: &mut dyn Heuristic,
    use_preferred: bool,
    lifo: bool,
    limits: &Limits,
    stats: &mut SearchStats,
) -> SearchOutcome {
    lazy_greedy_multi(task, &mut [h], use_preferred, lifo, limits, stats)
}

/// Per-path data of the nodes of a search, for path-dependent heuristics (landmark count):
/// one segment of `Heuristic::path_words` words per heuristic per node.
struct PathStore {
    offsets: Vec<usize>,
    words: usize,
    data: Vec<u64>,
}

impl PathStore {
    fn new(words: impl IntoIterator<Item = usize>) -> Self {
        let mut offsets = vec![0];
        for w in words {
            offsets.push(offsets.last().copied().unwrap_or(0) + w);
        }
        let words = offsets.last().copied().unwrap_or(0);
        PathStore {
            offsets,
            words,
            data: Vec::new(),
        }
    }
    /// Appends the path data of a new node (`parent` = `u32::MAX` for the initial state):
    /// `each(k, parent_data, out)` fills heuristic `k`'s segment.
    fn push(&mut self, parent: u32, mut each: impl FnMut(usize, Option<&[u64]>, &mut [u64])) {
        if self.words == 0 {
            return;
        }
        let at = self.data.len();
        self.data.resize(at + self.words, 0);
        let (old, new) = self.data.split_at_mut(at);
        for k in 0..self.offsets.len() - 1 {
            let (a, b) = (self.offsets[k], self.offsets[k + 1]);
            if a == b {
                continue;
            }
            if parent == u32::MAX {
                each(k, None, &mut new[a..b]);
            } else {
                let p = parent as usize * self.words;
                each(k, Some(&old[p + a..p + b]), &mut new[a..b]);
            }
        }
    }
    fn get(&self, id: u32, k: usize) -> &[u64] {
        if self.words == 0 {
            return &[];
        }
        let p = id as usize * self.words;
        &self.data[p + self.offsets[k]..p + self.offsets[k + 1]]
    }
    fn bytes(&self) -> usize {
        self.data.capacity() * 8
    }
}

fn eval(
    h: &mut dyn Heuristic,
    state: &[u64],
    paths: &PathStore,
    id: u32,
    k: usize,
    preferred: Option<&mut Vec<u32>>,
) -> Estimate {
    if h.path_words() == 0 {
        h.estimate(state, preferred)
    } else {
        h.estimate_path(state, paths.get(id, k), preferred)
    }
}

/// Lazy greedy best-first search alternating between several heuristics, as Fast Downward's
/// `lazy_greedy([h1, h2, ...], preferred=[...], boost=1000)` (lama-first is `[hff, hlm]`).
///
/// There is one open list per heuristic, and with `use_preferred` one more per heuristic that
/// holds only the successors by preferred operators (the union over the heuristics). The
/// next entry comes from the non-empty list used least so far; whenever a heuristic reaches a
/// new best value the preferred lists get 1000 turns of priority. Each successor is keyed by
/// its parent's value (lazy evaluation) and evaluated when it is taken from a list.
/// Path-dependent heuristics get their per-node data from the first path reaching a state.
pub fn lazy_greedy_multi(
    task: &GroundTask,
    hs: &mut [&mut dyn Heuristic],
    use_preferred: bool,
    lifo: bool,
    limits: &Limits,
    stats: &mut SearchStats,
) -> SearchOutcome {
    let space = StateSpace::new(task);
    let nh = hs.len().max(1);
    let mut reg = Registry::new(space.words);
    let mut nodes: Vec<Node> = Vec::new();
    let mut paths = PathStore::new(hs.iter().map(|h| h.path_words()));
    let init = space.initial(task);
    let mut state = vec![0u64; space.words];
    let mut parent_state = vec![0u64; space.words];
    let mut open = LazyOpen::new(nh, use_preferred, lifo);
    let mut pref_ops: Vec<u32> = Vec::new();
    let mut app: Vec<u32> = Vec::new();
    let mut best_h = vec![f64::INFINITY; nh];
    let mut hv = vec![0.0f64; nh];
    let mut check = Checker { limits, tick: 0 };
    let stall = limits.stall_expansions.unwrap_or(u64::MAX);
    let mut since_progress = 0u64;
    let mut last_progress = Instant::now();
    // the pseudo-entry for the initial state
    let mut current: Option<(u32, u32)> = Some((u32::MAX, u32::MAX));
    loop {
        let (parent, o) = match current.take() {
            Some(x) => x,
            None => match open.pop() {
                Some(x) => x,
                None => return SearchOutcome::Unsolvable,
            },
        };
        let queued = open.queued;
        if check.stop(|| reg.bytes() + nodes.capacity() * 40 + paths.bytes() + queued * 24) {
            return SearchOutcome::LimitReached;
        }
        let g = if parent == u32::MAX {
            state.copy_from_slice(&init);
            0.0
        } else {
            let opr = &task.ops[o as usize];
            parent_state.copy_from_slice(reg.get(parent));
            space.apply_into(task, &parent_state, opr, &mut state);
            stats.generated += 1;
            nodes[parent as usize].g + opr.cost
        };
        let (id, new) = reg.insert(&state);
        if !new {
            continue;
        }
        nodes.push(Node {
            parent,
            op: o,
            g,
            h: 0.0,
            closed: true,
        });
        paths.push(parent, |k, p, out| match p {
            None => hs[k].init_path(&state, out),
            Some(p) => hs[k].progress_path(p, &state, out),
        });
        if space.is_goal(task, &state) {
            return SearchOutcome::Plan(extract(&nodes, id));
        }
        stats.evaluated += 1;
        let eval = EvalInput {
            state: &state,
            paths: &paths,
            id,
            use_preferred,
        };
        if !evaluate_all(hs, &eval, &mut pref_ops, &mut hv) {
            continue;
        }
        nodes[id as usize].h = hv[0];
        let progress = new_best(&mut best_h, &hv[..hs.len()]);
        if progress && use_preferred {
            open.boost_preferred();
        }
        if progress {
            since_progress = 0;
            last_progress = Instant::now();
        } else if since_progress >= stall || stalled_for(limits, since_progress, last_progress) {
            return SearchOutcome::Stalled;
        }
        since_progress += 1;
        stats.longest_stall = stats.longest_stall.max(since_progress);
        stats.expanded += 1;
        app.clear();
        space.applicable_ops(task, &state, &mut app);
        open.push_successors(id, &app, &pref_ops, &hv[..hs.len()]);
    }
}

/// Whether [`Limits::stall_time`] has passed since the last progress (looked at every 64
/// expansions without progress).
fn stalled_for(limits: &Limits, since_progress: u64, last: Instant) -> bool {
    match limits.stall_time {
        Some(t) => since_progress % 64 == 63 && last.elapsed() >= t,
        None => false,
    }
}

/// Whether some value of `hv` is below the best so far of its heuristic in `best` (which
/// takes the new bests).
fn new_best(best: &mut [f64], hv: &[f64]) -> bool {
    let mut progress = false;
    for (b, &v) in best.iter_mut().zip(hv) {
        if v < *b {
            *b = v;
            progress = true;
        }
    }
    progress
}

/// The node a lazy search evaluates.
struct EvalInput<'a> {
    state: &'a [u64],
    paths: &'a PathStore,
    id: u32,
    use_preferred: bool,
}

/// Evaluates a node with every heuristic, their values into `hv` and the union of their
/// preferred operators (sorted) into `pref_ops`; false for a dead end.
fn evaluate_all(
    hs: &mut [&mut dyn Heuristic],
    node: &EvalInput<'_>,
    pref_ops: &mut Vec<u32>,
    hv: &mut [f64],
) -> bool {
    pref_ops.clear();
    for (k, h) in hs.iter_mut().enumerate() {
        let want = node.use_preferred && h.properties().preferred_operators;
        let preferred = if want { Some(&mut *pref_ops) } else { None };
        match eval(&mut **h, node.state, node.paths, node.id, k, preferred) {
            Estimate::DeadEnd => return false,
            Estimate::Value(v) => hv[k] = v,
        }
    }
    if hs.len().max(1) > 1 {
        pref_ops.sort_unstable();
        pref_ops.dedup();
    }
    true
}

/// The open lists of a lazy search: one per heuristic, and with preferred operators one
/// more per heuristic for the successors by preferred operators; the next entry comes from
/// the non-empty list used least so far.
struct LazyOpen {
    /// lists `0..nh`: regular per heuristic; `nh..2nh`: preferred per heuristic
    lists: Vec<BinaryHeap<LazyEntry>>,
    turns: Vec<i64>,
    nh: usize,
    use_preferred: bool,
    order: i64,
    step: i64,
    /// entries in all lists
    queued: usize,
}

impl LazyOpen {
    fn new(nh: usize, use_preferred: bool, lifo: bool) -> Self {
        let nl = if use_preferred { 2 * nh } else { nh };
        LazyOpen {
            lists: (0..nl).map(|_| BinaryHeap::new()).collect(),
            turns: vec![0; nl],
            nh,
            use_preferred,
            order: 0,
            step: if lifo { -1 } else { 1 },
            queued: 0,
        }
    }

    /// The next (parent, operator) from the non-empty list used least so far.
    fn pop(&mut self) -> Option<(u32, u32)> {
        let mut pick = usize::MAX;
        for (i, l) in self.lists.iter().enumerate() {
            if !l.is_empty() && (pick == usize::MAX || self.turns[i] < self.turns[pick]) {
                pick = i;
            }
        }
        if pick == usize::MAX {
            return None;
        }
        self.turns[pick] += 1;
        self.queued -= 1;
        self.lists[pick].pop().map(|e| (e.parent, e.op))
    }

    /// Gives the preferred lists 1000 turns of priority.
    fn boost_preferred(&mut self) {
        for t in &mut self.turns[self.nh..] {
            *t -= 1000;
        }
    }

    /// Queues the successors of node `id` by the operators `app`, keyed by the node's
    /// values `hv` (one per heuristic).
    fn push_successors(&mut self, id: u32, app: &[u32], pref_ops: &[u32], hv: &[f64]) {
        for &a in app {
            self.order += self.step;
            let is_pref = self.use_preferred && pref_ops.binary_search(&a).is_ok();
            for (k, v) in hv.iter().enumerate() {
                let e = LazyEntry {
                    h: v.to_bits(),
                    order: self.order,
                    parent: id,
                    op: a,
                };
                if is_pref {
                    self.lists[self.nh + k].push(e);
                    self.queued += 1;
                }
                self.lists[k].push(e);
                self.queued += 1;
            }
        }
    }
}

/// Number of distinct states a registry holds (used by tests).
#[doc(hidden)]
pub fn _registry_len_for_tests(words: usize, states: &[Vec<u64>]) -> usize {
    let mut r = Registry::new(words);
    for s in states {
        r.insert(s);
    }
    r.len()
}
