"""Numpydoc docstrings on the public API, after python-control's ``control/tests/docstrings_test.py``.

The public API is the names in ``__all__`` of `lpvkit` and of its subpackages, resolved through getattr
(several subpackages export lazily, PEP 562). For every public function, every public class and every
public method of a public class (defined in the class itself, not inherited), the docstring must have

* a one-line summary as its first line (then a blank line, if there is more);
* well-formed numpydoc sections (a known title underlined by dashes of the same length);
* a ``Parameters`` section documenting each parameter of the signature as ``name : type`` followed by an
  indented description (self/cls excepted; ``*args``/``**kwargs`` written so), and no parameter that is
  not in the signature (stale docs); a class documents its ``__init__`` parameters in the class docstring;
* a return annotation, and a ``Returns`` (or ``Yields``) section when it is not None.

Names with no signature to check are listed with their reason: `PENDING` (modules being rewritten),
`WITHOUT_ALL` (subpackages that export nothing yet); an exception class without its own ``__init__``
documents no parameters (its message argument is ValueError's).

The section parser is written here (numpydoc is not a dependency) and is strict on purpose.
"""

from __future__ import annotations

import importlib
import inspect
import re
from collections.abc import Callable, Iterator

import pytest

PACKAGES = (
    "lpvkit",
    "lpvkit.systems",
    "lpvkit.embedding",
    "lpvkit.simulation",
    "lpvkit.data",
    "lpvkit.reduction",
    "lpvkit.regions",
    "lpvkit.evaluation",
    "lpvkit.plots",
    "lpvkit.tracking",
)

# Subpackages without an ``__all__``: they export no public names yet. When one gains an ``__all__`` its
# names are covered automatically, and test_packages_without_all_are_listed says to drop it from here.
WITHOUT_ALL = {"lpvkit.simulation", "lpvkit.data", "lpvkit.plots", "lpvkit.tracking"}

# Public names whose docstrings are knowingly not checked yet (none now: add one only with its reason).
PENDING: set[str] = set()

SECTIONS = (
    "Parameters",
    "Returns",
    "Yields",
    "Receives",
    "Other Parameters",
    "Raises",
    "Warns",
    "Warnings",
    "See Also",
    "Notes",
    "References",
    "Examples",
    "Attributes",
    "Methods",
)
PARAMETER_SECTIONS = ("Parameters", "Other Parameters")
ENTRY = re.compile(r"^(?P<names>\*{0,2}[A-Za-z_]\w*(?:, \*{0,2}[A-Za-z_]\w*)*) : (?P<type>\S.*)$")


def public_objects() -> Iterator[tuple[str, object]]:
    """Yield (qualified name, object) for every name in the packages' ``__all__``, each object once."""
    seen: set[int] = set()
    for package in PACKAGES:
        module = importlib.import_module(package)
        for name in getattr(module, "__all__", ()):
            obj = getattr(module, name)
            if id(obj) not in seen and (inspect.isclass(obj) or inspect.isfunction(obj)):
                seen.add(id(obj))
                yield f"{package}.{name}", obj


def public_methods(cls: type) -> Iterator[tuple[str, Callable]]:
    """Yield (name, function) for the public methods defined in `cls` itself (not properties)."""
    for name, attr in vars(cls).items():
        if name.startswith("_"):
            continue
        if isinstance(attr, (classmethod, staticmethod)):
            attr = attr.__func__
        if inspect.isfunction(attr):
            yield name, attr


def split_sections(doc: str) -> tuple[list[str], dict[str, list[str]]]:
    """Return (the lines before the first section, {section title: its lines}); raise on a malformed header."""
    lines = doc.splitlines()
    head: list[str] = []
    sections: dict[str, list[str]] = {}
    current = head
    for i, line in enumerate(lines):
        if re.fullmatch(r"-{3,}", line.strip()):
            continue
        following = lines[i + 1].strip() if i + 1 < len(lines) else ""
        if re.fullmatch(r"-{3,}", following):
            title = line.strip()
            if title not in SECTIONS:
                raise AssertionError(f"unknown section {title!r}: allowed {SECTIONS}")
            if line != title:
                raise AssertionError(f"section title {title!r} must not be indented")
            if len(following) != len(title):
                raise AssertionError(f"the dashes under {title!r} must be as long as the title")
            if title in sections:
                raise AssertionError(f"section {title!r} appears twice")
            if i == 0 or lines[i - 1].strip():
                raise AssertionError(f"section {title!r} must follow a blank line")
            current = sections[title] = []
            continue
        current.append(line)
    return head, sections


