"""The add-on's layers (README, Design): addon/reenact imports nothing from the repository around
it (cli/, jobs/, demo/, bench/), core/ never imports bpy or the Blender layer, and no two modules
import each other (directly or round a longer cycle). Read from the sources with ast, so it holds
for imports inside functions too."""
import ast
import os

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
ADDON = os.path.join(ROOT, "addon", "reenact")
OUTSIDE = ("cli", "jobs", "demo", "bench")
BLENDER_ONLY = ("bpy", "mathutils", "gpu", "gpu_extras", "bl_ui", "addon_utils", "bgl", "blf")


def modules(top=ADDON, package="reenact"):
    """{module name: path} of every .py under the add-on."""
    out = {}
    for folder, _dirs, files in os.walk(top):
        rel = os.path.relpath(folder, top)
        pkg = package if rel == "." else package + "." + rel.replace(os.sep, ".")
        for f in files:
            if f.endswith(".py"):
                out[pkg if f == "__init__.py" else f"{pkg}.{f[:-3]}"] = os.path.join(folder, f)
    return out


def imports(name, path, known):
    """(imported module names resolved to absolute, with line numbers) of one module."""
    tree = ast.parse(open(path, encoding="utf-8").read(), path)
    is_pkg = path.endswith("__init__.py")
    package = name if is_pkg else name.rsplit(".", 1)[0]
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [(a.name, node.lineno) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                parts = package.split(".")
                base = ".".join(parts[:len(parts) - node.level + 1] + ([node.module] if node.module else []))
            else:
                base = node.module
            for a in node.names:  # `from pkg import module` names the module itself
                full = f"{base}.{a.name}"
                found.append((full if full in known else base, node.lineno))
    return found


def graph():
    known = modules()
    return known, {m: imports(m, p, known) for m, p in known.items()}


def find_cycle(edges):
    """One import cycle among the add-on's modules as a list of names, or None. A package's
    __init__ importing its own submodules (registration) is not a cycle of the layers."""
    state, stack = {}, []

    def visit(m):
        state[m] = 1
        stack.append(m)
        for t in edges.get(m, ()):
            if state.get(t) == 1:
                return stack[stack.index(t):] + [t]
            if t not in state:
                c = visit(t)
                if c:
                    return c
        state[m] = 2
        stack.pop()
        return None

    for m in sorted(edges):
        if m not in state:
            c = visit(m)
            if c:
                return c
    return None


def internal_edges(known, found):
    edges = {}
    for m, imps in found.items():
        for target, _line in imps:
            # the add-on's __init__ imports everything to register it; importing a package
            # (`from .core import x`) runs the package's __init__, which imports nothing here
            if target in known and target != m and m != "reenact":
                edges.setdefault(m, set()).add(target)
    return edges


def test_addon_imports_nothing_outside_itself():
    known, found = graph()
    bad = [f"{known[m]}:{line}: imports {t}" for m, imps in found.items() for t, line in imps
           if t.split(".")[0] in OUTSIDE]
    assert not bad, "\n".join(bad)


def test_core_has_no_blender():
    known, found = graph()
    bad = [f"{known[m]}:{line}: imports {t}" for m, imps in found.items() if m.startswith("reenact.core")
           for t, line in imps
           if t.split(".")[0] in BLENDER_ONLY or t.startswith(("reenact.blender", "reenact.ops", "reenact.ui"))]
    assert not bad, "\n".join(bad)


def test_layers_point_one_way():
    """core <- blender <- ops <- ui (props and prefs are the add-on's data in Blender: blender/):
    no module imports from a layer above its own."""
    rank = {"core": 0, "native": 0, "blender": 1, "ops": 2, "ui": 3}
    known, found = graph()
    bad = []
    for m, imps in found.items():
        layer = m.split(".")[1] if "." in m else None
        for t, line in imps:
            if layer in rank and t.startswith("reenact.") and t != "reenact":
                other = t.split(".")[1]
                if other in rank and rank[other] > rank[layer]:
                    bad.append(f"{known[m]}:{line}: {layer}/ imports {t}")
    assert not bad, "\n".join(bad)


def test_no_import_cycles():
    known, found = graph()
    cycle = find_cycle(internal_edges(known, found))
    assert cycle is None, "import cycle: " + " -> ".join(cycle)


def test_the_cycle_check_sees_a_cycle():
    edges = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    assert find_cycle(edges) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": set()}) is None
