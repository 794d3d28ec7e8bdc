"""A module of fbwhq as it was at a git revision, loaded beside this tree's, for the benchmarks that time the
old code against the new in one process.

    from _revision import module_at
    old = module_at("0b668c0", "src/fbwhq/plots.py", "fbwhq._plots_before")

(Run the benchmarks as ``python benchmarks/bench_*.py``: their folder is then on ``sys.path``.)
"""

from __future__ import annotations

import importlib.util
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def module_at(rev: str, path: str, name: str):
    """The file ``path`` (relative to the repository) at revision ``rev``, executed as the module ``name``
    (registered in ``sys.modules``; a name inside the ``fbwhq`` package, e.g. ``fbwhq._plots_before``, lets
    its relative imports resolve to this tree's modules). Raises ``subprocess.CalledProcessError`` when git
    does not know ``rev:path``."""
    import fbwhq  # noqa: F401  (the parent package of ``name``)

    src = subprocess.run(["git", "-C", str(ROOT), "show", f"{rev}:{path}"], check=True,
                         capture_output=True, text=True).stdout
    file = Path(tempfile.mkdtemp(prefix="fbwhq-rev-")) / Path(path).name
    file.write_text(src, encoding="utf-8")
    spec = importlib.util.spec_from_file_location(name, file)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    return mod
