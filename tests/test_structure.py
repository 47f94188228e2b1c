"""The house keeps its shape: the README's parameter table is the declarations, sitl knows only
what it shares with fc, and the kernel cache follows every kernel source."""
import pytest
import ast
import pathlib
import subprocess
import sys

from e2e_helpers import ROOT, env


def test_the_documented_parameter_table_is_the_declarations():
    from fc.param_table import markdown
    readme = pathlib.Path(ROOT, "docs", "PROTOCOL.md").read_text()
    start = readme.index("| Name | Type | Default | Range | Unit | Meaning |")
    end = readme.index("\n\n", start)
    assert readme[start:end + 1] == markdown(), "docs/PROTOCOL.md's table out of date: python -m fc.param_table prints it"


def _imports(pkg):
    out = {}
    for f in pathlib.Path(ROOT, pkg).rglob("*.py"):
        names = set()
        for n in ast.walk(ast.parse(f.read_text())):
            if isinstance(n, ast.ImportFrom) and n.module and n.level == 0:
                names.add(n.module)
            elif isinstance(n, ast.Import):
                names.update(a.name for a in n.names)
            elif isinstance(n, ast.ImportFrom) and n.level >= 2:
                names.add("fc.<relative-above>")
        out[str(f.relative_to(ROOT))] = names
    return out


def test_sitl_imports_only_what_it_shares_with_fc():
    for f, names in _imports("sitl").items():
        fc = sorted(n for n in names if n == "fc" or n.startswith("fc."))
        assert all(n.startswith("fc.common") for n in fc), (f, fc)
    for f, names in _imports("fc/common").items():
        assert not any(n.startswith("fc.") and not n.startswith("fc.common") for n in names), f
        assert "fc.<relative-above>" not in names, f


@pytest.mark.process
def test_the_kernel_cache_is_named_by_every_kernel_source(tmp_path):
    """A copy of the tree with one kernel changed (a law another file's kernel calls) gets
    another cache directory; an edit that touches no kernel source keeps it."""
    import shutil
    for pkg in ("fc", "sitl", "gcs"):
        shutil.copytree(pathlib.Path(ROOT, pkg), tmp_path / pkg, ignore=shutil.ignore_patterns("__pycache__"))
    probe = "from fc.common import jit; print(jit.fingerprint())"

    def fp():
        e = dict(env(), PYTHONPATH=str(tmp_path))
        return subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, env=e,
                              cwd=str(tmp_path), check=True).stdout.strip()
    a = fp()
    law = tmp_path / "fc" / "laws" / "dsmc.py"
    law.write_text(law.read_text().replace("sigma = k1 * e + k2 * ed + w", "sigma = k1 * e + (k2 * ed + w)"))
    b = fp()
    (tmp_path / "gcs" / "link" / "params_file.py").write_text("# a comment\n" + (tmp_path / "gcs" / "link" / "params_file.py").read_text())
    assert a != b and fp() == b and len(a) == 16


# ---------------------------------------------------------------- the ground station's layers
# each gcs module may import from its own layer and the ones below, never above
LAYERS = {"errors": 0, "link": 0, "config": 1, "design": 2, "analysis": 3, "report": 4, "runs": 5,
          "commands": 6, "cli": 6, "__main__": 6, "__init__": 0}
# what a function may import where it runs, rather than at the top: heavy and optional packages
# whose cost is the point (matplotlib only to draw, Dask and pandas only in a campaign, pymavlink's
# reader only as the tests' reference, fc.node only to load its kernels, SALib only in a
# sensitivity analysis)
LOCAL_OK = ("matplotlib", "dask", "distributed", "pandas", "pyarrow", "pymavlink", "fc.node", "SALib")


def _modules():
    out = {}
    for pkg in ("fc", "sitl", "gcs"):
        for f in pathlib.Path(ROOT, pkg).rglob("*.py"):
            rel = f.relative_to(ROOT).with_suffix("")
            parts = list(rel.parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join(parts)] = f
    return out


def _imported(name, f, tree):
    """(module imported, line, local) for every import of a project module in file f."""
    pkg = name if f.name == "__init__.py" else name.rpartition(".")[0]
    out = []
    funcs = [n for n in ast.walk(tree) if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef))]
    local = {id(n) for fn in funcs for n in ast.walk(fn) if isinstance(n, (ast.Import, ast.ImportFrom))}
    for n in ast.walk(tree):
        mods = []
        if isinstance(n, ast.Import):
            mods = [a.name for a in n.names]
        elif isinstance(n, ast.ImportFrom):
            base = n.module or ""
            if n.level:
                up = pkg.split(".")[:len(pkg.split(".")) - (n.level - 1)]
                base = ".".join(up + ([base] if base else []))
            mods = [base] + [f"{base}.{a.name}" for a in n.names]
        for m in mods:
            if m.split(".")[0] in ("fc", "sitl", "gcs"):
                out.append((m, n.lineno, id(n) in local))
    return out


