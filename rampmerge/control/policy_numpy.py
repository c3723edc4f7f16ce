"""Evaluate an exported actor (``.npz`` from :mod:`rampmerge.rl.export`) with numpy only: no torch at run time.

The network is Linear -> tanh -> ... -> Linear (2 d outputs for d action entries); concentrations
c = softplus(out) + 1 with concentration1 = c[:d], concentration0 = c[d:]. The deterministic action is the
Beta mean c1 / (c1 + c0) scaled to [low, high]; :meth:`NumpyPolicy.sample` draws from the Betas with a
caller-owned generator (unit samples clipped to [1e-6, 1 - 1e-6] as in training).

A file carries everything needed to run it:

* format 3: ``action_mode`` ("full": (a, delta), d = 2; "lateral_only": delta, d = 1, the longitudinal command
  is SUMO's CACC), ``observation_set`` ("paper" or "extended") and every divisor of the observation
  (``observation_*``: :class:`rampmerge.control.mdp.ObservationSpec`), and the steering-rate limit it was
  trained under (``steer_rate_limit_deg_per_s``, 0 = none; a run whose config sets no limit applies it to the
  policy's vehicles), besides the weights and bounds;
* format 2 adds only ``observation_gap_scale_m`` to format 1; both are full-action, paper-observation
  policies trained on the paper's ramp (x / 175 m, y / 3.75 m, v / 25, Phi / 15 degrees, dv / 10), with a dx
  divisor of 100 m in format 1. They load with exactly those values.
"""

from __future__ import annotations

import zipfile
import zlib
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rampmerge import detmath
from rampmerge.control.mdp import SPEC_FIELDS, ObservationSpec, observation_sets
from rampmerge.errors import ConfigError

FORMAT_VERSION = 3
LEGACY_GAP_SCALE_M = 100.0
"""The dx divisor of format-1 files."""
ACTION_MODES: tuple[str, ...] = ("full", "lateral_only")
"""``full``: (a, delta); ``lateral_only``: delta alone (a is SUMO's CACC answer)."""
ACTION_DIMS = {"full": 2, "lateral_only": 1}
N_OUTPUTS = 4
"""Outputs of the last layer of a full-action actor: (concentration1, concentration0) x (a, delta)."""


def spec_arrays(spec: ObservationSpec) -> dict[str, np.ndarray]:
    """The arrays a format-3 file records of the observation: ``observation_set``, then every divisor as
    ``observation_<name>`` (:data:`~rampmerge.control.mdp.SPEC_FIELDS`, in :class:`ObservationSpec`'s order)."""
    arrays = {f"observation_{name}": np.array(float(getattr(spec, name))) for name in SPEC_FIELDS}
    return {"observation_set": np.array(spec.observation_set), **arrays}


MAX_LAYERS = 64
EXPORTED = "a .npz policy exported by rampmerge (rampmerge export, or the policy.npz of rampmerge train)"
"""What :meth:`NumpyPolicy.load` accepts, as its errors say it."""
_EPS = 1e-6
_READ_ERRORS = (OSError, ValueError, EOFError, RuntimeError, zipfile.BadZipFile, zlib.error)
"""What numpy and zipfile raise on a file that is not an intact .npz (text, truncated, corrupted, pickled)."""


