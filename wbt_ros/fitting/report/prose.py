"""The report's prose: the packaged template ``templates/reproduction.md``, read once per process.

Every module that turns results into the report's words takes them from here: :func:`blocks`
(the parsed template) and :func:`fill` (one block with its ``$name`` values).
"""

from __future__ import annotations

from .markdown_template import Blocks

TEMPLATE = "reproduction.md"

_blocks: Blocks | None = None


def blocks() -> Blocks:
    """The report template (read once per process)."""
    global _blocks
    if _blocks is None:
        _blocks = Blocks.packaged(TEMPLATE)
    return _blocks


def fill(block: str, **values) -> str:
    """The text of ``block`` with its ``$name`` placeholders filled from ``values``."""
    return blocks().text(block, **values)
