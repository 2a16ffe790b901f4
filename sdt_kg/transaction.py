"""One ontology edit = one transaction: all files change together or none do, and editors take turns.

An edit may rewrite several Turtle modules and always regenerates ``sdt.owl``. A transaction

1. stages every new file in ``<dir>/.sdt-edit/staging-<id>/`` (fsync'd), with hard-link
   backups of the files it replaces;
2. writes the journal ``<dir>/.sdt-edit/journal.json`` (atomically, fsync'd), listing each
   file with the SHA-256 of its old and new bytes: from here on the edit is decided;
3. renames each staged file into place (same file system, so each rename is atomic) and
   fsyncs the directory;
4. removes the staging area, then the journal, last.

If the process dies anywhere in between, the next edit or load (:func:`read_lock`,
:func:`edit_lock`) finds the leftover journal and rolls the edit forward from the staged
files (or back from the backups when a staged file is missing), logging a line that says
so; a staging area without a journal is an edit that was never decided and is discarded.

Editors are serialised by an OS lock (``fcntl.flock`` on ``.sdt-edit/edit.lock``) held
around read, validate and write; readers take a shared lock on the directory itself while
they read the files, which the committer takes exclusively only while it renames, so a
reader never sees half an edit and an installed read-only copy can still be read.

>>> import shutil, tempfile
>>> from ontology import ONTOLOGY_DIR
>>> d = shutil.copytree(ONTOLOGY_DIR, tempfile.mkdtemp() + "/onto")
>>> with edit_lock(d):
...     r = commit(d, {"sdt-notes.ttl": "<https://example.org/n#a> <https://example.org/n#b> 1 .\\n"}, what="doctest")
>>> sorted(r.files)
['sdt-notes.ttl', 'sdt.owl']
>>> owl_source_digest(d) == turtle_digest(d)
True
>>> shutil.rmtree(os.path.dirname(d))
"""
from __future__ import annotations

import contextlib
import errno
import fcntl
import hashlib
import json
import logging
import os
import shutil
import threading
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator, Mapping

from .errors import EditRefused, SDTError

log = logging.getLogger("sdt_kg.transaction")

__all__ = ["EDIT_DIR", "EditConflict", "EditLockTimeout", "CommitResult", "turtle_digest", "texts_digest",
           "module_texts", "edit_lock", "read_lock", "commit", "recover", "save_base", "load_base",
           "owl_source_digest", "RecoveryError", "InstalledCopyError", "edit_dir", "settle"]

EDIT_DIR = ".sdt-edit"  # inside the ontology folder: same file system, so renames are atomic
JOURNAL = "journal.json"
LOCK_TIMEOUT_S = 120.0  # an editor waits this long for another editor before giving up
KEEP_BASES = 20  # Turtle snapshots kept for three-way merges of stale sdt.owl files


class EditConflict(EditRefused):
    """The edit no longer applies on top of the current files; ``triples`` names the conflicting statements."""

    def __init__(self, message: str, triples: list[str]) -> None:
        self.triples = triples
        super().__init__(message, "\n".join(f"  - {t}" for t in triples))


class EditLockTimeout(EditRefused):
    """Another editor held the ontology's edit lock for longer than the timeout."""


class RecoveryError(SDTError):
    """A leftover journal could be neither rolled forward nor back (its staged files and backups are gone)."""


class InstalledCopyError(EditRefused):
    """The only ontology found is an installed (site-packages) copy: an edit there would be lost."""


def edit_dir(directory: str | Path | None = None) -> Path:
    """The folder an edit writes to: ``directory``, else the checkout's ``ontology/`` (absolute).

    Refuses an installed copy, which git does not see and a reinstall would wipe.
    """
    from ontology import ONTOLOGY_DIR, is_installed_copy, source_dir

    found = Path(directory).resolve() if directory is not None else source_dir()
    if found is None or is_installed_copy(found):
        where = found or ONTOLOGY_DIR
        raise InstalledCopyError(
            f"refusing to edit the installed copy of the ontology in {where}: git would not see the edit and a "
            "reinstall would wipe it. Either install the checkout in editable mode (`pip install -e .` in your "
            "clone, then run from it), or name the folder to edit with --dir DIR "
            "(from Python: OntologyEditor(DIR), SDT.load(ontology_dir=DIR))")
    return found


@dataclass(frozen=True)
class CommitResult:
    """What a transaction wrote: ``files`` (names, sdt.owl included) and the new Turtle digest."""

    files: list[str]
    digest: str
    directory: Path = field(default_factory=Path)

    def paths(self) -> list[Path]:
        return [self.directory / n for n in self.files]


# ---------------------------------------------------------------------------------- hashing


