"""The layout shows the architecture: the engine never imports a study, no import hides
inside a function (the one way a circle of imports gets past Python), the time loop stays
short, README stays a user's guide."""

import ast

from .conftest import ROOT

PACKAGE = ROOT / "fsi_contact"
FRONT = {"cli.py", "__init__.py"}     # the command line and the lazy API over everything


def engine_modules():
    return [p for p in PACKAGE.rglob("*.py") if "studies" not in p.relative_to(PACKAGE).parts
            and p.name not in FRONT]


def package_imports(path):
    """(module imported, inside a function?) for every import of this package's modules."""
    tree = ast.parse(path.read_text())
    out = []

    def visit(node, in_function):
        for child in ast.iter_child_nodes(node):
            inside = in_function or isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef)
            if isinstance(child, ast.ImportFrom) and (child.level or (child.module or "")
                                                      .startswith("fsi_contact")):
                names = [child.module or ""] + [a.name for a in child.names]
                out.append((".".join(filter(None, names[:1])) + ":" + ",".join(names[1:]),
                            in_function))
            elif isinstance(child, ast.Import):
                out.extend((a.name, in_function) for a in child.names
                           if a.name.startswith("fsi_contact"))
            visit(child, inside)
    visit(tree, False)
    return out


def test_no_engine_module_imports_a_study():
    found = [(p.name, m) for p in engine_modules() for m, _ in package_imports(p)
             if "studies" in m]
    assert not found, found


def test_no_engine_module_imports_inside_a_function():
    found = [(p.relative_to(PACKAGE).as_posix(), m) for p in engine_modules()
             for m, inside in package_imports(p) if inside]
    assert not found, found


def test_the_time_loop_reads_in_a_few_screens():
    assert len((PACKAGE / "simulation.py").read_text().splitlines()) <= 300


def test_readme_is_a_users_guide():
    lines = (ROOT / "README.md").read_text().splitlines()
    assert len(lines) <= 300
    assert all(len(line) <= 100 for line in lines), [n for n, x in enumerate(lines, 1)
                                                     if len(x) > 100]
