"""The structure the code keeps (issue 25): small modules and functions, region modules
that import only the shared layers, tests on public names, scripts and tests apart, and
relative imports inside the core.

Checks (a), (b) and (d) carry a ``KNOWN`` allowance: the offenders of the day the check
was written, while other modules are being restructured.  Each check fails for an
offender not in its allowance, and also for an allowance that is no longer needed, so the
lists only shrink; empty them as the offenders are fixed.
"""
import ast
import glob
import os
import re
import sys

import pytest

from conftest import ROOT

MAX_MODULE_LINES = 600
MAX_FUNCTION_LINES = 80
CORE = os.path.join(ROOT, "core")
ADDON = os.path.join(ROOT, "skelex_addon")
TESTS = os.path.join(ROOT, "tests")
SCRIPTS = os.path.join(ROOT, "scripts")

# (a) Modules above MAX_MODULE_LINES lines.  Allowance: empty it as they are split.
KNOWN_LONG_MODULES = set()

# (b) Functions above MAX_FUNCTION_LINES lines (numba kernels excepted), as "path:qualname".
# Allowance: empty it as they are split.
KNOWN_LONG_FUNCTIONS = set()

# (d) Private names of core / add-on modules that tests use, as "path:module._name".
# Allowance: empty it as the tests move to public names.
KNOWN_PRIVATE_ACCESS = set()


def _py_files(folder):
    for base, dirs, files in os.walk(folder):
        dirs[:] = sorted(d for d in dirs if d != "__pycache__" and not d.startswith("."))
        for f in sorted(files):
            if f.endswith(".py"):
                yield os.path.join(base, f)


def _rel(path):
    return os.path.relpath(path, ROOT).replace(os.sep, "/")


def _tree(path):
    with open(path, encoding="utf-8") as fh:
        return ast.parse(fh.read(), filename=path)


def _checked_modules():
    return [p for folder in (CORE, ADDON) for p in _py_files(folder)]


def _allowance(found, known, what):
    """Fail for an offender outside ``known`` and for an entry of ``known`` no longer needed."""
    new = sorted(set(found) - set(known))
    fixed = sorted(set(known) - set(found))
    assert not new, f"new {what} (split them; the allowance only shrinks): {new}"
    assert not fixed, f"no longer {what}: remove them from the allowance: {fixed}"


# ----------------------------------------------------------------------------- (a), (b)

def long_modules():
    """Modules of core/ and skelex_addon/ above :data:`MAX_MODULE_LINES` lines."""
    out = set()
    for p in _checked_modules():
        with open(p, encoding="utf-8") as fh:
            if sum(1 for _ in fh) > MAX_MODULE_LINES:
                out.add(_rel(p))
    return out


def _is_kernel(fn):
    for d in fn.decorator_list:
        d = d.func if isinstance(d, ast.Call) else d
        if (isinstance(d, ast.Name) and d.id == "njit") or (isinstance(d, ast.Attribute) and d.attr == "njit"):
            return True
    return False


def _functions(tree):
    """``(qualname, node)`` of every function and method, nested ones included."""
    stack = [("", node) for node in tree.body]
    while stack:
        prefix, node = stack.pop()
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            name = prefix + node.name
            if not isinstance(node, ast.ClassDef):
                yield name, node
            stack.extend((name + ".", child) for child in ast.iter_child_nodes(node))
        else:
            stack.extend((prefix, child) for child in ast.iter_child_nodes(node))


def long_functions():
    """``path:qualname`` of the functions above :data:`MAX_FUNCTION_LINES` lines (numba
    kernels excepted) in core/ and skelex_addon/."""
    out = set()
    for p in _checked_modules():
        for name, fn in _functions(_tree(p)):
            if fn.end_lineno - fn.lineno + 1 > MAX_FUNCTION_LINES and not _is_kernel(fn):
                out.add(f"{_rel(p)}:{name}")
    return out


def test_no_module_above_600_lines():
    _allowance(long_modules(), KNOWN_LONG_MODULES, f"modules above {MAX_MODULE_LINES} lines")


