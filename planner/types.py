"""Plain data types shared by every planner stage (proposers, grounding, gate, resolver, replanner).

Stages exchange these values only, the way pyperplan's stages exchange ``Task``:
a proposer never sees an SDT object and the simulator never sees a proposer.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Union

from planner.goal.language import Goal  # noqa: F401  (re-exported: every stage exchanges goals)

Slot = Union[str, int]  # a type name, an objectId, the paper's slice form, or 0 for "none"


@dataclass(frozen=True)
class Triplet:
    """One ``(HighLevelAction, Object1, Object2)`` step in the paper's format.

    >>> Triplet.from_list(["PutObject", "WineBottle", "Fridge"]).to_list()
    ['PutObject', 'WineBottle', 'Fridge']
    >>> Triplet.from_list(["OpenObject", "Fridge", 0]).target is None
    True
    """

    action: str
    object: str | None = None
    target: str | None = None

    @classmethod
    def from_list(cls, item: Any) -> "Triplet":
        """Parse ``[Action, Object1, Object2|0]``; raise ValueError saying what is wrong."""
        if isinstance(item, Triplet):
            return item
        if isinstance(item, dict):
            item = [item.get("action"), item.get("object"), item.get("target")]
        if not isinstance(item, (list, tuple)) or not 1 <= len(item) <= 3:
            raise ValueError(
                f"malformed triplet {item!r}: expected [Action, Object1, Object2 or 0], "
                "e.g. ['PutObject', 'Apple', 'Fridge'] or ['OpenObject', 'Fridge', 0]"
            )
        parts = list(item) + [0] * (3 - len(item))
        action, obj, target = parts
        if not isinstance(action, str) or not action.strip():
            raise ValueError(f"malformed triplet {item!r}: the action must be a non-empty string")

        def slot(v: Any, name: str) -> str | None:
            if v in (0, None, "", "0", "None", "none", "null"):
                return None
            if not isinstance(v, str):
                raise ValueError(f"malformed triplet {item!r}: {name} must be a string or 0, got {v!r}")
            return v.strip()

        return cls(action.strip(), slot(obj, "Object1"), slot(target, "Object2"))

    def to_list(self) -> list[Slot]:
        return [self.action, self.object if self.object is not None else 0, self.target if self.target is not None else 0]

    def __str__(self) -> str:  # the paper prints triplets as lists
        return str(self.to_list())


@dataclass
class Usage:
    """LLM accounting for one call or a sum of calls (zero for the offline proposer)."""

    calls: int = 0
    input_tokens: int = 0
    output_tokens: int = 0
    cache_read_input_tokens: int = 0
    cache_creation_input_tokens: int = 0

    def add(self, other: "Usage") -> None:
        self.calls += other.calls
        self.input_tokens += other.input_tokens
        self.output_tokens += other.output_tokens
        self.cache_read_input_tokens += other.cache_read_input_tokens
        self.cache_creation_input_tokens += other.cache_creation_input_tokens


@dataclass
class ObjectView:
    """What a proposer may know about one task-relevant object (from the SDT)."""

    object_id: str
    object_type: str
    affordances: list[str] = field(default_factory=list)
    states: dict[str, Any] = field(default_factory=dict)
    location: list[str] = field(default_factory=list)  # parent receptacle ids
    description: str = ""


@dataclass
class RuleView:
    """One ontology rule in structured form (what ``rules`` says in words)."""

    name: str
    produces: list[str] = field(default_factory=list)  # state names
    applies_to: list[str] = field(default_factory=list)  # disposition names
    placed_in: list[str] = field(default_factory=list)  # container classes
    activated_by: list[str] = field(default_factory=list)  # classes switched on
    activator_relation: str | None = None  # "self", "controls", "flowsInto"
    requires_closed: bool = False
    tools: list[str] = field(default_factory=list)  # classes held while acting
    priority: float = 0.0
    text: str = ""
    container_placed_in: list[str] = field(default_factory=list)  # where the container must stand


@dataclass
class ClassView:
    """TBox facts about one task-relevant class."""

    name: str
    affordances: list[str] = field(default_factory=list)
    superclasses: list[str] = field(default_factory=list)  # e.g. MustBeOpenToPlaceReceptacle
    slices_into: str | None = None
    accepts: list[str] = field(default_factory=list)  # relevant classes this receptacle accepts
    rules: list[str] = field(default_factory=list)  # names of rules that apply to this class
    description: str = ""


@dataclass
class PlanningContext:
    """The SDT context a proposer sees: relevant objects, their affordances, rules, examples."""

    instruction: str
    objects: list[ObjectView] = field(default_factory=list)
    rules: list[str] = field(default_factory=list)  # rule texts from the ontology
    actions: list[str] = field(default_factory=list)  # high-level action names from the ontology
    examples: list[dict[str, Any]] = field(default_factory=list)  # worked examples (never the task itself)
    oracle_goal: Goal | None = None  # from ALFRED pddl_params when --goal oracle
    holding: str | None = None
    parsed_goal: Goal | None = None  # the SDT's reading of the instruction (ontology labels)
    rule_views: list[RuleView] = field(default_factory=list)  # ``rules`` in structured form
    classes: dict[str, ClassView] = field(default_factory=dict)  # TBox facts of the relevant classes
    planner: Any = None  # a planner.model.planner.SearchPlanner over the SDT's current state (offline search)

    def objects_of(self, object_type: str) -> list[ObjectView]:
        """The relevant objects of one type."""
        return [o for o in self.objects if o.object_type == object_type]

    def object(self, object_id: str) -> ObjectView | None:
        return next((o for o in self.objects if o.object_id == object_id), None)


@dataclass
class PlanProposal:
    goal: Goal
    triplets: list[Triplet]
    usage: Usage = field(default_factory=Usage)
    raw: Any = None  # the proposer's raw output, for the trace


@dataclass(frozen=True)
class ActionPair:
    """A candidate recovery step of the ActionSearch Graph: an action on an object (and target)."""

    action: str
    object_id: str | None = None
    target_id: str | None = None

    def to_list(self) -> list[Slot]:
        return [self.action, self.object_id or 0, self.target_id or 0]


@dataclass
class FailureContext:
    """What the failure resolver tells a ranker about one execution failure."""

    instruction: str
    failed: Triplet
    grounded: ActionPair
    error_message: str
    error_kind: str
    tried: list[list[ActionPair]] = field(default_factory=list)  # adaptive memory at this failure point
    feedback: list[str] = field(default_factory=list)  # what happened to earlier attempts
    facts: list[str] = field(default_factory=list)  # SDT relations about the objects concerned
    relations: list[tuple[str, str, Any]] = field(default_factory=list)  # the same facts as (subject, property, value)
    recovery: Any = None  # the ontology's failure kinds and repairs (planner.recovery.RecoveryKnowledge); None: the bundled one
