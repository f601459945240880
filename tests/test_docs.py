"""Every public function, class and method of the runtime documents every argument.

The check parses the numpydoc ``Parameters`` (and ``Other Parameters``) section: a
parameter counts as documented only if it is named in an entry's header line (``name :
type``, grouped ``a, b : type``, ``*args``, ``**kwargs``), not if its name merely occurs
somewhere in the text. An entry that names no parameter is reported too (a stale entry).
"""

from __future__ import annotations

import importlib
import inspect
import pkgutil
import re

import acld

SECTION_RULE = re.compile(r"^-{3,}\s*$")
#: An entry's header: names (``a``, ``a, b``, ``*args``, ``**kwargs``), then `` : type``.
ENTRY = re.compile(r"^(\*{0,2}[A-Za-z_]\w*(?:\s*,\s*\*{0,2}[A-Za-z_]\w*)*)\s*(?::.*)?$")
PARAMETER_SECTIONS = ("Parameters", "Other Parameters")
#: Sections that document a class's constructor arguments (a dataclass lists its fields
#: as Attributes).
CLASS_SECTIONS = PARAMETER_SECTIONS + ("Attributes",)
NO_DOCSTRING = "(no docstring)"

# Known violations, to be fixed by their owners (empty: every public parameter is
# documented). Each entry is
# (module, function or Class.method, parameter); NO_DOCSTRING marks a missing docstring
# and "(documents absent NAME)" a stale entry. The list is exact: an entry that no longer
# fails makes the test fail, so it cannot outlive its fix.
ALLOWED: set[tuple[str, str, str]] = set()


def sections(doc: str) -> dict[str, list[str]]:
    """The numpydoc sections of a cleaned docstring: title -> its lines.

    Parameters
    ----------
    doc : str
        As returned by :func:`inspect.getdoc`.
    """
    lines = doc.splitlines()
    found, title = {}, None
    for i, line in enumerate(lines):
        if i + 1 < len(lines) and SECTION_RULE.match(lines[i + 1]) and line.strip():
            title = line.strip()
            found[title] = []
        elif title is not None and not SECTION_RULE.match(line):
            found[title].append(line)
    return found


def documented_names(doc: str, titles=PARAMETER_SECTIONS) -> list[str]:
    """Names in the entry headers (unindented lines) of the given sections.

    Parameters
    ----------
    doc : str
        A cleaned docstring.
    titles : tuple of str
        Section titles to read.
    """
    names = []
    for title, lines in sections(doc).items():
        if title not in titles:
            continue
        for line in lines:
            if not line.strip() or line[0].isspace():
                continue  # blank or part of a description
            entry = ENTRY.match(line)
            if entry is None:  # prose in the section: numpydoc would misread it
                names.append("(not an entry: " + " ".join(line.split()[:3]) + ")")
                continue
            names += [n.strip().lstrip("*") for n in entry.group(1).split(",")]
    return names


def _parameters(obj, skip_first: bool) -> list[str]:
    try:
        params = list(inspect.signature(obj).parameters.values())
    except (TypeError, ValueError):
        return []
    return [p.name for p in params[1 if skip_first else 0:]]


def problems_of(module: str, qualname: str, obj, params: list[str], titles) -> set:
    """The documentation problems of one callable.

    Parameters
    ----------
    module, qualname : str
        Where it is defined (for the report).
    obj : object
        The function, method or class.
    params : list of str
        Its parameters that must be documented.
    titles : tuple of str
        Sections that may document them.
    """
    doc = inspect.getdoc(obj) or ""
    if not doc.strip():
        return {(module, qualname, NO_DOCSTRING)}
    names = documented_names(doc, titles)
    out = {(module, qualname, p) for p in params if p not in names}
    out |= {(module, qualname, n) for n in names if n.startswith("(not an entry")}
    if titles == PARAMETER_SECTIONS:  # a class's Attributes may list more than __init__ takes
        out |= {(module, qualname, f"(documents absent {n})") for n in names
                if n not in params and not n.startswith("(")}
    return out


