"""The run folder: a manifest and stage bookkeeping.

Nothing in an existing folder is overwritten by a new run; a resumed run only adds
what its unfinished stages produce.
"""

from __future__ import annotations

import hashlib
import json
import platform
import resource
import subprocess
import sys
import time
from importlib import metadata
from pathlib import Path
from typing import Any

from sweeps.distributed import is_main, sync
from sweeps.errors import UsageError
from sweeps.storage import lock
from sweeps.storage.atomic import atomic_write_text
from sweeps.storage.schema import MANIFEST, Manifest

#: The manifest's fields a resumed run reads, and their JSON types.
MANIFEST_FIELDS: dict[str, type] = {"command": str, "spec": dict, "stages_done": list,
                                    "stage_seconds": dict}


def read_json(file: Path, allowed: str) -> Any:
    """A JSON file's content; UsageError naming the file, where it breaks and
    ``allowed`` when it cannot be read or is not JSON (a JSON object expected)."""
    try:
        obj = json.loads(file.read_text())
    except (OSError, UnicodeDecodeError) as err:
        raise UsageError(f"{file} cannot be read ({err}); allowed: {allowed}"
                         ) from err
    except json.JSONDecodeError as err:
        raise UsageError(f"{file} is not valid JSON ({err.msg} at line {err.lineno}"
                         f" column {err.colno}); allowed: {allowed}") from err
    if not isinstance(obj, dict):
        raise UsageError(f"{file} holds a JSON {type(obj).__name__}, not an object; "
                         f"allowed: {allowed}")
    return obj


def _git(*args: str) -> str | None:
    """Output of a git command in the source tree, or None without git."""
    here = Path(__file__).resolve().parent
    try:
        out = subprocess.run(["git", *args], cwd=here, check=True,
                             capture_output=True, text=True, timeout=10)
        return out.stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return None


def git_revision() -> str:
    """The git commit of the source tree, or 'unknown'."""
    return _git("rev-parse", "HEAD") or "unknown"


#: What makes a run's numbers: the packages and the project file (a run's own
#: outputs, docs and tests do not count as a dirty tree).
CODE_PATHS = ("glider_jax", "agents", "pilots", "sweeps", "pyproject.toml")


def git_dirty() -> bool | None:
    """Whether the code (CODE_PATHS) differs from its commit: changes to
    tracked files or new files git does not ignore; None without git."""
    root = _git("rev-parse", "--show-toplevel")
    if root is None:
        return None
    out = _git("-C", root, "status", "--porcelain", "--", *CODE_PATHS)
    return None if out is None else bool(out)


def dirty_diff_hash() -> str | None:
    """sha256 (hex) of the code's uncommitted changes: ``git diff HEAD`` of
    CODE_PATHS, then each untracked file's path and bytes; None without git."""
    root = _git("rev-parse", "--show-toplevel")
    diff = _git("-C", root, "diff", "HEAD", "--", *CODE_PATHS) if root else None
    if diff is None:
        return None
    digest = hashlib.sha256(diff.encode())
    untracked = _git("-C", root, "ls-files", "--others", "--exclude-standard",
                     "--", *CODE_PATHS) or ""
    for name in sorted(untracked.split()):
        digest.update(name.encode())
        digest.update((Path(root) / name).read_bytes())
    return digest.hexdigest()


def _under_docs(path: Path) -> bool:
    """Whether ``path`` lies in the repository's docs/ (a committed run's home)."""
    root = _git("rev-parse", "--show-toplevel")
    return root is not None and Path(path).resolve().is_relative_to(
        Path(root).resolve() / "docs")


def provenance(path: Path, allow_dirty: bool) -> dict[str, Any]:
    """The manifest's provenance fields for a command about to write ``path``:
    a folder under docs/ is refused (UsageError) while the code has uncommitted
    changes, unless ``allow_dirty``, which the manifest records with the hash
    of those changes (dirty_diff_hash)."""
    dirty = git_dirty()
    if dirty and not allow_dirty and _under_docs(path):
        raise UsageError(
            f"{path} is under docs/ and the code (glider_jax, agents, pilots, "
            "sweeps, pyproject.toml) has uncommitted changes; allowed: a clean, "
            "committed tree, or --allow-dirty (the manifest then records it and "
            "the changes' sha256)")
    if dirty and allow_dirty:
        return {"git_dirty": True, "allow_dirty": True,
                "dirty_diff_sha256": dirty_diff_hash()}
    return {"git_dirty": dirty}


def code_revision() -> str:
    """The commit that runs now, with '+dirty' for a tree that differs from it."""
    return git_revision() + ("+dirty" if git_dirty() else "")


def peak_memory_mib() -> float:
    """This process's peak resident memory since it started (MiB; Linux reports
    ru_maxrss in KiB, macOS in bytes)."""
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return peak / 2**20 if sys.platform == "darwin" else peak / 2**10


