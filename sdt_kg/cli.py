"""``sdt query``, ``sdt check`` and ``sdt onto validate|export`` (registered by planner.cli).

Exit codes: ``check`` 0 valid, 1 invalid, 2 error; ``query`` 0 ok, 2 error;
``onto validate`` 0 valid, 1 invalid.
"""
from __future__ import annotations

import argparse
import copy
import csv
import io
import json
import sys
from pathlib import Path
from typing import Any, Sequence

from .errors import SDTError


def register(subparsers: Any, context: Any) -> None:
    """Add this package's subcommands; ``context`` gives ``scene_loader(name)`` and ``scene_names()``."""

    def common(p: argparse.ArgumentParser) -> None:
        p.add_argument("--backend", default=None, help="store backend: oxigraph (default) or rdflib")
        p.add_argument("--reasoner", default="hermit", choices=["hermit", "owlrl", "none"],
                       help="TBox reasoner (hermit falls back to owlrl without Java; cached on disk)")
        p.add_argument("--ontology-dir", type=Path, default=None, help="ontology folder (default: the packaged one)")

    q = subparsers.add_parser("query", help="run a SPARQL query over the SDT (TBox + closure + scene)")
    q.add_argument("sparql", help="SELECT, ASK or CONSTRUCT; sdt: rdf: rdfs: owl: xsd: skos: are predeclared")
    q.add_argument("--scene", default=None, help="scene to load as the ABox, e.g. FloorPlan1")
    q.add_argument("--state-json", type=Path, default=None, help="ai2thor metadata JSON to use as the ABox")
    q.add_argument("--format", choices=["table", "json", "csv"], default="table")
    common(q)
    q.set_defaults(func=lambda a: _query(a, context))

    c = subparsers.add_parser("check", help="C_a: is ACTION valid on OBJECT [TARGET] in a scene state?")
    c.add_argument("action", help="e.g. PickupObject, PutObject, OpenObject, ToggleObjectOn, SliceObject")
    c.add_argument("object", nargs="?", default=None, help="objectId or type name (none for Crouch/Stand/Look*)")
    c.add_argument("target", nargs="?", default=None, help="receptacle for PutObject (objectId or type name)")
    c.add_argument("--scene", default=None, help="scene, e.g. FloorPlan1")
    c.add_argument("--state-json", type=Path, default=None,
                   help="ai2thor metadata JSON to use as the state (e.g. with the agent holding something)")
    c.add_argument("--holding", metavar="OBJ", default=None,
                   help="set up the state with the agent holding OBJ (objectId or type name; the nearest of the type)")
    c.add_argument("--open", metavar="OBJ", action="append", default=[], help="set up the state with OBJ open (repeatable)")
    c.add_argument("--on", metavar="OBJ", action="append", default=[],
                   help="set up the state with OBJ switched on (repeatable)")
    c.add_argument("--json", action="store_true", help="print the result as JSON")
    common(c)
    c.set_defaults(func=lambda a: _check(a, context))

    o = subparsers.add_parser("onto", help="ontology tools: validate, export, import (a Protégé edit)")
    osub = o.add_subparsers(dest="onto_command", metavar="SUBCOMMAND")
    v = osub.add_parser("validate", help="SHACL shapes + reasoner consistency (exit 0 valid, 1 invalid)")
    v.add_argument("--dir", type=Path, default=None, help="ontology folder (default: the packaged one)")
    v.add_argument("--reasoner", default="hermit", choices=["hermit", "owlrl", "none"])
    v.add_argument("--scene", default=None, help="also validate this scene's ABox against the ABox shapes")
    v.set_defaults(func=lambda a: _validate(a, context))
    e = osub.add_parser("export", help="export the merged ontology as RDF/XML (owl) or sorted Turtle (ttl)")
    formats = ["owl", "ttl"]  # add_export_format appends the formats other packages add (the planner's pddl)
    e.add_argument("--format", choices=formats, default="owl")
    e.add_argument("-o", "--output", type=Path, default=None, help="file to write (default: stdout)")
    e.add_argument("--dir", type=Path, default=None, help="ontology folder (default: the packaged one)")
    e.set_defaults(func=_export)
    register.export_parser, register.export_formats = e, formats  # type: ignore[attr-defined]
    o.set_defaults(func=lambda a: (o.print_help(), 2)[1])
    # sub-subcommands registered by other packages (e.g. "onto import") can use this parser
    register.onto_subparsers = osub  # type: ignore[attr-defined]
    from sdt_kg.protege import register_cli  # `sdt onto import FILE`: the Protégé round trip

    register_cli(osub)


