"""rampmerge: on-ramp merging of automated vehicles over C-V2X Mode 4, on SUMO."""

__version__ = "0.1.0"
