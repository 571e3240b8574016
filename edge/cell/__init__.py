"""The cobot cell: the Robot Protocol (robot.py), its configuration (config.py: sim | mock), the one factory
(factory.py: open_robot), the pybullet implementation (sim.py: scene, arm, motion, skills, record) and the mock
(mock.py: no physics). The controller only ever sees the Protocol."""
