"""Generate ``sim/data/thor_types.json``: the emulator world's own AI2-THOR type facts.

The emulator is the world and must not read the ontology at run time (the SDT is
the robot's knowledge; letting the world consult it would make validation check
itself). This script derives the world's facts once from the project's type table
``ontology/source_object_types.csv`` plus the Unity ``ReceptacleRestrictions``
class lists and slicing prefabs, and writes a plain JSON file the emulator loads.

Run: ``python -m sim.tools.gen_thor_types`` (idempotent; output is sorted).
"""
from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[2]
CSV_PATH = ROOT / "ontology" / "source_object_types.csv"
OUT_PATH = ROOT / "sim" / "data" / "thor_types.json"

# Unity ReceptacleRestrictions (SimObjType.cs) class lists, fact sheet §1.3.
IN_RECEPTACLES = ["Drawer", "Cabinet", "Fridge", "Microwave", "LaundryHamper", "Box"]
ON_RECEPTACLES = ["DiningTable", "TVStand", "CoffeeTable", "SideTable", "Desk", "Dresser", "CounterTop",
                  "Shelf", "ArmChair", "Sofa", "Ottoman", "StoveBurner", "Bathtub", "Plate", "Floor"]
IN_BOTTOM_FOUR = ["Cup", "Bowl", "GarbageCan", "Sink", "BathtubBasin", "Pan", "Pot"]
MUST_BE_OPEN = ["Drawer", "Cabinet", "LaundryHamper", "Microwave", "Fridge", "Box"]
ALWAYS_UPRIGHT = ["Pot", "Pan", "Bowl", "Plate", "Bread", "Cup", "Mug", "Laptop", "SaltShaker", "PepperShaker",
                  "AlarmClock", "Box", "SoapBottle", "SoapBottleFilled", "Kettle", "Bottle", "CreditCard",
                  "RemoteControl", "Candle", "SprayBottle", "Statue", "Vase", "KeyChain", "CD", "Book",
                  "EggCracked", "Dumbbell", "TableTopDecor"]
# Object-specific receptacles and the types each accepts (§1.3, C4 ObjectSpecificReceptacle.cs).
OBJECT_SPECIFIC = {"CoffeeMachine": ["Mug"], "Toaster": ["BreadSliced"], "StoveBurner": ["Pot", "Pan", "Kettle"],
                   "ToiletPaperHanger": ["ToiletPaper"], "TowelHolder": ["Towel"], "HandTowelHolder": ["HandTowel"]}
# §2.8: toggling these requires them closed; these must be off to be opened.
MUST_BE_CLOSED_TO_TURN_ON = ["Microwave"]
MUST_BE_OFF_TO_OPEN = ["Microwave", "Laptop"]
# §2.1 heat zones: which heat sources cook and whether they toast BreadSliced (HeatZone.CanToastBread).
HEAT_ZONES = {"Microwave": {"toasts_bread": False}, "Toaster": {"toasts_bread": True},
              "StoveBurner": {"toasts_bread": True}}
# §2.4 coffee machine fills a mug with coffee; §2.3/2.4 running water sources.
LIQUID_DISPENSERS = {"CoffeeMachine": "coffee"}
WATER_SOURCES = ["Faucet", "ShowerHead"]
BASIN_TYPES = ["SinkBasin", "BathtubBasin"]
# §2.5 slicing prefabs. Piece counts: at least (max piece index in ALFRED valid_seen ids) + 1
# (Tomato/Lettuce/Bread reach _6 there); Apple _7 appears in ALFRED train ids.
SLICES = {"Apple": ["AppleSliced", 8], "Bread": ["BreadSliced", 10], "Lettuce": ["LettuceSliced", 7],
          "Potato": ["PotatoSliced", 8], "Tomato": ["TomatoSliced", 7], "Egg": ["EggCracked", 1]}
BREAKS = {"Egg": "EggCracked"}
# §2.1 HeatZone: BreadSliced is cooked only by zones with CanToastBread (not by microwaves).
TOAST_ONLY = ["BreadSliced"]
# §3.4 openable objects that are themselves not opened into (Laptop, Book, ...) need nothing extra.
# §1.3 UseParentObjectIDasPrefix (child basins).
CHILD_BASINS = ["SinkBasin", "BathtubBasin"]

FLAG_WORDS = {"pickupable": "pickupable", "receptacle": "receptacle", "openable": "openable",
              "toggleable": "toggleable", "sliceable": "sliceable", "breakable": "breakable",
              "cookable": "cookable", "dirtyable": "dirtyable", "fillable": "canFillWithLiquid",
              "canFillWithLiquid": "canFillWithLiquid", "moveable": "moveable"}
SALIENT = {"AppleSliced": ["Food"], "BreadSliced": ["Food"], "LettuceSliced": ["Food"],
           "PotatoSliced": ["Food"], "TomatoSliced": ["Food"], "EggCracked": ["Food"]}


def _flags(cell: str) -> dict[str, bool]:
    """Parse 'pickupable;breakable(22/30) [n=..]' into {flag: True} for flags true in any instance."""
    out: dict[str, bool] = {}
    cell = cell.split("[")[0]
    for part in cell.split(";"):
        word = part.strip().split("(")[0].split(" ")[0]
        if word in FLAG_WORDS:
            out[FLAG_WORDS[word]] = True
    return out


def build() -> dict[str, Any]:
    types: dict[str, Any] = {}
    with CSV_PATH.open(newline="", encoding="utf-8") as fh:
        for row in csv.DictReader(fh):
            t = row["type"]
            restr = row["placement_restrictions_csharp"].strip()
            entry: dict[str, Any] = {
                # None = no entry in PlacementRestrictions: any receptacle allowed (§1.3).
                "placement_restrictions": None if (not restr or restr.startswith("(no entry")) else sorted(restr.split(";")),
                # default capability flags for objects this world creates (slices, cracked eggs).
                "default_flags": _flags(row["observed_flags_ai2thor5"]) or _flags(row["actionable_properties_docs"]),
            }
            types[t] = entry
    return {
        "_comment": "Generated by sim/tools/gen_thor_types.py from ontology/source_object_types.csv and Unity "
                    "ReceptacleRestrictions (AI2-THOR, Apache-2.0). Do not edit by hand.",
        "types": dict(sorted(types.items())),
        "in_receptacles": IN_RECEPTACLES,
        "on_receptacles": ON_RECEPTACLES,
        "in_bottom_four_corners": IN_BOTTOM_FOUR,
        "must_be_open_to_place": MUST_BE_OPEN,
        "always_place_upright": ALWAYS_UPRIGHT,
        "object_specific_receptacles": OBJECT_SPECIFIC,
        "must_be_closed_to_turn_on": MUST_BE_CLOSED_TO_TURN_ON,
        "must_be_off_to_open": MUST_BE_OFF_TO_OPEN,
        "heat_zones": HEAT_ZONES,
        "liquid_dispensers": LIQUID_DISPENSERS,
        "water_sources": WATER_SOURCES,
        "basin_types": BASIN_TYPES,
        "slices": SLICES,
        "breaks": BREAKS,
        "toast_only": TOAST_ONLY,
        "salient_materials": SALIENT,
    }


def main() -> None:
    OUT_PATH.write_text(json.dumps(build(), indent=1, sort_keys=False) + "\n", encoding="utf-8")
    print(f"wrote {OUT_PATH.relative_to(ROOT)}")


if __name__ == "__main__":
    main()