def _err(msg: str) -> int:
    one = " | ".join(line.strip() for line in str(msg).splitlines() if line.strip())  # the CLI's errors are one line
    print(f"error: {one}", file=sys.stderr)
    return 2


def _check_metadata(md: Any, source: str) -> dict[str, Any]:
    """The ai2thor metadata shape the ABox reads (SDTError naming the first wrong field otherwise)."""
    if not isinstance(md, dict) or not isinstance(md.get("objects"), list):
        raise SDTError(f"{source}: expected ai2thor metadata, a JSON object with an 'objects' list "
                       f"(got {type(md.get('objects') if isinstance(md, dict) else md).__name__})")
    for i, o in enumerate(md["objects"]):
        if not isinstance(o, dict):
            raise SDTError(f"{source}: objects[{i}] is a {type(o).__name__}, expected an object")
        for key in ("objectId", "objectType"):
            if not isinstance(o.get(key), str):
                raise SDTError(f"{source}: objects[{i}].{key} must be a string, got {o.get(key)!r}")
        for key, want in (("parentReceptacles", list), ("receptacleObjectIds", list), ("position", dict)):
            if o.get(key) is not None and not isinstance(o[key], want):
                raise SDTError(f"{source}: objects[{i}].{key} must be a {want.__name__} or null, "
                               f"got {type(o[key]).__name__}")
    return md


def _find_object(md: dict[str, Any], name: str, option: str) -> dict[str, Any]:
    """The object an option names: an objectId, else the nearest object of that type (case-insensitive)."""
    from .errors import UnknownNameError

    objs = md["objects"]
    exact = [o for o in objs if o["objectId"] == name]
    if exact:
        return exact[0]
    typed = [o for o in objs if o["objectType"].lower() == name.lower()]
    if not typed:
        raise UnknownNameError("object", name, sorted({o["objectType"] for o in objs}), f" for {option}")
    return min(typed, key=lambda o: (float(o.get("distance") or 0.0), o["objectId"]))


def apply_state_options(md: dict[str, Any], holding: str | None = None, open_: Sequence[str] = (),
                        on: Sequence[str] = ()) -> dict[str, Any]:
    """A copy of ``md`` set up as the simulator would leave it: OBJ held (off its receptacle), opened, switched on."""
    md = copy.deepcopy(md)
    for name in open_:
        o = _find_object(md, name, "--open")
        if o.get("openable") is False:
            raise SDTError(f"--open {name}: {o['objectId']} cannot be opened (its metadata says openable: false)")
        o["isOpen"], o["openness"] = True, 1.0
    for name in on:
        o = _find_object(md, name, "--on")
        if o.get("toggleable") is False:
            raise SDTError(f"--on {name}: {o['objectId']} cannot be switched on (its metadata says toggleable: false)")
        o["isToggled"] = True
    if holding:
        held = _find_object(md, holding, "--holding")
        if held.get("pickupable") is False:
            raise SDTError(f"--holding {holding}: {held['objectId']} cannot be picked up (pickupable: false)")
        oid = held["objectId"]
        for o in md["objects"]:
            if o["objectId"] == oid:
                o["isPickedUp"], o["parentReceptacles"] = True, None
            elif o.get("receptacleObjectIds") and oid in o["receptacleObjectIds"]:
                o["receptacleObjectIds"] = [i for i in o["receptacleObjectIds"] if i != oid]
        md["inventoryObjects"] = [{"objectId": oid, "objectType": held["objectType"]}]
    return md


