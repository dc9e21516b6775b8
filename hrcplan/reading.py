"""Reading input files: guarded text and YAML, and errors that point into them.

Every input file (scenario, agent state, timeline, grid, a domain's
``domain.yaml``) is read into a ``Document``: the parsed data and the YAML
nodes it came from. A shape (hrcplan.inputs) checks the data; what fails
becomes one ``InputError`` naming the file, the field path (``agents[0].at``),
what was expected and the line. Checks that need more than the file (does this
location exist, is this an action of the domain) use ``Document.fail`` for the
same kind of message.

Nothing here imports pydantic until a document is validated: reading a
scenario kept in the user cache (hrcplan.scenario) costs no pydantic start-up.
"""

from __future__ import annotations

import re
import reprlib
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeVar

import yaml

from hrcplan.errors import InputError

if TYPE_CHECKING:
    from pydantic import TypeAdapter, ValidationError

Atom = tuple[str, ...]
"""A ground fact, e.g. ``("at", "blue", "wp4")``."""
Loc = tuple[str | int, ...]
"""Where a value is in a file: keys and list indices from the top."""

NAME = re.compile(r"[a-z][a-z0-9_-]*")
"""A PDDL name as hrcplan accepts it; always matched whole (``fullmatch``)."""
MAX_NAME = 64
"""Longest name: LPG overflows its buffers on long tokens."""
RESERVED = frozenset((
    "define", "domain", "problem", "and", "or", "not", "imply", "exists", "forall", "when",
    "either", "object", "number", "at", "over", "all", "start", "end", "increase",
    "decrease", "assign", "scale-up", "scale-down", "minimize", "maximize", "total-time",
    "total-cost", "duration", "preference", "is-violated", "always", "sometime", "within",
    "at-most-once", "sometime-after", "sometime-before", "always-within", "hold-during",
    "hold-after", "strips", "typing", "negative-preconditions", "disjunctive-preconditions",
    "equality", "existential-preconditions", "universal-preconditions",
    "quantified-preconditions", "conditional-effects", "fluents", "numeric-fluents",
    "object-fluents", "adl", "durative-actions", "duration-inequalities",
    "continuous-effects", "derived-predicates", "timed-initial-literals", "preferences",
    "constraints", "action-costs",
))
"""PDDL keywords and requirement words: planners and VAL read them as syntax, not names."""
MAX_VALUE = 1e6
"""Largest number an input may hold: VAL reads whole numbers as 32-bit integers and
Fast Downward sums whole action costs in 32 bits, so values stay far below 2**31."""
MIN_MAGNITUDE = 1e-12
"""Smallest non-zero number: planners read a limited number of digits (LPG crashes on
long numbers), and finer values change no plan."""
MAX_INPUT_BYTES = 4 * 1024 * 1024
MAX_YAML_CHARS = 256 * 1024
"""Characters of a YAML input (scenario, agent state, timeline, grid, roles file): the
largest real one is a few KiB (the 20-box, 6-agent family scenario of bench/family.py,
1.8 KiB; a timeline of thousands of events fits). The YAML reader takes seconds for
each MiB (1.6 s for 256 KiB of timeline events, on a loaded machine): a larger file is
refused at once (in milliseconds), not read for a minute."""
MAX_ALIASES = 100
"""YAML aliases per file: each may stand for a whole tree (an 'alias bomb')."""
ECHO_CHARS = 80
"""Values quoted in an error message are cut to about this many characters."""

_REPR = reprlib.Repr()
_REPR.maxstring = _REPR.maxother = _REPR.maxlong = ECHO_CHARS - 20
_REPR.maxlist = _REPR.maxdict = _REPR.maxtuple = _REPR.maxset = 4
_REPR.maxlevel = 2


def cut(value: Any) -> str:
    """``repr(value)``, cut to about ECHO_CHARS characters, cheaply for huge values."""
    text = _REPR.repr(value)
    return text if len(text) <= ECHO_CHARS else text[:ECHO_CHARS - 3] + "..."


def listing(names: Iterable[str], most: int = 10) -> str:
    """Names for a message, at most ``most`` of them."""
    names = list(names)
    shown = ", ".join(names[:most])
    return shown + (f", ... ({len(names) - most} more)" if len(names) > most else "")


def kind(value: Any) -> str:
    """A value as an error message quotes it: its type and (cut) its text."""
    return "nothing" if value is None else f"{type(value).__name__} {cut(value)}"


# -- YAML --------------------------------------------------------------------------


