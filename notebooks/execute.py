"""Execute the notebooks in place (their outputs are committed), or check that re-executing them changes nothing.

    python notebooks/execute.py            # re-execute every notebook and write its outputs
    python notebooks/execute.py --check    # re-execute into memory; exit 1 if anything but timings/ids changed
    python notebooks/execute.py 02_plan_a_task.ipynb

Needs the ``notebooks`` extra (``pip install -e ".[notebooks]"``). The notebooks run without
an API key or network; figures are inline PNGs. Before comparing, :func:`normalize` removes
what legitimately differs between two runs: execution timings, cell ids, memory addresses,
durations printed by the planner, temporary directory names, how a stream was split into
chunks, and PNG bytes (compared by size
in pixels, since font rasterisation differs across machines).
"""
from __future__ import annotations

import argparse
import copy
import difflib
import json
import os
import re
import struct
import sys
from base64 import b64decode
from pathlib import Path
from typing import Any, Sequence

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
NOTEBOOKS: tuple[str, ...] = ("01_query_the_sdt.ipynb", "02_plan_a_task.ipynb", "03_extend_the_ontology.ipynb",
                             "04_read_goals_in_words.ipynb")
TIMEOUT_S = 300  # per cell; each notebook runs in well under a minute

# Volatile text, each replaced by a placeholder before two runs are compared.
_VOLATILE: tuple[tuple[re.Pattern[str], str], ...] = (
    (re.compile(r"0x[0-9a-fA-F]{6,}"), "0x<addr>"),
    (re.compile(r"sdt-nb\d+-[A-Za-z0-9_]+"), "sdt-nb-<tmp>"),
    (re.compile(r"(wall[ :=]*|in |took |after )(\d+\.\d+) ?(s|ms)\b"), r"\1<t>\3"),
    (re.compile(r"\b\d+\.\d+ ?(s|ms) (wall|elapsed)\b"), r"<t>\1 \2"),
    (re.compile(r"'wall_time': \d+(\.\d+)?(e-?\d+)?"), "'wall_time': <t>"),
)
# Strings that must never appear in a committed output (machine-specific paths, this checkout's included).
_FORBIDDEN = ("/tmp/", "/home/", "/root/", "/var/folders/", "site-packages", str(Path(__file__).resolve().parents[1]) + "/")


def _png_size(data: str) -> tuple[int, int]:
    raw = b64decode(data)
    width, height = struct.unpack(">II", raw[16:24])  # the IHDR chunk
    return width, height


def _text(value: Any) -> str:
    return "".join(value) if isinstance(value, list) else str(value)


def normalize_text(text: str) -> str:
    for pattern, repl in _VOLATILE:
        text = pattern.sub(repl, text)
    return text


def normalize(nb: Any) -> list[dict[str, Any]]:
    """The comparable content of a notebook: per cell its source and outputs, volatile fields removed."""
    out: list[dict[str, Any]] = []
    for cell in nb["cells"]:
        item: dict[str, Any] = {"type": cell["cell_type"], "source": _text(cell["source"])}
        if cell["cell_type"] == "code":
            outputs = []
            for o in cell.get("outputs", []):
                kind = o["output_type"]
                if kind == "stream":  # the kernel splits a stream into chunks at flush points: join them
                    text = normalize_text(_text(o["text"]))
                    if outputs and outputs[-1].get("stream") == o["name"]:
                        outputs[-1]["text"] += text
                    else:
                        outputs.append({"stream": o["name"], "text": text})
                elif kind in ("execute_result", "display_data"):
                    data = {}
                    for mime, value in sorted(o.get("data", {}).items()):
                        if mime == "image/png":
                            data[mime] = "png %dx%d" % _png_size(_text(value))
                        else:
                            data[mime] = normalize_text(_text(value))
                    outputs.append({kind: data})
                elif kind == "error":
                    outputs.append({"error": f"{o.get('ename')}: {normalize_text(str(o.get('evalue')))}"})
            item["outputs"] = outputs
        out.append(item)
    return out


def forbidden_strings(nb: Any) -> list[str]:
    """Machine-specific paths found in a notebook's outputs (they must not be committed)."""
    found = []
    for i, cell in enumerate(nb["cells"]):
        blob = json.dumps(cell.get("outputs", []))
        found += [f"cell {i}: {s!r}" for s in _FORBIDDEN if s in blob]
    return found


def execute(path: Path, workdir: Path | None = None) -> Any:
    """A copy of the notebook at ``path``, executed top to bottom in a fresh python3 kernel (nbclient)."""
    import nbformat
    from nbclient import NotebookClient

    nb = nbformat.read(path, as_version=4)
    env_backup = {k: os.environ.get(k) for k in ("MPLBACKEND", "ANTHROPIC_API_KEY", "PYTHONPATH")}
    os.environ.pop("MPLBACKEND", None)  # the kernel's inline backend shows figures in the notebook
    os.environ.pop("ANTHROPIC_API_KEY", None)  # the notebooks must not need a key
    os.environ["PYTHONPATH"] = str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")
    try:
        client = NotebookClient(nb, timeout=TIMEOUT_S, kernel_name="python3", record_timing=False,
                                resources={"metadata": {"path": str(workdir or path.parent)}})
        client.execute()  # raises CellExecutionError naming the failing cell
    finally:
        for k, v in env_backup.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    for cell in nb.cells:  # nothing run-specific in the committed file
        cell.get("metadata", {}).pop("execution", None)
    nb.metadata.pop("widgets", None)
    if "language_info" in nb.metadata:
        nb.metadata["language_info"] = {"name": "python"}
    return nb


def diff(committed: Any, fresh: Any) -> str:
    """A unified diff of the normalised notebooks ('' when they agree)."""
    a = json.dumps(normalize(committed), indent=1, ensure_ascii=False).splitlines()
    b = json.dumps(normalize(fresh), indent=1, ensure_ascii=False).splitlines()
    return "\n".join(difflib.unified_diff(a, b, "committed", "re-executed", lineterm="", n=2))


def main(argv: Sequence[str] | None = None) -> int:
    import nbformat

    ap = argparse.ArgumentParser(prog="python notebooks/execute.py", description=__doc__.split("\n\n")[0])
    ap.add_argument("names", nargs="*", help=f"notebooks (default: {', '.join(NOTEBOOKS)})")
    ap.add_argument("--check", action="store_true", help="compare with the committed outputs; write nothing")
    args = ap.parse_args(argv)
    status = 0
    for name in args.names or NOTEBOOKS:
        path = HERE / Path(name).name
        fresh = execute(path)
        bad = forbidden_strings(fresh)
        if bad:
            print(f"{path.name}: outputs contain machine-specific paths: {'; '.join(bad)}", file=sys.stderr)
            status = 1
        if args.check:
            d = diff(nbformat.read(path, as_version=4), fresh)
            print(f"{path.name}: {'matches its committed outputs' if not d else 'CHANGED'}")
            if d:
                print(d)
                status = 1
        elif not bad:
            nbformat.write(copy.deepcopy(fresh), path)
            print(f"{path.name}: executed, outputs written")
    return status


if __name__ == "__main__":
    sys.exit(main())
