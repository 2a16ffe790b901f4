"""One-time generator of the first SDT Turtle from ``ontology/source_object_types.csv``.

PROVENANCE ONLY. The Turtle files in ``ontology/*.ttl`` are the source of the SDT
now; edit them (by hand, in Protégé via ``sdt.owl`` and back, or through
``sdt_kg`` edits), not this script. It is kept so that a reader can see how the
first version was derived from the tables (AI2-THOR docs, Unity
``SimObjType.cs``, ai2thor 5.0.0 metadata, ALFRED ``gen/constants.py``), and it is
never part of the normal load path. Running it again OVERWRITES hand edits:

    python ontology/tools/bootstrap_from_tables.py --force

Derivation rules (also documented in ontology/README.md):

* Dispositions: the ai2thor 5.0.0 metadata flags where the type occurs in the
  recorded scenes, else the docs' actionable properties; a flag true for only a
  minority of instances (e.g. Cabinet breakable 1/516) is not a class disposition,
  but is noted. Every difference from the docs becomes a ``skos:editorialNote``.
* Heatable/Coolable/Cleanable: ALFRED's task-level ``VAL_ACTION_OBJECTS``.
* canContain: union of the docs' compatible receptacles and Unity's
  ``PlacementRestrictions``; for the 5 ALFRED-only type names (no docs, no Unity
  entry) ALFRED's ``VAL_RECEPTACLE_OBJECTS`` is the only source.
"""
from __future__ import annotations

import argparse
import csv
import re
import sys
from pathlib import Path

from rdflib import BNode, Graph, Literal, Namespace, URIRef
from rdflib.collection import Collection
from rdflib.namespace import DCTERMS, OWL, RDF, RDFS, SKOS, XSD

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))
from sdt_kg.turtle import serialize_sorted, write_atomic  # noqa: E402

SDT = Namespace("https://w3id.org/sdt-planner/ontology#")
BASE = "https://w3id.org/sdt-planner/ontology"
CSV = ROOT / "ontology" / "source_object_types.csv"
VERSION = "0.1.0"

MODULES = {
    "core": "sdt-core.ttl",
    "states": "sdt-states.ttl",
    "abox": "sdt-abox.ttl",
    "objects": "sdt-objects.ttl",
    "receptacles": "sdt-receptacles.ttl",
    "rules": "sdt-rules.ttl",
    "actions": "sdt-actions.ttl",  # written by the sdt_kg action module, not here
}

DISPOSITIONS = {
    # name: (flag names in docs/metadata, label, description)
    "Pickupable": (("pickupable",), "pickupable", "Can be picked up and carried in the agent's hand."),
    "Receptacle": (("receptacle",), "receptacle", "Other objects can be placed in or on it."),
    "Openable": (("openable",), "openable", "Can be opened and closed."),
    "Toggleable": (("toggleable",), "toggleable", "Can be switched on and off directly (ToggleObjectOn/Off)."),
    "Sliceable": (("sliceable",), "sliceable", "Can be sliced (SliceObject) into pieces."),
    "Breakable": (("breakable",), "breakable", "Will break if subjected to sufficient force."),
    "Cookable": (("cookable",), "cookable", "Becomes cooked when heated by an active heat source; cooking is irreversible."),
    "Dirtyable": (("dirtyable",), "dirtyable", "Can be dirty or clean; a dirty one becomes clean under running water."),
    "CanFillWithLiquid": (("fillable", "canFillWithLiquid"), "can fill with liquid", "Fills with water under a running water source (or with coffee in a coffee machine)."),
    "CanBeUsedUp": (("usedUp", "canBeUsedUp"), "can be used up", "Can be used up (UseUpObject)."),
    "Moveable": (("moveable",), "moveable", "Can be pushed or moved, but not picked up."),
    "Heatable": ((), "heatable", "ALFRED task-level class: can be heated (pick_heat_then_place tasks)."),
    "Coolable": ((), "coolable", "ALFRED task-level class: can be cooled (pick_cool_then_place tasks)."),
    "Cleanable": ((), "cleanable", "ALFRED task-level class: can be cleaned (pick_clean_then_place tasks)."),
}
FLAG_TO_DISP = {f: d for d, (flags, _, _) in DISPOSITIONS.items() for f in flags}

# ---------------------------------------------------------------------------
# Labels and synonyms. Nouns mined from the 345 ALFRED valid_seen task_desc
# strings (sim/data/alfred/alfred_valid_seen_chc_manifest.json) and everyday usage.
# A word is attached to exactly one class/state (the one ALFRED's pddl_params
# mean by it), so a goal parser can look words up without ambiguity.
# ---------------------------------------------------------------------------
def split_camel(t: str) -> str:
    """'SinkBasin' → 'sink basin', 'TVStand' → 'tv stand', 'CD' → 'cd'."""
    return re.sub(r"(?<=[a-z])(?=[A-Z])|(?<=[A-Z])(?=[A-Z][a-z])", " ", t).lower()


LABELS = {  # preferred label where the split CamelCase name reads badly
    "CD": "cd", "TVStand": "tv stand", "BasketBall": "basketball", "KeyChain": "key chain",
    "CounterTop": "counter top", "GarbageCan": "garbage can", "HousePlant": "house plant",
    "DishSponge": "dish sponge", "EggCracked": "cracked egg", "AppleSliced": "apple slice",
    "BreadSliced": "bread slice", "LettuceSliced": "lettuce slice", "PotatoSliced": "potato slice",
    "TomatoSliced": "tomato slice", "Glassbottle": "glass bottle", "LaundryHamperLid": "laundry hamper lid",
    "Desktop": "desktop computer", "Sink": "sink unit", "Bathtub": "bathtub unit", "Floor": "floor",
    "RoomDecor": "room decor", "TableTopDecor": "table top decor",
}