class _Loader(yaml.SafeLoader):
    """Safe YAML with limits: a bounded number of aliases, text keys only, no key twice."""

    def __init__(self, stream: str) -> None:
        super().__init__(stream)
        self.aliases = 0

    def compose_node(self, parent: Any, index: Any) -> Any:
        if self.check_event(yaml.AliasEvent):
            self.aliases += 1
            if self.aliases > MAX_ALIASES:
                raise yaml.composer.ComposerError(
                    None, None, f"more than {MAX_ALIASES} aliases (*name); write the values "
                    "out", self.peek_event().start_mark)  # type: ignore[no-untyped-call]
        return super().compose_node(parent, index)

    def construct_mapping(self, node: Any, deep: bool = False) -> Any:
        first: dict[Any, int] = {}
        for key_node, _ in node.value:
            if key_node.tag == "tag:yaml.org,2002:merge":
                continue
            key = self.construct_object(key_node, deep=True)
            if not isinstance(key, str):
                raise yaml.constructor.ConstructorError(
                    None, None, f"the key {cut(key)} is not text; quote it",
                    key_node.start_mark)
            if key in first:
                raise yaml.constructor.ConstructorError(
                    None, None, f"the key {cut(key)} is given twice (first on line "
                    f"{first[key] + 1}); keep one", key_node.start_mark)
            first[key] = key_node.start_mark.line
        return super().construct_mapping(node, deep)

    def construct_object(self, node: Any, deep: bool = False) -> Any:
        try:
            return super().construct_object(node, deep)
        except ValueError as e:  # a value PyYAML cannot convert: its line is named
            digits = isinstance(node.value, str) and node.value.isdigit()
            problem = (f"a number of {len(node.value)} digits, beyond any field's range"
                       if digits and len(node.value) > 100 else
                       f"{cut(node.value)} cannot be read ({e})")
            raise yaml.constructor.ConstructorError(None, None, problem,
                                                    node.start_mark) from None


# YAML 1.1, which PyYAML reads, has no float without a dot or with an unsigned exponent
# ("1e2", "1.0e2" are text there); YAML 1.2 and people write them, so they are numbers here.
_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9][0-9_]*)[eE][-+]?[0-9]+$"),
    list("-+0123456789."))


def read_text(path: Path, what: str = "file") -> str:
    """A UTF-8 input file of at most MAX_INPUT_BYTES, or an InputError saying why not."""
    try:
        with path.open("rb") as f:
            raw = f.read(MAX_INPUT_BYTES + 1)
    except FileNotFoundError:
        raise InputError(f"{path}: no such file; check the path") from None
    except OSError as e:
        raise InputError(f"{path}: cannot read: {e.strerror}") from None
    if len(raw) > MAX_INPUT_BYTES:
        raise InputError(f"{path}: larger than {MAX_INPUT_BYTES // 2**20} MiB; is this the "
                         f"right {what}?")
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as e:
        raise InputError(f"{path}: {not_utf8(raw, e)}; save the {what} as UTF-8") from None


def not_utf8(raw: bytes, error: UnicodeDecodeError) -> str:
    """Where ``raw`` stops being UTF-8 text, as a message says it: the byte, and the line
    and column an editor shows it at."""
    start = error.start
    line_start = raw.rfind(b"\n", 0, start) + 1
    line = raw.count(b"\n", 0, start) + 1
    column = len(raw[line_start:start].decode("utf-8", "replace")) + 1
    return f"byte {start + 1} is not UTF-8 text (line {line}, column {column})"


def read_document(path: Path) -> Document:
    """One YAML input file, parsed, with its nodes for the lines of errors."""
    return parse_document(read_text(path), path)


def parse_document(text: str, path: Path) -> Document:
    """YAML read from ``path``, parsed; every failure is an InputError naming its line."""
    if len(text) > MAX_YAML_CHARS:
        raise InputError(f"{path}: {len(text)} characters, more than the "
                         f"{MAX_YAML_CHARS // 1024} KiB a YAML input may have (a scenario, "
                         "state or timeline is a few KiB); is this the right file?")
    try:
        node, data = _load(text)
    except yaml.reader.ReaderError as e:  # a character YAML does not allow, such as NUL
        line = text.count("\n", 0, e.position) + 1
        column = e.position - (text.rfind("\n", 0, e.position) + 1) + 1
        raise InputError(f"{path}: line {line}, column {column}: not valid YAML: the "
                         f"character #x{e.character:04x} cannot be in YAML; remove it"
                         ) from None
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}" if mark else "YAML"
        problem = getattr(e, "problem", None) or "cannot parse"
        raise InputError(f"{path}: {where}: not valid YAML: {problem}") from None
    except ValueError as e:  # one that construct_object does not see: none is known
        raise InputError(f"{path}: not usable YAML: {cut(str(e))}") from None
    except RecursionError:
        raise InputError(f"{path}: nested too deeply to read") from None
    return Document(path, data, node)