def _sha(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def texts_digest(texts: Mapping[str, str | bytes]) -> str:
    """SHA-256 of a set of Turtle modules (name and bytes of each, in name order)."""
    h = hashlib.sha256()
    for name in sorted(texts):
        t = texts[name]
        h.update(name.encode() + b"\0" + (t.encode("utf-8") if isinstance(t, str) else t) + b"\0")
    return h.hexdigest()


def module_texts(directory: str | Path) -> dict[str, str]:
    """The Turtle modules (``*.ttl``, top level) of ``directory`` as ``{name: text}``."""
    return {p.name: p.read_text(encoding="utf-8") for p in sorted(Path(directory).glob("*.ttl")) if p.is_file()}


def turtle_digest(directory: str | Path) -> str:
    """The digest of the Turtle modules on disk: the hash ``sdt.owl`` must carry to be in step."""
    return texts_digest({p.name: p.read_bytes() for p in sorted(Path(directory).glob("*.ttl")) if p.is_file()})


def owl_source_digest(directory: str | Path) -> str | None:
    """The Turtle digest recorded in ``<directory>/sdt.owl`` (None if absent or unrecorded)."""
    from .owl_export import OWL_FILE, source_digest_of

    path = Path(directory) / OWL_FILE
    return source_digest_of(path) if path.exists() else None


# ---------------------------------------------------------------------------------- locks

_held = threading.local()  # per thread: {directory: depth}, so nested edit_lock calls are re-entrant


def _meta(directory: Path) -> Path:
    return directory / EDIT_DIR


def _ensure_meta(directory: Path) -> Path:
    meta = _meta(directory)
    meta.mkdir(exist_ok=True)
    ignore = meta / ".gitignore"
    if not ignore.exists():  # the folder is machine state: keep it out of git without touching .gitignore
        ignore.write_text("*\n", encoding="utf-8")
    return meta


def _flock(fd: int, kind: int, timeout: float | None, what: str, holder: Path | None = None) -> None:
    deadline = None if timeout is None else time.monotonic() + timeout
    while True:
        try:
            fcntl.flock(fd, kind | fcntl.LOCK_NB)
            return
        except BlockingIOError:
            if deadline is not None and time.monotonic() >= deadline:
                who = ""
                if holder is not None:
                    with contextlib.suppress(OSError):
                        who = f" (held by pid {holder.read_text().strip() or '?'})"
                raise EditLockTimeout(f"{what} is busy{who}: another edit did not finish within {timeout:.0f} s; "
                                      "try again when it is done") from None
            time.sleep(0.02)


@contextlib.contextmanager
def edit_lock(directory: str | Path, timeout: float | None = LOCK_TIMEOUT_S) -> Iterator[Path]:
    """Hold the ontology's edit lock (exclusive among editors, re-entrant in one thread).

    On entry a leftover journal of an interrupted edit is recovered, so the caller reads
    the files as the last finished edit left them.
    """
    d = Path(directory).resolve()
    depth = getattr(_held, "dirs", None)
    if depth is None:
        depth = _held.dirs = {}
    if depth.get(d):
        depth[d] += 1
        try:
            yield d
        finally:
            depth[d] -= 1
        return
    try:
        meta = _ensure_meta(d)
    except OSError as exc:
        raise EditRefused(f"cannot edit {d}: the folder is not writable ({exc.strerror})") from exc
    lock_path = meta / "edit.lock"
    fd = os.open(lock_path, os.O_RDWR | os.O_CREAT, 0o666)
    try:
        _flock(fd, fcntl.LOCK_EX, timeout, f"the ontology in {d}", lock_path)
        os.ftruncate(fd, 0)
        os.write(fd, str(os.getpid()).encode())
        depth[d] = 1
        try:
            _recover_locked(d)
            yield d
        finally:
            depth.pop(d, None)
            os.ftruncate(fd, 0)
            fcntl.flock(fd, fcntl.LOCK_UN)
    finally:
        os.close(fd)


@contextlib.contextmanager
def read_lock(directory: str | Path) -> Iterator[Path]:
    """Read the ontology files consistently: never between the renames of an edit.

    A journal left by a dead editor is rolled forward (or back) first, with a log line.
    """
    d = Path(directory).resolve()
    if getattr(_held, "dirs", {}).get(d):  # this thread is the editor: it sees its own state
        yield d
        return
    fd = os.open(d, os.O_RDONLY)
    try:
        _flock(fd, fcntl.LOCK_SH, None, str(d))
        if (_meta(d) / JOURNAL).exists() and _editor_is_gone(d):
            fcntl.flock(fd, fcntl.LOCK_UN)
            recover(d)
            _flock(fd, fcntl.LOCK_SH, None, str(d))
        yield d
    finally:
        with contextlib.suppress(OSError):
            fcntl.flock(fd, fcntl.LOCK_UN)
        os.close(fd)


def settle(directory: str | Path) -> None:
    """Wait while an edit is being switched in and recover a dead editor's journal; cheap when neither."""
    try:
        with read_lock(directory):
            pass
    except (FileNotFoundError, NotADirectoryError):
        return  # the caller reports the missing folder in its own words


def _editor_is_gone(d: Path) -> bool:
    """True when no live process holds the edit lock (so a journal on disk is a dead editor's)."""
    try:
        fd = os.open(_meta(d) / "edit.lock", os.O_RDWR)
    except OSError:
        return True
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return False
    finally:
        os.close(fd)  # closing drops the probe lock
    return True


# ---------------------------------------------------------------------------------- durable writes


def _fsync_dir(d: Path) -> None:
    try:
        fd = os.open(d, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _write_durable(path: Path, data: bytes, mode: int) -> None:
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, mode)
    try:
        view = memoryview(data)
        while view:
            view = view[os.write(fd, view):]
        os.fsync(fd)
    finally:
        os.close(fd)


def _file_sha(path: Path) -> str | None:
    try:
        return _sha(path.read_bytes())
    except FileNotFoundError:
        return None


def _mode_for(target: Path) -> int:
    if target.exists():
        return target.stat().st_mode & 0o7777
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


# ---------------------------------------------------------------------------------- commit


def commit(directory: str | Path, changes: Mapping[str, str | None], *, what: str = "edit",
           regenerate_owl: bool = True, owl_text: str | None = None) -> CommitResult:
    """Apply ``changes`` (``{module name: new text}``, None deletes a module) as one transaction.

    Must be called inside :func:`edit_lock`. ``sdt.owl`` is regenerated from the new Turtle
    (carrying its digest) and written in the same transaction; ``owl_text`` is one already
    generated for exactly the resulting Turtle (checked by its digest), else ignored.
    """
    from .owl_export import OWL_FILE, owl_document

    d = Path(directory).resolve()
    if not getattr(_held, "dirs", {}).get(d):
        raise SDTError("transaction.commit must run inside transaction.edit_lock(directory)")
    for name in changes:
        if "/" in name or name.startswith(".") or not name.endswith(".ttl"):
            raise SDTError(f"not a Turtle module name: {name!r}")
    texts = module_texts(d)
    new_texts = dict(texts)
    for name, text in changes.items():
        if text is None:
            new_texts.pop(name, None)
        else:
            new_texts[name] = text
    payload: dict[str, bytes | None] = {n: (None if t is None else t.encode("utf-8")) for n, t in changes.items()
                                        if (texts.get(n) != t)}
    digest = texts_digest(new_texts)
    if regenerate_owl:
        ready = owl_text is not None and f"<sdt:sourceTurtleDigest>{digest}</sdt:sourceTurtleDigest>" in owl_text
        owl = (owl_text if ready else owl_document(new_texts)).encode("utf-8")  # type: ignore[union-attr]
        if _file_sha(d / OWL_FILE) != _sha(owl):
            payload[OWL_FILE] = owl
    save_base(d, new_texts, digest)  # lets a later import of this sdt.owl merge three-way
    if not payload:
        return CommitResult([], digest, d)
    meta = _ensure_meta(d)
    txid = uuid.uuid4().hex[:12]
    staging = meta / f"staging-{txid}"
    staging.mkdir()
    entries = []
    for name, data in sorted(payload.items()):
        target = d / name
        if data is not None:
            _write_durable(staging / name, data, _mode_for(target))
        old_sha = _file_sha(target)
        if old_sha is not None:  # a backup for rolling back, without copying bytes
            try:
                os.link(target, staging / f"{name}.old")
            except OSError:
                shutil.copy2(target, staging / f"{name}.old")
        entries.append({"name": name, "old": old_sha, "new": None if data is None else _sha(data)})
    _fsync_dir(staging)
    journal = {"id": txid, "what": what, "pid": os.getpid(), "time": time.time(), "digest": digest,
               "staging": staging.name, "files": entries}
    _write_durable(meta / f"{JOURNAL}.tmp", json.dumps(journal, indent=1).encode(), 0o644)
    os.replace(meta / f"{JOURNAL}.tmp", meta / JOURNAL)
    _fsync_dir(meta)  # the edit is decided from here on: a crash rolls it forward
    _switch(d, journal)
    _finish(d, journal)
    log.info("committed %s: %s", what, ", ".join(e["name"] for e in entries))
    return CommitResult([e["name"] for e in entries], digest, d)


def _switch(d: Path, journal: dict) -> None:
    """Rename every staged file into place while readers are held off."""
    staging = _meta(d) / journal["staging"]
    fd = os.open(d, os.O_RDONLY)
    try:
        _flock(fd, fcntl.LOCK_EX, None, str(d))
        for e in journal["files"]:
            target = d / e["name"]
            if e["new"] is None:
                with contextlib.suppress(FileNotFoundError):
                    target.unlink()
            elif (staging / e["name"]).exists():
                os.replace(staging / e["name"], target)
        _fsync_dir(d)
    finally:
        fcntl.flock(fd, fcntl.LOCK_UN)
        os.close(fd)


def _finish(d: Path, journal: dict) -> None:
    """Remove the staging area, then the journal (last)."""
    meta = _meta(d)
    shutil.rmtree(meta / journal["staging"], ignore_errors=True)
    _fsync_dir(meta)
    with contextlib.suppress(FileNotFoundError):
        (meta / JOURNAL).unlink()
    _fsync_dir(meta)


# ---------------------------------------------------------------------------------- recovery


def recover(directory: str | Path) -> str | None:
    """Finish or undo an interrupted edit of ``directory``; returns "forward", "back", or None (nothing to do)."""
    with edit_lock(directory):  # edit_lock recovers on entry; report what it did
        return getattr(_held, "last_recovery", {}).pop(Path(directory).resolve(), None)


def _recover_locked(d: Path) -> None:
    meta = _meta(d)
    if not meta.is_dir():
        return
    journal_path = meta / JOURNAL
    outcome = None
    if journal_path.exists():
        try:
            journal = json.loads(journal_path.read_text(encoding="utf-8"))
        except ValueError:  # only a fully written journal is renamed into place, so this is outside damage
            raise RecoveryError(f"{journal_path} is unreadable; inspect it and the staging folders in {meta}")
        staging = meta / journal["staging"]
        forward = all(_file_sha(d / e["name"]) == e["new"] or
                      (e["new"] is not None and _file_sha(staging / e["name"]) == e["new"])
                      for e in journal["files"])
        if forward:
            _switch(d, journal)
            outcome = "forward"
        else:
            _roll_back(d, journal, staging)
            outcome = "back"
        _finish(d, journal)
        log.warning("an interrupted ontology edit (%s, pid %s) was rolled %s: %s in %s", journal.get("what"),
                    journal.get("pid"), outcome, ", ".join(e["name"] for e in journal["files"]), d)
    for stale in meta.glob("staging-*"):  # staged but never decided (no journal): the files were not touched
        shutil.rmtree(stale, ignore_errors=True)
        log.warning("discarded the staging area %s of an edit interrupted before it was decided", stale.name)
    with contextlib.suppress(FileNotFoundError):
        (meta / f"{JOURNAL}.tmp").unlink()
    if outcome is not None:
        last = getattr(_held, "last_recovery", None)
        if last is None:
            last = _held.last_recovery = {}
        last[d] = outcome


def _roll_back(d: Path, journal: dict, staging: Path) -> None:
    fd = os.open(d, os.O_RDONLY)
    try:
        _flock(fd, fcntl.LOCK_EX, None, str(d))
        for e in journal["files"]:
            target, backup = d / e["name"], staging / f"{e['name']}.old"
            if _file_sha(target) == e["old"]:
                continue
            if e["old"] is None:
                target.unlink()
            elif _file_sha(backup) == e["old"]:
                os.replace(backup, target)
            else:
                raise RecoveryError(f"cannot recover the interrupted edit of {d}: {e['name']} is neither the old "
                                    f"nor the new version and its staged copies are gone; see {journal}")
        _fsync_dir(d)
    finally:
        fcntl.flock(fd, fcntl.LOCK_UN)
        os.close(fd)


# ---------------------------------------------------------------------------------- bases for three-way merges


def save_base(directory: str | Path, texts: Mapping[str, str], digest: str | None = None) -> None:
    """Keep the Turtle an ``sdt.owl`` was made from, so an import of that file can merge three-way."""
    d = Path(directory)
    digest = digest or texts_digest(texts)
    try:
        bases = _ensure_meta(d) / "bases"
        bases.mkdir(exist_ok=True)
        path = bases / f"{digest}.json"
        if not path.exists():
            tmp = bases / f".{digest}.tmp"
            tmp.write_text(json.dumps(dict(texts)), encoding="utf-8")
            os.replace(tmp, path)
        for old in sorted(bases.glob("*.json"), key=lambda p: p.stat().st_mtime)[:-KEEP_BASES]:
            old.unlink()
    except OSError as exc:
        if exc.errno not in (errno.EACCES, errno.EROFS, errno.EPERM):
            raise
        log.info("cannot keep the Turtle base of sdt.owl in %s (%s)", d, exc.strerror)


def load_base(directory: str | Path, digest: str) -> dict[str, str] | None:
    """The Turtle modules whose digest is ``digest``: the current ones, or a kept snapshot (None if unknown)."""
    d = Path(directory)
    current = module_texts(d)
    if texts_digest(current) == digest:
        return current
    path = _meta(d) / "bases" / f"{digest}.json"
    try:
        texts = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return texts if texts_digest(texts) == digest else None
