"""The notebooks are committed with their outputs, and re-executing them (nbclient, no API key, no network)
changes nothing but timings and ids. Refresh them with ``python notebooks/execute.py``."""
from __future__ import annotations

import copy
import importlib.util
import json
from pathlib import Path

import nbformat
import pytest

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOKS = sorted((ROOT / "notebooks").glob("*.ipynb"))


def _execute_module():  # type: ignore[no-untyped-def]
    spec = importlib.util.spec_from_file_location("notebooks_execute", ROOT / "notebooks" / "execute.py")
    assert spec and spec.loader
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


nbexec = _execute_module()


def test_all_four_notebooks_are_there() -> None:
    assert [p.name for p in NOTEBOOKS] == list(nbexec.NOTEBOOKS)


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_notebook_is_committed_with_its_outputs(path: Path) -> None:
    nb = nbformat.read(path, as_version=4)
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert [c.execution_count for c in code] == list(range(1, len(code) + 1)), "re-run notebooks/execute.py"
    assert all(c.outputs for c in code), "every code cell shows a result"
    assert [o for c in code for o in c.outputs if o.output_type == "error"] == []
    assert nbexec.forbidden_strings(nb) == []  # no machine-specific paths in a committed file


def test_notebook_02_shows_the_action_search_graph_inline_with_readable_labels() -> None:
    nb = nbformat.read(ROOT / "notebooks" / "02_plan_a_task.ipynb", as_version=4)
    cell = next(c for c in nb.cells if c.cell_type == "code" and "action_search_graph" in c.source)
    pngs = [o.data["image/png"] for o in cell.outputs if "image/png" in o.get("data", {})]
    assert len(pngs) == 1
    width, height = nbexec._png_size(pngs[0])
    assert width >= 600 and height >= 300
    assert "matplotlib.use(" not in "".join(c.source for c in nb.cells)  # an Agg backend would hide it
    assert "('object'," not in json.dumps(cell.outputs)  # labels are names, not raw node tuples


def test_normalize_ignores_timings_and_ids_but_not_results() -> None:
    nb = nbformat.v4.new_notebook()
    cell = nbformat.v4.new_code_cell("print(ep)")
    cell.outputs = [nbformat.v4.new_output("stream", name="stdout",
                                           text="success: True   wall: 0.69s  <Episode at 0x7f3a2b1c9d00>\n")]
    nb.cells = [cell]
    other = copy.deepcopy(nb)
    other.cells[0].id = "another-id"
    other.cells[0].outputs[0].text = "success: True   wall: 1.42s  <Episode at 0x7f00deadbeef>\n"
    assert nbexec.diff(nb, other) == ""
    changed = copy.deepcopy(nb)
    changed.cells[0].outputs[0].text = "success: False   wall: 0.69s  <Episode at 0x7f3a2b1c9d00>\n"
    assert "success: False" in nbexec.diff(nb, changed)


@pytest.mark.slow
@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_re_executing_the_notebook_reproduces_its_committed_outputs(path: Path) -> None:
    before = (ROOT / "ontology" / "sdt-objects.ttl").read_bytes()
    fresh = nbexec.execute(path)  # raises CellExecutionError naming the failing cell
    assert nbexec.forbidden_strings(fresh) == []
    d = nbexec.diff(nbformat.read(path, as_version=4), fresh)
    assert d == "", f"{path.name} changed on re-execution (refresh with python notebooks/execute.py):\n{d}"
    assert (ROOT / "ontology" / "sdt-objects.ttl").read_bytes() == before  # notebook 03 edits a copy only
