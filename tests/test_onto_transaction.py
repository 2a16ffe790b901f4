"""An ontology edit is one transaction: SIGKILL at any moment leaves all-old or all-new files, sdt.owl in step."""
from __future__ import annotations

import contextlib
import hashlib
import json
import os
import random
import re
import shutil
import signal
import time
from pathlib import Path

import pytest
from rdflib import BNode, Graph, Literal
from rdflib.namespace import OWL, RDF, RDFS

from ontology import ONTOLOGY_DIR
from sdt_kg.namespaces import SDT
from sdt_kg.owl_export import OWL_FILE, owl_document, write_owl
from sdt_kg.protege import apply_plan, plan_import, read_ontology_file
from sdt_kg.transaction import (EDIT_DIR, JOURNAL, RecoveryError, commit, edit_lock, module_texts, owl_source_digest,
                                recover, turtle_digest)

KILLS = 50


def _copy(tmp_path: Path, name: str = "ontology") -> Path:
    d = Path(shutil.copytree(ONTOLOGY_DIR, tmp_path / name, ignore=shutil.ignore_patterns("__pycache__", EDIT_DIR)))
    write_owl(d)  # in step with its Turtle, as after any edit
    return d


def _digests(d: Path) -> dict[str, str]:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(d.iterdir()) if p.is_file()}


def _owl_digest_fast(d: Path) -> str | None:
    """The digest sdt.owl records, read from the bytes (the full parse is checked once, outside the loop)."""
    m = re.search(rb"<sdt:sourceTurtleDigest>([0-9a-f]{64})</sdt:sourceTurtleDigest>", (d / OWL_FILE).read_bytes())
    return m.group(1).decode() if m else None


def _multi_module_edit(src: Path, out: Path) -> None:
    """A Protégé save of sdt.owl adding a class (sdt-objects.ttl) and a receptacle fact (sdt-receptacles.ttl)."""
    g = Graph().parse(data=owl_document(module_texts(src)), format="xml")
    t, r, c = SDT.Thermos, BNode(), BNode()
    for triple in [(t, RDF.type, OWL.Class), (t, RDFS.subClassOf, SDT.ThorObject),
                   (t, RDFS.label, Literal("thermos", lang="en")),
                   (t, RDFS.comment, Literal("A vacuum flask.", lang="en")), (t, SDT.thorType, Literal("Thermos")),
                   (t, RDFS.subClassOf, r), (r, RDF.type, OWL.Restriction), (r, OWL.onProperty, SDT.hasDisposition),
                   (r, OWL.someValuesFrom, SDT.Pickupable),
                   (SDT.Fridge, RDFS.subClassOf, c), (c, RDF.type, OWL.Restriction), (c, OWL.onProperty, SDT.canContain),
                   (c, OWL.someValuesFrom, t)]:
        g.add(triple)
    g.serialize(out, format="xml")


def _restore(d: Path, old: dict[str, bytes]) -> None:
    for name, data in old.items():
        (d / name).write_bytes(data)
    shutil.rmtree(d / EDIT_DIR, ignore_errors=True)


def _wait_for_staging(d: Path, limit: float = 30.0) -> float | None:
    """Poll until the child has created its staging folder (the file writes begin); None if it never did."""
    meta, deadline = d / EDIT_DIR, time.monotonic() + limit
    while time.monotonic() < deadline:
        with contextlib.suppress(FileNotFoundError):
            if any(e.name.startswith("staging-") for e in os.scandir(meta)):
                return time.monotonic()
        time.sleep(0.0005)
    return None


def _fork_apply(plan) -> int:  # type: ignore[no-untyped-def]
    pid = os.fork()
    if pid == 0:  # the child: the write phase of `sdt onto import`, exactly as the CLI runs it
        try:
            apply_plan(plan)
        except BaseException:  # noqa: BLE001 - a child must never return into pytest
            os._exit(1)
        os._exit(0)
    return pid


