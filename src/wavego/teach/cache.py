"""`RouteCache`: routes made on demand, once, and kept on disk.

Routes are part of the episode data but not of the episode files: an episodes file written
before route memory, or a suite drawn with a seed never used before, must work in the route
setting. So a route is recorded when it is missing, deterministically from the episode
(`wavego.teach.record`), and cached under a key that names everything its content depends
on: the sha256 of the episode's static fields (canonical JSON), the `RouteConfig`, the
simulator configuration and `FORMAT_VERSION`. A changed config is a new key, never a stale
hit.

On disk, per key: ``<key>.safetensors`` (the arrays; safetensors, not ``.npz``, because the
package never reads a format that can unpickle — tests/faults/test_safe_loading.py) and
``<key>.json`` (format, key, episode id, the arrays' sha256, the recording stats), each
written atomically (`wavego._atomic`), the JSON last: it is the commit record, so a crash
between the two leaves a miss, not a torn route. A sidecar or array file that does not match
(unreadable, wrong format or key, hash mismatch, arrays that do not validate) is reported
with a `RouteCacheWarning` and re-recorded.
"""

from __future__ import annotations

import hashlib
import json
import warnings
from pathlib import Path
from typing import Any

from safetensors.numpy import load as st_load
from safetensors.numpy import save as st_save

from wavego import paths
from wavego._atomic import sha256_file, write_bytes, write_json
from wavego.route.memory import DEFAULT_ROUTE, FORMAT_VERSION, Route, RouteConfig, RouteStats
from wavego.sim.config import SimConfig
from wavego.sim.episodes import EpisodeSpec
from wavego.teach.record import canonical_json, record_route, route_basis

DEFAULT_FOLDER = Path(paths.ROUTES)  # under the working directory (git-ignored)
_ARRAYS = ("rgb", "depth", "poses", "true_poses", "modes")


class RouteCacheWarning(UserWarning):
    """A cached route could not be used and is recorded again (the message says why)."""


def route_key(episode: EpisodeSpec, config: RouteConfig = DEFAULT_ROUTE,
              sim_config: SimConfig | None = None) -> str:
    """The cache key: sha256 over format, episode basis, route config and sim config."""
    sim = sim_config or SimConfig()
    body = {"format": FORMAT_VERSION, "episode": route_basis(episode),
            "route": config.to_dict(),
            # the dataclass repr names every field and value, nested configs included
            "sim": hashlib.sha256(repr(sim).encode()).hexdigest()}
    return hashlib.sha256(canonical_json(body).encode()).hexdigest()


class _Unusable(Exception):
    """A cache entry that exists but cannot be used (the message says why)."""


class RouteCache:
    """Load-or-record routes in ``folder`` (created on first write)."""

    def __init__(self, folder: str | Path = DEFAULT_FOLDER,
                 config: RouteConfig = DEFAULT_ROUTE, sim_config: SimConfig | None = None) -> None:
        self.folder = Path(folder)
        self.config = config
        self.sim_config = sim_config
        self.hits = 0
        self.recorded = 0

    def key(self, episode: EpisodeSpec) -> str:
        return route_key(episode, self.config, self.sim_config)

    def paths(self, key: str) -> tuple[Path, Path]:
        """(arrays, sidecar) of ``key``."""
        return self.folder / f"{key}.safetensors", self.folder / f"{key}.json"

    def get(self, episode: EpisodeSpec) -> Route:
        """The cached route of ``episode``, recorded and stored first when missing or bad;
        raises `RouteRecordingFailed` when it cannot be recorded."""
        key = self.key(episode)
        route = self.load(episode, key)
        if route is not None:
            self.hits += 1
            return route
        route = record_route(episode, self.config, self.sim_config)
        self.store(key, route)
        self.recorded += 1
        return route

    def load(self, episode: EpisodeSpec, key: str | None = None) -> Route | None:
        """The cached route, or None when there is none (or it was unusable: warned)."""
        key = key or self.key(episode)
        arrays, side = self.paths(key)
        if not side.exists():
            return None
        try:
            return _read(arrays, side, key, episode.id)
        except _Unusable as err:
            warnings.warn(f"route cache {side.name}: {err}; recording it again",
                          RouteCacheWarning, stacklevel=2)
            return None

    def store(self, key: str, route: Route) -> None:
        self.folder.mkdir(parents=True, exist_ok=True)
        arrays, side = self.paths(key)
        write_bytes(arrays, st_save({k: v.copy() for k, v in route.arrays().items()}))
        write_json(side, {"format": FORMAT_VERSION, "key": key, "episode_id": route.episode_id,
                          "nodes": route.n, "length": route.length,
                          "arrays_sha256": sha256_file(arrays), "config": self.config.to_dict(),
                          "stats": route.stats.to_dict()}, indent=1)


def _read(arrays: Path, side: Path, key: str, episode_id: str) -> Route:
    try:
        meta: Any = json.loads(side.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise _Unusable(f"sidecar unreadable ({err})") from None
    if not isinstance(meta, dict):
        raise _Unusable("sidecar is not a JSON object")
    if meta.get("format") != FORMAT_VERSION or meta.get("key") != key:
        raise _Unusable(f"format/key {meta.get('format')!r}/{str(meta.get('key'))[:12]!r} "
                        f"!= {FORMAT_VERSION}/{key[:12]}")
    if not arrays.exists():
        raise _Unusable(f"{arrays.name} is missing")
    if sha256_file(arrays) != meta.get("arrays_sha256"):
        raise _Unusable(f"{arrays.name} does not match its recorded sha256 (partial or altered)")
    try:
        loaded = st_load(arrays.read_bytes())
        stats = RouteStats.from_dict(meta.get("stats"))
        return Route.from_arrays(episode_id, {name: loaded[name] for name in _ARRAYS}, stats)
    except Exception as err:  # safetensors raises its own types; InvalidValue from validation
        raise _Unusable(f"arrays unreadable ({type(err).__name__}: {err})") from None