ALT = {
    "AlarmClock": ["alarm", "clock"],
    "AluminumFoil": ["aluminium foil", "foil", "tin foil"],
    "Apple": ["apples"],
    "AppleSliced": ["apple slices", "sliced apple", "slice of apple", "piece of apple", "apple piece",
                    "chunk of apple", "apple chunk", "apple section", "slice apple"],
    "ArmChair": ["armchair", "arm chair", "easy chair"],
    "BaseballBat": ["bat", "baseball bat"],
    "BasketBall": ["basket ball", "ball"],
    "Bathtub": ["bathtub fixture"],
    "BathtubBasin": ["bathtub", "bath tub", "tub", "bath", "bathtub basin"],
    "Bed": ["bed"],
    "Blinds": ["window blinds", "blind"],
    "Book": ["books", "novel"],
    "Boots": ["boot", "pair of boots"],
    "Bottle": ["bottle", "plastic bottle"],
    "Bowl": ["bowls", "glass bowl", "dish bowl"],
    "Box": ["cardboard box", "carton"],
    "Bread": ["loaf", "loaf of bread", "bread loaf"],
    "BreadSliced": ["bread slices", "sliced bread", "slice of bread", "piece of bread", "toast",
                    "bread piece"],
    "ButterKnife": ["butter knife", "table knife", "dinner knife"],
    "Cabinet": ["cupboard", "cabinets", "kitchen cabinet"],
    "Candle": ["candles"],
    "CD": ["compact disc", "disc", "cd"],
    "CellPhone": ["cell phone", "phone", "mobile phone", "cellphone", "smartphone"],
    "Chair": ["chair"],
    "Cloth": ["rag", "washcloth", "dish cloth", "dishcloth"],  # no "clean…"/"wash…" words: they are state words
    "CoffeeMachine": ["coffee maker", "coffeemaker", "coffee machine", "espresso machine"],
    "CoffeeTable": ["coffee table", "low table"],
    "CounterTop": ["counter", "countertop", "kitchen counter", "kitchen island", "island", "counter top"],
    "CreditCard": ["credit card", "card", "bank card"],
    "Cup": ["glass", "glasses", "drinking glass", "wine glass"],
    "Curtains": ["curtain", "drapes"],
    "Desk": ["writing desk", "work desk"],
    "DeskLamp": ["desk lamp", "lamp", "table lamp", "reading lamp"],
    "Desktop": ["desktop", "computer", "pc", "monitor"],
    "DiningTable": ["table", "kitchen table", "dining table", "round table", "wooden table", "white table"],
    "DishSponge": ["sponge", "dish sponge", "scrub sponge", "kitchen sponge"],
    "DogBed": ["dog bed", "pet bed"],
    "Drawer": ["drawers", "kitchen drawer"],
    "Dresser": ["chest of drawers", "bureau"],
    "Dumbbell": ["dumbbell", "weight", "hand weight"],
    "Egg": ["eggs"],
    "EggCracked": ["broken egg", "egg cracked", "cracked eggs"],
    "Faucet": ["tap", "water tap", "sink faucet", "spigot"],
    "FloorLamp": ["floor lamp", "standing lamp", "tall lamp"],
    "Footstool": ["foot stool", "footrest"],
    "Fork": ["forks"],
    "Fridge": ["refrigerator", "fridge", "freezer", "icebox", "refridgerator"],
    "GarbageBag": ["garbage bag", "trash bag", "bin bag"],
    "GarbageCan": ["trash can", "garbage can", "trash", "garbage", "bin", "trash bin", "garbage bin",
                   "waste bin", "wastebasket", "waste basket", "recycling bin", "dustbin"],
    "HandTowel": ["hand towel", "small towel"],
    "HandTowelHolder": ["hand towel holder", "hand towel rack", "hand towel ring"],
    "HousePlant": ["plant", "potted plant", "houseplant"],
    "Kettle": ["tea kettle", "teakettle", "teapot"],
    "KeyChain": ["keychain", "keys", "key ring", "key"],
    "Knife": ["knife", "kitchen knife", "chef knife", "sharp knife", "bread knife", "knives"],
    "Ladle": ["ladle", "ice cream scoop", "scoop", "serving ladle"],
    "Laptop": ["laptop", "notebook computer", "laptop computer"],
    "LaundryHamper": ["laundry hamper", "hamper", "laundry basket", "clothes hamper"],
    "LaundryHamperLid": ["hamper lid"],
    "Lettuce": ["head of lettuce", "lettuce head", "salad"],
    "LettuceSliced": ["lettuce slices", "sliced lettuce", "slice of lettuce", "piece of lettuce",
                      "lettuce piece", "lettuce leaf"],
    "LightSwitch": ["light switch", "switch", "lights"],
    "Microwave": ["microwave oven", "oven"],
    "Mirror": ["mirror", "wall mirror"],
    "Mug": ["coffee mug", "mug", "coffee cup", "mugs"],
    "Newspaper": ["paper", "news paper"],
    "Ottoman": ["pouf"],
    "Painting": ["picture", "artwork", "painting"],
    "Pan": ["frying pan", "skillet", "fry pan", "pan"],
    "PaperTowel": ["paper towel", "paper towels"],
    "PaperTowelRoll": ["paper towel roll", "roll of paper towels", "kitchen roll"],
    "Pen": ["ballpoint pen", "pens"],
    "Pencil": ["pencils"],
    "PepperShaker": ["pepper shaker", "pepper", "pepper pot"],
    "Pillow": ["pillow", "cushion"],
    "Plate": ["plates", "dish", "dinner plate"],
    "Plunger": ["toilet plunger"],
    "Poster": ["wall poster"],
    "Pot": ["saucepan", "stock pot", "pot"],  # not "cooking pot": "cooking" is a state word
    "Potato": ["potatoes"],
    "PotatoSliced": ["potato slices", "sliced potato", "slice of potato", "piece of potato",
                     "potato piece", "slice potato"],
    "RemoteControl": ["remote", "remote control", "tv remote", "controller"],
    "Safe": ["safe", "lockbox", "strongbox"],
    "SaltShaker": ["salt shaker", "salt", "salt cellar"],
    "ScrubBrush": ["scrub brush", "brush", "toilet brush", "scrubber"],
    "Shelf": ["shelf", "shelves"],
    "ShelvingUnit": ["shelving unit", "bookcase", "shelving"],
    "ShowerCurtain": ["shower curtain"],
    "ShowerDoor": ["shower door"],
    "ShowerGlass": ["shower glass", "shower screen"],
    "ShowerHead": ["shower head", "shower", "showerhead"],
    "SideTable": ["side table", "end table", "nightstand", "night stand", "small table", "stand",
                  "black table", "bedside table"],
    "Sink": ["sink fixture"],
    "SinkBasin": ["sink", "kitchen sink", "sink basin", "bathroom sink", "basin", "wash basin"],
    "SoapBar": ["soap", "bar of soap", "soap bar", "bar soap"],
    "SoapBottle": ["soap bottle", "soap dispenser", "liquid soap", "dish soap", "bottle of soap"],
    "Sofa": ["couch", "settee"],
    "Spatula": ["spatulas", "turner"],
    "Spoon": ["spoon", "spoons", "teaspoon", "tablespoon"],
    "SprayBottle": ["spray bottle", "spray", "spritzer"],
    "Statue": ["statue", "figurine", "sculpture"],
    "Stool": ["bar stool", "stool"],
    "StoveBurner": ["stove", "burner", "stove burner", "stove top", "stovetop", "gas stove",
                    "gas cooker", "hob", "range", "cooker", "cooktop"],
    "StoveKnob": ["stove knob", "knob", "burner knob", "stove dial"],
    "TargetCircle": ["target circle"],
    "TeddyBear": ["teddy bear", "teddy", "stuffed bear", "stuffed animal"],
    "Television": ["tv", "television set", "tv set"],
    "TennisRacket": ["tennis racket", "racket", "racquet"],
    "TissueBox": ["tissue box", "tissues", "box of tissues", "kleenex"],
    "Toaster": ["toaster"],
    "Toilet": ["toilet", "toilet tank", "toilet bowl", "commode"],
    "ToiletPaper": ["toilet paper", "toilet roll", "bathroom tissue"],
    "ToiletPaperHanger": ["toilet paper hanger", "toilet paper holder", "toilet roll holder"],
    "ToiletPaperRoll": ["toilet paper roll", "roll of toilet paper"],
    "Tomato": ["tomatoes"],
    "TomatoSliced": ["tomato slices", "sliced tomato", "slice of tomato", "piece of tomato",
                     "tomato piece", "slice tomato"],
    "Towel": ["bath towel", "towel"],
    "TowelHolder": ["towel holder", "towel rack", "towel bar", "towel rail"],
    "TVStand": ["tv stand", "tv cabinet", "television stand", "entertainment center"],
    "VacuumCleaner": ["vacuum cleaner", "vacuum", "hoover"],
    "Vase": ["vases", "flower vase"],
    "Watch": ["wristwatch", "wrist watch"],
    "WateringCan": ["watering can", "watering pot"],
    "Window": ["window", "window pane"],
    "WineBottle": ["wine bottle", "wine", "bottle of wine"],
    "Cart": ["rack", "metal rack", "trolley", "cart", "utility cart", "shelf cart"],
    "Glassbottle": ["glass bottle"],
    "GarbageBag_": [],
}
HIDDEN = {  # common misspellings seen in instructions (skos:hiddenLabel)
    "Ladle": ["laddle"], "Fridge": ["refridgerator", "frige"], "Lettuce": ["lettuse"],
    "Potato": ["potatoe"], "Tomato": ["tomatoe"], "Spatula": ["spatual"], "Microwave": ["microwve"],
}