def test_no_function_above_80_lines():
    _allowance(long_functions(), KNOWN_LONG_FUNCTIONS, f"functions above {MAX_FUNCTION_LINES} lines")


def test_the_size_checks_see_long_code():
    src = "def f():\n" + "    x = 1\n" * 90 + "\n@nb.njit(cache=True)\ndef k():\n" + "    x = 1\n" * 90
    src += "\nclass C:\n    def m(self):\n" + "        x = 1\n" * 90
    names = [(n, fn.end_lineno - fn.lineno + 1, _is_kernel(fn)) for n, fn in _functions(ast.parse(src))]
    assert sorted(names) == [("C.m", 91, False), ("f", 91, False), ("k", 91, True)]


# ----------------------------------------------------------------------------- (c)

#: What a region module of core/joints/ may import from the core (relative to core/).
REGION_ALLOWED = {"geometry", "mesh", "errors", "parts", "joints.types", "joints.params"}
#: ... and from outside (besides the standard library).
REGION_THIRD_PARTY = {"numpy", "scipy", "numba", "sklearn"}


def _imports(tree):
    """``(level, module, names)`` of every import statement (``level`` 0: absolute)."""
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                yield 0, a.name, ()
        elif isinstance(node, ast.ImportFrom):
            yield node.level, node.module or "", tuple(a.name for a in node.names)


def region_import_problems(path):
    """The imports of one ``core/joints/<region>.py`` outside :data:`REGION_ALLOWED`."""
    out = []
    stdlib = set(sys.stdlib_module_names)
    for level, mod, names in _imports(_tree(path)):
        if level == 0:
            top = mod.split(".")[0]
            if top not in REGION_THIRD_PARTY and top not in stdlib:
                out.append(mod)
            continue
        # relative to core/ (level 2 from core/joints/x.py) or to core/joints/ (level 1)
        base = "" if level == 2 else "joints" if level == 1 else None
        if base is None:
            out.append("." * level + mod)
            continue
        targets = [".".join(p for p in (base, mod) if p)] if mod else [".".join((base, n)) if base else n
                                                                      for n in names]
        out += [t for t in targets if t not in REGION_ALLOWED]
    return out


def test_region_modules_import_only_the_shared_layers():
    pkg = os.path.join(CORE, "joints")
    if not os.path.isdir(pkg):
        pytest.skip("core/joints/ is not a package (yet)")
    bad = {}
    for p in _py_files(pkg):
        name = os.path.relpath(p, pkg)
        if name in ("__init__.py", "types.py", "params.py"):
            continue
        problems = region_import_problems(p)
        if problems:
            bad[_rel(p)] = problems
    assert not bad, f"region modules import more than {sorted(REGION_ALLOWED)}: {bad}"


# ----------------------------------------------------------------------------- (d)

_PACKAGES = ("core", "skelex_addon")


def _is_ours(module):
    return module.split(".")[0] in _PACKAGES


def _private(name):
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def private_access(tree):
    """Private names of core / add-on modules a test uses: ``module._name`` (an attribute,
    or a ``setattr`` / ``getattr`` / ``monkeypatch.setattr`` string), ``from core.x import
    _name`` and private modules (``skelex_addon._core``)."""
    bound, out = set(), set()
    for level, mod, names in _imports(tree):
        if level or not _is_ours(mod):
            continue
        parts = mod.split(".")
        out.update(".".join(parts[:i + 1]) for i, p in enumerate(parts) if _private(p))
        if names:
            out.update(f"{mod}.{n}" for n in names if _private(n))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            bound.update((a.asname or a.name.split(".")[0]) for a in node.names if _is_ours(a.name))
        elif isinstance(node, ast.ImportFrom) and not node.level and _is_ours(node.module or ""):
            bound.update(a.asname or a.name for a in node.names)
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and _private(node.attr):
            chain, v = [node.attr], node.value
            while isinstance(v, ast.Attribute):
                chain.append(v.attr)
                v = v.value
            if isinstance(v, ast.Name) and v.id in bound:
                out.add(".".join([v.id] + chain[::-1]))
        elif isinstance(node, ast.Call) and len(node.args) >= 2:
            fn = node.func
            name = fn.attr if isinstance(fn, ast.Attribute) else fn.id if isinstance(fn, ast.Name) else ""
            obj, attr = node.args[0], node.args[1]
            if (name in ("setattr", "getattr", "delattr", "hasattr") and isinstance(obj, ast.Name)
                    and obj.id in bound and isinstance(attr, ast.Constant) and isinstance(attr.value, str)
                    and _private(attr.value)):
                out.add(f"{obj.id}.{attr.value}")
        if isinstance(node, ast.Constant) and isinstance(node.value, str):
            m = re.fullmatch(r"((?:core|skelex_addon)(?:\.\w+)*)\.(_\w+)", node.value)
            if m and _private(m.group(2)):
                out.add(node.value)
    return out


