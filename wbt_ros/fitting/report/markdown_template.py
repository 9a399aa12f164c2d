"""A tiny renderer for the report templates in ``wbt_ros/fitting/report/templates/``: named blocks of
markdown with ``$name`` substitutions (:class:`string.Template`), and nothing else.

Why not a template engine: the report needs no loops or logic in the template -- every count,
table row and conclusion is computed in Python from the results and handed in as a value; the
template holds the prose.  A template file is a sequence of blocks, each starting with a line
``::: block-name``; lines starting with ``::: #`` are comments.  A block's text is every line
up to the next marker, exactly (blank lines included), without the newline before the marker
(the last block: without the file's final newline).

Values are strings, or lists of lines: a line holding nothing but ``$name`` (or ``${name}``)
expands to the lines of a list value -- none for an empty list, so an absent section leaves
no blank line behind.  A missing value, an unknown block or a list inside a line is an error:
a template cannot silently print a placeholder.
"""

from __future__ import annotations

import re
import string
from importlib import resources

MARKER = "::: "
COMMENT = "::: #"
_WHOLE_LINE = re.compile(r"^\$(?:(\w+)|\{(\w+)\})$")


class TemplateError(ValueError):
    """A template file or its use is wrong (names the template and the block)."""


class Blocks:
    """The blocks of one template file, rendered with :meth:`text` or :meth:`lines`."""

    def __init__(self, source: str, name: str = "<template>"):
        self.name = name
        self._blocks: dict[str, str] = {}
        current: str | None = None
        lines: list[str] = []
        source = source[:-1] if source.endswith("\n") else source  # the file's own last newline
        for n, line in enumerate(source.split("\n"), 1):
            if line.startswith(COMMENT):
                continue
            if line.startswith(MARKER):
                if current is not None:
                    self._blocks[current] = "\n".join(lines)
                current, lines = line[len(MARKER) :].strip(), []
                if not current or current in self._blocks:
                    raise TemplateError(f"{name}:{n}: empty or repeated block name {current!r}")
                continue
            if current is None:
                if line.strip():
                    raise TemplateError(f"{name}:{n}: text before the first '::: block' line")
                continue
            lines.append(line)
        if current is not None:
            self._blocks[current] = "\n".join(lines)

    @classmethod
    def packaged(cls, filename: str) -> Blocks:
        """A template shipped in ``wbt_ros/fitting/report/templates/`` (found in a wheel as in a checkout)."""
        path = resources.files(__package__).joinpath("templates", filename)
        return cls(path.read_text(encoding="utf-8"), filename)

    def names(self) -> tuple[str, ...]:
        return tuple(self._blocks)

    def lines(self, block: str, **values) -> list[str]:
        """The block's lines with every ``$name`` replaced (list values expand whole lines)."""
        try:
            text = self._blocks[block]
        except KeyError:
            raise TemplateError(f"{self.name}: no block {block!r}") from None
        out: list[str] = []
        for line in text.split("\n"):
            whole = _WHOLE_LINE.match(line)
            if whole:
                key = whole.group(1) or whole.group(2)
                if key not in values:
                    raise TemplateError(f"{self.name}, block {block!r}: no value for ${key}")
                value = values[key]
                if isinstance(value, list):
                    out.extend(value)
                    continue
            try:
                out.append(string.Template(line).substitute(_inline(values, self.name, block)))
            except TemplateError:
                raise
            except KeyError as exc:
                raise TemplateError(f"{self.name}, block {block!r}: no value for ${exc.args[0]}") from None
            except ValueError as exc:
                raise TemplateError(f"{self.name}, block {block!r}: {exc}") from None
        return out

    def text(self, block: str, **values) -> str:
        """:meth:`lines` joined by newlines (a one-line block is an inline fragment)."""
        return "\n".join(self.lines(block, **values))


class _Inline(dict):
    """Values as :class:`string.Template` sees them inside a line: a list there is an error."""

    def __init__(self, values: dict, name: str, block: str):
        super().__init__(values)
        self._where = f"{name}, block {block!r}"

    def __getitem__(self, key):
        value = super().__getitem__(key)
        if isinstance(value, list):
            raise TemplateError(f"{self._where}: ${key} is a list of lines; put it on a line of its own")
        return value


def _inline(values: dict, name: str, block: str) -> _Inline:
    return _Inline(values, name, block)
