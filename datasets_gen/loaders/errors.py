"""The error every loader raises for malformed input: a ValueError that names the file and the problem."""

from __future__ import annotations

import os


class VolumeFileError(ValueError):
    """Malformed or unsupported volume file; the message starts with the file's path."""

    def __init__(self, path: str | os.PathLike, problem: str) -> None:
        self.path = os.fspath(path)
        self.problem = problem
        super().__init__(f"{self.path}: {problem}")
