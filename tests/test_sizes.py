"""Sizes a reader can hold at once (docs/CONVENTIONS.md, "Layers and sizes"): no function of
flightid/ over MAX_FUNCTION_LINES lines, no class over MAX_CLASS_LINES; the command line's
argparse table alone may run to MAX_TABLE_LINES."""

from __future__ import annotations

import ast

import pytest

from conftest import PACKAGE, statements

MAX_FUNCTION_LINES = 60
MAX_CLASS_LINES = 300
MAX_TABLE_LINES = 100


def _is_table(file: str, name: str) -> bool:
    """The argparse tables (cli.py's build_parser and its _add_* parts): a list of options reads as one table."""
    return file == "cli.py" and (name == "build_parser" or name.startswith("_add_"))


@pytest.fixture(scope="module")
def definitions(package_trees):
    """(file, kind of definition, name, lines) of every function and class."""
    return [(path.relative_to(PACKAGE).as_posix(), type(node), node.name,
             node.end_lineno - min([node.lineno] + [d.lineno for d in node.decorator_list]) + 1)
            for path, tree in package_trees.items() for node in statements(tree)
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef))]


def _sizes(definitions, kind):
    return [(f, name, n) for f, k, name, n in definitions if issubclass(k, kind)]


def test_no_function_over_the_limit(definitions):
    long = [f"{f}:{name} {n} lines" for f, name, n in _sizes(definitions, (ast.FunctionDef, ast.AsyncFunctionDef))
            if n > (MAX_TABLE_LINES if _is_table(f, name) else MAX_FUNCTION_LINES)]
    assert not long, f"functions over {MAX_FUNCTION_LINES} lines (split them by job): " + "; ".join(long)


def test_no_class_over_the_limit(definitions):
    long = [f"{f}:{name} {n} lines" for f, name, n in _sizes(definitions, ast.ClassDef) if n > MAX_CLASS_LINES]
    assert not long, f"classes over {MAX_CLASS_LINES} lines (split them by job): " + "; ".join(long)
