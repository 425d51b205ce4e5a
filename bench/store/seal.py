"""Seals for cache entries: an HMAC-SHA256 of an entry's content under a key private to the
user (``$XDG_CACHE_HOME/kkl-bench/cache-key``, made on first use, readable by its owner only).

A cache folder may be shared, copied or edited; an entry is used only if its seal checks, so a
trajectory, fit or certificate that this user's runs did not write (or that was changed since)
is recomputed, never believed. Where the key cannot be stored, a key of the process is used:
entries are then recomputed by every process, which is slower and still right.
"""

from __future__ import annotations

import hashlib
import hmac
import os
import secrets
import sys
from pathlib import Path

_KEY: list[bytes] = []


def _key_path() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "kkl-bench" / "cache-key"


def _key() -> bytes:
    if _KEY:
        return _KEY[0]
    path = _key_path()
    key = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        try:
            fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)  # the first process makes it
            with os.fdopen(fd, "wb") as fh:
                fh.write(secrets.token_bytes(32))
        except FileExistsError:
            pass
        key = path.read_bytes()
    except OSError:
        key = None
    if key is not None and len(key) not in (0, 32):  # (empty: being written right now by another process)
        print(f"warning: {path} is not a key of 32 bytes: every cache is recomputed by every process "
              "(delete the file to make a new key)", file=sys.stderr)
    if not key or len(key) != 32:  # unwritable home, or a key being written right now
        key = secrets.token_bytes(32)
    _KEY.append(key)
    return key


def seal(*parts: bytes | str) -> str:
    """The hex HMAC of ``parts`` (each length-prefixed, so that parts cannot run together)."""
    mac = hmac.new(_key(), digestmod=hashlib.sha256)
    for part in parts:
        data = part.encode() if isinstance(part, str) else bytes(part)
        mac.update(len(data).to_bytes(8, "little"))
        mac.update(data)
    return mac.hexdigest()


def sealed(tag: object, *parts: bytes | str) -> bool:
    """Whether ``tag`` is the seal of ``parts``."""
    return isinstance(tag, str) and hmac.compare_digest(tag, seal(*parts))
