"""The synthetic hand's calibration: stats.json measured on the SHREC'21 training set (calibrate), and the realism
report comparing real and synthetic (realism). Only these read the training data; edge.synth only reads stats.json."""
