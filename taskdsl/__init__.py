"""taskdsl: prioritized inequality task hierarchies compiled to dependency-free C."""

__version__ = "0.1.0"
