"""Mutation testing of the cost terms, the reflexes, the CPG and the journal (not run in CI).

A small AST mutator: each mutant changes one thing in one module (an arithmetic or comparison
operator, ``and``/``or``, a unary minus or ``not`` dropped, a number n → n + 1, ``True`` ↔
``False``), is written into a scratch copy of the package, and the module group's test files
run against it (``pytest -x``). A mutant is *killed* when the tests fail (or run past
``--timeout``), *survived* when they pass. Prints killed / survived per module and group, and
every survivor with its line, so that each can be killed by a test or listed as equivalent in
docs/testing.md.

Run: ``python benchmarks/mutation.py`` (every mutant of every group; about a second or two of
CPU per mutant) or ``python benchmarks/mutation.py --sample 40 --seed 0`` (40 mutants per group,
drawn with a fixed seed). ``--root DIR`` mutates and tests another checkout (e.g. an older
commit unpacked with ``git archive``), so kill shares can be compared before and after a change.
"""

from __future__ import annotations

import argparse
import ast
import copy
import os
import random
import shutil
import subprocess
import sys
import tempfile
import time
from collections import Counter
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

GROUPS: dict[str, tuple[list[str], list[str]]] = {
    # group: (modules to mutate, glob patterns under the root; test files with pytest options)
    "costs": (["morti_lab/costs/*.py"], ["tests/test_costs.py"]),
    "reflexes": (["morti_lab/reflexes/*.py"], ["tests/test_reflexes.py"]),
    "cpg": (["morti_lab/cpg/*.py"], ["tests/test_cpg.py", "tests/test_reflexes.py"]),
    "journal": (
        ["morti_lab/results/journal.py"],
        [
            "tests/test_journal.py",
            "tests/test_campaign.py",
            "-m",
            "not slow",
            "-k",
            "test_journal or resume_completes or stop_counts",
        ],
    ),
}

_BINARY_SWAPS = {
    ast.Add: ast.Sub,
    ast.Sub: ast.Add,
    ast.Mult: ast.Div,
    ast.Div: ast.Mult,
    ast.FloorDiv: ast.Div,
    ast.Mod: ast.FloorDiv,
    ast.Pow: ast.Mult,
}
_COMPARE_SWAPS = {
    ast.Lt: ast.LtE,
    ast.LtE: ast.Lt,
    ast.Gt: ast.GtE,
    ast.GtE: ast.Gt,
    ast.Eq: ast.NotEq,
    ast.NotEq: ast.Eq,
    ast.Is: ast.IsNot,
    ast.IsNot: ast.Is,
    ast.In: ast.NotIn,
    ast.NotIn: ast.In,
}


@dataclass(frozen=True)
class Mutant:
    """One change: the span of the expression it replaces in ``path`` and its new text."""

    path: str  # relative to the root
    line: int
    col: int
    end_line: int
    end_col: int
    before: str
    after: str

    def describe(self) -> str:
        return f"{self.path}:{self.line}: {self.before}  ->  {self.after}"


def mutations(node: ast.AST) -> Iterator[ast.AST]:
    """Every one-step mutation of the expression ``node`` itself (not of its children)."""
    if isinstance(node, ast.BinOp) and type(node.op) in _BINARY_SWAPS:
        mutated = copy.deepcopy(node)
        mutated.op = _BINARY_SWAPS[type(node.op)]()
        yield mutated
    elif isinstance(node, ast.Compare):
        for index, op in enumerate(node.ops):
            if type(op) in _COMPARE_SWAPS:
                mutated = copy.deepcopy(node)
                mutated.ops[index] = _COMPARE_SWAPS[type(op)]()
                yield mutated
    elif isinstance(node, ast.BoolOp):
        mutated = copy.deepcopy(node)
        mutated.op = ast.Or() if isinstance(node.op, ast.And) else ast.And()
        yield mutated
    elif isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub | ast.Not):
        yield copy.deepcopy(node.operand)
    elif isinstance(node, ast.Constant) and isinstance(node.value, bool):
        yield ast.Constant(not node.value)
    elif isinstance(node, ast.Constant) and isinstance(node.value, int | float):
        yield ast.Constant(node.value + 1)


def _skipped(tree: ast.Module) -> set[int]:
    """ids of nodes never mutated: docstrings, annotations, ``__all__`` and logging calls."""
    skipped: set[int] = set()
    for node in ast.walk(tree):
        body = getattr(node, "body", None)
        if isinstance(body, list) and body and isinstance(body[0], ast.Expr):
            if isinstance(body[0].value, ast.Constant) and isinstance(body[0].value.value, str):
                skipped.add(id(body[0].value))
        annotations = []
        if isinstance(node, ast.AnnAssign):
            annotations.append(node.annotation)
        if isinstance(node, ast.arg) and node.annotation is not None:
            annotations.append(node.annotation)
        if isinstance(node, ast.FunctionDef) and node.returns is not None:
            annotations.append(node.returns)
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute):
            if isinstance(node.func.value, ast.Name) and node.func.value.id == "log":
                annotations.append(node)
        for annotation in annotations:
            skipped.update(id(child) for child in ast.walk(annotation))
    return skipped


