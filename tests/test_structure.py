"""The house keeps its shape: the README's parameter table is the declarations, sitl knows only
what it shares with fc, and the kernel cache follows every kernel source."""
import ast
import pathlib
import subprocess
import sys

from e2e_helpers import ROOT, env


def test_the_documented_parameter_table_is_the_declarations():
    from fc.params import markdown
    readme = pathlib.Path(ROOT, "docs", "PROTOCOL.md").read_text()
    start = readme.index("| Name | Type | Default | Range | Unit | Meaning |")
    end = readme.index("\n\n", start)
    assert readme[start:end + 1] == markdown(), "docs/PROTOCOL.md's table out of date: python -m fc.params prints it"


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
