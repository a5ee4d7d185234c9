"""The paper's hyperparameters are written once, in dockrl.training.hyperparameters."""

from __future__ import annotations

import ast
from pathlib import Path

from dockrl.training import hyperparameters as hp

ROOT = Path(__file__).resolve().parents[2] / "dockrl"
#: parameter / field / key name -> the paper's value it must not repeat
PAPER = {
    "gamma": hp.GAMMA,
    "epsilon": hp.EPSILON,
    "beta": hp.BETA,
    "sigma": hp.SIGMA,
    "trials": hp.TRIALS,
    "radius": hp.RADIUS,
    "lam": hp.LAMBDA,
    "lambda": hp.LAMBDA,
}


def _number(node: ast.AST | None) -> float | None:
    ok = isinstance(node, ast.Constant) and type(node.value) in (int, float)
    return node.value if ok else None  # type: ignore[union-attr]


def _named_values(tree: ast.AST) -> list[tuple[int, str, float | None]]:
    """(line, name, literal) of parameter defaults, fields, keywords and ``.get`` keys."""
    out: list[tuple[int, str, float | None]] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            args = node.args.posonlyargs + node.args.args
            for arg, default in zip(
                args[len(args) - len(node.args.defaults) :], node.args.defaults, strict=True
            ):
                out.append((default.lineno, arg.arg, _number(default)))
            for arg, kw in zip(node.args.kwonlyargs, node.args.kw_defaults, strict=True):
                if kw is not None:
                    out.append((kw.lineno, arg.arg, _number(kw)))
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            out.append((node.lineno, node.target.id, _number(node.value)))
        elif isinstance(node, ast.Call):
            out += [(k.lineno, k.arg, _number(k.value)) for k in node.keywords if k.arg]
            func = node.func
            if isinstance(func, ast.Attribute) and func.attr == "get" and len(node.args) == 2:
                key = node.args[0]
                if isinstance(key, ast.Constant) and isinstance(key.value, str):
                    out.append((node.lineno, key.value, _number(node.args[1])))
    return out


def repeated(source: str) -> list[str]:
    """Where ``source`` writes one of the paper's values under its name."""
    found = []
    for line, name, value in _named_values(ast.parse(source)):
        if name in PAPER and value is not None and value == PAPER[name]:
            found.append(f"{line}: {name} = {value}")
    return found


def test_no_module_repeats_the_papers_numbers() -> None:
    found = []
    for path in sorted(ROOT.rglob("*.py")):
        if path.name != "hyperparameters.py":
            rel = path.relative_to(ROOT.parent).as_posix()
            found += [f"{rel}:{x}" for x in repeated(path.read_text(encoding="utf-8"))]
    assert found == []


def test_the_check_catches_each_form() -> None:
    source = (
        "def f(gamma=0.65, *, beta=500.0): ...\n"
        "class C:\n    trials: int = 300\n"
        "g(sigma=0.85)\n"
        "hp.get('lambda', 0.9)\n"
        "def h(trials=100, epsilon=EPSILON): ...\n"  # another value, or the name: fine
    )
    assert [x.split(": ")[1] for x in repeated(source)] == [
        "gamma = 0.65",
        "beta = 500.0",
        "trials = 300",
        "sigma = 0.85",
        "lambda = 0.9",
    ]
