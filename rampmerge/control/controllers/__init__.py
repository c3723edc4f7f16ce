"""The merge controllers, one module each; ``merge.controller`` picks one by name.

The names live in :mod:`rampmerge.control.controller_registry`. A controller is a callable
``(ego, believed) -> command`` (:mod:`.command`) built once per episode by its factory from a
:class:`~.command.ControllerContext`; the learned controller's actions pass through the shield ``merge.shield``
names (:mod:`.shields`). :class:`rampmerge.control.takeover.MergeControl` integrates the command on the bicycle
model.
"""
