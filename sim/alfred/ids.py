"""ALFRED / AI2-THOR objectId arithmetic.

AI2-THOR builds an objectId from the object's position at scene setup:
``Type|fmt(x)|fmt(y)|fmt(z)``, where ``fmt`` is the C# ``float.ToString("00.00")`` with an
explicit ``+`` for non-negatives. Two details of that C# formatting matter for ALFRED ids:

* a ``float`` is first reduced to 7 significant digits, then rounded half away from zero,
  so ``-1.06499982`` prints as ``-01.07`` (``-1.065000`` → away from zero);
* a negative value that rounds to zero prints as ``00.00`` with no sign
  (``CounterTop|-00.08|+01.15|00.00`` in real 5.0.0 metadata).

Child objects append ``|<ChildType>`` (``Sink|…|SinkBasin``) and slices append
``|<Type>Sliced_<n>``.

>>> fmt_coord(-1.06499982), fmt_coord(0.595), fmt_coord(-0.004), fmt_coord(2.451)
('-01.07', '+00.60', '00.00', '+02.45')
>>> make_object_id("Apple", {"x": -0.47, "y": 1.15, "z": 0.48})
'Apple|-00.47|+01.15|+00.48'
>>> parse_object_id("Sink|-02.54|+00.66|+00.25|SinkBasin")
ParsedId(object_type='SinkBasin', x=-2.54, y=0.66, z=0.25, base_id='Sink|-02.54|+00.66|+00.25', suffix='SinkBasin')
"""
from __future__ import annotations

import re
import struct
from dataclasses import dataclass
from decimal import ROUND_HALF_UP, Decimal
from typing import Mapping

# ALFRED (ai2thor 2.1.0) type names that 5.0.0 spells differently (§1.1: ALFRED-only names).
ALFRED_TYPE_ALIASES: dict[str, str] = {"Glassbottle": "Bottle"}

_NUM = r"[+-]?\d+\.\d+"
_ID_RE = re.compile(rf"^(?P<type>[A-Za-z]+)\|(?P<x>{_NUM})\|(?P<y>{_NUM})\|(?P<z>{_NUM})(?:\|(?P<suffix>.+))?$")


def _float32(v: float) -> float:
    """Round-trip through IEEE single precision, as Unity stores positions."""
    return struct.unpack("f", struct.pack("f", float(v)))[0]


def fmt_coord(v: float) -> str:
    """Format one coordinate exactly like AI2-THOR's objectId (C# ``"00.00"`` on a float)."""
    seven = Decimal(f"{_float32(v):.6e}")  # C# float formatting keeps 7 significant digits first
    rounded = seven.quantize(Decimal("0.01"), rounding=ROUND_HALF_UP)  # half away from zero
    if rounded == 0:
        return "00.00" if v < 0 else "+00.00"  # small negatives lose their sign (§4.1 obs)
    sign = "-" if rounded < 0 else "+"
    return f"{sign}{abs(rounded):05.2f}"


def make_object_id(object_type: str, position: Mapping[str, float]) -> str:
    """``Type|fmt(x)|fmt(y)|fmt(z)`` from a position dict."""
    return "|".join([object_type, fmt_coord(position["x"]), fmt_coord(position["y"]), fmt_coord(position["z"])])


def alfred_type(object_name: str) -> str:
    """ALFRED ``objectName`` (``Mug_291e6e8a``) → object type (``Mug``)."""
    return object_name.split("_")[0]


def thor_type(alfred_type_name: str) -> str:
    """ALFRED type → 5.0.0 type (identity except the few renamed types)."""
    return ALFRED_TYPE_ALIASES.get(alfred_type_name, alfred_type_name)


@dataclass(frozen=True)
class ParsedId:
    """An objectId split into its parts; ``object_type`` is the child's type for child ids."""

    object_type: str
    x: float
    y: float
    z: float
    base_id: str
    suffix: str | None

    @property
    def is_slice(self) -> bool:
        return bool(self.suffix) and "Sliced_" in (self.suffix or "")

    @property
    def position(self) -> dict[str, float]:
        return {"x": self.x, "y": self.y, "z": self.z}


def parse_object_id(object_id: str) -> ParsedId | None:
    """Split an objectId; ``None`` when it is not of the ``Type|x|y|z[|suffix]`` form."""
    m = _ID_RE.match(object_id)
    if not m:
        return None
    suffix = m.group("suffix")
    base = object_id if suffix is None else object_id[: -(len(suffix) + 1)]
    if suffix is None:
        obj_type = m.group("type")
    elif "_" in suffix:  # slice / crack pieces: AppleSliced_2 → AppleSliced
        obj_type = suffix.split("_")[0]
    else:  # child objects: Sink|…|SinkBasin
        obj_type = suffix
    return ParsedId(obj_type, float(m.group("x")), float(m.group("y")), float(m.group("z")), base, suffix)
