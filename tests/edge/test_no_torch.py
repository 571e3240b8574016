"""`edge` runs on the plant floor with `pip install gesturelink`: no module of it may import torch."""

import subprocess
import sys

CODE = """
import importlib, pkgutil, sys
import edge
for m in pkgutil.walk_packages(edge.__path__, "edge."):
    importlib.import_module(m.name)
bad = sorted(k for k in sys.modules if k.split(".")[0] in ("torch", "onnx", "onnxscript"))
print(",".join(bad))
"""


def test_no_edge_module_imports_torch_or_onnx():
    r = subprocess.run([sys.executable, "-c", CODE], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == ""