def _state(args: argparse.Namespace, context: Any, required: bool) -> dict[str, Any] | None:
    md = _base_state(args, context, required)
    flags = (getattr(args, "holding", None), getattr(args, "open", ()) or (), getattr(args, "on", ()) or ())
    if md is not None and any(flags):
        md = apply_state_options(md, *flags)
    return md


def _base_state(args: argparse.Namespace, context: Any, required: bool) -> dict[str, Any] | None:
    if args.state_json is not None:
        try:
            md = json.loads(Path(args.state_json).read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            raise SDTError(f"cannot read --state-json {args.state_json}: {exc}") from exc
        if isinstance(md, dict) and "metadata" in md and "objects" not in md:
            md = md["metadata"]  # an Event dump
        md = _check_metadata(md, f"--state-json {args.state_json}")
        if args.scene:
            md.setdefault("sceneName", args.scene)
        return md
    if args.scene is not None:
        try:
            return context.scene_loader(args.scene)
        except (ValueError, KeyError) as exc:
            raise SDTError(str(exc)) from exc
    if required:
        raise SDTError("give --scene FloorPlanN or --state-json FILE")
    return None


def _load(args: argparse.Namespace, md: dict[str, Any] | None):  # type: ignore[no-untyped-def]
    from .sdt import SDT

    sdt = SDT.load(backend=args.backend, reasoner=args.reasoner, ontology_dir=args.ontology_dir)
    if md is not None:
        try:
            sdt.load_scene(md)
        except (TypeError, AttributeError, ValueError) as exc:  # a field of the wrong type deep in the metadata
            if isinstance(exc, SDTError):
                raise
            raise SDTError(f"the state is not valid ai2thor metadata: {type(exc).__name__}: {exc}") from exc
    return sdt


def _query(args: argparse.Namespace, context: Any) -> int:
    try:
        sdt = _load(args, _state(args, context, required=False))
        head = args.sparql.lstrip()
        kind = _query_kind(head)
        if kind == "ASK":
            ans = sdt.ask(args.sparql)
            print(json.dumps({"boolean": ans}) if args.format == "json" else str(ans).lower())
            return 0
        if kind in ("CONSTRUCT", "DESCRIBE"):
            g = sdt.construct(args.sparql)
            print(g.serialize(format="json-ld" if args.format == "json" else "turtle"))
            return 0
        names, rows = sdt.select_terms(args.sparql)
    except SDTError as exc:
        return _err(str(exc))
    from .conditions import display

    if args.format == "json":
        out = [{n: (None if v is None else (v.toPython() if hasattr(v, "toPython") else str(v))) for n, v in zip(names, r)} for r in rows]
        print(json.dumps(out, default=str, indent=1))
    elif args.format == "csv":
        buf = io.StringIO()
        w = csv.writer(buf)
        w.writerow(names)
        for r in rows:
            w.writerow(["" if v is None else str(v) for v in r])
        print(buf.getvalue(), end="")
    else:
        cells = [[("" if v is None else display(v)) for v in r] for r in rows]
        widths = [max([len(n)] + [len(c[i]) for c in cells]) for i, n in enumerate(names)]
        print("  ".join(n.ljust(w) for n, w in zip(names, widths)))
        print("  ".join("-" * w for w in widths))
        for c in cells:
            print("  ".join(x.ljust(w) for x, w in zip(c, widths)))
        print(f"({len(rows)} row{'s' if len(rows) != 1 else ''})")
    return 0


def _query_kind(text: str) -> str:
    import re

    body = re.sub(r"(?im)^\s*(PREFIX|BASE)\s+[^\n]*\n", "", text + "\n").lstrip()
    word = body.split(None, 1)[0].upper() if body else ""
    return word if word in ("ASK", "CONSTRUCT", "DESCRIBE") else "SELECT"


def _check(args: argparse.Namespace, context: Any) -> int:
    try:
        md = _state(args, context, required=True)
        sdt = _load(args, md)
        target = None if args.target in (None, "0") else args.target
        r = sdt.check(args.action, args.object, target)
    except SDTError as exc:
        if args.json:
            print(json.dumps({"error": str(exc), "close_matches": getattr(exc, "close_matches", [])}))
        return _err(str(exc))
    if args.json:
        print(json.dumps(r.to_dict(), indent=1))
    else:
        args_text = " ".join(x for x in (r.object_id, r.target_id) if x)
        print(f"{'valid' if r.valid else 'invalid'}: {r.action} {args_text}".rstrip())
        if not r.valid:
            print(f"  {r.explanation}")
            print(f"  failed: {', '.join(r.failed_parts)}")
        elif getattr(r, "no_op", False):
            print(f"  no-op: {r.note}")  # the world would do it, but nothing would change
    return 0 if r.valid else 1


def _validate(args: argparse.Namespace, context: Any) -> int:
    from ontology import source_dir

    from .sdt import default_ontology_dir
    from .validate import validate

    directory = (args.dir or source_dir() or default_ontology_dir()).resolve()  # the checkout's, when in one
    try:
        scene = context.scene_loader(args.scene) if args.scene else None
        report = validate(directory, reasoner=args.reasoner, scene=scene)
    except (SDTError, ValueError) as exc:
        return _err(str(exc))
    print(report.text())
    print(f"(validated {directory})", file=sys.stderr)
    return 0 if report.conforms else 1


_EXPORT_HANDLERS: dict[str, Any] = {}  # format -> handler(args) -> exit code, added by other packages


def add_export_format(name: str, handler: Any, configure: Any = None) -> None:
    """Add ``sdt onto export --format NAME`` to the parser :func:`register` built last (sdt_kg never imports
    the package that adds it); ``configure(parser)`` adds the format's own options."""
    if name not in register.export_formats:  # type: ignore[attr-defined]
        register.export_formats.append(name)  # type: ignore[attr-defined]
        if configure is not None:
            configure(register.export_parser)  # type: ignore[attr-defined]
    _EXPORT_HANDLERS[name] = handler


def _export(args: argparse.Namespace) -> int:
    if args.format in _EXPORT_HANDLERS:
        return int(_EXPORT_HANDLERS[args.format](args))
    from ontology import source_dir
    from rdflib import Graph

    from .owl_export import OWL_FILE, export_graph, owl_document, write_owl
    from .sdt import default_ontology_dir
    from .transaction import module_texts, read_lock, save_base
    from .turtle import serialize_sorted, write_atomic

    directory = (args.dir or source_dir() or default_ontology_dir()).resolve()
    try:
        if args.format == "owl" and args.output is not None and args.output.resolve() == directory / OWL_FILE:
            print(f"wrote {write_owl(directory)}", file=sys.stderr)  # the folder's own sdt.owl: a transaction
            return 0
        with read_lock(directory):
            texts = module_texts(directory)
        if not texts:
            return _err(f"no *.ttl files in {directory}; expected the SDT ontology modules there")
        if args.format == "owl":  # carries the Turtle digest; the base is kept so its import can merge three-way
            text = owl_document(texts)
            save_base(directory, texts)
        else:
            merged = Graph()
            for name in sorted(texts):
                merged.parse(data=texts[name], format="turtle")
            text = serialize_sorted(export_graph(merged))
    except (ValueError, FileNotFoundError, SDTError) as exc:
        return _err(str(exc))
    if args.output is None:
        sys.stdout.write(text)
    else:
        write_atomic(args.output, text)
        print(f"wrote {args.output.resolve()} (from {directory})", file=sys.stderr)
    return 0