def section_entries(title: str, lines: list[str]) -> list[tuple[str, list[str]]]:
    """Return [(entry line, description lines)] of a Parameters-like or Returns-like section, strictly."""
    entries: list[tuple[str, list[str]]] = []
    for line in lines:
        if not line.strip():
            if entries:
                entries[-1][1].append("")
            continue
        if not line.startswith(" "):
            entries.append((line, []))
        elif not entries:
            raise AssertionError(f"{title}: indented line before the first entry: {line!r}")
        elif not line.startswith("    "):
            raise AssertionError(f"{title}: description lines are indented by 4 spaces: {line!r}")
        else:
            entries[-1][1].append(line)
    if not entries:
        raise AssertionError(f"{title}: empty section")
    for entry, description in entries:
        if not any(d.strip() for d in description):
            raise AssertionError(f"{title}: {entry!r} has no indented description")
    return entries


def documented_parameters(sections: dict[str, list[str]]) -> list[str]:
    """Return the parameter names of the Parameters sections, checking each ``name : type`` line."""
    names: list[str] = []
    for title in PARAMETER_SECTIONS:
        for entry, _ in section_entries(title, sections[title]) if title in sections else ():
            match = ENTRY.fullmatch(entry)
            if match is None:
                raise AssertionError(f"{title}: expected 'name : type', got {entry!r}")
            names.extend(match["names"].split(", "))
    return names


def signature_parameters(obj: object) -> list[str]:
    """Return the parameters of `obj` (a class: of its constructor) as they are documented."""
    if inspect.isclass(obj) and issubclass(obj, BaseException):
        if not any("__init__" in vars(k) for k in obj.__mro__ if k.__module__.startswith("lpvkit")):
            return []  # the exception's own message argument: nothing to document
    out = []
    for i, p in enumerate(inspect.signature(obj).parameters.values()):
        if i == 0 and p.name in ("self", "cls"):
            continue
        prefix = {p.VAR_POSITIONAL: "*", p.VAR_KEYWORD: "**"}.get(p.kind, "")
        out.append(prefix + p.name)
    return out


def returns_value(func: Callable) -> bool:
    """Return whether the function's return annotation says it returns a value (it must have one)."""
    annotation = inspect.signature(func).return_annotation
    if annotation is inspect.Signature.empty:
        raise AssertionError("no return annotation: annotate it (-> None if it returns nothing)")
    return annotation not in (None, "None")


def docstring_problems(obj: object, doc: str | None) -> list[str]:
    """Return what is wrong with the docstring of `obj` (empty when it is conforming)."""
    if not doc or not doc.strip():
        return ["no docstring"]
    doc = inspect.cleandoc(doc)
    lines = doc.splitlines()
    problems = []
    if not lines[0].strip() or lines[0].startswith(" "):
        problems.append("the first line must be the one-line summary")
    if len(lines) > 1 and lines[1].strip():
        problems.append("the one-line summary must be followed by a blank line")
    try:
        _, sections = split_sections(doc)
        documented = documented_parameters(sections)
        for title in ("Returns", "Yields", "Raises", "Attributes"):
            if title in sections:
                section_entries(title, sections[title])
    except AssertionError as exc:
        return [*problems, str(exc)]
    params = signature_parameters(obj)
    missing = [p for p in params if p not in documented]
    stale = [p for p in documented if p not in params]
    duplicated = sorted({p for p in documented if documented.count(p) > 1})
    if missing:
        problems.append(f"parameters not documented: {missing}")
    if stale:
        problems.append(f"documented parameters not in the signature: {stale}")
    if duplicated:
        problems.append(f"parameters documented twice: {duplicated}")
    if not inspect.isclass(obj):
        try:
            if returns_value(obj) and not ({"Returns", "Yields"} & set(sections)):
                problems.append("returns a value but has no Returns section")
        except AssertionError as exc:
            problems.append(str(exc))
    return problems