def _graph():
    mods = _modules()
    g = {}
    for name, f in mods.items():
        tree = ast.parse(f.read_text())
        g[name] = {m for m, _, _ in _imported(name, f, tree) if m in mods and m != name}
    return g, mods


def test_gcs_imports_run_one_way_down_its_layers():
    g, mods = _graph()
    bad = []
    for name, deps in g.items():
        if not name.startswith("gcs"):
            continue
        layer = LAYERS[name.split(".")[1] if name.count(".") else "__init__"]
        for d in deps:
            if d.startswith("gcs.") and d.count("."):
                if LAYERS[d.split(".")[1]] > layer:
                    bad.append(f"{name} -> {d}")
    assert not bad, bad


def test_no_import_circle_anywhere():
    g, _ = _graph()
    seen, stack, circles = {}, [], []

    def visit(n):
        seen[n] = 1
        stack.append(n)
        for d in sorted(g.get(n, ())):
            if seen.get(d) == 1:
                circles.append(stack[stack.index(d):] + [d])
            elif d not in seen:
                visit(d)
        stack.pop()
        seen[n] = 2
    for n in sorted(g):
        if n not in seen:
            visit(n)
    # a package's __init__ importing its own modules is not a circle of design
    circles = [c for c in circles if not all(x == c[0] or x.startswith(c[0] + ".") for x in c)]
    assert not circles, circles[:5]


def test_gcs_imports_at_the_top_of_each_module():
    mods = _modules()
    bad = []
    for name, f in mods.items():
        if not name.startswith("gcs"):
            continue
        tree = ast.parse(f.read_text())
        for n in ast.walk(tree):
            if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef)):
                for m in ast.walk(n):
                    if isinstance(m, (ast.Import, ast.ImportFrom)):
                        what = [a.name for a in m.names] if isinstance(m, ast.Import) else [m.module or ""]
                        if not all(w.startswith(LOCAL_OK) for w in what):
                            bad.append(f"{f.relative_to(ROOT)}:{m.lineno} {what}")
    assert not bad, bad


def test_no_module_over_400_lines_no_class_over_300():
    big = []
    for pkg in ("fc", "sitl", "gcs"):
        for f in pathlib.Path(ROOT, pkg).rglob("*.py"):
            text = f.read_text()
            if len(text.splitlines()) > 400:
                big.append(f"{f.relative_to(ROOT)}: {len(text.splitlines())} lines")
            for n in ast.walk(ast.parse(text)):
                if isinstance(n, ast.ClassDef) and n.end_lineno - n.lineno + 1 > 300:
                    big.append(f"{f.relative_to(ROOT)}: class {n.name} {n.end_lineno - n.lineno + 1} lines")
    assert not big, big


def _calls(name):
    """Where fc/, sitl/ and gcs/ call the function `name`: (file, the function the call is in)."""
    out = []
    for pkg in ("fc", "sitl", "gcs"):
        for f in sorted(pathlib.Path(ROOT, pkg).rglob("*.py")):
            tree = ast.parse(f.read_text())
            for fn in ast.walk(tree):
                if isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
                    for n in ast.walk(fn):
                        if (isinstance(n, ast.Call) and getattr(n.func, "id", getattr(n.func, "attr", None)) == name):
                            out.append((str(f.relative_to(ROOT)), fn.name))
    return sorted(set(out))


def test_the_closed_loop_step_is_written_once():
    """The FC's step and the simulator's step have one body each, called by the drivers, not
    copied into them: the law from fc_step (and the FlightController's direct update), the
    vehicle's step from sim_step alone; sim_step from the lockstep's exchange, the Simulator's
    per-call wrapper and the in-process loop; fc_step from the FC's exchange, its Python path
    and the in-process loop."""
    assert _calls("control_step") == [("fc/control.py", "fc_step"), ("fc/control.py", "update_flat")]
    assert _calls("sim_apply") == _calls("sim_apply_rotors") == [("sitl/simulator.py", "sim_step")]
    assert _calls("sim_step") == [("gcs/runs/inprocess.py", "run_loop"), ("sitl/simulator.py", "_step"),
                                  ("sitl/simulator.py", "sim_exchange")]
    assert _calls("fc_step") == [("fc/control.py", "on_clock"), ("fc/exchange.py", "fc_exchange"),
                                 ("gcs/runs/inprocess.py", "run_loop")]


def test_the_readme_reads_in_five_minutes():
    """At most 120 lines, no table cell over 40 words; the detail lives in docs/."""
    text = pathlib.Path(ROOT, "README.md").read_text()
    assert len(text.splitlines()) <= 120
    for line in text.splitlines():
        if line.startswith("|"):
            for cell in line.strip("|").split("|"):
                assert len(cell.split()) <= 40, cell
    for doc in ("USAGE", "RESULTS", "PROTOCOL", "SPEED", "ARCHITECTURE"):
        assert f"(docs/{doc}.md)" in text and pathlib.Path(ROOT, "docs", f"{doc}.md").exists(), doc
