"""``hoil methods``: the methods, and each one's options with their defaults.

hoil methods            every method: what it is, whether it queries the oracle
hoil methods iwre       its options (--option KEY=VALUE), defaults and meaning
"""

from __future__ import annotations

import argparse
import ast
import dataclasses
import inspect
import itertools
import re
import textwrap
from typing import Any

_SENTENCE_END = re.compile(r"(?<=[a-z)`'])\.\s+(?=[A-Z(])")
"""A sentence's end (not "Eq. 9", not "e.g. a"): a field's meaning is its first."""


def register(commands: argparse._SubParsersAction) -> None:
    """Add ``hoil methods`` to ``commands``."""
    methods = commands.add_parser("methods", help="the methods, and a method's options")
    methods.add_argument("name", nargs="?", help="a method: list its options and defaults")
    methods.set_defaults(func=_cmd_methods)


def field_docs(cls: type) -> dict[str, str]:
    """The attribute docstrings of a dataclass (the string after each field), by
    field name, over its bases too; first sentence only."""
    docs: dict[str, str] = {}
    for klass in reversed(cls.__mro__):
        if not dataclasses.is_dataclass(klass):
            continue
        try:
            tree = ast.parse(textwrap.dedent(inspect.getsource(klass)))
        except (OSError, TypeError, SyntaxError):
            continue
        body = tree.body[0].body if tree.body and isinstance(tree.body[0], ast.ClassDef) else []
        for field, after in itertools.pairwise(body):
            if (
                isinstance(field, ast.AnnAssign)
                and isinstance(field.target, ast.Name)
                and isinstance(after, ast.Expr)
                and isinstance(after.value, ast.Constant)
                and isinstance(after.value.value, str)
            ):
                text = " ".join(after.value.value.split())
                docs[field.target.id] = _SENTENCE_END.split(text)[0].rstrip(".")
    return docs


def option_rows(config: Any, prefix: str = "") -> list[tuple[str, Any, str]]:
    """``(dotted key, default, meaning)`` of every option of a method's config,
    nested groups flattened (``weighting.pretrain_steps``)."""
    docs = field_docs(type(config))
    rows: list[tuple[str, Any, str]] = []
    for field in dataclasses.fields(config):
        value = getattr(config, field.name)
        if dataclasses.is_dataclass(value) and not isinstance(value, type):
            rows.extend(option_rows(value, f"{prefix}{field.name}."))
        else:
            rows.append((f"{prefix}{field.name}", value, docs.get(field.name, "")))
    return rows


def _summary(name: str) -> str:
    from hoil.algorithms.adversarial import Adversarial
    from hoil.algorithms.registry import make_method
    from hoil.oracle import Budget

    method = make_method(name)
    doc = (inspect.getdoc(type(method)) or "").split("\n")[0]
    if isinstance(method, Adversarial):
        c = method.config
        doc = (f"the adversarial loop: importance weights {'on' if c.importance_weights else 'off'}"
               f", rejection {'on' if c.rejection else 'off'}, queries {c.strategy}")  # fmt: skip
    kind = (
        "true reward"
        if method.uses_true_reward
        else "offline"
        if method.offline
        else "queries the oracle"
        if method.will_query(Budget(0.25))
        else "never queries"
    )
    return f"{name:<18} {kind:<19} {doc}"


def _cmd_methods(args: argparse.Namespace) -> None:
    from hoil.algorithms.registry import METHODS, make_method

    if args.name is None:
        print(f"{'method':<18} {'budget':<19} what it is")
        print("\n".join(_summary(name) for name in METHODS))
        print("options of one: hoil methods NAME")
        return
    make_method(args.name)  # one-line error for an unknown name
    print(_summary(args.name))
    config = getattr(make_method(args.name), "config", None)
    if config is None or not dataclasses.is_dataclass(config):
        print("no options")
        return
    print("options (hoil train --option KEY=VALUE, or --set method_options.KEY=VALUE):")
    rows = option_rows(config)
    width = max(len(f"{key} = {value!r}") for key, value, _ in rows)
    for key, value, doc in rows:
        print(f"  {f'{key} = {value!r}':<{width}}  {doc}".rstrip())