GLOSS = {  # one-sentence "what it is" preceding the behaviour sentences
    "Fridge": "A kitchen refrigerator; its interior is a cold source.",
    "Microwave": "A microwave oven; while on, it heats what is inside.",
    "StoveBurner": "A burner of a stove; a heat source switched by its StoveKnob.",
    "StoveKnob": "The knob that switches a linked StoveBurner on and off.",
    "Toaster": "A toaster; it toasts (cooks) bread slices while on.",
    "CoffeeMachine": "A coffee machine; it fills a mug with hot coffee while on.",
    "Faucet": "A tap; when on, it pours running water into the basin below it.",
    "ShowerHead": "A shower head; when on, it pours running water.",
    "SinkBasin": "The interior basin of a Sink, where objects are put to be washed.",
    "Sink": "The sink fixture; objects are placed in its SinkBasin child object.",
    "BathtubBasin": "The interior basin of a Bathtub.",
    "Bathtub": "The bathtub fixture; objects are usually placed in its BathtubBasin child object.",
    "CounterTop": "A kitchen or bathroom counter surface.",
    "DiningTable": "A dining or kitchen table. ALFRED's 'TableTop' receptacle stands for DiningTable, CoffeeTable and SideTable.",
    "CoffeeTable": "A low table in a living room. ALFRED's 'TableTop' receptacle includes it.",
    "SideTable": "A small side or bedside table. ALFRED's 'TableTop' receptacle includes it.",
    "GarbageCan": "A trash can.",
    "Knife": "A kitchen knife; holding it enables slicing (ALFRED requires a held knife to slice).",
    "ButterKnife": "A butter knife; ALFRED also accepts it as a slicing tool.",
    "EggCracked": "A cracked egg, produced by slicing or breaking an Egg.",
    "Cart": "A metal utility cart or rack (an ALFRED 2.1.0-era type name, absent from the 5.0.0 scenes).",
    "Glassbottle": "A glass bottle (an ALFRED 2.1.0-era type name, absent from the 5.0.0 scenes).",
    "PaperTowel": "A paper towel (an ALFRED 2.1.0-era type name, absent from the 5.0.0 scenes).",
    "ToiletPaperRoll": "A roll of toilet paper (an ALFRED 2.1.0-era type name; 5.0.0 uses ToiletPaper).",
    "LaundryHamperLid": "The lid of a laundry hamper (an ALFRED 2.1.0-era type name, absent from the 5.0.0 scenes).",
    "TargetCircle": "A marker object that is only spawned by the SpawnTargetCircles action.",
    "Floor": "The floor of the room; it is a receptacle of everything standing on it.",
}

ALFRED_ONLY_DISPOSITIONS = {  # no docs row and no 5.0.0 instance: dispositions from ALFRED's usage
    "Cart": {"Receptacle"}, "Glassbottle": {"Pickupable"}, "PaperTowel": {"Pickupable"},
    "ToiletPaperRoll": {"Pickupable"}, "LaundryHamperLid": set(),
}

SLICES_INTO = {"Apple": "AppleSliced", "Bread": "BreadSliced", "Lettuce": "LettuceSliced",
               "Potato": "PotatoSliced", "Tomato": "TomatoSliced", "Egg": "EggCracked"}
BREAKS_INTO = {"Egg": "EggCracked"}

OBJECT_SPECIFIC = {  # receptacle → accepted types (docs S1; ALFRED's ToiletPaperRoll alias)
    "CoffeeMachine": ["Mug"], "Toaster": ["BreadSliced"], "StoveBurner": ["Pot", "Pan", "Kettle"],
    "ToiletPaperHanger": ["ToiletPaper", "ToiletPaperRoll"], "TowelHolder": ["Towel"],
    "HandTowelHolder": ["HandTowel"],
}
MUST_BE_OPEN = ["Drawer", "Cabinet", "LaundryHamper", "Microwave", "Fridge", "Box"]
ENCLOSING = ["Drawer", "Cabinet", "Fridge", "Microwave", "LaundryHamper", "Box"]
SURFACE = ["DiningTable", "TVStand", "CoffeeTable", "SideTable", "Desk", "Dresser", "CounterTop", "Shelf",
           "ArmChair", "Sofa", "Ottoman", "StoveBurner", "Bathtub", "Plate", "Floor"]
BASIN = ["Cup", "Bowl", "GarbageCan", "Sink", "BathtubBasin", "Pan", "Pot"]
MUST_BE_CLOSED_TO_TOGGLE_ON = ["Microwave"]
MUST_BE_OFF_TO_OPEN = ["Microwave", "Laptop"]
LAMPS = ["DeskLamp", "FloorLamp"]
SLICING_TOOLS = ["Knife", "ButterKnife"]
WATER_SOURCES = ["Faucet", "ShowerHead"]


def lit(s: str) -> Literal:
    return Literal(s, lang="en")


def restriction(g: Graph, prop: URIRef, kind: URIRef, filler) -> BNode:
    b = BNode()
    g.add((b, RDF.type, OWL.Restriction))
    g.add((b, OWL.onProperty, prop))
    g.add((b, kind, filler))
    return b


def rdf_list(g: Graph, items: list) -> BNode:
    head = BNode()
    Collection(g, head, list(items))
    return head


def ontology_header(g: Graph, name: str, title: str, comment: str, imports: list[str]) -> None:
    iri = URIRef(f"{BASE}/{name}") if name else URIRef(BASE)
    g.add((iri, RDF.type, OWL.Ontology))
    g.add((iri, DCTERMS.title, lit(title)))
    g.add((iri, RDFS.comment, lit(comment)))
    g.add((iri, OWL.versionInfo, Literal(VERSION)))
    g.add((iri, DCTERMS.license, URIRef("https://opensource.org/licenses/MIT")))
    for imp in imports:
        g.add((iri, OWL.imports, URIRef(f"{BASE}/{imp}")))


def parse_flags(cell: str) -> tuple[set[str], set[str]]:
    """'pickupable;breakable(34/48) [n=48 ...]' → (majority flags, minority flags)."""
    cell = cell.split("[")[0].strip()
    major, minor = set(), set()
    for part in filter(None, (p.strip() for p in cell.split(";"))):
        m = re.match(r"^(\w+)(?:\((\d+)/(\d+)\))?", part)
        name, k, n = m.group(1), m.group(2), m.group(3)
        (minor if k and int(k) * 2 < int(n) else major).add(name)
    return major, minor


def parse_docs(cell: str) -> set[str]:
    return {re.sub(r"\s*\(.*\)", "", p).strip() for p in cell.split(";") if p.strip()}


def receptacle_list(cell: str) -> list[str]:
    if not cell or cell.startswith("(no entry"):
        return []
    return [p.strip() for p in cell.split(";") if p.strip()]


