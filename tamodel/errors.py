"""The one error type users see for bad input.

Every problem with a file the user gave us (scenario, map, trace) is raised as an
InputError naming the file, the key path inside it, what was expected and what was
found. The command line prints its message on one line and exits with code 2;
nothing else is ever caught that broadly, so programming errors still show a
traceback to the developer.
"""

from __future__ import annotations

from pathlib import Path


class InputError(Exception):
    """Bad user input: a file, a key path in it, what was expected, what was found."""

    def __init__(
        self,
        file: str | Path | None,
        key: str | None,
        problem: str,
        *,
        expected: str | None = None,
        found: object = None,
        hint: str | None = None,
    ) -> None:
        self.file = str(file) if file is not None else None
        self.key = key
        self.problem = problem
        self.expected = expected
        self.found = found
        self.hint = hint
        super().__init__(self.message())

    def message(self) -> str:
        where = self.file or "<input>"
        if self.key:
            where += f": {self.key}"
        text = f"{where}: {self.problem}"
        if self.expected is not None:
            text += f" (expected {self.expected}"
            text += f", found {self.found!r})" if self.found is not None else ")"
        elif self.found is not None:
            text += f" (found {self.found!r})"
        if self.hint:
            text += f"; {self.hint}"
        return text