def versions() -> dict[str, str]:
    """Versions of Python and of the libraries the results depend on."""
    out = {"python": sys.version.split()[0], "platform": platform.platform()}
    for dist in ("jax", "jaxlib", "flax", "optax", "orbax-checkpoint", "glider-jax"):
        try:
            out[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            out[dist] = "absent"
    return out



def portable(path: Path) -> str:
    """``path`` as a manifest keeps it: relative to the working folder where
    it lies inside it (no machine path in a committed run), else absolute."""
    full, here = Path(path).resolve(), Path.cwd().resolve()
    return str(full.relative_to(here)) if full.is_relative_to(here) else str(full)

class RunDir:
    """A run folder and its manifest (config, versions, seeds, stage times)."""

    def __init__(self, path: Path, manifest: Manifest):
        self.path = path
        self.manifest = manifest
        self._lap_start = time.perf_counter()

    def lap(self) -> float:
        """Seconds since the last lap (or since this folder was opened)."""
        now = time.perf_counter()
        seconds, self._lap_start = now - self._lap_start, now
        return seconds

    def add_chunk_time(self, stage: str) -> None:
        """Add the lap that ends with a checkpointed chunk to ``stage``'s time
        and count the chunk as timed, saved at once: a killed run keeps the
        time of every chunk it finished (a resumed stage sums its processes)."""
        self.manifest.timed_chunks[stage] = self.manifest.timed_chunks.get(stage,
                                                                           0) + 1
        self.add_time(stage, self.lap())

    @classmethod
    def create(cls, path: Path, command: str, spec: dict[str, Any],
               allow_dirty: bool = False) -> RunDir:
        """A new run folder; refused where it exists, or where it is under docs/
        and the code is uncommitted without ``allow_dirty`` (provenance)."""
        if path.exists():
            raise UsageError(f"output folder {path} already exists; choose a new "
                             "--out, or continue it with --resume")
        origin = provenance(path, allow_dirty)
        sync(f"run folder {path}: checked")  # every process looked before any made it
        if is_main():
            path.mkdir(parents=True)
        lock.hold(path)  # one command at a time in a folder (sweeps.storage.lock)
        manifest = Manifest(command=command, spec=spec, versions=versions(),
                            git_revision=git_revision(), created=time.time(),
                            **origin)
        run = cls(path, manifest)
        run.save()
        sync(f"run folder {path}: made")
        return run

    @staticmethod
    def _read(path: Path) -> Manifest:
        """The manifest of ``path``; UsageError (one line) when the folder is
        missing, or the manifest unreadable, not JSON or lacking a field."""
        file = path / MANIFEST
        allowed = "allowed: a folder made by an earlier glider-sweep paper run"
        if not path.exists():
            raise UsageError(f"run folder {path} does not exist; {allowed}")
        if not file.is_file():
            raise UsageError(f"{path} is not a run folder (no {MANIFEST}); {allowed}")
        manifest = read_json(file, f"the {MANIFEST} an earlier run wrote")
        for field, kind in MANIFEST_FIELDS.items():
            if not isinstance(manifest.get(field), kind):
                got = (f"= {manifest[field]!r}" if field in manifest else "is missing")
                raise UsageError(f"{file}: field {field!r} {got}; allowed: a "
                                 f"{kind.__name__}, as an earlier run wrote it")
        return Manifest.from_json(manifest)

    @classmethod
    def read_manifest(cls, path: Path) -> Manifest:
        """The manifest of an existing run folder, migrated to this schema."""
        return cls._read(path)

    @classmethod
    def preset_of(cls, path: Path) -> str | None:
        """The preset an existing run folder was made with."""
        return cls._read(path).spec.get("preset")

    @classmethod
    def spec_of(cls, path: Path) -> dict[str, Any] | None:
        """The spec (a dict) an existing run folder was made with, migrated to
        this schema (sweeps.storage.schema.migrate_spec)."""
        return cls._read(path).spec

    @classmethod
    def open(cls, path: Path, command: str, spec: dict[str, Any],
             allow_dirty: bool = False) -> RunDir:
        """An existing run folder to continue, with the same command and spec;
        provenance as for create (a dirty resume is recorded the same way)."""
        manifest = cls._read(path)
        origin = provenance(path, allow_dirty)
        same_spec = manifest.spec == json.loads(json.dumps(spec))
        if manifest.command != command or not same_spec:
            raise UsageError(
                f"{path} was made by '{manifest.command}' with preset "
                f"{manifest.spec.get('preset')!r}; resume it with the "
                "same command and preset")
        lock.hold(path)  # refuses a folder another command is writing, first
        sync(f"run folder {path}: read")  # by every process, before 0 writes to it
        if origin.get("allow_dirty"):
            manifest.allow_dirty = True
            manifest.dirty_diff_sha256 = origin["dirty_diff_sha256"]
        return cls(path, manifest)

    def save(self) -> None:
        """Write the manifest (process 0; the others keep theirs in memory)."""
        if not is_main():
            return
        atomic_write_text(self.path / MANIFEST, self.manifest.to_json())

    def done(self, stage: str) -> bool:
        return stage in self.manifest.stages_done

    def finish(self, stage: str, seconds: float) -> None:
        """Record a finished stage, the wall time it took (s), the commit that
        ran it and the peak memory of the process that finished it (MiB, its
        peak since it started, so at least the stage's; the larger where a
        resumed stage is recorded again)."""
        times = self.manifest.stage_seconds
        times[stage] = times.get(stage, 0.0) + seconds
        if stage not in self.manifest.stages_done:
            self.manifest.stages_done.append(stage)
        self.manifest.stage_commits[stage] = code_revision()
        peaks = self.manifest.stage_peak_memory_mib
        peaks[stage] = max(peaks.get(stage, 0.0), round(peak_memory_mib(), 1))
        self.save()

    def add_time(self, stage: str, seconds: float) -> None:
        times = self.manifest.stage_seconds
        times[stage] = times.get(stage, 0.0) + seconds
        self.save()
