"""The one error of the config package: :class:`ConfigError`, a problem as a single line.

Every check of the package (the schema's types and ranges, duplicate keys, ``--set`` paths, poses on
the map) raises it, so that a caller catches one type and prints one line naming the file, the field
and the fix. It imports nothing of the package, so that every module can raise it.
"""

from __future__ import annotations

from pathlib import Path


class ConfigError(ValueError):
    """A config problem, as one line: ``FILE: FIELD: PROBLEM; FIX``."""

    def __init__(self, file: str | Path, field_path: str, problem: str, fix: str) -> None:
        self.file = str(file)
        self.field_path = field_path
        self.problem = problem
        self.fix = fix
        where = f"{self.file}: {field_path}: " if field_path else f"{self.file}: "
        super().__init__(f"{where}{problem}; {fix}")
