"""`ShardDataset`: a collection folder as `Batch` samples of eq:data-tuple.

All shards are loaded (each verified against the index's sha256; a mismatch is refused with an
error naming the shard) into flat numpy arrays kept in their stored dtypes (uint8 images,
float16 depth and LiDAR). Samples are anchors (episode, t) for every command step t of every
episode; a batch is built by fancy indexing only:

* history: observations t-h .. t, indices clamped at 0 (the first step repeats); the executed
  commands t-h .. t-1, with the robot's rest command (zero drive, start posture) before t = 0;
* targets: the expert's labels t .. t+H-1 and observations t+1 .. t+H; past the episode's end
  indices are clamped to its last step and ``valid`` is False there.

Stratification (`wavego.predictor.tags`): each anchor has a weight from the tag windows it lies
in. `sample` draws anchors with probability ∝ weight — train on it with an *unweighted* loss;
`iter_batches` visits anchors uniformly and carries ``Batch.weight`` for a weighted loss (or for
plain validation). `split_by_scene` holds out whole scenes for validation.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from wavego.errors import ConfigError
from wavego.predictor.batch import Batch
from wavego.predictor.encoding import FRAME_DTYPES, gather_history
from wavego.predictor.shards import ShardError, fill_optional, read_index, read_shard
from wavego.predictor.tags import (
    DEFAULT_STRAT,
    StratConfig,
    Tag,
    homing_bits,
    tag_weights,
    window_tags,
)
from wavego.types import HORIZON

_J = np.arange(1, HORIZON + 1)  # j = 1..H


@dataclass(frozen=True)
class _Store:
    """Every shard's arrays concatenated (names as in `shards.SCHEMA`), offsets made global."""

    arrays: dict[str, np.ndarray]
    frame_off: np.ndarray  # (E,) first frame row of each episode
    step_off: np.ndarray  # (E,) first step row
    n_steps: np.ndarray  # (E,) T_e
    windows: np.ndarray  # (steps,) uint8 tag-window bits per step row
    weights: np.ndarray  # (steps,) float32 stratification weight per step row


def _load(folders: tuple[Path, ...], strat: StratConfig) -> _Store:
    files = []
    for folder in folders:
        _, entries = read_index(folder)
        if not entries:
            raise ShardError(f"{folder}: the index lists no shards")
        files += [(folder / e.file, e.sha256) for e in entries]
    parts: dict[str, list[np.ndarray]] = {}
    f_base = s_base = 0
    f_offs, s_offs = [], []
    for path, sha in files:
        ts = fill_optional(read_shard(path, sha))
        f_offs.append(ts["episode.frame_offset"][:-1] + f_base)
        s_offs.append(ts["episode.step_offset"][:-1] + s_base)
        f_base += len(ts["frame.rgb"])
        s_base += len(ts["step.exec_action"])
        for k, v in ts.items():
            if not k.endswith("_offset"):
                parts.setdefault(k, []).append(v)
        del ts
    arrays = {k: (v[0] if len(v) == 1 else np.concatenate(v)) for k, v in parts.items()}
    parts.clear()
    step_off = np.concatenate(s_offs)
    n_steps = np.diff(np.append(step_off, s_base))
    windows = np.zeros(s_base, np.uint8)
    onsets = arrays["step.onsets"]
    for lo, n in zip(step_off, n_steps, strict=True):
        windows[lo: lo + n] = window_tags(onsets[lo: lo + n], strat.before, strat.after)
    windows |= homing_bits(arrays["step.node"], arrays["step.displacement"],
                           arrays["step.displacement_valid"], strat.homing_min)
    return _Store(arrays, np.concatenate(f_offs), step_off, n_steps, windows,
                  tag_weights(windows, strat))


def _frame_view(store: _Store) -> dict[str, np.ndarray]:
    """The stored frame arrays keyed as `encoding.gather_history` reads them (no copy)."""
    return {k: store.arrays[f"frame.{k}"] for k in FRAME_DTYPES}


