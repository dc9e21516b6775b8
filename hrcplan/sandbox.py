"""The Jinja2 environment problem templates render in: what a template may read, how big
a value it may build, and how long it may take.

A domain directory is anyone's: its template may try to read the machine's files, or to
exhaust memory or time. So, on top of Jinja's sandbox (no way from a template to Python's
internals):

- templates are read from the domain directory and hrcplan's own templates only, a file
  reached by a symbolic link included: it must lie in one of them, resolved;
- no value a template builds (text, list, whole number) grows past MAX_VALUE (characters,
  items, or digits' bits): ``*``, ``+``, ``~``, ``%`` and ``**``, and every filter, call
  and method are checked before they build it where its size is known from the inputs,
  and after otherwise (those are then bounded by their inputs);
- rendering stops after MAX_SECONDS: every loop step, call and filter counts, and the
  clock is read every few hundred of them.

Whatever a template does wrong is a TemplateError (a SecurityError for these bounds),
which hrcplan.render reports as a DomainError naming the template.
"""

from __future__ import annotations

import re
import threading
import time
from collections.abc import Callable, Iterable, Iterator, Sized
from functools import wraps
from pathlib import Path
from types import GeneratorType
from typing import Any

import jinja2
import jinja2.compiler
import jinja2.nodes
import jinja2.runtime
import jinja2.sandbox
from jinja2.exceptions import SecurityError

SHIPPED = Path(__file__).parent / "templates"
MAX_VALUE = 1 << 20
"""The most characters or items a value built by a template may have (1 Mi)."""
MAX_INT_BITS = 1 << 16
MAX_SECONDS = 10.0
"""The longest a problem may take to render; the shipped templates take milliseconds."""
_CHECK_EVERY = 256
_WIDE = re.compile(r"[0-9]{7,}")
"""A width or precision in a format string that would build a value past MAX_VALUE."""


class _Budget(threading.local):
    """This thread's rendering: when it must be done (0: not rendering), and steps taken."""

    deadline = 0.0
    steps = 0


_BUDGET = _Budget()


class Deadline:
    """Held while one problem renders in this thread: the clock of MAX_SECONDS."""

    def __enter__(self) -> None:
        _BUDGET.deadline, _BUDGET.steps = time.monotonic() + MAX_SECONDS, 0

    def __exit__(self, *_: object) -> None:
        _BUDGET.deadline = 0.0


def _step() -> None:
    _BUDGET.steps += 1
    if _BUDGET.steps % _CHECK_EVERY == 0:
        _check_time()


def _check_time() -> None:
    if _BUDGET.deadline and time.monotonic() > _BUDGET.deadline:
        raise SecurityError(f"the template renders for more than {MAX_SECONDS:g} s; check "
                            "its loops")


def _size(value: object) -> int:
    """How big ``value`` is, in MAX_VALUE's units (0 for what has no size)."""
    kind = type(value)
    if kind is str or kind is tuple or kind is list:  # the common cases first: this is hot
        return len(value)  # type: ignore[arg-type]
    if isinstance(value, int) and kind is not bool:
        return value.bit_length() * MAX_VALUE // MAX_INT_BITS
    if isinstance(value, Sized):  # a dict, a range, ...
        return len(value)
    return 0


def _bounded(value: object, what: str) -> object:
    if _size(value) > MAX_VALUE:
        raise SecurityError(f"{what} builds a value larger than {MAX_VALUE} characters or "
                            "items")
    return value


def _check_inputs(value: object, extras: Iterable[object], what: str) -> None:
    """Refuse what would make a filter or a text's method build a huge value from small
    inputs: a width or count past MAX_VALUE (``center``, ``ljust``, ``indent``), a huge
    format width, or a text to put between or in place of parts whose size times the
    parts' passes MAX_VALUE (``join``, ``replace``, ``indent``, ``wordwrap``)."""
    widest = 0
    for arg in extras:  # often none, or one short text
        if isinstance(arg, int) and not isinstance(arg, bool) and abs(arg) > MAX_VALUE:
            raise SecurityError(f"{what}: {arg} is larger than {MAX_VALUE}")
        if isinstance(arg, str):
            if _WIDE.search(arg) and ("%" in arg or "{" in arg):
                raise SecurityError(f"{what}: a format width past {MAX_VALUE}")
            widest = max(widest, len(arg))
    if widest > 1 and _size(value) * widest > MAX_VALUE:
        raise SecurityError(f"{what} would build a value larger than {MAX_VALUE} characters "
                            "or items")


def _bounded_size(size: int, what: str) -> None:
    if size > MAX_VALUE:
        raise SecurityError(f"{what} would build a value larger than {MAX_VALUE} characters "
                            "or items")


def _binop_size(operator: str, left: object, right: object) -> int:
    """The size of ``left OPERATOR right``, known before it is built."""
    if operator == "*":
        if isinstance(left, int) and isinstance(right, int):
            return _size(left) + _size(right)
        count = right if isinstance(right, int) else left
        thing = left if isinstance(right, int) else right
        return _size(thing) * count if isinstance(count, int) else 0
    if operator == "**" and isinstance(left, int) and isinstance(right, int):
        return _size(left) * max(right, 0)
    if operator == "+":
        return _size(left) + _size(right)
    return 0


