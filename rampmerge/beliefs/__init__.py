"""The belief seam, a leaf layer: what a vehicle knows of the others when it controls itself.

Everything here is plain Python and numpy. It imports nothing of ``sim/``, ``v2x/``, ``rl/``, libsumo or
torch, so that controllers (``control/``) can depend on it without pulling in the simulation. The pieces:

- :mod:`rampmerge.beliefs.state`: a vehicle's ground-truth state, one belief, a belief set;
- :mod:`rampmerge.beliefs.samples`: control-instant samples (AoI, position error) for AOR/PEOR;
- :mod:`rampmerge.beliefs.provider`: the provider interface and the registry of providers by name;
- :mod:`rampmerge.beliefs.perfect`: ground truth (age 0) and the shifted sensitivity probe;
- :mod:`rampmerge.beliefs.radar`: the on-board radar fallback, a wrapper around any provider.

The V2X provider lives above the radio layer (:mod:`rampmerge.sim.v2x_beliefs`) and is registered here by a
lazily imported ``"module:function"`` string.
"""
