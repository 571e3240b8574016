"""The shipped models say nothing about the machine that built them: no absolute path anywhere in the files, no node
stack traces or metadata; their own contract (metadata key `gesturelink`) is there."""

import re
from pathlib import Path

import onnx
import pytest

from edge.model import METADATA_KEY, SHIPPED_MODELS

# An absolute path: a source file (/any/where/x.py) or anything under the usual roots. (A Windows drive pattern
# is left out: two bytes of weights look like "d:/" too often.) The files before stripping matched 843 times.
ABSOLUTE = re.compile(rb"(?<![A-Za-z0-9_.:])/(?:[A-Za-z0-9_.-]+/)+[A-Za-z0-9_.-]+\.py"
                      rb"|/(?:work|home|root|tmp|usr|opt|Users|private|var|site-packages)/")
MODELS = sorted(Path(SHIPPED_MODELS).glob("*.onnx"))


def test_the_default_and_the_stream_models_ship():
    from edge.model import OnnxModel

    assert [p.name for p in MODELS] == ["gesture.int8.onnx", "gesture.onnx", "gesture.stream.int8.onnx",
                                        "gesture.stream.onnx"]
    c = {p.name: OnnxModel(p).contract for p in MODELS}
    assert [c[n].kind for n in ("gesture.int8.onnx", "gesture.onnx")] == ["window", "window"]  # the default
    assert [c[n].kind for n in ("gesture.stream.int8.onnx", "gesture.stream.onnx")] == ["stream", "stream"]
    assert c["gesture.stream.int8.onnx"].stride == 1 and c["gesture.stream.int8.onnx"].window % 1 == 0
    assert {r["model"] for r in c["gesture.stream.int8.onnx"].training["validation"]} == {"stream", "window"}


@pytest.mark.parametrize("path", MODELS, ids=lambda p: p.name)
def test_no_absolute_path_and_no_node_metadata(path):
    found = ABSOLUTE.findall(path.read_bytes())
    assert found == [], found[:5]
    m = onnx.load(str(path))
    assert sum(len(n.metadata_props) + bool(n.doc_string) for n in m.graph.node) == 0
    assert METADATA_KEY in {p.key for p in m.metadata_props}


@pytest.mark.parametrize("path", MODELS, ids=lambda p: p.name)
def test_no_subnormal_or_tiny_weight(path):
    """A weight decayed to 1e-40 is zero in effect but halves the speed on x86 (export.onnx_export.flush_tiny)."""
    import numpy as np

    from export.onnx_export import TINY_WEIGHT

    m = onnx.load(str(path))
    weights = [onnx.numpy_helper.to_array(t) for t in m.graph.initializer if t.data_type == onnx.TensorProto.FLOAT]
    assert sum(int(((w != 0) & (np.abs(w) < TINY_WEIGHT)).sum()) for w in weights) == 0
