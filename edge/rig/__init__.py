"""The rig: what runs the product on one machine to show, soak, drill and measure it, and the synthetic hand's
calibration from SHREC'21. Never needed on an edge box (the `rig` extra: the cell and pictures); nothing in the
product imports it.

    harness     one local cell: processes started from spec objects, the bus recorded once
    demo        `make demo`          soak    `make soak`          bench   `make benchmark`
    drill       `gesturelink drill`  kpi     `gesturelink kpi`    synth   stats.json from the training set
"""
