"""`sbc --help` and `sbc CMD --help` load none of the heavy libraries (issue 17 item 6).

A fresh interpreter runs the group's help and every command's help, as the
`sbc` entry point does, and then lists which of the heavy modules are in
`sys.modules`. The time this saves is measured by
benchmarks/bench_startup.py; no timing is asserted here.
"""

from __future__ import annotations

import json
import subprocess
import sys

HEAVY = ("scipy", "pandas", "pybullet", "numba", "matplotlib", "numpy", "pyarrow", "mcap")
"""The test's list: the issue's five, and numpy, pyarrow and mcap, which --help needs as
little."""

_CHILD = """
import json, sys
from sbc_cli.cli import main
names = [[]] + [[name] for name in sorted(main.commands)]
for args in names:
    try:
        main([*args, "--help"], prog_name="sbc")
    except SystemExit as e:
        assert e.code == 0, (args, e.code)
print(json.dumps(sorted({m.split(".")[0] for m in sys.modules})))
"""


def test_help_imports_no_heavy_library():
    r = subprocess.run([sys.executable, "-c", _CHILD], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 0, r.stderr
    loaded = set(json.loads(r.stdout.strip().splitlines()[-1]))
    assert loaded & set(HEAVY) == set(), sorted(loaded & set(HEAVY))


def test_version_needs_no_heavy_library():
    code = ("import json, sys\nfrom sbc_cli.cli import main\ntry:\n    main(['--version'])\n"
            "except SystemExit:\n    pass\n"
            "print(json.dumps(sorted({m.split('.')[0] for m in sys.modules})))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith("sbc, version ")
    assert set(json.loads(r.stdout.splitlines()[-1])) & set(HEAVY) == set()
