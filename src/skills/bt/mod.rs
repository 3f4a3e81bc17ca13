//! # bt: the behaviour-tree engine
//!
//! Statuses, control and decorator nodes, stateful action nodes with halt, a typed blackboard,
//! an injected clock, BehaviorTree.CPP v4 XML loading and a status-change log.
//!
//! May depend on: nothing else in shelfbot (skills build on it).
