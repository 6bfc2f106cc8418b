"""Per-case result store: content keys, atomic JSON records, validation, lock.

Layout of a campaign folder::

    <out>/campaign.json      which campaign the folder belongs to (name + definition hash)
    <out>/cases/<key>.json   one record per finished case (atomic: temp + fsync + os.replace)
    <out>/branches/<key>.json one record per finished branch (its cases listed by key and checksum)
    <out>/claims/<key>.claim which run is computing a case (:mod:`.claims`)
    <out>/runs.jsonl         one line per run: counts, recomputed (corrupt) records, lost cases
    <out>/.lock              advisory lock (fcntl) held while the table/report are rebuilt
    <out>/cases.csv, report.md, *.png   rebuilt from the stored records

``key`` is a hash of everything that determines a case's numbers: the full
swimmer and numerics dicts, whether it is a theory-only case, and the code
version (``rodsim.__version__`` plus a hash of the rodsim sources that compute
results). Each record carries a sha256 ``checksum`` of its own content. A
record whose JSON does not parse, lacks a required key, whose checksum does
not match (an edited or bit-flipped record), or whose stored key does not
match its file name or its own inputs is treated as missing and recomputed.

One folder holds one campaign: ``campaign.json`` names it and the sha256 of
its definition (the parsed TOML, not the code version), and a different
campaign is refused (:class:`FolderInUse`); the same campaign run by a newer
rodsim resumes (its records have new keys, the old ones stay valid for
``--report-only``).

A branch (a stiffness sweep computed as one task, :class:`.definition.BranchSpec`)
stores one record per case under ``cases/`` and then its own record under
``branches/``, which lists its cases by key and checksum: a branch is complete
when its record is valid and every case it lists is stored with that checksum
(:meth:`Store.load_branch`); otherwise the whole branch is computed again.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import time
from pathlib import Path
from typing import Any

from rodsim import atomic as _atomic
from rodsim.atomic import OutputError
from rodsim.jsonsafe import clean
from rodsim.readfile import ReadRefused, read_tail, read_text
from rodsim.status import BRANCH, ERROR, STORE

SCHEMA = 2  # 2: records carry a checksum
REQUIRED_KEYS = ("schema", "key", "inputs", "code", "status", "message", "result", "theory", "checksum")
MANIFEST = "campaign.json"
RUNS_LOG = "runs.jsonl"
STATUSES = STORE  # every status a record may carry (rodsim.status)

# rodsim modules that only do I/O, argument parsing or reporting: they cannot
# change a stored number, and other people edit them while campaigns run.
_NOT_HASHED = {"vtu.py", "campaign/analysis.py", "campaign/runner.py", "campaign/executor.py", "campaign/progress.py",
               "campaign/__init__.py", "campaign/claims.py", "campaign/watchdog.py",
               "continuation/plot.py",
               # reading and writing files, and the resource budget (whether a run may start or must stop,
               # like wall_time_max itself): none changes the numbers of a finished case
               "readfile.py", "atomic.py", "outdir.py", "preflight.py", "deadline.py"}
_NOT_HASHED_DIRS = ("cli/", "campaign/report/")

_code_version_cache: dict | None = None


def source_hash(root: Path | None = None) -> str:
    """sha256 over the relative paths and bytes of ``rodsim/**/*.py`` (except the I/O-only modules)."""
    if root is None:
        root = Path(__file__).resolve().parents[1]
    h = hashlib.sha256()
    for p in sorted(root.rglob("*.py")):
        rel = p.relative_to(root).as_posix()
        if rel in _NOT_HASHED or rel.startswith(_NOT_HASHED_DIRS):
            continue
        h.update(rel.encode())
        h.update(b"\0")
        h.update(p.read_bytes())
        h.update(b"\0")
    return h.hexdigest()[:16]


def code_version(refresh: bool = False) -> dict:
    """``{"rodsim": __version__, "source_hash": ...}`` of the rodsim that this process imports."""
    global _code_version_cache
    if _code_version_cache is None or refresh:
        from ..version import __version__

        _code_version_cache = {"rodsim": str(__version__), "source_hash": source_hash()}
    return dict(_code_version_cache)


def _canonical(v) -> str:
    """``json.dumps(clean(v), sort_keys=True, separators=(",", ":"))``, without the copy when ``v`` is JSON already.

    Inputs are plain dicts of finite floats, ints, strings and bools with string keys; for them
    ``json.dumps`` alone gives the same text (numpy floats print as Python's), and anything it
    refuses (a numpy integer or bool, a non-finite float) goes through :func:`clean` first. Measured:
    ``clean`` was half of a resume's time at 10^4 records (two keys per record).
    """
    try:
        return json.dumps(v, sort_keys=True, separators=(",", ":"), allow_nan=False)
    except (TypeError, ValueError):
        return json.dumps(clean(v), sort_keys=True, separators=(",", ":"))


def case_key(inputs: dict, code: dict) -> str:
    """Content hash of one case's inputs (swimmer, numerics, theory_only) and the code version."""
    return hashlib.sha256(_canonical({"inputs": inputs, "code": code}).encode()).hexdigest()[:24]


def inputs_key(inputs: dict) -> str:
    """Hash of a case's inputs alone (to find a case's record made by another code version)."""
    return hashlib.sha256(_canonical(inputs).encode()).hexdigest()[:24]


def record_checksum(record: dict) -> str:
    """sha256 of a (JSON-safe) record's canonical JSON without its ``checksum`` field."""
    return _checksummed(record)[0]


def _checksummed(record: dict) -> tuple[str, str]:
    """``(checksum, text)``: :func:`record_checksum` and the record's file text, from one serialisation.

    The text is the canonical JSON of the body (sorted keys, no spaces) with the checksum appended as
    its last member, so that a reader can check the file's bytes against the checksum without
    serialising the parsed record again (:func:`_text_checksum_ok`). Measured on a main-job record
    (66 kB, 2573 values): one ``json.dumps`` 4.2 ms, ``clean`` 1.1 ms, ``json.loads`` 2.1 ms; a write
    cost three serialisations and a load one, now one and none.
    """
    body = {k: v for k, v in record.items() if k != "checksum"}
    blob = json.dumps(body, sort_keys=True, separators=(",", ":"), allow_nan=False)
    cs = hashlib.sha256(blob.encode()).hexdigest()
    return cs, blob[:-1] + ("," if body else "") + f'"checksum":"{cs}"}}'


#: the tail ``,"checksum":"<64 hex>"}`` of a record file written by :meth:`Store.write`
_TAIL = len(',"checksum":"') + 64 + len('"}')


def _text_checksum_ok(text: str, checksum) -> bool:
    """Whether ``text`` is a record file in :func:`_checksummed`'s layout whose body hashes to ``checksum``.

    sha256 of the bytes before the tail equals the checksum of the canonical body only when they are
    that canonical body (collision resistance), so the parsed record is the one that was checksummed.
    ``False`` for any other layout (an older store's indented files): the caller then checks the
    parsed record (:func:`record_checksum`).
    """
    if not isinstance(checksum, str) or len(text) <= _TAIL or text[-_TAIL:] != f',"checksum":"{checksum}"}}':
        return False
    return hashlib.sha256((text[:-_TAIL] + "}").encode()).hexdigest() == checksum


class FolderInUse(Exception):
    """The output folder belongs to another campaign, or holds no store where one is needed."""


def atomic_write_text(path: Path, text: str, durable: bool = True) -> None:
    """Write ``text`` to ``path`` atomically (:mod:`rodsim.atomic`: temp file, fsync, os.replace, fsync dir)."""
    _atomic.atomic_write_text(path, text, durable)


def atomic_write_bytes(path: Path, data: bytes) -> None:
    _atomic.atomic_write_bytes(path, data)


class Store:
    """The ``cases/`` folder of one campaign output directory."""

    def __init__(self, out: str | Path):
        self.out = Path(out)
        self.cases_dir = self.out / "cases"
        self.branches_dir = self.out / "branches"
        self._unsynced: list[Path] = []  # written with durable=False, not yet fsynced (:meth:`sync`)

    def path(self, key: str, kind: str = "case") -> Path:
        return (self.branches_dir if kind == BRANCH else self.cases_dir) / f"{key}.json"

    def write(self, record: dict, kind: str = "case", durable: bool = True) -> Path:
        """Store ``record`` (made JSON-safe, with its checksum) atomically under its key (``kind`` case or branch).

        ``durable=False``: without fsync (:mod:`rodsim.atomic`); the record is visible at once to every
        process and survives the writer's death, and :meth:`sync` makes it survive a crash of the
        machine. Until then such a crash may leave it missing or empty: a later run finds it missing
        or failing its checksum and computes the case again.
        """
        return self.put(record, kind, durable)[1]

    def put(self, record: dict, kind: str = "case", durable: bool = True, text: str | None = None) -> tuple[dict, Path]:
        """:meth:`write`, returning ``(the stored record with its checksum, its path)``.

        ``text``: the record's file text, already made where the record was (a worker: the canonical JSON
        of the JSON-safe ``record``, with the ``checksum`` it carries, :func:`_checksummed`); written as it
        is when it hashes to that checksum, which saves this process a clean and a serialisation per record
        (~5 ms of a main-job record, ~2 s of the main process's CPU beside the workers). Otherwise, and
        without it, the record is cleaned and serialised here.
        """
        if text is not None and _text_checksum_ok(text, record.get("checksum")):
            rec = record
        else:
            rec = clean(record)
            rec.pop("checksum", None)
            cs, text = _checksummed(rec)
            rec["checksum"] = cs
        p = self.path(rec["key"], kind)
        atomic_write_text(p, text, durable)
        if not durable:
            self._unsynced.append(p)
        return rec, p

    def sync(self) -> int:
        """fsync the records written with ``durable=False`` since the last call, and their folders, at once;
        how many. Raises :class:`rodsim.atomic.OutputError` when the file system reports a failed write."""
        paths, self._unsynced = self._unsynced, []
        _atomic.fsync_paths(paths)
        return len(paths)

    def load_branch(self, key: str) -> tuple[dict | None, dict, str | None]:
        """``(branch record, {case key: record}, None)`` when the branch is stored complete, else
        ``(None, {}, reason)``: its record missing or invalid, or a case it lists missing, invalid or
        not the one it lists (another checksum)."""
        rec, why = self.load(key, BRANCH)
        if rec is None:
            return None, {}, why
        if rec["status"] not in (BRANCH, ERROR):
            return None, {}, f"status {rec['status']!r} is not a branch's"
        listing = (rec.get("result") or {}).get("cases")
        if not isinstance(listing, list):
            return None, {}, "the branch record lists no cases"
        cases = {}
        for ent in listing:
            if not isinstance(ent, dict) or not isinstance(ent.get("key"), str):
                return None, {}, "the branch record's case list is damaged"
            crec, cwhy = self.load(ent["key"])
            if crec is None:
                return None, {}, f"its case {ent['key']} is {cwhy}"
            if crec["checksum"] != ent.get("checksum"):
                return None, {}, f"its case {ent['key']} is not the one it lists (checksum)"
            cases[ent["key"]] = crec
        return rec, cases, None

    def check(self, key: str, record: Any, text: str | None = None) -> str | None:
        """Why ``record`` is not a valid record for ``key`` (None when it is); ``text``: the file it was parsed
        from (its checksum is then checked on the bytes when it has :meth:`write`'s layout)."""
        if not isinstance(record, dict):
            return "not a JSON object"
        missing = [k for k in REQUIRED_KEYS if k not in record]
        if missing:
            return "missing keys " + ", ".join(missing)
        if record["schema"] != SCHEMA:
            return f"schema {record['schema']!r} != {SCHEMA}"
        try:
            ok = ((text is not None and _text_checksum_ok(text, record["checksum"]))
                  or record_checksum(record) == record["checksum"])
        except (TypeError, ValueError):
            ok = False
        if not ok:
            return "checksum mismatch (record edited or damaged)"
        if record["key"] != key:
            return f"stored key {record['key']!r} != file key {key!r}"
        if not isinstance(record["inputs"], dict) or not isinstance(record["code"], dict):
            return "inputs/code are not objects"
        if case_key(record["inputs"], record["code"]) != key:
            return "key does not match the stored inputs"
        if record["status"] not in STATUSES:
            return f"unknown status {record['status']!r}"
        return None

    def load(self, key: str, kind: str = "case") -> tuple[dict | None, str | None]:
        """``(record, None)`` when a valid record is stored, else ``(None, reason)``."""
        p = self.path(key, kind)
        try:
            text = read_text(p, "record")
        except FileNotFoundError:
            return None, "missing"
        except ReadRefused as e:  # a special file, over the cap, unreadable, not UTF-8 (rodsim.readfile)
            return None, f"unreadable ({e.reason})"
        try:
            rec = json.loads(text)
        except json.JSONDecodeError as e:
            return None, f"bad JSON ({e.msg} at char {e.pos})"
        why = self.check(key, rec, text)
        return (None, why) if why else (rec, None)

    def scan(self, kind: str = "case") -> dict:
        """Every valid record in the folder (``kind`` case or branch), by key (whatever code version made it)."""
        out = {}
        d = self.branches_dir if kind == BRANCH else self.cases_dir
        if not d.is_dir():
            return out
        for p in d.glob("*.json"):
            rec, _ = self.load(p.stem, kind)
            if rec is not None:
                out[p.stem] = rec
        return out

    # ------------------------------------------------------------ folder identity
    @property
    def manifest_path(self) -> Path:
        return self.out / MANIFEST

    def has_store(self) -> bool:
        """Whether the folder holds a campaign store (a manifest or a ``cases/`` folder)."""
        return self.manifest_path.is_file() or self.cases_dir.is_dir()

    def bind(self, identity: dict, create: bool = True) -> None:
        """Check that the folder belongs to the campaign ``identity`` (``name``, ``definition_sha256``).

        A folder without a manifest is claimed for it (``create``; the first of
        two concurrent runs wins, atomically). Raises :class:`FolderInUse` when it
        belongs to another campaign.
        """
        ident = {"name": identity["name"], "definition_sha256": identity["definition_sha256"]}
        p = self.manifest_path
        for _ in range(2):
            have = self._read_manifest()
            if have is not None:
                if (have.get("name"), have.get("definition_sha256")) != (ident["name"], ident["definition_sha256"]):
                    raise FolderInUse(
                        f"--out {self.out} holds campaign {have.get('name')!r} (definition "
                        f"{str(have.get('definition_sha256'))[:12]}), not {ident['name']!r} (definition "
                        f"{ident['definition_sha256'][:12]}): use another --out, or remove that folder")
                return
            if not create:
                return
            self.out.mkdir(parents=True, exist_ok=True)
            tmp = self.out / f".{MANIFEST}.{os.getpid()}.tmp"
            tmp.write_text(json.dumps(dict(ident, created=time.time()), sort_keys=True), encoding="utf-8")
            try:
                os.link(tmp, p)  # fails when another run created it first: then compare with that one
                return
            except FileExistsError:
                continue
            finally:
                with contextlib.suppress(OSError):
                    tmp.unlink()
        raise FolderInUse(f"--out {self.out}: cannot create {MANIFEST}")

    def _read_manifest(self) -> dict | None:
        try:
            text = read_text(self.manifest_path, "manifest")
        except FileNotFoundError:
            return None
        except ReadRefused as e:
            raise FolderInUse(f"--out {self.out}: unreadable {MANIFEST} ({e.reason})") from None
        try:
            d = json.loads(text)
        except ValueError:
            d = None
        if not isinstance(d, dict):
            raise FolderInUse(f"--out {self.out}: {MANIFEST} is not a campaign manifest; remove it or use another --out")
        return d

    # ------------------------------------------------------------ run log
    def log_run(self, entry: dict) -> None:
        """Append one JSON line to ``runs.jsonl`` (one ``write`` on an ``O_APPEND`` file)."""
        line = (json.dumps(clean(entry), sort_keys=True, allow_nan=False) + "\n").encode()
        try:
            fd = os.open(self.out / RUNS_LOG, os.O_RDWR | os.O_CREAT | os.O_APPEND, 0o644)
        except OSError as e:
            raise OutputError(self.out / RUNS_LOG, e) from e
        try:
            size = os.fstat(fd).st_size
            # a line cut short by a full disk or a kill: start on a fresh line, or this one is lost with it
            if size and os.pread(fd, 1, size - 1) != b"\n":
                line = b"\n" + line
            n = os.write(fd, line)
            if n != len(line):  # a short write: the disk filled up under it
                raise OSError(28, "No space left on device (short write)")
        except OSError as e:
            raise OutputError(self.out / RUNS_LOG, e) from e
        finally:
            os.close(fd)

    def runs(self) -> list[dict]:
        """The entries of ``runs.jsonl`` (oldest first; a damaged line is skipped)."""
        out = []
        try:  # the newest 16 MB of the log (it grows by a line per run)
            text = read_tail(self.out / RUNS_LOG, "log").decode("utf-8", errors="replace")
        except (OSError, ReadRefused):
            return out
        for ln in text.splitlines():
            with contextlib.suppress(ValueError):
                d = json.loads(ln)
                if isinstance(d, dict):
                    out.append(d)
        return out

    def clean_temp(self, older_than_s: float = 3600.0) -> int:
        """Remove temp files left by killed writers (older than ``older_than_s``)."""
        n = 0
        now = time.time()
        for d in (self.cases_dir, self.branches_dir):
            if not d.is_dir():
                continue
            for p in d.glob(".*.tmp"):
                with contextlib.suppress(OSError):
                    if now - p.stat().st_mtime > older_than_s:
                        p.unlink()
                        n += 1
        return n


@contextlib.contextmanager
def folder_lock(out: str | Path, timeout_s: float = 600.0):
    """Exclusive advisory lock on ``<out>/.lock`` (fcntl.flock), for rebuilding table and report."""
    import fcntl

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    f = open(out / ".lock", "a+")
    try:
        deadline = time.monotonic() + timeout_s
        while True:
            try:
                fcntl.flock(f.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except BlockingIOError:
                if time.monotonic() > deadline:
                    raise TimeoutError(f"{out / '.lock'} held for more than {timeout_s:g} s") from None
                time.sleep(0.1)
        yield
    finally:
        with contextlib.suppress(OSError):
            fcntl.flock(f.fileno(), fcntl.LOCK_UN)
        f.close()
