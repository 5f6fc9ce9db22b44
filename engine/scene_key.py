"""What an accelerator was built for: the volume, the transfer function, the mode and the brick size.

A BrickSet made by `Volume.classify` or `build_lbvh` carries a SceneKey; a Tree or a
BrickSequence over that BrickSet inherits it, so the baselines' trees (imported over the
BrickSet they classified) are bound the same way. `render` calls `check_scene` and refuses
an accelerator bound to another Volume object, another transfer function (table or domain)
or another brick size with a SceneMismatchError. An accelerator over a BrickSet built by
hand (no key) is unbound: only its brick grid is checked.
"""

from __future__ import annotations

import hashlib
import itertools
import os
from dataclasses import dataclass

import numpy as np

_VOLUME_TOKENS = itertools.count(1)


class SceneMismatchError(ValueError):
    """An accelerator used with a volume or transfer function it was not built for."""


def new_volume_token() -> str:
    """A token unique to one Volume object in this process (process id and a counter)."""
    return f"{os.getpid()}-{next(_VOLUME_TOKENS)}"


def tf_fingerprint(tf) -> str:
    """Digest of a transfer function as the engine sees it: float32 table and float32 domain."""
    digest = hashlib.blake2b(digest_size=16)
    digest.update(np.ascontiguousarray(tf.table, dtype=np.float32).tobytes())
    digest.update(np.asarray(tf.domain, dtype=np.float32).tobytes())
    return digest.hexdigest()


@dataclass(frozen=True)
class SceneKey:
    """The scene an accelerator belongs to: Volume token, transfer-function digest, mode, brick size."""

    volume: str
    tf: str
    mode: str | None
    brick_size: int

    @classmethod
    def of(cls, volume, tf, mode: str | None) -> SceneKey:
        """The key of (volume, tf, mode) now."""
        return cls(volume.token, tf_fingerprint(tf), mode, int(volume.brick_size))


def check_scene(key: SceneKey | None, volume, tf, what: str = "accelerator") -> None:
    """Raises SceneMismatchError unless `key` (None: unbound, accepted) matches `volume` and `tf`."""
    if key is None:
        return
    if key.volume != volume.token:
        raise SceneMismatchError(
            f"{what} was built for another Volume (token {key.volume}, this one is "
            f"{volume.token}); rebuild it for this volume"
        )
    if key.brick_size != volume.brick_size:
        raise SceneMismatchError(
            f"{what} was built with brick size {key.brick_size}, the volume has {volume.brick_size}"
        )
    if key.tf != tf_fingerprint(tf):
        raise SceneMismatchError(
            f"{what} was built under another transfer function (table or domain differs); "
            f"rebuild it with this one (mode {key.mode!r})"
        )