def _bounded_filter(function: Callable[..., Any], name: str) -> Callable[..., Any]:
    """``function`` as a filter whose inputs and result are checked (see the module)."""
    first = 1 if getattr(function, "jinja_pass_arg", None) else 0  # the context, if passed

    @wraps(function)  # keeps jinja_pass_arg: Jinja passes what the filter asks for
    def bounded(*args: Any, **kwargs: Any) -> Any:
        _step()
        if len(args) > first and isinstance(args[first], GeneratorType):
            # A generator (a map's, a select's) is taken whole, to know its size.
            args = (*args[:first], list(counted(args[first])), *args[first + 1:])
        value = args[first] if len(args) > first else None
        _check_inputs(value, [*args[first + 1:], *kwargs.values()], f"the filter {name}")
        return _bounded(function(*args, **kwargs), f"the filter {name}")

    return bounded


def counted(items: Iterable[Any]) -> Iterator[Any]:
    """A loop's items, each step counted against the rendering's time."""
    budget = _BUDGET
    for item in items:
        budget.steps += 1
        if budget.steps % _CHECK_EVERY == 0:
            _check_time()
        yield item


_COUNTED = "hrcplan counted"
"""The filter every loop's items pass through (a name no template can write)."""


class _Compiler(jinja2.compiler.CodeGenerator):
    """Jinja's code generator, with loops counted and ``~`` bounded."""

    def visit_Template(self, node: jinja2.nodes.Template,
                       frame: jinja2.compiler.Frame | None = None) -> None:
        for loop in node.find_all(jinja2.nodes.For):  # a filter: called directly, not
            loop.iter = jinja2.nodes.Filter(loop.iter, _COUNTED, [], [], None, None,  # via call
                                            lineno=loop.lineno)
        super().visit_Template(node, frame)

    def visit_Concat(self, node: jinja2.nodes.Concat, frame: jinja2.compiler.Frame) -> None:
        self.write("environment.bounded_concat(")
        super().visit_Concat(node, frame)
        self.write(")")


class Sandbox(jinja2.sandbox.SandboxedEnvironment):
    """Jinja's sandbox with every value bounded and the rendering timed (see the module)."""

    code_generator_class = _Compiler
    intercepted_binops = frozenset({"*", "**", "+", "%"})

    def __init__(self, **options: Any) -> None:
        super().__init__(**options)
        del self.globals["lipsum"]  # paragraphs by the thousand: no use in PDDL
        self.filters = {name: _bounded_filter(f, name) for name, f in self.filters.items()}
        self.filters[_COUNTED] = counted

    @staticmethod
    def bounded_concat(text: str) -> str:
        return str(_bounded(text, "~"))

    def add_filter(self, name: str, function: Callable[..., Any]) -> None:
        self.filters[name] = _bounded_filter(function, name)

    def wrap_str_format(self, value: Any) -> Callable[..., str] | None:
        text = getattr(value, "__self__", None)
        if isinstance(text, str) and _WIDE.search(text) and "{" in text:
            raise SecurityError(f"format(): a format width past {MAX_VALUE}")
        return super().wrap_str_format(value)

    def call_binop(self, context: jinja2.runtime.Context, operator: str, left: Any,
                   right: Any) -> Any:
        _step()
        if operator == "**" and isinstance(right, (int, float)) and abs(right) > 64:
            raise SecurityError("an exponent above 64 in a template")
        if operator == "%" and isinstance(left, str) and _WIDE.search(left):
            raise SecurityError(f"% with a format width past {MAX_VALUE}")
        _bounded_size(_binop_size(operator, left, right), operator)
        return super().call_binop(context, operator, left, right)

    def call(__self, __context: jinja2.runtime.Context, __obj: Any,
             *args: Any, **kwargs: Any) -> Any:
        _step()
        owner = getattr(__obj, "__self__", None)
        if isinstance(owner, (str, bytes, list, tuple)):  # a text's or a list's method
            _check_inputs(owner, [*args, *kwargs.values()], f"{__obj.__name__}()")
        result = super().call(__context, __obj, *args, **kwargs)
        return _bounded(result, f"{getattr(__obj, '__name__', 'a call')}()")


class ConfinedLoader(jinja2.FileSystemLoader):
    """Templates from ``directory`` and hrcplan's own, never from a file a symbolic link
    leads out of them to."""

    def __init__(self, directory: Path) -> None:
        self.roots = (directory.resolve(), SHIPPED.resolve())
        super().__init__(list(self.roots))

    def get_source(self, environment: jinja2.Environment,
                   template: str) -> tuple[str, str, Callable[[], bool]]:
        source, filename, uptodate = super().get_source(environment, template)
        real = Path(filename).resolve()
        if not any(real.is_relative_to(root) for root in self.roots):
            raise SecurityError(f"the template {template!r} is a link to {real}, outside the "
                                "domain directory; copy the file into the directory instead")
        return source, filename, uptodate
