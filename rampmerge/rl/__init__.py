"""PPO training of the merge controller on TorchRL: the only package that imports torch, torchrl and tensordict.

Modules: :mod:`.distributions` (the scaled Beta policy distribution), :mod:`.models` (actor and critic),
:mod:`.advantage` (slot flattening and GAE), :mod:`.ppo` (config, rollout, advantage, loss, update, the loop),
:mod:`.ppo_io` (checkpoints, progress.csv, TensorBoard), :mod:`.export` (actor -> ``.npz``), :mod:`.torchrl_env`
(the merge task as a TorchRL ``EnvBase``), :mod:`.train_sumo` (``rampmerge train``), :mod:`.policy_shape` (the
actor's shape from the scenario). The environments PPO drives are torch-free and live in :mod:`rampmerge.envs`.
Nothing here changes torch settings at import but :mod:`.train_sumo` (the training entry point), which pins
torch's CPU kernels before torch loads (:mod:`.cpu_kernels`); the caller decides ``torch.set_num_threads``.
"""
