"""Every public function of the runtime documents every argument (numpydoc)."""

from __future__ import annotations

import importlib
import inspect
import pkgutil

import acld


def _public_functions():
    for info in pkgutil.iter_modules(acld.__path__):
        if info.name.startswith("_") or info.name == "cli":
            continue
        module = importlib.import_module(f"acld.{info.name}")
        for name, obj in vars(module).items():
            if name.startswith("_") or getattr(obj, "__module__", None) != module.__name__:
                continue
            if inspect.isfunction(obj) or inspect.isclass(obj):
                yield f"{module.__name__}.{name}", obj


def test_public_api_is_documented():
    problems = []
    for name, obj in _public_functions():
        doc = inspect.getdoc(obj) or ""
        if not doc:
            problems.append(f"{name}: no docstring")
        elif inspect.isfunction(obj):
            missing = [p for p in inspect.signature(obj).parameters if p not in doc]
            if missing:
                problems.append(f"{name}: undocumented {missing}")
    assert not problems, "\n".join(problems)
