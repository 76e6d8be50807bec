"""The task vocabulary: ``TRANSFER part FROM table TO vise FOR deburring e3 e7 S2`` and
``GRASP part FOR painting f4 f5``, on the command line, in a TOML task file or in Python.

A command is parsed into a :class:`TaskSpec`; :func:`resolve_spec` then checks its
entities against a part.  Bad words are a :class:`gripselect.UsageError` that names the
word, where it is, and lists the valid ones (the CLI exits 2).  docs/tasks.md lists the
words and what each operation means.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path

from .errors import UsageError

__all__ = ["VERBS", "PLACES", "OPERATIONS", "TaskSpec", "parse_task", "load_task_file", "resolve_spec", "task_spec"]

VERBS = ("TRANSFER", "GRASP")
#: the places of the workstation; ``pallet`` is the table's other name (the thesis'
#: parts arrive on a pallet)
PLACES = ("table", "vise")
PLACE_SYNONYMS = {"pallet": "table", "table": "table", "vise": "vise"}
#: operation → the entity kinds it takes, and what it asks of the grasp and the clamp
OPERATIONS: dict[str, tuple[str, ...]] = {
    "deburring": ("edge", "surface", "face"),
    "painting": ("face", "surface"),
    "machining": ("face", "surface"),
    "inspection": ("face", "surface"),
}
OPERATION_MEANING = {
    "deburring": "the jaws, the floor and the fingers leave the edges and surfaces, and the faces next to an edge, free",
    "painting": "the jaws, the floor and the fingers leave the faces free",
    "machining": "the faces face up (+z) in the vise, free of the jaws and floor, and nothing stands above them",
    "inspection": "the faces are visible from outside: nothing of the part or of the devices lies in front of them",
}
_KIND_OF_PREFIX = {"e": "edge", "S": "surface", "f": "face", "r": "face"}
_KEYWORDS = ("FROM", "TO", "FOR")


@dataclass(frozen=True)
class TaskSpec:
    """A parsed task.

    verb : ``TRANSFER`` or ``GRASP``.
    part : the word naming the part (``part`` or its name).
    source, target : places (``table``, ``vise``) for TRANSFER; None for GRASP.
    operation : one of :data:`OPERATIONS`, or None (no FOR clause).
    entities : the operation's entities, as written.
    text : the command as given (or rebuilt from a task file).
    """

    verb: str
    part: str
    source: str | None = None
    target: str | None = None
    operation: str | None = None
    entities: tuple[str, ...] = ()
    text: str = ""

    def to_dict(self) -> dict:
        return {"text": self.text, "verb": self.verb, "part": self.part, "from": self.source, "to": self.target,
                "operation": self.operation, "entities": list(self.entities)}


def _word_error(what: str, word: str, where: str, valid) -> UsageError:
    return UsageError(f"{where}: unknown {what} {word!r}; expected one of: {', '.join(valid)}")


def parse_task(text: str, *, where: str = "task") -> TaskSpec:
    """Parse a task command.

    Grammar (keywords in any case, entity names as the part names them)::

        TRANSFER <part> FROM <place> TO <place> [FOR <operation> <entity>...]
        GRASP <part> [FOR <operation> <entity>...]
    """
    if not isinstance(text, str) or not text.strip():
        raise UsageError(f"{where}: empty task; expected e.g. 'TRANSFER part FROM table TO vise FOR deburring S2' "
                         "or 'GRASP part FOR painting f4'")
    words = text.split()
    verb = words[0].upper()
    if verb not in VERBS:
        raise UsageError(f"{where}: word 1: unknown verb {words[0]!r}; expected one of: {', '.join(VERBS)}")
    if len(words) < 2:
        raise UsageError(f"{where}: {verb} needs the part after it (e.g. '{verb} part …')")
    part = words[1]
    if part.upper() in _KEYWORDS:
        raise UsageError(f"{where}: word 2: expected the part after {verb}, found the keyword {part!r}")
    i = 2
    source = target = None
    if verb == "TRANSFER":
        for keyword in ("FROM", "TO"):
            if i >= len(words):
                raise UsageError(f"{where}: TRANSFER needs '{keyword} <place>' (places: {', '.join(PLACES)})")
            if words[i].upper() != keyword:
                raise UsageError(f"{where}: word {i + 1}: expected {keyword}, found {words[i]!r}")
            if i + 1 >= len(words):
                raise UsageError(f"{where}: {keyword} needs a place after it ({', '.join(PLACES)})")
            place = words[i + 1].lower()
            if place not in PLACE_SYNONYMS:
                raise UsageError(f"{where}: word {i + 2}: unknown place {words[i + 1]!r}; expected one of: "
                                 f"{', '.join(PLACES)} (pallet = table)")
            if keyword == "FROM":
                source = PLACE_SYNONYMS[place]
            else:
                target = PLACE_SYNONYMS[place]
            i += 2
        if (source, target) != ("table", "vise"):
            raise UsageError(f"{where}: TRANSFER FROM {source} TO {target}: the workstation transfers parts from the "
                             "table to the vise (and plans the way back after the operation); write "
                             "'TRANSFER part FROM table TO vise …'")
    operation = None
    entities: list[str] = []
    if i < len(words):
        if words[i].upper() != "FOR":
            expected = "FOR" if verb == "GRASP" else "FOR (or the end of the command)"
            raise UsageError(f"{where}: word {i + 1}: expected {expected}, found {words[i]!r}")
        if i + 1 >= len(words):
            raise UsageError(f"{where}: FOR needs an operation after it ({', '.join(OPERATIONS)})")
        op = words[i + 1].lower()
        if op not in OPERATIONS:
            raise UsageError(f"{where}: word {i + 2}: unknown operation {words[i + 1]!r}; expected one of: "
                             f"{', '.join(OPERATIONS)}")
        operation = op
        for w in words[i + 2:]:
            entities.extend(e for e in w.split(",") if e)
        for e in entities:
            if e.upper() in _KEYWORDS or e.upper() in VERBS:
                raise UsageError(f"{where}: {e!r} after FOR {op}: expected entity names (e3, S2, f4), found a keyword")
        if not entities:
            raise UsageError(f"{where}: FOR {op} needs the entities it works on (it takes "
                             f"{_kinds_text(OPERATIONS[op])}), e.g. 'FOR {op} {_example(op)}'")
    if operation == "machining" and verb == "GRASP":
        raise UsageError(f"{where}: machining happens in the vise; write 'TRANSFER part FROM table TO vise FOR "
                         f"machining {' '.join(entities)}'")
    return TaskSpec(verb=verb, part=part, source=source, target=target, operation=operation,
                    entities=tuple(entities), text=" ".join(words))


def _kinds_text(kinds) -> str:
    return " and ".join({"edge": "edges (eN)", "surface": "surfaces (SN)", "face": "faces (fN)"}[k] for k in kinds)


def _example(op: str) -> str:
    return "e3 S2" if op == "deburring" else "f4 f5"


_FILE_KEYS = {"command", "verb", "part", "from", "to", "operation", "entities"}


#: the largest task file read (bytes): a task file is a few lines
TASK_FILE_MAX_BYTES = 1 << 20


def load_task_file(path: str | Path) -> TaskSpec:
    """A task from a TOML file: either ``command = "TRANSFER part FROM table TO vise FOR
    deburring S2"`` or the fields ``verb``, ``part``, ``from``, ``to``, ``operation`` and
    ``entities`` (a list), at the top level or in a ``[task]`` table."""
    from .gate import read_text

    p = Path(path)
    # the input gate: a regular file, read with a bound (a pipe would be read forever)
    text = read_text(p, TASK_FILE_MAX_BYTES, "task file (TOML)", UsageError, missing="task file")
    try:
        data = tomllib.loads(text)
    except RecursionError:
        raise UsageError(f"{p}: the TOML is nested too deeply; not a task file") from None
    except tomllib.TOMLDecodeError as exc:
        raise UsageError(f"{p}: not valid TOML ({exc})") from None
    if "task" in data and isinstance(data["task"], dict) and len(data) == 1:
        data = data["task"]
    unknown = sorted(set(data) - _FILE_KEYS)
    if unknown:
        raise UsageError(f"{p}: unknown field {unknown[0]!r}; a task file has: {', '.join(sorted(_FILE_KEYS))}")
    for key, value in data.items():
        if key == "entities":
            if not isinstance(value, list) or not all(isinstance(x, str) for x in value):
                raise UsageError(f"{p}: field entities: expected a list of entity names like ['e3', 'S2'], found {value!r}")
        elif not isinstance(value, str):
            raise UsageError(f"{p}: field {key}: expected a string, found {value!r}")
    if "command" in data:
        if len(data) > 1:
            raise UsageError(f"{p}: give either command or the fields verb, part, from, to, operation, entities, not both")
        return parse_task(data["command"], where=f"{p}: field command")
    if "verb" not in data:
        raise UsageError(f"{p}: field verb is missing (or give command = \"TRANSFER part FROM table TO vise …\")")
    words = [data["verb"], data.get("part", "part")]
    if "from" in data or "to" in data:
        words += ["FROM", data.get("from", ""), "TO", data.get("to", "")]
    elif data["verb"].upper() == "TRANSFER":
        words += ["FROM", "table", "TO", "vise"]
    if "operation" in data:
        words += ["FOR", data["operation"]] + list(data.get("entities", []))
    elif data.get("entities"):
        raise UsageError(f"{p}: field entities needs an operation (field operation: {', '.join(OPERATIONS)})")
    if any(not w.strip() for w in words):
        raise UsageError(f"{p}: fields from and to must both name a place ({', '.join(PLACES)})")
    return parse_task(" ".join(words), where=str(p))


def task_spec(task) -> TaskSpec:
    """A TaskSpec from a spec, a command string or a task-file path (``.toml``)."""
    import os

    if isinstance(task, TaskSpec):
        return task
    if not isinstance(task, (str, os.PathLike)):
        from .arguments import _kind

        raise UsageError("command: expected a task like 'TRANSFER part FROM table TO vise FOR deburring S2', a TaskSpec "
                         f"or the path of a task file (.toml), found {_kind(task)}")
    if isinstance(task, os.PathLike) or task.strip().lower().endswith(".toml"):
        return load_task_file(task)
    return parse_task(task)


def entity_kind(name: str) -> str:
    return _KIND_OF_PREFIX.get(name.rstrip("0123456789"), "other")


def resolve_spec(spec: TaskSpec, part, source_name: str | None = None) -> dict[str, tuple[str, ...]]:
    """Check the spec against the part: the part word and the entities.  Returns entity →
    the faces it makes free (an edge: the faces that meet at it; a surface: its faces;
    a face: itself)."""
    names = {"part", part.name.strip().lower()}
    if source_name:
        names.add(Path(source_name).stem.lower())
    if spec.part.lower() not in names:
        raise UsageError(f"task: unknown part {spec.part!r}; expected one of: {', '.join(sorted(names))}")
    out: dict[str, tuple[str, ...]] = {}
    if spec.operation is None:
        return out
    valid = OPERATIONS[spec.operation]
    known = {k: v for k, v in part.entities.items() if entity_kind(k) in valid}
    for e in spec.entities:
        if e not in part.entities:
            listing = _listing(known)
            raise UsageError(f"task: FOR {spec.operation}: part {part.name.strip()} has no entity {e!r}; {spec.operation} "
                             f"takes {_kinds_text(valid)}: {listing}")
        if entity_kind(e) not in valid:
            raise UsageError(f"task: FOR {spec.operation}: {e!r} is {_article(entity_kind(e))}; {spec.operation} takes "
                             f"{_kinds_text(valid)}: {_listing(known)}")
        out[e] = tuple(part.entities[e])
    return out


def _article(kind: str) -> str:
    return {"edge": "an edge", "surface": "a surface", "face": "a face"}.get(kind, f"a {kind}")


def _listing(entities) -> str:
    import re

    def key(n):
        m = re.match(r"([A-Za-z]+)(\d+)$", n)
        return (m.group(1), int(m.group(2))) if m else (n, 0)

    names = sorted(entities, key=key)
    if len(names) > 24:
        return ", ".join(names[:24]) + f", … ({len(names)} in all)"
    return ", ".join(names) or "(none)"
