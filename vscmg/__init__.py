"""vscmg: symbolic dynamics of a spacecraft with variable-speed control moment gyroscopes."""

__version__ = "0.1.0"
