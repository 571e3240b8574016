"""The cell controller: the command grammar (gate.py, grammar.py), the control loop over a Robot (loop.py), its Zenoh
service (service.py), offline replay (replay.py) and the keyboard baseline (keyboard.py)."""