def _load(text: str) -> tuple[yaml.Node | None, Any]:
    """The node tree of a YAML text and the data it stands for."""
    loader = _Loader(text)
    try:
        node = loader.get_single_node()
        return node, None if node is None else loader.construct_document(node)
    finally:
        loader.dispose()


# -- documents and their errors ------------------------------------------------------

M = TypeVar("M")


@dataclass(frozen=True)
class Document:
    """A parsed input file: its data and the YAML node tree it came from (None: empty)."""

    path: Path
    data: Any
    node: yaml.Node | None = None

    def validate(self, shape: type[M] | TypeAdapter[M], at: Loc = (),
                 context: dict[str, Any] | None = None, where: Loc | None = None) -> M:
        """The value at ``at`` checked against ``shape`` (a model, or an adapter of a
        type); an error names ``where`` (default: the field that is wrong)."""
        from pydantic import TypeAdapter, ValidationError

        adapter = shape if isinstance(shape, TypeAdapter) else _adapter(shape)
        try:
            return adapter.validate_python(self.value_at(at), context=context)
        except ValidationError as e:
            raise self.explain(e, at, where) from None

    def value_at(self, loc: Loc) -> Any:
        value = self.data
        for part in loc:
            value = value[part]
        return value

    def explain(self, error: ValidationError, at: Loc = (), where: Loc | None = None
                ) -> InputError:
        """The first problem of ``error`` (raised for the value at ``at``) as one error."""
        item = error.errors(include_url=False)[0]
        loc, message, problem = (*at, *item["loc"]), item["msg"], item["type"]
        line = loc
        if problem == "missing":
            loc, line = loc[:-1], loc[:-1]
            message = f"missing field {cut(item['loc'][-1])}"
        elif problem == "unknown_field":
            line = (*loc, item["ctx"]["key"])
        elif problem in ("model_type", "model_attributes_type", "dict_type"):
            got = kind(item["input"])
            if not self.path_of(loc):  # the whole file: never echo it (it may hold anything)
                got = f"{type(item['input']).__name__}; is this the right file?"
            message = f"expected a mapping (fields as 'key: value'), got {got}"
        elif problem in ("list_type", "tuple_type"):
            message = f"expected a list, got {kind(item['input'])}"
        return self.fail(loc if where is None else where, message, line)

    def fail(self, loc: Loc, message: str, line: Loc | None = None) -> InputError:
        """An error in this file at ``loc``: its field path, the message and its line
        (that of ``line``, by default of ``loc``)."""
        where = ".".join(self.path_of(loc)).replace(".[", "[") or "top level"
        if len(where) > ECHO_CHARS:  # a field path may hold a key of any length
            where = where[:ECHO_CHARS - 3] + "..."
        number = self.line(loc if line is None else line)
        suffix = f" (line {number})" if number is not None else ""
        return InputError(f"{self.path}: {where}: {message}{suffix}")

    def path_of(self, loc: Loc) -> list[str]:
        """The parts of ``loc`` that are keys and indices of the data (pydantic adds the
        names of union members), as a field path shows them."""
        parts, value = [], self.data
        for part in loc:
            if isinstance(value, dict) and part in value:
                parts.append(str(part))
            elif isinstance(value, list) and isinstance(part, int) and part < len(value):
                parts.append(f"[{part}]")
            else:
                continue
            value = value[part]
        return parts

    def line(self, loc: Loc) -> int | None:
        """The line (from 1) of the value at ``loc``, or of the deepest part of it found."""
        node = self.node
        if node is None:
            return None
        for part in loc:
            child = _child(node, part)
            if child is not None:
                node = child
        return int(node.start_mark.line) + 1


def _child(node: yaml.Node, part: str | int) -> yaml.Node | None:
    if isinstance(node, yaml.MappingNode):
        for key, value in node.value:
            if key.value == part:
                return value  # type: ignore[no-any-return]
    elif isinstance(node, yaml.SequenceNode) and isinstance(part, int) \
            and 0 <= part < len(node.value):
        return node.value[part]  # type: ignore[no-any-return]
    return None


_ADAPTERS: dict[Any, TypeAdapter[Any]] = {}


def _adapter(shape: type[M]) -> TypeAdapter[M]:
    from pydantic import TypeAdapter

    if shape not in _ADAPTERS:  # building one costs more than a validation
        _ADAPTERS[shape] = TypeAdapter(shape)
    return _ADAPTERS[shape]