def test_tests_use_public_names_only():
    found = {f"{_rel(p)}:{name}" for p in _py_files(TESTS) if p != os.path.abspath(__file__)
             for name in private_access(_tree(p))}
    _allowance(found, KNOWN_PRIVATE_ACCESS, "private names used by tests")


def test_the_private_access_check_sees_it():
    src = ("import core.pipeline\nfrom core import mesh as m\nfrom core.joints import _part_mask, JointSet\n"
           "from skelex_addon import _core\nimport numpy as np\n"
           "def t(monkeypatch):\n    m._adjacency(1)\n    core.pipeline._problems\n    np._x\n"
           "    monkeypatch.setattr(m, '_cache', 1)\n    monkeypatch.setattr('core.prepare._fine', 1)\n"
           "    JointSet.__init__\n    m.public\n")
    assert private_access(ast.parse(src)) == {
        "core.joints._part_mask", "skelex_addon._core", "m._adjacency", "core.pipeline._problems",
        "m._cache", "core.prepare._fine"}


# ----------------------------------------------------------------------------- (e)

def _stems(folder):
    return {os.path.splitext(os.path.basename(p))[0] for p in _py_files(folder)}


def _path_calls(tree):
    """The string constants of every ``sys.path`` insert / append / extend call."""
    for node in ast.walk(tree):
        if (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
                and node.func.attr in ("insert", "append", "extend")
                and isinstance(node.func.value, ast.Attribute) and node.func.value.attr == "path"):
            yield [c.value for c in ast.walk(node) if isinstance(c, ast.Constant) and isinstance(c.value, str)]


def cross_imports(tree, other_folder, other_stems, own_stems):
    """How a file reaches into the other folder: ``sys.path`` entries naming it, imports of
    its modules."""
    out = [f"sys.path + {other_folder!r}" for consts in _path_calls(tree)
           if any(c.strip("/").split("/")[-1] == other_folder for c in consts)]
    for level, mod, _ in _imports(tree):
        top = mod.split(".")[0]
        if not level and top in other_stems and top not in own_stems:
            out.append(f"import {mod}")
    return out


@pytest.mark.parametrize("own, other", [(SCRIPTS, TESTS), (TESTS, SCRIPTS)], ids=["scripts", "tests"])
def test_scripts_and_tests_do_not_import_each_other(own, other):
    other_name = os.path.basename(other)
    bad = {}
    for p in _py_files(own):
        found = cross_imports(_tree(p), other_name, _stems(other), _stems(own))
        if found:
            bad[_rel(p)] = found
    assert not bad, f"files of {os.path.basename(own)}/ that import from {other_name}/: {bad}"


def test_the_cross_import_check_sees_it():
    src = ("import os, sys\nsys.path.insert(0, os.path.join(ROOT, 'scripts'))\nimport extract\n"
           "import numpy\nimport bodies\n")
    assert cross_imports(ast.parse(src), "scripts", {"extract", "bench"}, {"bodies"}) == [
        "sys.path + 'scripts'", "import extract"]


# ----------------------------------------------------------------------------- (f)

def test_core_imports_itself_relatively():
    bad = {}
    for p in _py_files(CORE):
        found = [mod for level, mod, _ in _imports(_tree(p)) if not level and mod.split(".")[0] == "core"]
        if found:
            bad[_rel(p)] = found
    assert not bad, f"absolute imports of core inside core/ (use relative ones): {bad}"


