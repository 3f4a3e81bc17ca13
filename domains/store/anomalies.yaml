# The anomaly types of the store package: each maps a detection rule of perception's library
# (with its parameters) to a goal template over domain.pddl. Goal variables are bound from the
# anomaly: ?item (the flagged item), ?row (its row), ?home-row (where a stray item goes: the
# row it looks like when that row has room, else the buffer, as the scenario's goal policy
# says), ?stock (each backroom item of the row's group, one per empty slot). `retract` is
# removed from the knowledge base first; `reason` is the correction's reason in the report
# ({row}, {item}, {group} are filled in).
types:
  misplaced:
    rule: appearance-outlier
    goal: "(item-at ?item ?home-row)"
  out-of-stock:
    rule: empty-row
    goal: "(item-at ?stock ?row)"
    reason: "row {row} is out of stock"
  misaligned:
    rule: { aspect-outlier: { factor: 1.5 } }
    retract: "(aligned ?item)"
    goal: "(and (aligned ?item) (item-at ?item ?row))"
    reason: "it does not stand like the row's other items: stand it up"
  rearranged:
    rule: { two-clusters: { ratio: 2.7, min-items: 2 } }
    goal: "(item-at ?item ?home-row)"
  gap:
    rule: { gaps: { min-empty: 2 } }
    goal: "(item-at ?stock ?row)"
    reason: "row {row} has a gap"
