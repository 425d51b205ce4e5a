"""The size a zip archive (``.npz``, ``torch.save``'s files) declares it unpacks to, read from its
directory before any member is unpacked: a reader refuses an archive that would unpack to far
more than its kind of file holds (a small file of zeros can declare gigabytes)."""

from __future__ import annotations

import zipfile
from pathlib import Path


def unpacked_bytes(path: Path) -> int | None:
    """The sum of the members' declared sizes, or None for a file that is not a readable zip."""
    try:
        with zipfile.ZipFile(path) as archive:
            return sum(info.file_size for info in archive.infolist())
    except (zipfile.BadZipFile, OSError, ValueError):
        return None
