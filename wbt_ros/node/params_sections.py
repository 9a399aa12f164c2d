"""Which sections of a ROS parameter file apply to a node, by rcl's matching rules.

rcl applies a section ``/ns/node:`` (or ``node:``, read as ``/node``) when it equals the
node's fully qualified name, with ``/**`` standing for any number of namespace tokens
(including none) and ``/*`` for exactly one.  A section for a misspelt node name is
ignored by rcl in silence; the node uses this to warn and name the sections it found.
"""

from __future__ import annotations

import re


def section_pattern(key: str) -> re.Pattern:
    """The fully qualified names a parameter-file section applies to."""
    tokens = [t for t in ("/" + str(key).lstrip("/")).split("/")[1:]]
    parts = []
    for token in tokens:
        if token == "**":
            parts.append(r"(?:/[^/]+)*")
        elif token == "*":
            parts.append(r"/[^/]+")
        else:
            parts.append("/" + re.escape(token))
    return re.compile("".join(parts) or "/")


def sections_for(doc: dict, fully_qualified_name: str) -> list[str]:
    """Keys of ``doc`` (a loaded parameter file) whose section applies to this node."""
    return [str(k) for k in doc if section_pattern(k).fullmatch(fully_qualified_name)]


def unmatched_file_warning(path: str, doc: dict, fully_qualified_name: str) -> str | None:
    """One line when no section of ``path`` applies to the node (its parameters are not used)."""
    if not isinstance(doc, dict) or sections_for(doc, fully_qualified_name):
        return None
    found = ", ".join(repr(str(k)) for k in doc)
    return (
        f"parameter file {path}: no section applies to this node {fully_qualified_name} "
        f"(sections found: {found}); none of its parameters are used -- is the node name or "
        f"namespace misspelt? (use '/**/{fully_qualified_name.rsplit('/', 1)[-1]}:' for any namespace)"
    )
