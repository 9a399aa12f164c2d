"""Plain YAML for the files the node reads (model files, parameter files): no tags, bounded
alias expansion, bounded nesting, and every failure one line.

YAML aliases let a 566-byte file stand for gigabytes once a reader walks it (the "billion
laughs": each ``*alias`` repeats a whole list), and deep nesting is worse still for libyaml:
its composer recurses in C (100,000 nested ``[`` crashed the interpreter with SIGSEGV) and its
parser slows quadratically with depth (the same file took 5 minutes to parse; PyYAML 6.0.3 with
libyaml, tried once on the development machine).  So the text is first
streamed through the parser's *events*, counting the nodes it stands for with every alias
expanded; it stops at the first node deeper than :data:`MAX_DEPTH`, at the first alias of an
anchor still open (a recursive structure) and as soon as the expanded count passes
:data:`MAX_EXPANDED_NODES` -- a few milliseconds, whatever follows.  Only then is the text
composed and constructed by the safe loader (C when available).  Aliases within the bound
stay allowed: ``yaml.safe_dump`` writes them for a list that appears twice.  Tags that would
construct Python objects are refused by the safe loader itself.
"""

from __future__ import annotations

from typing import Any

import yaml

#: Deepest nesting of mappings and sequences accepted.  A model file nests 7 deep
#: (cpds/section/CPD/values/rows), a ROS parameter file 4; metadata gets the rest.
MAX_DEPTH = 32
#: Most nodes (scalars and collections, aliases expanded) a document may stand for.  The shipped
#: models have about 1,900; a file of the 8 MiB a model may have holds at most ~4 million
#: scalars, but only ones written out, not multiplied by aliases.
MAX_EXPANDED_NODES = 200_000

_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
_OPEN = (yaml.SequenceStartEvent, yaml.MappingStartEvent)
_CLOSE = (yaml.SequenceEndEvent, yaml.MappingEndEvent)


class PlainYAMLError(ValueError):
    """The text is not plain YAML (syntax, tag, alias, depth); ``str()`` is one line, no file name."""


def _at(mark: Any) -> str:
    return f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""


def yaml_problem(exc: Exception) -> str:
    """Why safe YAML loading failed, in a few words with the position.

    A tag such as ``!!python/object/apply:os.system`` is valid YAML that the safe loader
    refuses on purpose (it would run code): say that, rather than "not valid YAML"."""
    at = _at(getattr(exc, "problem_mark", None))
    problem = getattr(exc, "problem", "") or ""
    if isinstance(exc, yaml.constructor.ConstructorError) and "for the tag" in problem:
        tag = problem.split("for the tag", 1)[1].strip().strip("'\"")
        tag = tag.replace("tag:yaml.org,2002:", "!!")
        return f"YAML tag {tag!r}{at} is not allowed (plain YAML only: no Python or custom tags)"
    return f"not valid YAML{at}"


def check_plain(text: str) -> None:
    """Stream the parser's events: PlainYAMLError at the first too-deep node, recursive alias,
    or once the document, aliases expanded, stands for more than MAX_EXPANDED_NODES nodes."""
    expanded = 0  # nodes so far, each alias counted as the subtree it repeats
    sizes: dict[str, int] = {}  # anchor -> expanded size of its node
    open_frames: list[tuple[str | None, int]] = []  # (anchor, expanded count at its start)
    for event in yaml.parse(text, Loader=_LOADER):
        if isinstance(event, yaml.AliasEvent):
            if event.anchor not in sizes:
                raise PlainYAMLError(
                    f"YAML alias '*{str(event.anchor)[:40]}'{_at(event.start_mark)} refers to an "
                    "enclosing or undefined anchor (recursive structures are not allowed)"
                )
            expanded += sizes[event.anchor]
        elif isinstance(event, _OPEN):
            expanded += 1
            open_frames.append((event.anchor, expanded - 1))
            if len(open_frames) > MAX_DEPTH:
                raise PlainYAMLError(f"YAML nested deeper than {MAX_DEPTH} levels{_at(event.start_mark)}")
        elif isinstance(event, _CLOSE):
            anchor, start = open_frames.pop()
            if anchor is not None:
                sizes[anchor] = expanded - start
        elif isinstance(event, yaml.ScalarEvent):
            expanded += 1
            if event.anchor is not None:
                sizes[event.anchor] = 1
        if expanded > MAX_EXPANDED_NODES:
            raise PlainYAMLError(
                f"YAML document stands for more than {MAX_EXPANDED_NODES} values with its aliases "
                f"expanded{_at(event.start_mark)} (an alias bomb?)"
            )


def load_plain_yaml(text: str) -> Any:
    """The document of ``text`` (plain data: dict, list, str, int, float, bool, None)."""
    try:
        check_plain(text)
        return yaml.load(text, Loader=_LOADER)
    except PlainYAMLError:
        raise
    except yaml.YAMLError as exc:
        raise PlainYAMLError(yaml_problem(exc)) from None
    except (ValueError, TypeError, RecursionError, MemoryError) as exc:
        # e.g. an integer of 10,000 digits: Python's int() refuses it (ValueError)
        reason = " ".join(str(exc).split())[:120]
        raise PlainYAMLError(f"not loadable YAML ({exc.__class__.__name__}: {reason})") from None
