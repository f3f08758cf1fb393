"""The gallery ``examples/``: every script runs from the repository and writes its figure.

Running them all takes a few minutes on a shared machine, so that test is ``slow``; the layout
check (one lesson, one figure per script) is quick.
"""
import ast
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
EXAMPLES = sorted((REPO / "examples").glob("plot_*.py"))
#: Wall-clock limit of one example in this test (the examples take 10–20 s on an idle machine; the
#: limit leaves room for numba's first compilation and a busy machine).
TIMEOUT_S = 300


def test_gallery_layout():
    assert 6 <= len(EXAMPLES) <= 8, [p.name for p in EXAMPLES]
    assert (REPO / "examples" / "README.rst").is_file()  # the gallery's header (sphinx-gallery)
    for path in EXAMPLES:
        text = path.read_text()
        doc = ast.get_docstring(ast.parse(text))
        assert doc, path.name
        title, underline = doc.splitlines()[:2]
        assert set(underline) == {"="} and len(underline) >= len(title), path.name  # an reST title
        assert text.count(".savefig(") == 1 and f'"{path.stem}.png"' in text, path.name  # one figure


@pytest.mark.slow
@pytest.mark.parametrize("path", EXAMPLES, ids=[p.stem for p in EXAMPLES])
def test_example_runs(path, tmp_path):
    env = dict(os.environ, MPLBACKEND="Agg", VVSTEER_EXAMPLES_OUT=str(tmp_path),
               PYTHONPATH=os.pathsep.join([str(REPO)] + [p for p in [os.environ.get("PYTHONPATH")] if p]))
    start = time.perf_counter()
    proc = subprocess.run([sys.executable, str(path)], cwd=tmp_path, env=env, capture_output=True, text=True,
                          timeout=TIMEOUT_S)
    elapsed = time.perf_counter() - start
    assert proc.returncode == 0, proc.stderr[-3000:]
    figure = tmp_path / f"{path.stem}.png"
    assert figure.is_file() and figure.stat().st_size > 10_000, sorted(p.name for p in tmp_path.iterdir())
    print(f"{path.name}: {elapsed:.1f} s")
