"""`make demo`: the whole system on one machine in separate processes (edge.demo.run says which and how).

    from edge.demo import DemoConfig, run
    result = run(DemoConfig(out=Path("runs/demo")))      # result.ok, result.reason, result.wall_s
"""

from edge.demo.config import DemoConfig, ScriptConfig
from edge.demo.run import DemoResult, run

__all__ = ["DemoConfig", "DemoResult", "ScriptConfig", "run"]