# ---------------------------------------------------------------------------
def build_core() -> Graph:
    g = Graph()
    ontology_header(g, "core", "SDT core vocabulary",
                    "Top classes, dispositions (SOMA style), defined disposition classes, object categories, "
                    "and the properties of the Semantic Digital Twin of AI2-THOR.", [])
    def cls(name, label, comment, sup=None):
        c = SDT[name]
        g.add((c, RDF.type, OWL.Class))
        g.add((c, RDFS.label, lit(label)))
        g.add((c, RDFS.comment, lit(comment)))
        if sup is not None:
            g.add((c, RDFS.subClassOf, sup))
        return c
    cls("ThorObject", "thor object", "Any AI2-THOR simulation object (SimObj). Each AI2-THOR objectType is a direct subclass.")
    cls("Agent", "agent", "The embodied agent (robot) acting in the scene.")
    cls("Disposition", "disposition",
        "A disposition (SOMA sense): a property of an object class that enables interactions. "
        "An object class C has disposition D when C ⊑ ∃hasDisposition.D.")
    for d, (_, label, comment) in DISPOSITIONS.items():
        cls(d, label, comment, SDT.Disposition)
        # Defined class: objects that have this disposition (HermiT classifies the types under it).
        dc = cls(f"{d}Object", f"{label} object", f"A ThorObject that has the {d} disposition.")
        inter = rdf_list(g, [SDT.ThorObject, restriction(g, SDT.hasDisposition, OWL.someValuesFrom, SDT[d])])
        eq = BNode()
        g.add((eq, RDF.type, OWL.Class))
        g.add((eq, OWL.intersectionOf, inter))
        g.add((dc, OWL.equivalentClass, eq))
    g.add((SDT.CanBeUsedUp, SKOS.editorialNote, lit(
        "No type has this disposition: the AI2-THOR docs list 'usedUp' for PaperTowelRoll, ToiletPaper, "
        "SoapBottle and TissueBox, but ai2thor 5.0.0 metadata reports canBeUsedUp=False for every instance; "
        "the SDT follows the metadata.")))
    cls("ObjectCategory", "object category",
        "A class of ThorObjects grouped by shared behaviour (receptacle or appliance rules). Categories "
        "are not object types; types are placed under them with rdfs:subClassOf.")
    cats = {
        "ObjectSpecificReceptacle": ("object-specific receptacle", "A receptacle that accepts only the types in its "
                                     "canContain allValuesFrom union and holds one object (sdt:capacity 1); "
                                     "the object snaps to an attach point (Unity ObjectSpecificReceptacle)."),
        "MustBeOpenToPlaceReceptacle": ("must be open to place receptacle", "A receptacle that must be open before an "
                                        "object can be put into it (Unity MustBeOpenToPlaceObjectsIn)."),
        "EnclosingReceptacle": ("enclosing receptacle", "A receptacle that objects go inside: all 8 corners of the "
                                "object must fit in it (Unity InReceptacles)."),
        "SurfaceReceptacle": ("surface receptacle", "A receptacle that objects go on: only the bottom 4 corners "
                              "need to be on it (Unity OnReceptacles)."),
        "BasinReceptacle": ("basin receptacle", "An open container objects go into, checked by the bottom 4 corners "
                            "(Unity InReceptaclesThatOnlyCheckBottomFourCorners)."),
        "MustBeClosedToToggleOn": ("must be closed to toggle on", "An appliance that cannot be switched on while open "
                                   "(Unity CanToggleOnOff.MustBeClosedToTurnOn)."),
        "MustBeOffToOpen": ("must be off to open", "An object that cannot be opened while it is on "
                            "(Unity CanOpen_Object.WhatReceptaclesMustBeOffToOpen)."),
        "HeatSource": ("heat source", "An object whose active heat zone makes touching objects Hot and cooks cookables "
                       "(metadata isHeatSource)."),
        "ColdSource": ("cold source", "An object whose interior makes objects Cold (metadata isColdSource)."),
        "WaterSource": ("water source", "An object that, when on, pours running water that cleans dirty objects and "
                        "fills empty fillable ones."),
        "SlicingTool": ("slicing tool", "A tool the agent must hold to slice in ALFRED (its wrapper checks that the "
                        "held type contains 'Knife'; Unity 5.0.0 SliceObject checks no tool)."),
        "Lamp": ("lamp", "A movable lamp. ALFRED's look_at_obj_in_light tasks switch one on to examine an object; "
                 "ALFRED's Toggleable set is exactly the lamps."),
    }
    for name, (label, comment) in cats.items():
        cls(name, label, comment, SDT.ObjectCategory)
    # Rules, states, actions: classes
    cls("Rule", "rule", "A contextual interaction rule: the paper's 'Rules and Interaction Properties'.")
    cls("InteractionRule", "interaction rule",
        "A placement-based state change: an object that has the disposition sdt:appliesTo and is in/on a "
        "sdt:placedIn object gets sdt:producesState while the sdt:activatedBy object (reached through "
        "sdt:activatorRelation) is on; with sdt:requiresClosed true the container must be closed. "
        "Several sdt:placedIn values mean any one of them. A higher sdt:priority marks the rule ALFRED's "
        "evaluation counts.", SDT.Rule)
    cls("SlicingRule", "slicing rule", "SliceObject on an object with the sdt:appliesTo disposition, holding one of the "
        "sdt:usesTool types, replaces it by its sdt:slicesInto pieces.", SDT.Rule)
    cls("BreakingRule", "breaking rule", "Enough force (or BreakObject) breaks an object with the sdt:appliesTo "
        "disposition; types with sdt:breaksInto are replaced by that type.", SDT.Rule)
    cls("ObjectState", "object state", "A named state of an object, checkable in the ABox: the instance has "
            "sdt:stateProperty with value sdt:stateValue.")
    cls("Action", "action", "An agent action, with C_a preconditions (SPARQL ASK templates) and expected effects.")
    cls("HighLevelAction", "high-level action", "An action of the paper's triplets [Action, Object1, Object2|0].", SDT.Action)
    cls("RecoveryAction", "recovery action", "An action the failure resolver inserts (navigation, posture, camera).", SDT.Action)
    cls("Precondition", "precondition", "One ordered part of an action's C_a: a SPARQL ASK template and an explanation.")
    cls("Effect", "effect", "An expected effect of an action on its object or target.")

    def prop(name, kind, label, comment, domain=None, rng=None):
        p = SDT[name]
        g.add((p, RDF.type, kind))
        g.add((p, RDFS.label, lit(label)))
        g.add((p, RDFS.comment, lit(comment)))
        if domain is not None:
            g.add((p, RDFS.domain, domain))
        if rng is not None:
            g.add((p, RDFS.range, rng))
        return p
    OP, DP, AP = OWL.ObjectProperty, OWL.DatatypeProperty, OWL.AnnotationProperty
    prop("hasDisposition", OP, "has disposition", "Links an object to a disposition it has (SOMA hasDisposition).",
         SDT.ThorObject, SDT.Disposition)
    prop("canContain", OP, "can contain", "A receptacle can hold an object: Fridge ⊑ ∃canContain.Apple "
         "(docs' compatible receptacles ∪ Unity PlacementRestrictions).", SDT.ThorObject, SDT.ThorObject)
    prop("thorType", AP, "thor type", "The AI2-THOR objectType string of a class.")
    prop("capacity", AP, "capacity", "How many objects a receptacle holds at once (object-specific receptacles: 1).")
    prop("slicesInto", AP, "slices into", "Class-level: slicing an object of this class yields objects of the value class.")
    prop("breaksInto", AP, "breaks into", "Class-level: breaking an object of this class turns it into the value class.")
    prop("affords", AP, "affords", "Inferred shortcut (sdt_kg closure): type → each disposition it has.")
    prop("accepts", AP, "accepts", "Inferred shortcut (sdt_kg closure): receptacle type → each type it can contain.")
    for name, label, comment in [
        ("appliesTo", "applies to", "The disposition class an object must have for the rule to change it."),
        ("producesState", "produces state", "The sdt:ObjectState the rule produces."),
        ("placedIn", "placed in", "The class the object must be in/on (any of several values)."),
        ("containerPlacedIn", "container placed in", "For a rule whose sdt:placedIn is a container (Pot, Pan): "
         "the class that container must itself be on (StoveBurner)."),
        ("activatedBy", "activated by", "The class whose on-state activates the rule; absent means always active."),
        ("activatorRelation", "activator relation", "How the activator relates to the container: sdt:self (the "
         "container is toggled itself), sdt:controls (a knob controls it), sdt:flowsInto (a faucet over a basin)."),
        ("requiresClosed", "requires closed", "true: the container must be closed while the rule is active."),
        ("priority", "priority", "Preference among rules producing the same state; higher first. 10 marks the "
         "rule ALFRED's evaluation counts (heating = Microwave, cooling = Fridge, cleaning = SinkBasin + Faucet)."),
        ("usesTool", "uses tool", "A tool class the agent must hold for a slicing rule (any one of the values)."),
        ("stateProperty", "state property", "The ABox property that tests an sdt:ObjectState."),
        ("stateValue", "state value", "The value of sdt:stateProperty that an sdt:ObjectState means."),
        ("thorAction", "thor action", "The ai2thor action name of an sdt:Action."),
        ("arity", "arity", "Number of object arguments of an action: 0, 1 or 2."),
        ("hasPrecondition", "has precondition", "An ordered part (sdt:Precondition) of the action's C_a."),
        ("hasEffect", "has effect", "An expected effect (sdt:Effect) of the action."),
        ("order", "order", "Evaluation order of a precondition (1 first)."),
        ("askTemplate", "ask template", "A SPARQL ASK template over ?object, ?target, ?agent."),
        ("explanation", "explanation", "Words explaining a failed precondition; {object}, {target}, {action} are filled in."),
        ("effectOn", "effect on", "Which argument an effect changes: \"object\" or \"target\"."),
    ]:
        prop(name, AP, label, comment)
    g.add((SDT.self, RDF.type, OWL.NamedIndividual))
    g.add((SDT.self, RDFS.label, lit("self")))
    g.add((SDT.self, RDFS.comment, lit("Activator relation value: the container itself is switched on (Microwave, Toaster, CoffeeMachine).")))
    return g