def module_mutants(root: Path, relative: str) -> list[Mutant]:
    source = (root / relative).read_text(encoding="utf-8")
    tree = ast.parse(source)
    skipped = _skipped(tree)
    found = []
    for node in ast.walk(tree):
        if id(node) in skipped or not hasattr(node, "end_col_offset"):
            continue
        before = ast.get_source_segment(source, node)
        if before is None:
            continue
        for mutated in mutations(node):
            after = ast.unparse(mutated)
            if isinstance(node, ast.BinOp | ast.Compare | ast.BoolOp | ast.UnaryOp):
                after = f"({after})"
            found.append(
                Mutant(
                    relative,
                    node.lineno,
                    node.col_offset,
                    node.end_lineno,
                    node.end_col_offset,
                    before.replace("\n", " "),
                    after,
                )
            )
    return found


def mutated_source(source: str, mutant: Mutant) -> str:
    lines = source.splitlines(keepends=True)
    offsets = [0]
    for line in lines:
        offsets.append(offsets[-1] + len(line.encode("utf-8")))
    data = source.encode("utf-8")
    start = offsets[mutant.line - 1] + mutant.col
    end = offsets[mutant.end_line - 1] + mutant.end_col
    return (data[:start] + mutant.after.encode("utf-8") + data[end:]).decode("utf-8")


def scratch_copy(root: Path, target: Path) -> None:
    """The package (with conf/ as morti_lab/conf, as installed), the tests and pyproject.toml."""
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc")
    shutil.copytree(root / "morti_lab", target / "morti_lab", ignore=ignore)
    shutil.copytree(root / "conf", target / "morti_lab" / "conf", ignore=ignore)
    shutil.copytree(root / "tests", target / "tests", ignore=ignore)
    shutil.copy(root / "pyproject.toml", target / "pyproject.toml")


def run_tests(scratch: Path, tests: list[str], timeout: float) -> str:
    """``passed``, ``failed`` or ``timeout`` for the tests against the scratch copy."""
    command = [sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", *tests]
    env = {**os.environ, "PYTHONPATH": str(scratch), "PYTHONDONTWRITEBYTECODE": "1"}
    env.pop("CI", None)
    try:
        done = subprocess.run(
            command, cwd=scratch, env=env, capture_output=True, timeout=timeout, check=False
        )
    except subprocess.TimeoutExpired:
        return "timeout"
    return "passed" if done.returncode == 0 else "failed"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--root", type=Path, default=Path(__file__).resolve().parents[1])
    parser.add_argument("--group", action="append", choices=list(GROUPS), help="repeatable")
    parser.add_argument("--sample", type=int, default=0, help="mutants per group (0: all)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the sample")
    parser.add_argument("--timeout", type=float, default=120.0, help="s per test run")
    args = parser.parse_args()
    root = args.root.resolve()
    totals: Counter[str] = Counter()
    with tempfile.TemporaryDirectory(prefix="morti-mutation-") as tmp:
        scratch = Path(tmp)
        scratch_copy(root, scratch)
        for group in args.group or list(GROUPS):
            totals.update(run_group(root, scratch, group, args))
    killed, total = totals["killed"], totals["killed"] + totals["survived"]
    print(f"all groups: {killed} of {total} killed ({100 * killed / max(total, 1):.0f} %)")


def run_group(root: Path, scratch: Path, group: str, args: argparse.Namespace) -> Counter[str]:
    patterns, tests = GROUPS[group]
    modules = sorted(str(p.relative_to(root)) for pattern in patterns for p in root.glob(pattern))
    mutants = [m for module in modules for m in module_mutants(root, module)]
    if args.sample and args.sample < len(mutants):
        mutants = sorted(
            random.Random(args.seed).sample(mutants, args.sample),
            key=lambda m: (m.path, m.line, m.col),
        )
    if run_tests(scratch, tests, args.timeout) != "passed":
        raise SystemExit(f"{group}: the tests fail without any mutant; fix them first")
    print(f"== {group}: {len(mutants)} mutants, tests {' '.join(tests)}", flush=True)
    counts: dict[str, Counter[str]] = {module: Counter() for module in modules}
    survivors = []
    started = time.perf_counter()
    for mutant in mutants:
        original = (root / mutant.path).read_text(encoding="utf-8")
        target = scratch / mutant.path
        target.write_text(mutated_source(original, mutant), encoding="utf-8")
        try:
            outcome = run_tests(scratch, tests, args.timeout)
        finally:
            target.write_text(original, encoding="utf-8")
        status = "survived" if outcome == "passed" else "killed"
        counts[mutant.path][status] += 1
        if status == "survived":
            survivors.append(mutant)
            print(f"  survived  {mutant.describe()}", flush=True)
    total: Counter[str] = Counter()
    for module, count in counts.items():
        if count:
            n = count["killed"] + count["survived"]
            print(f"  {module}: {count['killed']} of {n} killed")
            total.update(count)
    n = total["killed"] + total["survived"]
    share = 100 * total["killed"] / max(n, 1)
    elapsed = time.perf_counter() - started
    print(f"  {group}: {total['killed']} of {n} killed ({share:.0f} %) in {elapsed:.0f} s")
    return total


if __name__ == "__main__":
    main()
