"""vfc-hil: velocity field control of robot manipulators (Moreno & Kelly 2002), in the loop."""

__version__ = "0.1.0"
