"""`make demo`: the whole system on one machine in separate processes (edge.rig.demo.run says which and how).

    from edge.rig.demo import DemoConfig, run
    result = run(DemoConfig(out=Path("runs/demo")))      # result.ok, result.reason, result.wall_s
"""

from edge.rig.demo.config import DemoConfig, ScriptConfig
from edge.rig.demo.run import DemoResult, run

__all__ = ["DemoConfig", "DemoResult", "ScriptConfig", "run"]
