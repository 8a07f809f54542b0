"""The one error type users see for bad input.

Every problem with a file the user gave us (scenario, map, trace) is raised as an
InputError naming the file, the key path inside it, what was expected and what was
found. The command line prints its message on one line and exits with code 2;
nothing else is ever caught that broadly, so programming errors still show a
traceback to the developer.
"""

from __future__ import annotations

import reprlib
from pathlib import Path

from tamodel.limits import MAX_MESSAGE_CHARS, MAX_QUOTE_CHARS

_QUOTE = reprlib.Repr()
_QUOTE.maxlevel = 3
_QUOTE.maxlist = _QUOTE.maxtuple = _QUOTE.maxdict = _QUOTE.maxset = 6
_QUOTE.maxstring = _QUOTE.maxother = MAX_QUOTE_CHARS
_QUOTE.maxlong = 40


def quote(value: object) -> str:
    """A bounded repr: a 10**400 integer or an alias bomb is quoted in a few dozen
    characters, and quoting never walks more than a handful of nested elements."""
    text = _QUOTE.repr(value)
    return text if len(text) <= MAX_QUOTE_CHARS + 10 else text[:MAX_QUOTE_CHARS] + "..."


def clip(text: str, limit: int = MAX_MESSAGE_CHARS) -> str:
    """Cut a message (or a user-given key) to `limit` characters, marking the cut."""
    return text if len(text) <= limit else text[: limit - 3] + "..."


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
        text = f"{clip(where, 200)}: {self.problem}"
        if self.expected is not None:
            text += f" (expected {self.expected}"
            text += f", found {quote(self.found)})" if self.found is not None else ")"
        elif self.found is not None:
            text += f" (found {quote(self.found)})"
        if self.hint:
            text += f"; {self.hint}"
        return clip(" ".join(text.split()))  # one line, whatever the input held

    def with_file(self, file: str | Path) -> InputError:
        """The same error naming `file`, for errors raised where the file was not known."""
        return InputError(file, self.key, self.problem, expected=self.expected,
                          found=self.found, hint=self.hint)
