"""The cobot cell: the Robot Protocol (robot.py) and its pybullet implementation (sim.py: scene, arm, motion, skills,
record). The controller only ever sees the Protocol."""