@dataclass(frozen=True)
class NumpyPolicy:
    """Weights and action bounds of an exported actor."""

    weights: tuple[NDArray[np.float64], ...]
    biases: tuple[NDArray[np.float64], ...]
    action_low: NDArray[np.float64]
    action_high: NDArray[np.float64]
    observation: ObservationSpec = field(default_factory=ObservationSpec)
    """The observation this actor expects (set and every divisor)."""
    action_mode: str = "full"
    """"full" ((a, delta)) or "lateral_only" (delta; the caller takes a from CACC)."""
    format_version: int = FORMAT_VERSION
    steer_rate_limit_deg_per_s: float = 0.0
    """The steering-rate limit the actor was trained under (deg/s; 0 = none, every file before format 3)."""

    @property
    def observation_gap_scale_m(self) -> float:
        """dx divisor of the observation this actor expects (m)."""
        return self.observation.gap_scale_m

    @property
    def lateral_only(self) -> bool:
        return self.action_mode == "lateral_only"

    @property
    def obs_dim(self) -> int:
        return int(self.weights[0].shape[1])

    @classmethod
    def load(
        cls, path: str | Path, obs_dim: int | None = -1, field: str = "merge.policy", accepted: str = EXPORTED
    ) -> NumpyPolicy:
        """Read and check an exported actor: every array present, numeric, finite and of the shape the
        network it describes needs (``W0`` takes ``obs_dim`` inputs, by default -1 the width of the file's own
        observation set, unchecked if None; each layer takes the previous one's outputs, the last gives two
        per action entry), so a bad file fails here, naming ``field``, and never at the first action.

        ``accepted``: what the caller takes, for the errors of a file that is missing or no intact ``.npz`` (a
        command that also takes a training checkpoint says so). Anything else numpy or zipfile raises on foreign,
        truncated or corrupted bytes is that one-line :class:`ConfigError` too (tests fuzz it)."""
        p = Path(path)
        if not p.is_file():
            raise ConfigError(field, str(p), f"{accepted} (no such file)")
        try:
            data = np.load(p, allow_pickle=False)
        except _READ_ERRORS as exc:
            raise ConfigError(field, str(p), f"{accepted} ({_reason(exc)})") from None
        if not isinstance(data, Mapping):  # np.load gives an ndarray for a single .npy
            raise ConfigError(field, str(p), f"{accepted} (this is one .npy array, not a .npz archive)")
        with data:
            try:
                arrays = {name: data[name] for name in data.files}
            except _READ_ERRORS as exc:
                raise ConfigError(field, str(p), f"{accepted} ({_reason(exc)})") from None
        return cls.from_arrays(arrays, obs_dim, lambda allowed: ConfigError(field, str(p), allowed))

    @classmethod
    def from_arrays(
        cls,
        arrays: Mapping[str, np.ndarray],
        obs_dim: int | None = -1,
        error: Callable[[str], ConfigError] | None = None,
    ) -> NumpyPolicy:
        """Check the arrays of an exported actor and build it; ``error(allowed)`` makes the exception."""
        if error is None:

            def error(allowed: str) -> ConfigError:
                return ConfigError("policy", "arrays", allowed)

        def get(name: str, kinds: str, ndim: int) -> np.ndarray:
            if name not in arrays:
                raise error(f"a .npz with the array {name!r} (it has {', '.join(sorted(arrays)) or 'none'})")
            a = np.asarray(arrays[name])
            if a.dtype.kind not in kinds or a.ndim != ndim:
                what = "an integer" if kinds == "iu" else "a float"
                raise error(f"{name} as {what} array of {ndim} dimensions (file: {a.dtype} of shape {a.shape})")
            if a.dtype.kind == "f" and not np.all(np.isfinite(a)):
                raise error(f"finite values in {name}")
            return a

        def text(name: str, allowed: tuple[str, ...]) -> str:
            if name not in arrays:
                raise error(f"a .npz with the array {name!r} (format 3 records it)")
            value = str(np.asarray(arrays[name]))
            if np.asarray(arrays[name]).dtype.kind != "U" or value not in allowed:
                raise error(f"{name} {' or '.join(allowed)} (file has {value!r})")
            return value

        version = int(get("format_version", "iu", 0))
        if version not in (1, 2, FORMAT_VERSION):
            raise error(f"format_version 1, 2 or {FORMAT_VERSION} (file has {version})")
        if version >= 3:
            action_mode = text("action_mode", ACTION_MODES)
            values = {}
            for name in SPEC_FIELDS:
                values[name] = float(get(f"observation_{name}", "f", 0))
                if not values[name] > 0:
                    raise error(f"observation_{name} > 0 (file has {values[name]})")
            spec = ObservationSpec(observation_set=text("observation_set", observation_sets()), **values)
            rate_limit = float(get("steer_rate_limit_deg_per_s", "f", 0))
            if not rate_limit >= 0:
                raise error(f"steer_rate_limit_deg_per_s >= 0 (file has {rate_limit})")
        else:  # the values every format-1/2 policy was trained with (the paper's ramp, full action)
            action_mode = "full"
            gap_scale = LEGACY_GAP_SCALE_M
            if version == 2:
                gap_scale = float(get("observation_gap_scale_m", "f", 0))
                if not gap_scale > 0:
                    raise error(f"observation_gap_scale_m > 0 (file has {gap_scale})")
            spec = ObservationSpec(gap_scale_m=gap_scale)
            rate_limit = 0.0
        if obs_dim == -1:
            obs_dim = spec.dim
        d = ACTION_DIMS[action_mode]
        n = int(get("n_layers", "iu", 0))
        if not 1 <= n <= MAX_LAYERS:
            raise error(f"n_layers 1 .. {MAX_LAYERS} (file has {n})")
        extra = {k for k in arrays if k[:1] in "Wb" and k[1:].isdigit()} - {f"{c}{i}" for c in "Wb" for i in range(n)}
        if extra:
            raise error(f"the layers W0..W{n - 1}, b0..b{n - 1} of n_layers = {n} (file also has {sorted(extra)})")
        weights, biases = [], []
        inputs = obs_dim
        for i in range(n):
            w, b = get(f"W{i}", "f", 2), get(f"b{i}", "f", 1)
            outputs = 2 * d if i == n - 1 else max(w.shape[0], 1)
            want = (outputs, w.shape[1] if inputs is None else inputs)
            if w.shape != want:
                raise error(f"W{i} of shape {want} ([outputs, inputs]) (file: {w.shape})")
            if b.shape != (outputs,):
                raise error(f"b{i} of shape {(outputs,)} (file: {b.shape})")
            weights.append(w.astype(np.float64))
            biases.append(b.astype(np.float64))
            inputs = outputs
        low, high = get("action_low", "f", 1), get("action_high", "f", 1)
        if low.shape != (d,) or high.shape != (d,) or not np.all(low < high):
            raise error(f"action_low < action_high, {d} values each (file: {low.tolist()}, {high.tolist()})")
        if "activation" in arrays and str(np.asarray(arrays["activation"])) != "tanh":
            raise error(f"activation 'tanh' (file has {np.asarray(arrays['activation'])!s})")
        return cls(
            tuple(weights),
            tuple(biases),
            low.astype(np.float64),
            high.astype(np.float64),
            spec,
            action_mode,
            version,
            rate_limit,
        )

    def concentrations(self, obs: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(concentration1, concentration0), each [..., d], for observations [..., obs_dim]."""
        h = np.asarray(obs, dtype=np.float64)
        last = len(self.weights) - 1
        for i, (w, b) in enumerate(zip(self.weights, self.biases, strict=True)):
            h = detmath.dense(h, w) + b  # fixed summation order, no BLAS (its kernels differ by CPU)
            if i < last:
                h = detmath.tanh(h)
        c = detmath.softplus(h) + 1.0  # overflow-safe
        d = self.action_low.shape[0]
        return c[..., :d], c[..., d:]

    def act(self, obs: ArrayLike) -> NDArray[np.float64]:
        """Deterministic actions [..., d] ((a m/s^2, delta rad), or (delta,) lateral-only): the scaled Beta means."""
        c1, c0 = self.concentrations(obs)
        return self.action_low + (self.action_high - self.action_low) * (c1 / (c1 + c0))

    def sample(self, obs: ArrayLike, rng: np.random.Generator) -> NDArray[np.float64]:
        """Stochastic actions [..., d] drawn with ``rng``."""
        c1, c0 = self.concentrations(obs)
        unit = np.clip(rng.beta(c1, c0), _EPS, 1.0 - _EPS)
        return self.action_low + (self.action_high - self.action_low) * unit


def _reason(exc: BaseException) -> str:
    """One line for an exception from reading a file (numpy's messages can span lines)."""
    text = " ".join(str(exc).split()) or type(exc).__name__
    if "pickled" in text:  # numpy's guess for any file that is neither .npy nor zip (text files included)
        return "it is not a .npz archive"
    if "allow_pickle" in text:  # an object array inside an archive: never unpickled
        return "it holds Python objects, which are never loaded: only numeric and text arrays"
    if isinstance(exc, (zipfile.BadZipFile, zlib.error, EOFError)):
        text = f"a truncated or damaged archive: {text}"
    return text if len(text) <= 120 else text[:117] + "..."