STATES = {
    # name: (property, value, label, altLabels, comment)
    "Hot": ("temperature", "Hot", "hot",
            ["warm", "heated", "heat", "heat up", "warmed", "warm up", "warming", "heating", "cooked", "cook",
             "cooking", "microwaved", "hot"],
            "temperature = Hot. In ALFRED instructions 'cooked' and 'microwaved' mean heated: pick_heat tasks are "
            "checked by the object having been in a Microwave switched on, not by isCooked."),
    "Cold": ("temperature", "Cold", "cold",
             ["chilled", "chill", "cool", "cooled", "cool down", "cool off", "cooling", "refrigerated", "refrigerate",
              "frozen", "freeze", "cold"],
             "temperature = Cold. 'cool' is also a verb ('cool a slice of bread'); either way the goal state is Cold."),
    "RoomTemp": ("temperature", "RoomTemp", "room temperature", ["room temp", "lukewarm"], "temperature = RoomTemp."),
    "Clean": ("isDirty", False, "clean",
              ["rinsed", "rinse", "rinse off", "rinsed off", "washed", "wash", "cleaned", "rinsing", "washing",
               "wet", "clean"],
              "isDirty = false. ALFRED's pick_clean tasks count an object as clean when the Faucet over the "
              "SinkBasin holding it is switched on; annotators often say 'wet' or 'rinsed'."),
    "Dirty": ("isDirty", True, "dirty", ["soiled", "unwashed", "filthy"], "isDirty = true."),
    "Cooked": ("isCooked", True, "cooked through",
               ["toasted", "fried", "boiled", "baked", "roasted"],
               "isCooked = true (Unity cooking, irreversible). The word 'cooked' itself is mapped to sdt:Hot because "
               "ALFRED instructions use it for heated objects."),
    "Sliced": ("isSliced", True, "sliced", ["slice", "slices", "cut", "cut up", "piece", "pieces", "chunk", "section",
                                            "chopped", "chop", "diced"],
               "isSliced = true (for the source object); its pieces are the <Type>Sliced objects."),
    "Filled": ("isFilledWithLiquid", True, "filled", ["full", "filled with water", "full of water", "fill", "filled up"],
               "isFilledWithLiquid = true."),
    "Empty": ("isFilledWithLiquid", False, "empty", ["emptied", "empty out"], "isFilledWithLiquid = false."),
    "Broken": ("isBroken", True, "broken", ["smashed", "shattered", "break", "cracked"], "isBroken = true."),
    "UsedUp": ("isUsedUp", True, "used up", ["depleted", "finished"], "isUsedUp = true."),
    "Open": ("isOpen", True, "open", ["opened", "ajar"], "isOpen = true."),
    "Closed": ("isOpen", False, "closed", ["shut", "close"], "isOpen = false."),
    "On": ("isToggled", True, "on", ["switched on", "turned on", "lit", "running", "turn on", "switch on"],
           "isToggled = true."),
    "Off": ("isToggled", False, "off", ["switched off", "turned off", "turn off", "switch off"], "isToggled = false."),
}


def build_states() -> Graph:
    g = Graph()
    ontology_header(g, "states", "SDT object states",
                    "Named object states (Hot, Cold, Clean, …) with the ABox property and value that test them, "
                    "and the words instructions use for them.", ["core", "abox"])
    for name, (p, v, label, alts, comment) in STATES.items():
        s = SDT[name]
        g.add((s, RDF.type, OWL.NamedIndividual))
        g.add((s, RDF.type, SDT.ObjectState))
        g.add((s, RDFS.label, lit(label)))
        g.add((s, RDFS.comment, lit(comment)))
        g.add((s, SDT.stateProperty, SDT[p]))
        g.add((s, SDT.stateValue, Literal(v)))
        for a in alts:
            if a != label:
                g.add((s, SKOS.altLabel, lit(a)))
    return g


def build_abox() -> Graph:
    g = Graph()
    ontology_header(g, "abox", "SDT scene-state (ABox) vocabulary",
                    "Properties of scene instances, mirroring ai2thor 5.0.0 object metadata, and of the agent.",
                    ["core"])
    def p(name, kind, label, comment, domain=None, rng=None):
        t = SDT[name]
        g.add((t, RDF.type, kind))
        g.add((t, RDFS.label, lit(label)))
        g.add((t, RDFS.comment, lit(comment)))
        if domain is not None:
            g.add((t, RDFS.domain, domain))
        if rng is not None:
            g.add((t, RDFS.range, rng))
    DP, OP = OWL.DatatypeProperty, OWL.ObjectProperty
    T = SDT.ThorObject
    p("objectId", DP, "object id", "The ai2thor objectId of the instance.", T, XSD.string)
    p("objectType", DP, "object type", "The ai2thor objectType string of the instance.", T, XSD.string)
    for name, field, label in [
        ("isOpen", "isOpen", "is open"), ("isToggled", "isToggled", "is toggled on"), ("isDirty", "isDirty", "is dirty"),
        ("isSliced", "isSliced", "is sliced"), ("isCooked", "isCooked", "is cooked"),
        ("isFilledWithLiquid", "isFilledWithLiquid", "is filled with liquid"), ("isBroken", "isBroken", "is broken"),
        ("isPickedUp", "isPickedUp", "is picked up"), ("isUsedUp", "isUsedUp", "is used up"),
        ("isVisible", "visible", "is visible"), ("isInteractable", "isInteractable", "is interactable"),
    ]:
        p(name, DP, label, f"Metadata field '{field}' (boolean). Asserted only where the object has the capability "
          "or the value is not the default.", T, XSD.boolean)
    p("temperature", DP, "temperature", "Metadata field 'temperature': \"Hot\", \"Cold\" or \"RoomTemp\".", T, XSD.string)
    p("fillLiquid", DP, "fill liquid", "Metadata field 'fillLiquid': \"water\", \"coffee\" or \"wine\".", T, XSD.string)
    p("openness", DP, "openness", "Metadata field 'openness' in [0, 1].", T, XSD.double)
    p("distance", DP, "distance", "Metadata field 'distance': metres from the agent.", T, XSD.double)
    for axis in "XYZ":
        p(f"pos{axis}", DP, f"position {axis.lower()}", f"World {axis.lower()} coordinate in metres (objects and the "
          "agent; no domain is declared so that both can use it).", None, XSD.double)
    p("inReceptacle", OP, "in receptacle", "Object → each of its metadata 'parentReceptacles' (often including "
      "the Floor). Not declared the inverse of sdt:contains because the two metadata lists can differ.", T, T)
    p("contains", OP, "contains", "Receptacle → each of its metadata 'receptacleObjectIds'.", T, T)
    p("controls", OP, "controls", "StoveKnob → each of its metadata 'controlledObjects' (StoveBurners).", T, T)
    p("flowsInto", OP, "flows into", "Faucet/ShowerHead → the basin its running water falls into. Not in the "
      "metadata: a scene sync asserts it (e.g. to the nearest SinkBasin, as ALFRED does).", T, T)
    p("sliceOf", OP, "slice of", "A piece '<src>|AppleSliced_<n>' → its source object.", T, T)
    p("holds", OP, "holds", "Agent → the object in its hand (0..1; metadata inventoryObjects).", SDT.Agent, T)
    p("handEmpty", DP, "hand empty", "True when the agent holds nothing.", SDT.Agent, XSD.boolean)
    p("isStanding", DP, "is standing", "Agent metadata 'isStanding'.", SDT.Agent, XSD.boolean)
    p("cameraHorizon", DP, "camera horizon", "Agent camera pitch in degrees (positive looks down).", SDT.Agent, XSD.double)
    p("rotationY", DP, "rotation y", "Agent yaw in degrees.", SDT.Agent, XSD.double)
    return g


