"""Safe policy checkpoints: ``weights.safetensors`` + ``run.json`` in a run folder.

Nothing is ever unpickled: the weights are safetensors (a JSON header and raw tensor bytes) and all
other facts (architecture, hyperparameters, normalization, dataset id, training time, mimic
version) are plain JSON. Loading checks every piece and turns anything wrong into a
:class:`~mimic.errors.CheckpointError` that names the file and the reason.
"""

from __future__ import annotations

import json
import os
import struct
from pathlib import Path
from typing import cast

import torch
from safetensors import SafetensorError, safe_open
from safetensors.torch import save

from mimic.errors import CheckpointError, ConfigError
from mimic.features import FEATURES
from mimic.io_utils import atomic_path, write_json_atomic
from mimic.policies.normalization import Normalization
from mimic.policies.records import RunInfo
from mimic.policies.registry import PolicyNet, get_architecture

FORMAT = "mimic-policy"
FORMAT_VERSION = 1
WEIGHTS = "weights.safetensors"
RUN_JSON = "run.json"


def save_checkpoint(run_dir: str | os.PathLike[str], net: PolicyNet, info: RunInfo) -> None:
    """Write ``net``'s weights and ``info`` (the run.json content) into ``run_dir``, atomically."""
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    tensors = {k: v.detach().to("cpu").contiguous() for k, v in net.state_dict().items()}
    meta = {"format": FORMAT, "version": str(FORMAT_VERSION), "architecture": info["architecture"]}
    with atomic_path(run_dir / WEIGHTS) as tmp:
        tmp.write_bytes(_reproducible(save(tensors, metadata=meta)))
    write_json_atomic(run_dir / RUN_JSON, info)


def _reproducible(blob: bytes) -> bytes:
    """The same safetensors file with its header's metadata in sorted key order: safetensors
    writes the metadata map in a random order each run, so equal weights gave files with
    different hashes. Tensors and offsets are untouched (the header keeps its length)."""
    (n,) = struct.unpack("<Q", blob[:8])
    header = json.loads(blob[8 : 8 + n])
    meta = header.pop("__metadata__", None)
    ordered = ({"__metadata__": dict(sorted(meta.items()))} if meta is not None else {}) | header
    text = json.dumps(ordered, separators=(",", ":")).encode()
    text += b" " * (-len(text) % 8)
    return struct.pack("<Q", len(text)) + text + blob[8 + n :]


def read_run_info(run_dir: str | os.PathLike[str]) -> RunInfo:
    """The validated run.json of a run folder (CheckpointError if missing, corrupt or foreign)."""
    run_dir = Path(run_dir)
    if not run_dir.exists():
        raise CheckpointError(f"{run_dir}: no such run folder")
    if not run_dir.is_dir():
        raise CheckpointError(f"{run_dir}: a run is a folder (with run.json and {WEIGHTS})")
    path = run_dir / RUN_JSON
    if not path.is_file():
        raise CheckpointError(f"{run_dir}: not a mimic policy run (no {RUN_JSON})")
    try:
        info = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise CheckpointError(f"{path}: corrupt JSON ({exc})") from None
    if not isinstance(info, dict) or info.get("format") != FORMAT:
        got = info.get("format") if isinstance(info, dict) else type(info).__name__
        raise CheckpointError(f"{path}: not a mimic policy run (format {got!r})")
    if info.get("format_version") != FORMAT_VERSION:
        raise CheckpointError(
            f"{path}: checkpoint format version {info.get('format_version')!r} is not supported "
            f"(this mimic reads version {FORMAT_VERSION})"
        )
    for key in ("architecture", "hyperparameters", "normalization", "inputs"):
        if key not in info:
            raise CheckpointError(f"{path}: run.json lacks {key!r}")
    if list(info["inputs"]) != list(FEATURES):
        raise CheckpointError(f"{path}: feature columns {info['inputs']} differ from {FEATURES}")
    return cast(RunInfo, info)  # the keys every reader needs are checked above


def load_checkpoint(
    run_dir: str | os.PathLike[str], device: torch.device | str = "cpu"
) -> tuple[PolicyNet, RunInfo, Normalization]:
    """Rebuild the network of a run folder: ``(net in eval mode, run.json, normalization)``."""
    run_dir = Path(run_dir)
    info = read_run_info(run_dir)
    where = run_dir / RUN_JSON
    try:
        arch = get_architecture(str(info["architecture"]))
    except ConfigError as exc:
        raise CheckpointError(f"{where}: {exc}") from None
    try:
        norm = Normalization.from_dict(info["normalization"])
        hidden = int(info["hyperparameters"]["hidden"])
        settings = dict(info["hyperparameters"].get("arch") or {})
    except CheckpointError as exc:
        raise CheckpointError(f"{where}: {exc}") from None
    except (KeyError, TypeError, ValueError) as exc:
        raise CheckpointError(f"{where}: hyperparameters malformed ({exc!r})") from None
    tensors = _read_weights(run_dir / WEIGHTS, arch.name)
    try:
        net = arch.build(norm.n_inputs, hidden, settings)
    except ConfigError as exc:
        raise CheckpointError(f"{where}: {exc}") from None
    expected = net.state_dict()
    missing = sorted(set(expected) - set(tensors))
    unexpected = sorted(set(tensors) - set(expected))
    if missing or unexpected:
        raise CheckpointError(
            f"{run_dir / WEIGHTS}: tensors do not match a {arch.name} network "
            f"(missing {missing[:4]}, unexpected {unexpected[:4]})"
        )
    for key, value in tensors.items():
        if value.shape != expected[key].shape:
            raise CheckpointError(
                f"{run_dir / WEIGHTS}: tensor {key} has shape {tuple(value.shape)}, expected "
                f"{tuple(expected[key].shape)} for {arch.name} hidden={hidden}"
            )
        if not torch.isfinite(value).all():
            raise CheckpointError(f"{run_dir / WEIGHTS}: tensor {key} has NaN or infinite values")
    net.load_state_dict(tensors, strict=True)
    net.to(device).eval()
    return net, info, norm


def _read_weights(path: Path, architecture: str) -> dict[str, torch.Tensor]:
    if not path.is_file():
        raise CheckpointError(f"{path}: weights file is missing")
    try:
        with safe_open(str(path), framework="pt", device="cpu") as f:
            meta = f.metadata() or {}
            tensors = {k: f.get_tensor(k) for k in f.keys()}  # noqa: SIM118 (safe_open API)
    except (SafetensorError, OSError, ValueError, RuntimeError) as exc:
        raise CheckpointError(f"{path}: corrupt or not a safetensors file ({exc})") from None
    if meta.get("format") != FORMAT:
        raise CheckpointError(f"{path}: not mimic policy weights (format {meta.get('format')!r})")
    if meta.get("architecture") != architecture:
        raise CheckpointError(
            f"{path}: weights are for {meta.get('architecture')!r}, run.json says {architecture!r}"
        )
    return tensors
