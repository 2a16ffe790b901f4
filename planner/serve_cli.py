"""``sdt serve``: the SDT as a SPARQL endpoint with C_a, scene and planning routes.

    sdt serve                                   # 127.0.0.1:8000, embedded Oxigraph in memory
    sdt serve --scene FloorPlan1 --port 8080
    sdt serve --store oxigraph:/var/lib/sdt     # embedded Oxigraph on disk
    sdt serve --store sparql:http://127.0.0.1:7878   # an external `oxigraph serve`
    sdt serve --update-token "$TOKEN"           # allow SPARQL Update with Authorization: Bearer $TOKEN
    sdt serve --read-token "$RTOKEN"            # every route but /health and /docs needs a token
    sdt serve --allow-service dbpedia.org       # SERVICE / LOAD may reach these hosts (default: none)

The app itself is :func:`sdt_kg.service.create_app`; this module adds ``/plan`` (from
:mod:`planner.service_routes`) and the vendored AI2-THOR scenes, so sdt_kg stays free of
planner and simulator imports.
"""
from __future__ import annotations

import argparse
import logging
import os
import sys
from typing import Any


def register(subparsers: Any, context: Any) -> None:
    """Add ``serve`` to the ``sdt`` CLI (called by planner/cli.py)."""
    p = subparsers.add_parser(
        "serve",
        help="serve the SDT: SPARQL 1.1 endpoint, /check, /plan, /scenes",
        description="Serve the Semantic Digital Twin over HTTP: a read-only SPARQL 1.1 Protocol endpoint at /sparql, "
                    "C_a at POST /check, the planner at POST /plan, scene ABoxes at /scenes, docs at /docs.",
    )
    p.add_argument("--host", default="127.0.0.1", help="interface to bind (default 127.0.0.1, local only)")
    p.add_argument("--port", type=int, default=8000, help="port (default 8000)")
    p.add_argument("--store", default="memory",
                   help="memory | oxigraph:DIR | sparql:URL (an external SPARQL server, e.g. oxigraph serve)")
    p.add_argument("--scene", action="append", default=None,
                   help="scene to load at start (repeatable; the first is the default for /check)")
    p.add_argument("--reasoner", default="hermit", choices=("hermit", "owlrl", "none"),
                   help="TBox reasoner (default hermit; falls back to owlrl without Java)")
    p.add_argument("--ontology-dir", default=None, help="ontology folder (default: the packaged one)")
    p.add_argument("--update-token", default=os.environ.get("SDT_UPDATE_TOKEN"),
                   help="enable SPARQL Update for requests with 'Authorization: Bearer TOKEN' "
                        "(default $SDT_UPDATE_TOKEN; unset = read-only)")
    p.add_argument("--read-token", default=os.environ.get("SDT_READ_TOKEN"),
                   help="require 'Authorization: Bearer TOKEN' (this or the update token) on every route but "
                        "/health and /docs (default $SDT_READ_TOKEN; unset = open reads)")
    p.add_argument("--allow-service", default=None, metavar="HOST[,HOST]",
                   help="hosts SPARQL SERVICE and LOAD may fetch from (default: none, federation refused with 400)")
    p.add_argument("--query-timeout", type=float, default=10.0, help="seconds per query (default 10)")
    p.add_argument("--query-memory", type=int, default=512, metavar="MIB",
                   help="memory one query may add, in MiB (default 512; over it: 413)")
    p.add_argument("--max-scenes", type=int, default=8,
                   help="scenes loaded on demand kept at once, least recently used dropped first (default 8)")
    p.add_argument("--max-results", type=int, default=10_000, help="rows/triples per result (default 10000)")
    p.add_argument("--max-request-bytes", type=int, default=4 * 1024 * 1024, help="request body limit (default 4 MiB)")
    p.add_argument("--log-level", default="info", choices=("critical", "error", "warning", "info", "debug"))
    p.set_defaults(func=lambda args: run_serve(args, context))


def build_app(args: argparse.Namespace, context: Any):  # type: ignore[no-untyped-def]
    """The app ``sdt serve`` runs (also used by the tests, without a socket)."""
    from sdt_kg import SDT
    from sdt_kg.service import Limits, create_app

    sdt = SDT.load(backend=args.store, reasoner=args.reasoner, ontology_dir=args.ontology_dir)
    from sim.scenes import normalize_scene_name

    names = [normalize_scene_name(n) for n in args.scene or []]  # one name per scene: aliases load nothing twice
    for name in names:
        sdt.load_scene(context.scene_loader(name), graph=name)
    if names:
        sdt.default_graph = names[0]
    from planner.service_routes import plan_router

    from sim.scenes import normalize_scene_name

    limits = Limits(query_timeout_s=args.query_timeout, max_results=args.max_results,
                    max_request_bytes=args.max_request_bytes,
                    memory_bytes=getattr(args, "query_memory", 512) * 1024 * 1024,
                    max_scenes=getattr(args, "max_scenes", 8))
    return create_app(sdt, scene_loader=context.scene_loader, scene_names=context.scene_names,
                      scene_canonical=normalize_scene_name, update_token=args.update_token or None,
                      read_token=getattr(args, "read_token", None) or None,
                      allow_service=getattr(args, "allow_service", None), limits=limits,
                      routers=[plan_router(context)])


def run_serve(args: argparse.Namespace, context: Any) -> int:
    import uvicorn

    from sdt_kg.errors import SDTError

    logging.basicConfig(level=args.log_level.upper(), format="%(levelname)s %(name)s: %(message)s")
    try:
        app = build_app(args, context)
    except (SDTError, ValueError) as exc:
        print(f"sdt serve: {exc}", file=sys.stderr)
        return 2
    if args.host not in ("127.0.0.1", "localhost", "::1") and not args.update_token:
        logging.getLogger("sdt_kg.service").info("serving read-only on %s", args.host)
    print(f"sdt serve: http://{args.host}:{args.port}/sparql  (docs at /docs; "
          f"{'updates with the token' if args.update_token else 'read-only'})", file=sys.stderr)
    uvicorn.run(app, host=args.host, port=args.port, log_level=args.log_level)
    return 0
