"""Studies: experiments on the scripted scenarios that are not SUMO episodes, as sweep runners.

Why a package of its own: ``v2x/`` is the radio layer (MAC, channel, sidelink engine, metrics) and stays a
library that knows nothing of experiments or sweeps; ``sim/`` is the SUMO episode. A study composes layers
(a scripted scenario, the sidelink engine, the metrics) into one run and returns its summary row. Dependencies
point one way: sweep -> studies -> v2x.
"""