def own_doc(obj: object) -> str | None:
    """Return the docstring written on `obj` itself (a dataclass without one gets a generated signature)."""
    return vars(obj).get("__doc__") if inspect.isclass(obj) else obj.__doc__


PUBLIC = sorted(public_objects())
COVERED = [(name, obj) for name, obj in PUBLIC if name not in PENDING]
METHODS = [
    (f"{name}.{method}", func)
    for name, obj in COVERED
    if inspect.isclass(obj)
    for method, func in public_methods(obj)
]


@pytest.mark.parametrize(("name", "obj"), COVERED, ids=[name for name, _ in COVERED])
def test_public_docstring(name: str, obj: object) -> None:
    """Each public function and class has a numpydoc docstring documenting exactly its parameters."""
    problems = docstring_problems(obj, own_doc(obj))
    assert not problems, f"{name}: " + "; ".join(problems)


@pytest.mark.parametrize(("name", "func"), METHODS, ids=[name for name, _ in METHODS])
def test_public_method_docstring(name: str, func: Callable) -> None:
    """Each public method of a public class documents exactly its parameters (and its return value)."""
    problems = docstring_problems(func, func.__doc__)
    assert not problems, f"{name}: " + "; ".join(problems)


def test_pending_names_are_public() -> None:
    """PENDING lists only public names (a renamed or removed one must go from the set)."""
    public = {name for name, _ in PUBLIC}
    assert PENDING <= public, f"not public: {sorted(PENDING - public)}"


def test_packages_without_all_are_listed() -> None:
    """Exactly the subpackages in WITHOUT_ALL lack ``__all__`` (so none is skipped silently)."""
    lacking = {p for p in PACKAGES if not hasattr(importlib.import_module(p), "__all__")}
    assert lacking == WITHOUT_ALL


def test_the_parser_is_strict() -> None:
    """The parser refuses the usual slips: no type, bad underline, unindented description, stale and missing names."""

    def f(a: int, *args: int, b: float = 1.0, **kwargs: str) -> int:
        """Sum.

        Parameters
        ----------
        a : int
            First.
        *args : int
            More.
        b : float
            Scale, in m.
        **kwargs : str
            Labels.

        Returns
        -------
        int
            The sum.
        """
        return a

    assert docstring_problems(f, f.__doc__) == []
    good = inspect.cleandoc(f.__doc__)
    cases = {
        good.replace("a : int", "a"): "expected 'name : type'",
        good.replace("----------", "-------"): "dashes",
        good.replace("    First.", "First."): "no indented description",
        good.replace("Returns\n-------\nint\n    The sum.", ""): "no Returns",
        good.replace("*args : int", "c : int"): "not documented: ['*args']",
        good.replace("Parameters", "Params").replace("----------", "------"): "unknown section",
        good.replace("Sum.\n", "Sum\nover two lines.\n"): "followed by a blank line",
        good.replace("a : int\n    First.\n", "a : int\n    First.\na : int\n    Again.\n"): "documented twice",
    }
    for doc, expected in cases.items():
        problems = docstring_problems(f, doc)
        assert any(expected in p for p in problems), (expected, problems)
    def g(a):  # no annotations, on purpose
        """Sum.

        Parameters
        ----------
        a : int
            First.
        """

    assert any("no return annotation" in p for p in docstring_problems(g, g.__doc__))
    assert "documented parameters not in the signature: ['c']" in docstring_problems(
        f, good.replace("**kwargs : str\n    Labels.", "**kwargs : str\n    Labels.\nc : int\n    Stale.")
    )


def test_unchecked_public_names_are_data() -> None:
    """Every public name not checked above is plain data (a constant or a registry), so no callable escapes."""
    for package in PACKAGES:
        module = importlib.import_module(package)
        for name in getattr(module, "__all__", ()):
            obj = getattr(module, name)
            if not (inspect.isclass(obj) or inspect.isfunction(obj)):
                assert isinstance(obj, (str, int, float, tuple, frozenset, dict)), f"{package}.{name}: {type(obj)}"