def load_rows() -> list[dict[str, str]]:
    with CSV.open(newline="", encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


def dispositions_of(row: dict[str, str]) -> tuple[set[str], list[str], set[str]]:
    """(dispositions, editorial notes, metadata-only extra flags like isHeatSource) of one CSV row."""
    t = row["type"]
    docs = {FLAG_TO_DISP[f] for f in parse_docs(row["actionable_properties_docs"]) if f in FLAG_TO_DISP}
    obs_cell = row["observed_flags_ai2thor5"]
    notes: list[str] = []
    extra: set[str] = set()
    if t in ALFRED_ONLY_DISPOSITIONS:
        disp = set(ALFRED_ONLY_DISPOSITIONS[t])
        notes.append("Not in the AI2-THOR docs table nor in the 5.0.0 scenes (an ALFRED 2.1.0-era type name); "
                     "dispositions follow ALFRED's use of the type.")
    elif "[n=" in obs_cell:
        major, minor = parse_flags(obs_cell)
        extra = {f for f in major if f in ("isHeatSource", "isColdSource")}
        disp = {FLAG_TO_DISP[f] for f in major if f in FLAG_TO_DISP}
        minor_d = {FLAG_TO_DISP[f] for f in minor if f in FLAG_TO_DISP}
        for d in sorted(docs - disp):
            if d in minor_d:
                disp.add(d)  # docs say so and some 5.0.0 instances agree: keep it
                notes.append(f"{d}: true for only some instances in 5.0.0 metadata ({_count(obs_cell, d)}); "
                             "the docs list it, so the class keeps it.")
            else:
                notes.append(f"{d}: listed by the AI2-THOR docs, but false for every instance in ai2thor 5.0.0 "
                             "metadata; the SDT follows the metadata.")
        for d in sorted(disp - docs):
            notes.append(f"{d}: true in ai2thor 5.0.0 metadata but not listed by the AI2-THOR docs; the SDT "
                         "follows the metadata.")
        for d in sorted(minor_d - disp):
            notes.append(f"{d}: true for only a minority of instances in 5.0.0 metadata ({_count(obs_cell, d)}); "
                         "not a class-level disposition.")
        for d in sorted(disp & {FLAG_TO_DISP[f] for f in major if f in FLAG_TO_DISP}):
            c = _count(obs_cell, d)
            if c and d not in minor_d:
                notes.append(f"{d}: true for most but not all instances in 5.0.0 metadata ({c}).")
    else:
        disp = set(docs)
        notes.append("No instance in the recorded 5.0.0 initial scenes (it appears only after an action); "
                     "dispositions follow the AI2-THOR docs.")
    for a in filter(None, row["alfred_action_classes"].split(";")):
        if a in ("Heatable", "Coolable", "Cleanable"):
            disp.add(a)
    return disp, notes, extra


def _count(cell: str, disp: str) -> str:
    for f, d in FLAG_TO_DISP.items():
        if d == disp:
            m = re.search(rf"{f}\((\d+/\d+)\)", cell)
            if m:
                return m.group(1)
    return ""


def description(t: str, disp: set[str], docs_text: str) -> str:
    name = LABELS.get(t, split_camel(t))
    parts = [GLOSS.get(t, f"{'An' if name[0] in 'aeiou' else 'A'} {name}.")]
    if docs_text:
        text = docs_text.strip().replace("recptacle", "receptacle").replace("automaticaly", "automatically")
        parts.append(text if text.endswith(".") else text + ".")
    else:
        lines = {
            "Pickupable": "Can be picked up.",
            "Moveable": "Can be pushed but not picked up.",
            "Openable": "Can be opened and closed.",
            "Toggleable": "Can be switched on and off.",
            "Receptacle": "Other objects can be placed in or on it.",
            "Breakable": "Will break if subjected to sufficient force.",
            "Dirtyable": "If dirty, will become clean if placed under running water.",
            "CanFillWithLiquid": "Will fill up with water if placed under a running water source.",
            "Cookable": "Will be cooked if heated by an active stove burner or a microwave that is on.",
        }
        for d in ["Pickupable", "Moveable", "Openable", "Toggleable", "Receptacle", "Breakable", "Dirtyable",
                  "CanFillWithLiquid", "Cookable"]:
            if d in disp:
                parts.append(lines[d])
        if not disp & set(lines):
            parts.append("A static scene object: it cannot be picked up, moved, opened, switched or used as a receptacle.")
    if t in SLICES_INTO:
        parts.append(f"Slicing it (SliceObject) produces {SLICES_INTO[t]}.")
    if "Heatable" in disp or "Coolable" in disp or "Cleanable" in disp:
        alf = [w for d, w in (("Heatable", "heated"), ("Coolable", "cooled"), ("Cleanable", "cleaned")) if d in disp]
        parts.append("In ALFRED tasks it can be " + ", ".join(alf[:-1]) + (" and " if len(alf) > 1 else "") + alf[-1] + ".")
    return " ".join(parts)


def build_objects(rows) -> Graph:
    g = Graph()
    ontology_header(g, "objects", "SDT object classes",
                    "One OWL class per AI2-THOR object type (130: the 125 docs types and 5 ALFRED-only names), "
                    "with labels, synonyms, textual descriptions and dispositions.", ["core"])
    all_types = []
    for row in rows:
        t = row["type"]
        all_types.append(SDT[t])
        c = SDT[t]
        disp, notes, _ = dispositions_of(row)
        g.add((c, RDF.type, OWL.Class))
        g.add((c, RDFS.subClassOf, SDT.ThorObject))
        label = LABELS.get(t, split_camel(t))
        g.add((c, RDFS.label, lit(label)))
        g.add((c, SDT.thorType, Literal(t)))
        g.add((c, RDFS.comment, lit(description(t, disp, row["contextual_interactions_docs"]))))
        for a in ALT.get(t, []):
            if a != label:
                g.add((c, SKOS.altLabel, lit(a)))
        for h in HIDDEN.get(t, []):
            g.add((c, SKOS.hiddenLabel, lit(h)))
        for d in sorted(disp):
            g.add((c, RDFS.subClassOf, restriction(g, SDT.hasDisposition, OWL.someValuesFrom, SDT[d])))
        for n in notes:
            g.add((c, SKOS.editorialNote, lit(n)))
        if t in SLICES_INTO:
            g.add((c, SDT.slicesInto, SDT[SLICES_INTO[t]]))
        if t in BREAKS_INTO:
            g.add((c, SDT.breaksInto, SDT[BREAKS_INTO[t]]))
        if t == "Egg":
            g.add((c, SKOS.editorialNote, lit("Not Cookable: ai2thor 5.0.0 metadata reports cookable=False for Egg "
                                             "(the docs' Microwave row says eggs cook); its EggCracked is cookable.")))
        if t == "StoveBurner":
            g.add((c, SKOS.editorialNote, lit("Not Toggleable: the docs say toggleable, but 5.0.0 metadata reports "
                                             "toggleable=False; burners are switched through a StoveKnob "
                                             "(sdt:controls). Metadata still reports isToggled.")))
        if t in ("DiningTable", "CoffeeTable", "SideTable"):
            g.add((c, SKOS.editorialNote, lit("ALFRED's VAL_RECEPTACLE_OBJECTS has one 'TableTop' list aliased to "
                                             "DiningTable, CoffeeTable and SideTable.")))
    # One type per object: the 130 types are pairwise disjoint.
    ad = BNode()
    g.add((ad, RDF.type, OWL.AllDisjointClasses))
    g.add((ad, OWL.members, rdf_list(g, sorted(all_types, key=str))))
    return g


def build_receptacles(rows) -> Graph:
    g = Graph()
    ontology_header(g, "receptacles", "SDT receptacle and appliance knowledge",
                    "Which types fit which receptacles (docs' compatible receptacles ∪ Unity PlacementRestrictions), "
                    "object-specific receptacles, receptacles that must be open, and appliance categories.",
                    ["core", "objects"])
    types = {r["type"] for r in rows}
    pairs: dict[str, set[str]] = {}
    for row in rows:
        o = row["type"]
        recs = set(receptacle_list(row["compatible_receptacles_docs"])) | set(receptacle_list(row["placement_restrictions_csharp"]))
        if o in ALFRED_ONLY_DISPOSITIONS and not recs:
            recs = set(receptacle_list(row["alfred_valid_receptacles"]))  # the only source for these names
        for r in recs:
            if r not in types:
                raise ValueError(f"{o}: receptacle {r!r} is not an object type")
            pairs.setdefault(r, set()).add(o)
    for r, objs in sorted(pairs.items()):
        accepted = set(OBJECT_SPECIFIC.get(r, objs))
        for o in sorted(objs):
            if o not in accepted:
                g.add((SDT[r], SKOS.editorialNote, lit(f"Unity lists {r} among {o}'s placement receptacles, but {r} "
                                                      f"is object-specific; {o} is not accepted.")))
                continue
            g.add((SDT[r], RDFS.subClassOf, restriction(g, SDT.canContain, OWL.someValuesFrom, SDT[o])))
    for r, accepted in OBJECT_SPECIFIC.items():
        c = SDT[r]
        g.add((c, RDFS.subClassOf, SDT.ObjectSpecificReceptacle))
        filler = SDT[accepted[0]] if len(accepted) == 1 else _union(g, accepted)
        g.add((c, RDFS.subClassOf, restriction(g, SDT.canContain, OWL.allValuesFrom, filler)))
        g.add((c, SDT.capacity, Literal(1)))
        for o in accepted:  # the accepted types are always compatible
            g.add((c, RDFS.subClassOf, restriction(g, SDT.canContain, OWL.someValuesFrom, SDT[o])))
    for names, cat in [(MUST_BE_OPEN, "MustBeOpenToPlaceReceptacle"), (ENCLOSING, "EnclosingReceptacle"),
                       (SURFACE, "SurfaceReceptacle"), (BASIN, "BasinReceptacle"),
                       (MUST_BE_CLOSED_TO_TOGGLE_ON, "MustBeClosedToToggleOn"), (MUST_BE_OFF_TO_OPEN, "MustBeOffToOpen"),
                       (LAMPS, "Lamp"), (SLICING_TOOLS, "SlicingTool"), (WATER_SOURCES, "WaterSource")]:
        for n in names:
            g.add((SDT[n], RDFS.subClassOf, SDT[cat]))
    for row in rows:
        _, _, extra = dispositions_of(row)
        if "isHeatSource" in extra:
            g.add((SDT[row["type"]], RDFS.subClassOf, SDT.HeatSource))
        if "isColdSource" in extra:
            g.add((SDT[row["type"]], RDFS.subClassOf, SDT.ColdSource))
    return g


def _union(g: Graph, names: list[str]) -> BNode:
    u = BNode()
    g.add((u, RDF.type, OWL.Class))
    g.add((u, OWL.unionOf, rdf_list(g, [SDT[n] for n in names])))
    return u


RULES = [
    # name, placedIn, containerPlacedIn, activatedBy, relation, requiresClosed, appliesTo, state, priority, comment
    ("FridgeCoolingRule", ["Fridge"], None, None, None, True, "Coolable", "Cold", 10,
     "A Coolable object inside a Fridge becomes Cold. Unity's ColdZone cools on contact (door state does not "
     "matter), but ALFRED counts cooling when the Fridge is closed (CloseObject) with the object inside, so the "
     "rule requires the Fridge closed."),
    ("MicrowaveHeatingRule", ["Microwave"], None, "Microwave", "self", True, "Heatable", "Hot", 10,
     "A Heatable object inside a closed Microwave that is switched on becomes Hot. This is the heating ALFRED "
     "counts (ToggleObjectOn of the Microwave)."),
    ("MicrowaveCookingRule", ["Microwave"], None, "Microwave", "self", True, "Cookable", "Cooked", 5,
     "A Cookable object inside a Microwave that is on is cooked (Unity HeatZone; BreadSliced is not toasted "
     "by a microwave)."),
    ("StoveHeatingRule", ["Pot", "Pan"], "StoveBurner", "StoveKnob", "controls", False, "Heatable", "Hot", 5,
     "A Heatable object in a Pot or Pan standing on a StoveBurner becomes Hot while the StoveKnob that "
     "controls that burner is on. ALFRED does not count stove heating."),
    ("StoveCookingRule", ["Pot", "Pan"], "StoveBurner", "StoveKnob", "controls", False, "Cookable", "Cooked", 8,
     "A Cookable object (e.g. Potato, PotatoSliced, EggCracked) in a Pot or Pan on a StoveBurner is cooked "
     "while the StoveKnob that controls that burner is on."),
    ("ToasterCookingRule", ["Toaster"], None, "Toaster", "self", False, "Cookable", "Cooked", 8,
     "A BreadSliced in a Toaster that is on is toasted (cooked)."),
    ("ToasterHeatingRule", ["Toaster"], None, "Toaster", "self", False, "Heatable", "Hot", 3,
     "What is in a Toaster that is on touches its heat zone and becomes Hot. ALFRED does not count it."),
    ("CoffeeMachineFillingRule", ["CoffeeMachine"], None, "CoffeeMachine", "self", False, "CanFillWithLiquid",
     "Filled", 5, "An empty Mug in a CoffeeMachine that is on fills with coffee (fillLiquid \"coffee\")."),
    ("CoffeeMachineHeatingRule", ["CoffeeMachine"], None, "CoffeeMachine", "self", False, "CanFillWithLiquid",
     "Hot", 3, "Filling a Mug with coffee makes it Hot (Unity Fill.cs). ALFRED does not count it."),
    ("SinkCleaningRule", ["SinkBasin"], None, "Faucet", "flowsInto", False, "Cleanable", "Clean", 10,
     "A Cleanable object in a SinkBasin becomes clean when the Faucet over it is switched on. This is the "
     "cleaning ALFRED counts (ToggleObjectOn of the Faucet cleans everything in the closest SinkBasin)."),
    ("SinkDirtCleaningRule", ["SinkBasin"], None, "Faucet", "flowsInto", False, "Dirtyable", "Clean", 8,
     "A dirty Dirtyable object under the running water of a Faucet becomes clean (Unity Dirty.cs; Unity "
     "cleans only what the stream touches, ALFRED everything in the basin)."),
    ("SinkFillingRule", ["SinkBasin"], None, "Faucet", "flowsInto", False, "CanFillWithLiquid", "Filled", 5,
     "An empty fillable object under a running Faucet fills with water."),
    ("BathtubCleaningRule", ["BathtubBasin"], None, "ShowerHead", "flowsInto", False, "Dirtyable", "Clean", 2,
     "A dirty Dirtyable object under the running water of a ShowerHead becomes clean. ALFRED does not count it."),
    ("BathtubFillingRule", ["BathtubBasin"], None, "ShowerHead", "flowsInto", False, "CanFillWithLiquid", "Filled", 2,
     "An empty fillable object under a running ShowerHead fills with water."),
]


def build_rules() -> Graph:
    g = Graph()
    ontology_header(g, "rules", "SDT contextual interaction rules",
                    "The paper's 'Rules and Interaction Properties' as queryable individuals: heat and cold sources, "
                    "running water, slicing and breaking.", ["core", "states", "objects"])
    for (name, placed, cont, act, rel, closed, applies, state, prio, comment) in RULES:
        r = SDT[name]
        g.add((r, RDF.type, OWL.NamedIndividual))
        g.add((r, RDF.type, SDT.InteractionRule))
        g.add((r, RDFS.label, lit(split_camel(name))))
        g.add((r, RDFS.comment, lit(comment)))
        for p in placed:
            g.add((r, SDT.placedIn, SDT[p]))
        if cont:
            g.add((r, SDT.containerPlacedIn, SDT[cont]))
        if act:
            g.add((r, SDT.activatedBy, SDT[act]))
            g.add((r, SDT.activatorRelation, SDT[rel]))
        g.add((r, SDT.requiresClosed, Literal(closed)))
        g.add((r, SDT.appliesTo, SDT[applies]))
        g.add((r, SDT.producesState, SDT[state]))
        g.add((r, SDT.priority, Literal(prio)))
    s = SDT.KnifeSlicingRule
    g.add((s, RDF.type, OWL.NamedIndividual))
    g.add((s, RDF.type, SDT.SlicingRule))
    g.add((s, RDFS.label, lit("knife slicing rule")))
    g.add((s, RDFS.comment, lit("SliceObject on a Sliceable object not in hand, holding a Knife or ButterKnife, "
                               "marks it sliced (isSliced) and spawns its sdt:slicesInto pieces, ids "
                               "'<sourceId>|<Type>_<n>'. Unity 5.0.0 checks no tool; ALFRED requires a held knife "
                               "('Knife' in the held type, so ButterKnife counts). Slicing a cooked object gives "
                               "cooked pieces.")))
    for tool in SLICING_TOOLS:
        g.add((s, SDT.usesTool, SDT[tool]))
    g.add((s, SDT.appliesTo, SDT.Sliceable))
    g.add((s, SDT.producesState, SDT.Sliced))
    g.add((s, SDT.priority, Literal(10)))
    b = SDT.ImpactBreakingRule
    g.add((b, RDF.type, OWL.NamedIndividual))
    g.add((b, RDF.type, SDT.BreakingRule))
    g.add((b, RDFS.label, lit("impact breaking rule")))
    g.add((b, RDFS.comment, lit("A Breakable object subjected to enough force (a drop, a throw, or BreakObject) "
                               "breaks (isBroken). An Egg becomes EggCracked (sdt:breaksInto); a broken CellPhone, "
                               "Laptop or Television is switched off and cannot be switched on.")))
    g.add((b, SDT.appliesTo, SDT.Breakable))
    g.add((b, SDT.producesState, SDT.Broken))
    g.add((b, SDT.priority, Literal(5)))
    return g


def build_top() -> Graph:
    g = Graph()
    ontology_header(g, "", "Semantic Digital Twin (SDT) of AI2-THOR",
                    "The SDT ontology of sdt-planner (after Naeem, Melnik, Beetz, 'Grounding Language Models with "
                    "Semantic Digital Twins for Robotic Planning'). This top ontology imports every module.",
                    [m for m in MODULES])
    top = URIRef(BASE)
    g.add((top, DCTERMS.source, lit("AI2-THOR object-types documentation (Apache-2.0); Unity SimObjType.cs "
                                    "placement restrictions (Apache-2.0); ai2thor 5.0.0 scene metadata recorded in "
                                    "Kajiih/rl_ai2thor (MIT); ALFRED gen/constants.py (MIT).")))
    g.add((top, URIRef("http://purl.org/vocab/vann/preferredNamespacePrefix"), Literal("sdt")))
    g.add((top, URIRef("http://purl.org/vocab/vann/preferredNamespaceUri"), Literal(str(SDT))))
    return g


HEADERS = {
    "sdt.ttl": "SDT top ontology: imports every module. Source of truth is the Turtle in this folder;\n"
               "ontology/sdt.owl is generated from it (python -m sdt_kg.owl_export).",
    "sdt-core.ttl": "SDT core: top classes, dispositions (SOMA style), defined <Disposition>Object classes,\n"
                    "object categories, rule/state/action vocabulary.",
    "sdt-states.ttl": "SDT object states: each names the ABox property and value that test it, plus the\n"
                      "words instructions use (labels and skos:altLabel).",
    "sdt-abox.ttl": "SDT ABox vocabulary: scene-instance and agent properties mirroring ai2thor 5.0.0 metadata.",
    "sdt-objects.ttl": "SDT object classes: the 130 AI2-THOR types. Dispositions follow ai2thor 5.0.0 metadata\n"
                       "where it and the docs disagree; each difference is a skos:editorialNote on the class.",
    "sdt-receptacles.ttl": "SDT receptacle knowledge: canContain (docs + Unity PlacementRestrictions),\n"
                           "object-specific receptacles, must-be-open receptacles, appliance categories.",
    "sdt-rules.ttl": "SDT contextual interaction rules (heating, cooling, cleaning, filling, slicing, breaking).\n"
                     "sdt:priority 10 marks the rule ALFRED's evaluation counts.",
}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--force", action="store_true", help="overwrite the Turtle files (destroys hand edits)")
    ap.add_argument("--out", type=Path, default=ROOT / "ontology", help="output folder")
    args = ap.parse_args(argv)
    rows = load_rows()
    graphs = {
        "sdt.ttl": build_top(), "sdt-core.ttl": build_core(), "sdt-states.ttl": build_states(),
        "sdt-abox.ttl": build_abox(), "sdt-objects.ttl": build_objects(rows),
        "sdt-receptacles.ttl": build_receptacles(rows), "sdt-rules.ttl": build_rules(),
    }
    for fname, g in graphs.items():
        path = args.out / fname
        if path.exists() and not args.force:
            print(f"refusing to overwrite {path} (the Turtle is the source now; pass --force)", file=sys.stderr)
            return 2
        write_atomic(path, serialize_sorted(g, header=HEADERS[fname]))
        print(f"wrote {path} ({len(g)} triples)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