@pytest.mark.skipif(not hasattr(os, "fork"), reason="needs os.fork")
def test_sigkill_during_a_multi_module_import_leaves_all_old_or_all_new(tmp_path: Path) -> None:
    d = _copy(tmp_path)
    saved = tmp_path / "edited.owl"
    _multi_module_edit(d, saved)
    with edit_lock(d):
        plan = plan_import(read_ontology_file(saved), d, source=saved, reasoner="none")  # validated once
    assert sorted(plan.new_texts) == ["sdt-objects.ttl", "sdt-receptacles.ttl"]
    old_bytes = {p.name: p.read_bytes() for p in d.iterdir() if p.is_file()}
    old = _digests(d)
    # one uninterrupted run gives the all-new state, the duration, and the length of the write phase
    t0 = time.monotonic()
    pid = _fork_apply(plan)
    t_staged = _wait_for_staging(d)
    assert os.waitpid(pid, 0)[1] == 0
    duration, t_end = time.monotonic() - t0, time.monotonic()
    window = t_end - (t_staged or t_end)
    new = _digests(d)
    assert {n for n in new if new[n] != old[n]} == {"sdt-objects.ttl", "sdt-receptacles.ttl", OWL_FILE}
    assert owl_source_digest(d) == turtle_digest(d)  # the full parse, once
    _restore(d, old_bytes)

    rng = random.Random(20261216)
    outcome = {"all-old": 0, "all-new": 0}
    recovered = {"forward": 0, "back": 0, None: 0}
    kills = tries = 0
    while kills < KILLS and tries < 4 * KILLS:
        tries += 1
        pid = _fork_apply(plan)
        if tries % 3 == 0:  # anywhere in the write phase of the import, sdt.owl generation included
            time.sleep(rng.uniform(0, duration))
        elif _wait_for_staging(d, limit=2 * duration + 0.5) is not None:  # aimed at the file writes, journal and renames
            time.sleep(rng.uniform(0, 1.2 * window))
        os.kill(pid, signal.SIGKILL)
        status = os.waitpid(pid, 0)[1]
        killed = os.WIFSIGNALED(status) and os.WTERMSIG(status) == signal.SIGKILL
        recovered[recover(d)] += 1  # what the next load or edit does first
        state = _digests(d)
        assert state in (old, new), {n: ("old" if state.get(n) == old.get(n) else "new" if state.get(n) == new.get(n)
                                          else "torn") for n in sorted(set(old) | set(state))}
        assert _owl_digest_fast(d) == turtle_digest(d), "sdt.owl out of step with the Turtle"
        assert not (d / EDIT_DIR / JOURNAL).exists() and not list((d / EDIT_DIR).glob("staging-*"))
        if killed:
            kills += 1
            outcome["all-old" if state == old else "all-new"] += 1
        _restore(d, old_bytes)
    print(f"\nkill test: {kills} SIGKILLs during a 3-file import ({duration * 1000:.0f} ms uninterrupted, "
          f"{window * 1000:.0f} ms of file writes): "
          f"{outcome['all-old']} all-old, {outcome['all-new']} all-new, 0 mixed; the next load rolled "
          f"{recovered['forward']} forward and {recovered['back']} back")
    assert kills == KILLS
    assert outcome["all-old"] and outcome["all-new"], outcome  # the kills did land on both sides of the switch


def test_a_leftover_journal_is_rolled_forward_by_the_next_load_with_a_log_line(tmp_path: Path, caplog) -> None:
    from sdt_kg import SDT as SDTClass
    from sdt_kg.transaction import _ensure_meta, _write_durable  # building a crash by hand

    d = _copy(tmp_path)
    meta = _ensure_meta(d)
    staging = meta / "staging-test"
    staging.mkdir()
    texts = module_texts(d)
    texts["sdt-objects.ttl"] += "\nsdt:Thermos a owl:Class ; rdfs:subClassOf sdt:ThorObject .\n"
    new = {"sdt-objects.ttl": texts["sdt-objects.ttl"].encode(), OWL_FILE: owl_document(texts).encode()}
    entries = []
    for name, data in new.items():
        _write_durable(staging / name, data, 0o644)
        entries.append({"name": name, "old": hashlib.sha256((d / name).read_bytes()).hexdigest(),
                        "new": hashlib.sha256(data).hexdigest()})
    os.replace(staging / OWL_FILE, d / OWL_FILE)  # died after the first rename: mixed on disk
    (meta / JOURNAL).write_text(json.dumps({"id": "test", "what": "hand-made crash", "pid": 1, "staging": staging.name,
                                            "files": entries}))
    with caplog.at_level("WARNING", logger="sdt_kg.transaction"):
        sdt = SDTClass.load(reasoner="none", ontology_dir=d, use_cache=False)
    assert any("rolled forward" in r.getMessage() for r in caplog.records)
    assert (SDT.Thermos, RDF.type, OWL.Class) in sdt.tbox  # the load read the rolled-forward Turtle
    assert owl_source_digest(d) == turtle_digest(d) and not (meta / JOURNAL).exists()


def test_a_journal_whose_staged_files_are_gone_is_rolled_back(tmp_path: Path) -> None:
    d = _copy(tmp_path)
    before = _digests(d)
    with edit_lock(d):
        commit(d, {"sdt-rules.ttl": (d / "sdt-rules.ttl").read_text() + "\n"}, what="setup")
    after = _digests(d)
    meta = d / EDIT_DIR
    staging = meta / "staging-x"
    staging.mkdir()
    for name in ("sdt-rules.ttl", OWL_FILE):  # backups of the state before, as commit links them
        os.link(d / name, staging / f"{name}.old")
    entries = [{"name": n, "old": after[n], "new": "0" * 64} for n in ("sdt-rules.ttl", OWL_FILE)]
    (meta / JOURNAL).write_text(json.dumps({"id": "x", "what": "lost staging", "staging": staging.name, "files": entries}))
    assert recover(d) == "back"
    assert _digests(d) == after != before


def test_a_journal_that_can_go_neither_way_is_an_error_not_a_guess(tmp_path: Path) -> None:
    d = _copy(tmp_path)
    meta = d / EDIT_DIR
    meta.mkdir(exist_ok=True)
    (meta / JOURNAL).write_text(json.dumps({"id": "y", "what": "damaged", "staging": "staging-y",
                                            "files": [{"name": OWL_FILE, "old": "1" * 64, "new": "2" * 64}]}))
    with pytest.raises(RecoveryError, match="neither the old nor the new"):
        recover(d)


def test_commit_outside_the_edit_lock_is_refused(tmp_path: Path) -> None:
    from sdt_kg.errors import SDTError

    d = _copy(tmp_path)
    with pytest.raises(SDTError, match="edit_lock"):
        commit(d, {"sdt-rules.ttl": ""})


def test_transaction_doctest() -> None:
    import doctest

    import sdt_kg.protege
    import sdt_kg.transaction

    for mod in (sdt_kg.transaction, sdt_kg.protege):
        result = doctest.testmod(mod, optionflags=doctest.ELLIPSIS)
        assert result.attempted > 0 and result.failed == 0, mod.__name__
