"""The simulator's known objects by name (no imports: the command line lists them
without loading the simulator)."""

OBJECTS = ("cup", "sphere", "cylinder", "torus", "panel")
# the camera distance (mm) of objects whose size needs another than the ring default
OBJECT_DISTANCE = {"panel": 2800.0}
