"""What code a campaign ran, and the held-out seed (core: stdlib only; docs/campaign.md, "Protocol").

Why: five rounds of tuning looked at seed 1, so its runs are development data; a result of record must come from
runs nobody looked at before the code was frozen, on code that can be named. Three facts identify the code:

* the commit (`git rev-parse HEAD` of the tree the packages are imported from; for a snapshot made with
  `git archive`, the commit written into a `PROVENANCE.txt` above the packages);
* the dirty state: files under the packages' folders that differ from that commit (tracked or untracked);
* the code hash: SHA-256 over every source and configuration file of the imported packages (`.py`, `.yaml`,
  `.yml`), path and content. It names exactly what ran, commit or not, and is written into every run's row by the
  worker that computed it, so rows of different code (an edit mid-campaign, a cluster node with other code) show.

A held-out seed is drawn from the operating system's entropy when the campaign starts, on a clean tree only, and
is never one of the development seeds (below `FIRST_HOLDOUT_SEED`).
"""

from __future__ import annotations

import functools
import hashlib
import importlib
import secrets
import subprocess
from dataclasses import asdict, dataclass
from pathlib import Path

PACKAGES = ("uas_sim", "uas_controller", "uas_planner", "uas_reach", "uas_bringup")
HASHED_SUFFIXES = (".py", ".yaml", ".yml")
# Seeds below this are development seeds: tuning, tracing and the rounds of docs/campaign.md used seed 1 (and a few
# small ones for spot checks). Held-out seeds are drawn above it.
FIRST_HOLDOUT_SEED = 1000
SEED_LIMIT = 2**31 - 1   # numpy SeedSequence takes any int; kept to 31 bits so it prints and parses everywhere


@dataclass(frozen=True)
class Provenance:
    """Commit (None when unknown), where it came from, the dirty files, and the code hash."""

    commit: str | None
    commit_source: str        # "git", "PROVENANCE.txt" or "unknown"
    dirty: tuple[str, ...]    # paths (relative to the repository) with uncommitted changes
    code_hash: str

    @property
    def clean(self) -> bool:
        return self.commit is not None and not self.dirty

    def as_dict(self) -> dict:
        return {**asdict(self), "dirty": list(self.dirty)}


def package_dirs() -> list[Path]:
    """The folders the campaign's packages are imported from (a snapshot's, when PYTHONPATH points at one)."""
    return [Path(importlib.import_module(p).__file__).resolve().parent for p in PACKAGES]


def code_hash(dirs: list[Path] | None = None) -> str:
    """SHA-256 (hex) over the relative path and bytes of every hashed file under `dirs`, in a fixed order."""
    h = hashlib.sha256()
    for d in dirs if dirs is not None else package_dirs():
        for f in sorted(p for p in d.rglob("*") if p.suffix in HASHED_SUFFIXES and "__pycache__" not in p.parts):
            h.update(f"{d.name}/{f.relative_to(d).as_posix()}\0".encode())
            h.update(f.read_bytes())
            h.update(b"\0")
    return h.hexdigest()


@functools.lru_cache(maxsize=1)
def worker_code_hash() -> str:
    """This process's code hash, computed once (what a worker writes into every row)."""
    return code_hash()


def _git(args: list[str], cwd: Path) -> str | None:
    try:
        out = subprocess.run(["git", *args], cwd=cwd, capture_output=True, text=True, timeout=30)
    except (OSError, subprocess.TimeoutExpired):
        return None
    return out.stdout if out.returncode == 0 else None


def provenance(dirs: list[Path] | None = None) -> Provenance:
    """Commit, dirty files and code hash of the packages in `dirs` (default: the imported ones)."""
    dirs = dirs if dirs is not None else package_dirs()
    digest = code_hash(dirs)
    for parent in dirs[0].parents:
        marker = parent / "PROVENANCE.txt"
        if marker.is_file():   # a `git archive` snapshot: clean by construction
            return Provenance(marker.read_text().split()[0], "PROVENANCE.txt", (), digest)
    top = _git(["rev-parse", "--show-toplevel"], dirs[0])
    commit = _git(["rev-parse", "HEAD"], dirs[0])
    if top is None or commit is None:
        return Provenance(None, "unknown", (), digest)
    root = Path(top.strip())
    status = _git(["status", "--porcelain", "--untracked-files=all", "--", *map(str, dirs)], root) or ""
    dirty = tuple(sorted(line[3:] for line in status.splitlines() if line.strip()))
    return Provenance(commit.strip(), "git", dirty, digest)


def draw_holdout_seed() -> int:
    """A fresh seed from the OS's entropy, never a development seed."""
    return FIRST_HOLDOUT_SEED + secrets.randbelow(SEED_LIMIT - FIRST_HOLDOUT_SEED)