def _methods(cls):
    for name, raw in vars(cls).items():
        if name.startswith("_"):
            continue
        if isinstance(raw, staticmethod):
            yield name, raw.__func__, False
        elif isinstance(raw, classmethod):
            yield name, raw.__func__, True
        elif inspect.isfunction(raw):
            yield name, raw, True


def _public_modules():
    for info in pkgutil.walk_packages(acld.__path__, "acld."):
        if any(part.startswith("_") for part in info.name.split(".")):
            continue
        yield importlib.import_module(info.name)


def collect_problems() -> set:
    """Every documentation problem of the public API of ``acld``."""
    found = set()
    for module in _public_modules():
        for name, obj in vars(module).items():
            if name.startswith("_") or getattr(obj, "__module__", None) != module.__name__:
                continue
            if inspect.isfunction(obj):
                found |= problems_of(module.__name__, name, obj, _parameters(obj, False),
                                     PARAMETER_SECTIONS)
            elif inspect.isclass(obj):
                init = _parameters(obj, False) if "__init__" in vars(obj) or \
                    hasattr(obj, "__dataclass_fields__") else []
                found |= problems_of(module.__name__, name, obj, init, CLASS_SECTIONS)
                for method, fn, bound in _methods(obj):
                    found |= problems_of(module.__name__, f"{name}.{method}", fn,
                                         _parameters(fn, bound), PARAMETER_SECTIONS)
                found |= {(module.__name__, f"{name}.{prop}", NO_DOCSTRING)
                          for prop in _undocumented_properties(obj)}
    return found


def _undocumented_properties(cls) -> list[str]:
    """Public properties of ``cls`` (its own, not inherited) without a docstring: a
    property takes no argument, but ``help()`` and the API reference show its docstring."""
    return [name for name, raw in vars(cls).items()
            if not name.startswith("_") and isinstance(raw, property)
            and not (inspect.getdoc(raw) or "").strip()]


def _listing(entries) -> str:
    return "\n".join(f"    {entry!r}," for entry in sorted(entries))


def test_public_api_documents_every_parameter():
    found = collect_problems()
    new = found - ALLOWED
    assert not new, "undocumented (document them, do not allow-list):\n" + _listing(new)
    fixed = ALLOWED - found
    assert not fixed, "fixed: remove these entries from ALLOWED:\n" + _listing(fixed)


def _sample(alpha, beta, gamma, *args, **kwargs):
    """A function whose prose mentions every parameter name but documents few.

    The words alpha, beta, gamma, args and kwargs all occur in this text.

    Parameters
    ----------
    alpha, beta : float
        Grouped; gamma is mentioned here only.
    *args
        Extra values.
    delta : int
        Not a parameter.
    """


def test_checker_reads_entries_not_substrings():
    # Reference: the docstring above, read by hand: alpha, beta and *args have entries,
    # gamma and kwargs only occur in prose, delta is an entry for no parameter.
    got = problems_of("m", "f", _sample, _parameters(_sample, False), PARAMETER_SECTIONS)
    assert got == {("m", "f", "gamma"), ("m", "f", "kwargs"),
                   ("m", "f", "(documents absent delta)")}
    assert documented_names("Parameters\n----------\n**kwargs : dict\n    Passed on.\n") \
        == ["kwargs"]


def test_checker_includes_properties_without_a_docstring():
    # Reference: the class below, read by hand: one property documented, one not, and a
    # private one that is not public API.
    class Public:
        @property
        def documented(self):
            """Yes."""

        @property
        def bare(self):
            return 1

        @property
        def _private(self):
            return 2

    assert _undocumented_properties(Public) == ["bare"]


def test_checker_includes_methods_and_constructors():
    class Public:
        """A class.

        Parameters
        ----------
        size : int
        """

        def __init__(self, size, colour):
            self.size = size

        def grow(self, by):
            """Grow."""

        @staticmethod
        def make(n):
            """Make.

            Parameters
            ----------
            n : int
            """

    found = problems_of("m", "Public", Public, _parameters(Public, False), CLASS_SECTIONS)
    for method, fn, bound in _methods(Public):
        found |= problems_of("m", f"Public.{method}", fn, _parameters(fn, bound),
                             PARAMETER_SECTIONS)
    assert found == {("m", "Public", "colour"), ("m", "Public.grow", "by")}
