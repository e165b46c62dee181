"""What each scenario field means, in one place: the docstrings beside the fields.

A scenario schema's fields carry their meaning and unit in the docstring written under
each field (``T_v: float = 0.05`` then the string ``Vision period ... (s).``). Python drops
those strings at run time, so :func:`field_docs` reads them back from the class's
source. The same text is what ``help()`` on a schema shows (:func:`documented_schema`
adds it to the class docstring) and what ``vservo show --explain`` prints
(:func:`explain_scenario`).
"""

import ast
import dataclasses as dc
import functools
import inspect
import textwrap
import typing
from pathlib import Path

__all__ = ["field_docs", "documented_schema", "explain_scenario"]


@functools.cache
def field_docs(schema: type) -> dict[str, str]:
    """The docstring of each field of a dataclass schema, from its source (cached).

    Parameters
    ----------
    schema : type
        A dataclass whose fields have docstrings under them.

    Returns
    -------
    dict
        Field name -> its docstring, one paragraph (empty for an undocumented field).

    """
    out = {f.name: "" for f in dc.fields(schema)}
    for klass in reversed(schema.__mro__):
        if not dc.is_dataclass(klass):
            continue
        node = _class_node(klass)
        if node is None:
            continue
        body = node.body
        for node, after in zip(body, body[1:], strict=False):
            if (isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name)
                    and isinstance(after, ast.Expr) and isinstance(after.value, ast.Constant)
                    and isinstance(after.value.value, str)):
                out[node.target.id] = " ".join(after.value.value.split())
    return out


def _class_node(klass: type) -> ast.ClassDef | None:
    """The definition of ``klass`` in its module's source, or None where there is none.

    Each module's source is parsed once (``inspect.getsource`` parses a class's whole
    module for every class it is asked for).
    """
    try:
        tree = _module_tree(inspect.getsourcefile(klass))
    except (OSError, TypeError, SyntaxError):
        return None
    node = tree
    for name in klass.__qualname__.split("."):
        node = next((n for n in getattr(node, "body", ())
                     if isinstance(n, ast.ClassDef) and n.name == name), None)
        if node is None:
            return None
    return node


@functools.cache
def _module_tree(path: str | None) -> ast.Module:
    """A source file parsed (once)."""
    if path is None:
        raise OSError("no source file")
    return ast.parse(Path(path).read_text(encoding="utf-8"))


def documented_schema(schema: type) -> type:
    """Class decorator: append an ``Attributes`` section of the field docstrings to ``help()``."""
    docs = field_docs(schema)
    lines = [inspect.cleandoc(schema.__doc__ or schema.__name__), "", "Attributes",
             "----------"]
    for name, hint in typing.get_type_hints(schema).items():
        if name in docs:
            lines.append(f"{name} : {_type_text(hint)}")
            lines += textwrap.wrap(docs[name], 84, initial_indent="    ",
                                   subsequent_indent="    ") or ["    (undocumented)"]
    schema.__doc__ = "\n".join(lines)
    return schema


def _type_text(hint) -> str:
    if isinstance(hint, type):
        return hint.__name__
    return str(hint).replace("typing.", "")


def explain_scenario(scenario) -> list[dict]:
    """Every value of a scenario with its dotted key, its value and what it means.

    Parameters
    ----------
    scenario : Scenario
        Any scenario.

    Returns
    -------
    list of dict
        ``{"key", "value", "meaning"}`` in schema order; the meaning (with its unit)
        is the field's docstring.

    Examples
    --------
    >>> from vservo.diagrams.scenario import load_scenario
    >>> rows = explain_scenario(load_scenario("kelly-circle"))
    >>> next(r for r in rows if r["key"] == "timing.T_v")["meaning"]
    'Vision period: images are sampled and held this often (s).'

    """
    from vservo.diagrams.scenario import require_scenario  # it imports this module

    require_scenario(scenario, "explain_scenario")
    return list(_explain(scenario, ""))


def _explain(node, prefix: str):
    docs = field_docs(type(node))
    for f in dc.fields(node):
        value = getattr(node, f.name)
        key = f"{prefix}{f.name}"
        if dc.is_dataclass(value):
            yield {"key": key, "value": None, "meaning": docs[f.name]}
            yield from _explain(value, key + ".")
        elif hasattr(type(value), "__fields__"):
            yield {"key": key, "value": None, "meaning": docs[f.name]}
            for sub in type(value).__fields__:
                yield {"key": f"{key}.{sub.name}", "value": getattr(value, sub.name),
                       "meaning": "Drake's SimulatorConfig field (see Drake's documentation)"}
        else:
            yield {"key": key, "value": value, "meaning": docs[f.name]}
