"""PPO training of the merge controller on TorchRL: the only package that imports torch, torchrl and tensordict.

Modules: :mod:`.protocol` (the environment protocol the trainer drives, numpy only), :mod:`.kinematic_env`
(a SUMO-free test bed implementing it, numpy only), :mod:`.distributions` (the scaled Beta policy
distribution), :mod:`.models` (actor and critic), :mod:`.advantage` (slot flattening and GAE),
:mod:`.ppo` (hyperparameters, rollout, update, checkpoints), :mod:`.export` (actor -> ``.npz``).
Nothing here changes torch settings at import but :mod:`.train_sumo` (the training entry point), which pins
torch's CPU kernels before torch loads (:mod:`.cpu_kernels`); the caller decides ``torch.set_num_threads``.
"""