# --------------------------------------------------------------------------- #
# (g) every parameter has a one-line doc
# --------------------------------------------------------------------------- #

MAX_DOC_CHARS = 160  # (a doc wrapped over two source lines by the 115-column limit still reads as one line)


def _attributes_section(doc):
    """``{name: description}`` of a numpydoc ``Attributes`` section (``a, b : type`` lines
    followed by indented description lines)."""
    out, names = {}, []
    lines = (doc or "").splitlines()
    if "Attributes" not in [ln.strip() for ln in lines]:
        return out
    start = [ln.strip() for ln in lines].index("Attributes") + 2
    for ln in lines[start:]:
        m = re.match(r"^\s{0,4}([A-Za-z_][\w, ]*) : ", ln)
        if m:
            names = [n.strip() for n in m.group(1).split(",")]
            for n in names:
                out[n] = ""
        elif ln.strip() and names:
            for n in names:
                out[n] = (out[n] + " " + ln.strip()).strip()
        elif not ln.strip() and names and all(out[n] for n in names):
            names = []
    return out


def param_docs(paths=None):
    """``{"file:Class.field": doc or None}`` for every field of every ``*Params`` dataclass
    in core/: the string literal right after the field, else its entry in the class
    docstring's numpydoc ``Attributes`` section (``None`` when there is neither)."""
    out = {}
    for path in paths or sorted(glob.glob(os.path.join(ROOT, "core", "**", "*.py"), recursive=True)):
        tree = ast.parse(open(path, encoding="utf-8").read())
        rel = os.path.relpath(path, ROOT)
        for node in ast.walk(tree):
            if not (isinstance(node, ast.ClassDef) and node.name.endswith("Params")):
                continue
            body = node.body
            section = _attributes_section(ast.get_docstring(node))
            for i, stmt in enumerate(body):
                if isinstance(stmt, ast.AnnAssign) and isinstance(stmt.target, ast.Name):
                    nxt = body[i + 1] if i + 1 < len(body) else None
                    doc = nxt.value.value if (isinstance(nxt, ast.Expr) and isinstance(nxt.value, ast.Constant)
                                              and isinstance(nxt.value.value, str)) else None
                    out[f"{rel}:{node.name}.{stmt.target.id}"] = doc or section.get(stmt.target.id) or None
    return out


def test_every_parameter_has_a_one_line_doc():
    docs = param_docs()
    assert len(docs) > 300  # (the checker sees the parameters: joints alone have about 200)
    missing = sorted(k for k, d in docs.items() if not d or not d.strip())
    assert not missing, f"parameters without a doc: {missing}"
    long = sorted(k for k, d in docs.items() if len(" ".join(d.split())) > MAX_DOC_CHARS or "\n\n" in d)
    assert not long, f"parameter docs longer than one line (history goes to docs/tuning/): {long}"


def test_the_parameter_doc_check_sees_a_missing_doc(tmp_path):
    p = tmp_path / "m.py"
    p.write_text('from dataclasses import dataclass\n\n@dataclass\nclass XParams:\n    a: float = 1.0\n'
                 '    """(m) One line."""\n    b: int = 2\n')
    docs = param_docs([str(p)])
    q = tmp_path / "n.py"
    q.write_text('class YParams:\n    """Y.\n\n    Attributes\n    ----------\n    a, b : float\n        Metres;'
                 ' both ends.\n    c : int\n    """\n\n    a: float = 1.0\n    b: float = 2.0\n    c: int = 3\n')
    docs_q = param_docs([str(q)])
    rq = os.path.relpath(str(q), ROOT)
    assert docs_q[f"{rq}:YParams.a"] == docs_q[f"{rq}:YParams.b"] == "Metres; both ends."
    assert docs_q[f"{rq}:YParams.c"] is None
    assert docs[f"{os.path.relpath(str(p), ROOT)}:XParams.a"] == "(m) One line."
    assert docs[f"{os.path.relpath(str(p), ROOT)}:XParams.b"] is None
