"""Resume: a sequence is analysed again only when something it depends on changed.

What an analysis depends on (its *fingerprint*): the content (sha256) of every
file of the sequence's folder, its acquisition values (from experiment.toml and
sequence.toml), for a multi-channel file which channel is which (``[channels]``),
the stage settings and the package version. The fingerprint is
stored in the sequence's ``row.json``; a later run that finds the same
fingerprint beside a successful row reuses that row instead of analysing again.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
from pathlib import Path
from typing import Any, Callable

from .. import __version__
from ..config import Settings
from ..io import SequenceInfo
from .sequence import ROW_FILE, process_sequence, sequence_dir

log = logging.getLogger(__name__)

_CHUNK = 1 << 20


def file_sha256(path: Path) -> str:
    """Hex sha256 of a file's bytes (read in 1 MiB chunks)."""
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        while block := fh.read(_CHUNK):
            digest.update(block)
    return digest.hexdigest()


def sequence_files(info: SequenceInfo) -> list[Path]:
    """Every non-hidden file under a sequence's folder, sorted."""
    out = []
    for path in sorted(info.path.rglob("*")):
        if path.is_file() and not any(part.startswith(".") for part in path.relative_to(info.path).parts):
            out.append(path)
    return out


def fingerprint(info: SequenceInfo, settings: Settings) -> dict[str, Any]:
    """Everything the analysis of one sequence depends on.

    Every file of :func:`sequence_files` is hashed, not only the ones today's
    readers open: a file a reader may use must not change unseen.

    Returns
    -------
    dict
        ``files`` (relative path -> sha256), ``acquisition``, ``channels``
        (multi-channel sequences only, so that the fingerprints of separate
        TIFFs are those of earlier versions), ``settings``, ``version`` and
        ``digest``, the sha256 of the rest (what is compared).
    """
    files = {p.relative_to(info.path).as_posix(): file_sha256(p) for p in sequence_files(info)}
    # the TOML's values; those a multi-channel file's metadata gives are in its hash
    parts = {
        "files": files,
        "acquisition": {k: v for k, (v, _) in info.declared.items()},
        "settings": settings.to_dict(),
        "version": __version__,
    }
    if info.channels is not None:  # which channel of the stack is which ([channels] of experiment.toml)
        parts["channels"] = dataclasses.asdict(info.channels)
    return {**parts, "digest": _digest(parts)}


def _digest(parts: dict[str, Any]) -> str:
    text = json.dumps(parts, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()


def read_row(folder: Path) -> dict[str, Any] | None:
    """The stored report row of a sequence's output folder, or None if absent or unreadable."""
    path = folder / ROW_FILE
    try:
        row = json.loads(path.read_text())
    except FileNotFoundError:
        return None
    except (OSError, ValueError) as exc:
        log.warning("%s: unreadable (%s); the sequence counts as not analysed", path, exc)
        return None
    return row if isinstance(row, dict) and "status" in row else None


def changes(old: dict[str, Any] | None, new: dict[str, Any]) -> list[str]:
    """What differs between two fingerprints, in words (empty when they match)."""
    if not old or "digest" not in old:
        return ["no record of a previous analysis"]
    if old["digest"] == new["digest"]:
        return []
    out = []
    for key in ("files", "acquisition", "channels", "settings", "version"):
        if json.dumps(old.get(key), sort_keys=True, default=str) != json.dumps(
            new.get(key), sort_keys=True, default=str
        ):
            out.append(f"{key} changed")
    return out or ["fingerprint changed"]


def run_sequence(
    info: SequenceInfo,
    settings: Settings,
    out_dir: Path,
    *,
    force: bool = False,
    on_stage: Callable[[str], Any] | None = None,
) -> dict[str, Any]:
    """Analyse one sequence unless its last successful analysis is still current.

    Parameters
    ----------
    info, settings, out_dir
        As for :func:`~pipeline.run.sequence.process_sequence`.
    force : bool
        Analyse even if nothing changed.
    on_stage : callable, optional
        Called with each stage's name as it starts.

    Returns
    -------
    dict
        The report row, with ``reused`` True when the stored row was kept.
    """
    current = fingerprint(info, settings)
    previous = read_row(sequence_dir(out_dir, info))
    if previous is not None and previous["status"] == "ok" and not force:
        why = changes(previous.get("inputs"), current)
        if not why:
            log.info(
                "%s/%s: unchanged since %s, not analysed again",
                info.condition,
                info.name,
                previous.get("analysed_at", "its last analysis"),
            )
            return {**previous, "reused": True}
        log.info("%s/%s: analysed again (%s)", info.condition, info.name, ", ".join(why))
    return {**process_sequence(info, settings, out_dir, inputs=current, on_stage=on_stage), "reused": False}
