"""gesturelink edge: everything that runs on the plant floor. Never imports torch."""

__version__ = "0.1.0"
