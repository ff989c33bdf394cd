"""What can the world model's disagreement rank? The figures of docs/predictor.md
("The disagreement and failures, measured"), rerunnable:

    python scripts/disagreement_figures.py --ckpt checkpoints/predictor --data data/route_calib
    python scripts/disagreement_figures.py --ckpt checkpoints/predictor --data data/onpolicy_calib

(``data/route_calib``: ``wavego collect --split calib --episodes 40``, the expert drives;
``data/onpolicy_calib``: the same with ``--policy checkpoints/predictor --expert-share 0
--max-steps 350``, the shipped model drives.) On a uniform sample of anchors, the label is
that of ``wavego.predictor.offline``: a failed transition or a new collision in the next 8
steps. Each score's AUC is printed for all failures and per cause (failed transition;
collision), each against all non-failures:

* the disagreement as the offline report takes it (ensemble variance of ẑ_{t+1..t+8}, mean
  over dimensions) and variants: j = 1 only, the max over j, relative to the predicted
  change |ẑ - z_t|², and the variance of the actions the inverse model reads off each
  member's successors;
* what an ideal spread could reach: the *realized* error of the ensemble mean against the
  encoder's latent of the true future frames (a disagreement can at best track the error
  it expects), and the realized change of the LiDAR sectors over the 8 steps;
* novelty: the distance from an anchor's (z_t, μ_t) to its k-th nearest anchor of *another*
  episode (standardised features) — what a disagreement driven by data sparsity could use;
* proximity, for comparison: the current LiDAR minimum, the predicted clearance cue, and the
  oracle minimum LiDAR range over the next 8 steps.
"""

from __future__ import annotations

import argparse

import numpy as np

FAIL_STEPS = 8


def _knn(x: np.ndarray, episode: np.ndarray, k: int) -> np.ndarray:
    """Distance to the k-th nearest row of another episode (standardised columns)."""
    x = (x - x.mean(0)) / (x.std(0) + 1e-6)
    sq = (x ** 2).sum(1)
    d2 = sq[:, None] + sq[None] - 2.0 * x @ x.T
    d2[episode[:, None] == episode[None]] = np.inf
    return np.asarray(np.sqrt(np.maximum(np.sort(d2, axis=1)[:, k - 1], 0.0)))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--ckpt", default="checkpoints/predictor")
    p.add_argument("--data", nargs="+", required=True)
    p.add_argument("--samples", type=int, default=3000)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--threads", type=int, default=2)
    args = p.parse_args()

    import torch

    from wavego._ranking import rank_auc as auc
    from wavego.predictor.checkpoint import load_checkpoint
    from wavego.predictor.dataset import ShardDataset
    from wavego.predictor.offline import failure_soon
    from wavego.predictor.tensors import batch_inputs

    torch.set_num_threads(args.threads)
    model = load_checkpoint(args.ckpt).model.eval()
    data = ShardDataset(args.data)
    rng = np.random.default_rng(args.seed)
    anchors = rng.choice(len(data), size=min(args.samples, len(data)), replace=False)
    first, t, n = data.anchor_rows(anchors)

    def soon(bad: np.ndarray) -> np.ndarray:
        out = np.zeros(len(anchors), bool)
        for j in range(FAIL_STEPS):
            out |= (t + j < n) & bad[first + np.minimum(t + j, n - 1)]
        return out

    fail = failure_soon(data, anchors)
    event = soon(data.array("step.event") != 0)
    collided = soon(data.array("step.collided") != 0)
    def sectors(a: np.ndarray) -> np.ndarray:
        out: np.ndarray = model.lidar_sectors(torch.from_numpy(np.asarray(a, np.float32))).numpy()
        return out

    cols: dict[str, list[np.ndarray]] = {}

    def put(name: str, value: np.ndarray) -> None:
        cols.setdefault(name, []).append(np.asarray(value, float))

    feats, episodes = [], []
    with torch.no_grad():
        for lo in range(0, len(anchors), 64):
            b = data.batch(anchors[lo: lo + 64])
            out = model(batch_inputs(b))
            lat = out.latent[:, :FAIL_STEPS]  # (B, J, E, D)
            var = lat.var(dim=2)  # (B, J, D)
            z_now = out.z_hist[:, -1]
            put("disagreement (offline report)", var.mean(dim=(1, 2)).numpy())
            put("disagreement, j = 1", var[:, 0].mean(-1).numpy())
            put("disagreement, max over j", var.mean(-1).amax(-1).numpy())
            change = (lat.mean(2) - z_now[:, None]).pow(2).mean(-1)
            put("disagreement / predicted change",
                (var.mean(-1) / (change + 1e-6)).mean(-1).numpy())
            prev = torch.cat([z_now[:, None, None].expand(-1, 1, lat.shape[2], -1),
                              lat[:, :-1]], dim=1)
            # the inverse model's input as in wavego.predictor.losses: (z_a, z_b, z_b - z_a)
            act = model.inverse(torch.cat([prev, lat, lat - prev], dim=-1))  # (B, J, E, 4)
            put("implied-action disagreement", act.var(dim=2).sum(-1).mean(-1).numpy())
            z_true = model.encode_future(
                torch.from_numpy(b.future_rgb[:, :FAIL_STEPS]),
                torch.from_numpy(b.future_depth[:, :FAIL_STEPS].astype(np.float32)))
            put("realized latent error (ideal spread)",
                (lat.mean(2) - z_true).pow(2).mean(-1).mean(-1).numpy())
            now_s = sectors(b.lidar[:, -1])
            fut_s = sectors(b.future_lidar[:, :FAIL_STEPS])
            put("realized LiDAR-sector change", ((fut_s - now_s[:, None]) ** 2).mean((1, 2)))
            put("current LiDAR minimum (lower = higher)", -b.lidar[:, -1].min(-1))
            put("predicted clearance cue (lower = higher)",
                -torch.sigmoid(out.cues[:, :FAIL_STEPS, 0]).amin(-1).numpy())
            put("oracle: future LiDAR minimum (lower = higher)",
                -b.future_lidar[:, :FAIL_STEPS].min(axis=(1, 2)))
            feats.append(np.concatenate([z_now.numpy(), out.motion.numpy()], 1))
            episodes.append(b.episode)
    x, ep = np.concatenate(feats), np.concatenate(episodes)
    for k in (1, 5):
        cols[f"novelty, {k}-NN of (z_t, mu_t)"] = [_knn(x, ep, k)]
    neg = ~fail
    print(f"{len(anchors)} anchors of {', '.join(args.data)}; {int(fail.sum())} with a failure "
          f"in {FAIL_STEPS} steps ({int(event.sum())} failed transition, "
          f"{int(collided.sum())} collision)\n")
    print("| score | AUC, all | failed transition | collision |")
    print("| --- | --- | --- | --- |")
    for name, parts in cols.items():
        s = np.concatenate(parts)
        cells = []
        for pos in (fail, event, collided):
            keep = pos | neg
            a = auc(s[keep], pos[keep])
            cells.append("n/a" if a is None else f"{a:.2f}")
        print(f"| {name} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