class ShardDataset:
    """Anchors over one or more collection folders (their episodes concatenated, e.g. expert
    data plus on-policy rounds), or a subset of their episodes (see `split_by_scene`)."""

    def __init__(self, folder: str | Path | Sequence[str | Path],
                 strat: StratConfig = DEFAULT_STRAT) -> None:
        self.folders = (Path(folder),) if isinstance(folder, str | Path) else \
            tuple(Path(f) for f in folder)
        if not self.folders:
            raise ConfigError("data", folder, "name at least one collection folder")
        self.folder = self.folders[0]
        self.strat = strat
        self._store = _load(self.folders, strat)
        self._frames = _frame_view(self._store)
        self._set_episodes(np.arange(len(self._store.n_steps)))

    def _set_episodes(self, episodes: np.ndarray) -> None:
        st = self._store
        self.episodes = np.asarray(episodes, np.int64)  # store-local episode numbers
        n = st.n_steps[self.episodes]
        self.anchor_episode = np.repeat(self.episodes, n)  # (A,)
        starts = np.repeat(np.cumsum(n) - n, n)
        self.anchor_step = np.arange(int(n.sum()), dtype=np.int64) - starts  # (A,) t
        rows = st.step_off[self.anchor_episode] + self.anchor_step
        self.anchor_weight = st.weights[rows]
        self.anchor_tags = st.windows[rows]

    def _view(self, episodes: np.ndarray) -> ShardDataset:
        out = ShardDataset.__new__(ShardDataset)
        out.folder, out.folders, out.strat = self.folder, self.folders, self.strat
        out._store = self._store
        out._frames = self._frames
        out._set_episodes(episodes)
        return out

    # ------------------------------------------------------------------ facts
    def __len__(self) -> int:
        return len(self.anchor_step)

    @property
    def n_episodes(self) -> int:
        return len(self.episodes)

    @property
    def scene_seeds(self) -> np.ndarray:
        return self._store.arrays["episode.scene_seed"][self.episodes]

    @property
    def episode_index(self) -> np.ndarray:
        """The episodes' positions in the collection (`Batch.episode` provenance)."""
        return self._store.arrays["episode.index"][self.episodes]

    def array(self, name: str) -> np.ndarray:
        """A stored array by its `shards.SCHEMA` name (all episodes of the folder)."""
        if name not in self._store.arrays:
            raise ConfigError("name", name, f"stored arrays: {sorted(self._store.arrays)}")
        return self._store.arrays[name]

    def anchor_rows(self, anchors: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(first step row of the episode, step t, the episode's T_e) of each anchor, for
        reading other steps of the anchors' episodes from `array`."""
        e = self.anchor_episode[anchors]
        return self._store.step_off[e], self.anchor_step[anchors], self._store.n_steps[e]

    def tag_share(self, tag: Tag, weighted: bool) -> float:
        """Share of anchors inside ``tag``'s windows, uniformly or under `sample`'s weights."""
        hit = (self.anchor_tags & int(tag)) != 0
        w = self.anchor_weight if weighted else np.ones(len(self), np.float32)
        return float(w[hit].sum() / w.sum())

    # ------------------------------------------------------------------ batches
    def batch(self, anchors: np.ndarray) -> Batch:
        """The samples at anchor positions ``anchors`` (B,) (indices into this dataset)."""
        a = np.asarray(anchors, np.int64)
        if a.ndim != 1 or (a.size and (a.min() < 0 or a.max() >= len(self))):
            raise ConfigError("anchors", a.shape, f"need a 1-d index array into [0, {len(self)})")
        st, arr = self._store, self._store.arrays
        e, t = self.anchor_episode[a], self.anchor_step[a]
        fo, so, n = st.frame_off[e][:, None], st.step_off[e][:, None], st.n_steps[e][:, None]
        tt = t[:, None]
        # the history through the one encoding the runtime uses too (`encoding`)
        hist = gather_history(self._frames, arr["step.exec_action"], fo[:, 0], so[:, 0], t)
        tgt = so + np.minimum(tt + _J - 1, n - 1)  # (B, H) step rows t .. t+H-1
        fut = fo + np.minimum(tt + _J, n)  # (B, H) frame rows t+1 .. t+H
        row = so[:, 0] + t
        return Batch(
            **hist,
            goal_rgb=arr["episode.goal_rgb"][e],
            language=arr["episode.language"][e].astype(np.int32),
            has_language=arr["episode.has_language"][e].astype(bool),
            task_state=arr["step.task_state"][row], node=arr["step.node"][row],
            target_action=arr["step.label_action"][tgt],
            target_mode=arr["step.label_mode"][tgt].astype(np.int64),
            future_rgb=arr["frame.rgb"][fut], future_depth=arr["frame.depth"][fut],
            future_lidar=arr["frame.lidar"][fut],
            valid=(tt + _J) <= n,
            displacement=arr["step.displacement"][row],
            displacement_valid=arr["step.displacement_valid"][row].astype(bool),
            weight=self.anchor_weight[a].astype(np.float32),
            episode=arr["episode.index"][e].astype(np.int64), step=t.astype(np.int64))

    def sample_anchors(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """``n`` anchor positions drawn with replacement, probability ∝ stratification weight."""
        if isinstance(n, bool) or not isinstance(n, int) or n < 1:
            raise ConfigError("batch_size", n, "must be an integer >= 1")
        p = self.anchor_weight.astype(np.float64)
        return rng.choice(len(self), size=n, p=p / p.sum())

    def sample(self, rng: np.random.Generator, batch_size: int) -> Batch:
        """A stratified batch: `sample_anchors` then `batch`."""
        return self.batch(self.sample_anchors(rng, batch_size))

    def iter_batches(self, batch_size: int, rng: np.random.Generator | None = None,
                     drop_last: bool = False) -> Iterator[Batch]:
        """One pass over every anchor (shuffled when ``rng`` is given), uniformly."""
        if isinstance(batch_size, bool) or not isinstance(batch_size, int) or batch_size < 1:
            raise ConfigError("batch_size", batch_size, "must be an integer >= 1")
        order = np.arange(len(self)) if rng is None else rng.permutation(len(self))
        stop = len(order) - (len(order) % batch_size if drop_last else 0)
        for i in range(0, stop, batch_size):
            yield self.batch(order[i: i + batch_size])

    # ------------------------------------------------------------------ splits
    def split_by_scene(self, val_fraction: float, seed: int) -> tuple[ShardDataset, ShardDataset]:
        """(train, val): whole scenes (scene seeds) held out, about ``val_fraction`` of them."""
        if not 0.0 < val_fraction < 1.0:
            raise ConfigError("val_fraction", val_fraction, "must lie in (0, 1)")
        scenes = np.unique(self.scene_seeds)
        if len(scenes) < 2:
            raise ConfigError("val_fraction", val_fraction,
                              f"need >= 2 distinct scenes to split, have {len(scenes)}")
        rng = np.random.default_rng([seed, 0x5C3E])
        n_val = min(max(1, round(val_fraction * len(scenes))), len(scenes) - 1)
        held = rng.permutation(scenes)[:n_val]
        is_val = np.isin(self.scene_seeds, held)
        return self._view(self.episodes[~is_val]), self._view(self.episodes[is_val])
