"""An independent NumPy implementation of the policy's forward pass, checked against candle.

Usage: policy_numpy.py MODEL_DIR TRACE.npz [--tolerance 1e-4] [--repeat N]

MODEL_DIR is a checkpoint from `umr train` (model.safetensors, read with the `safetensors`
package, and config.json for the sizes, the activation and the streams' statistics). TRACE.npz
comes from `umr infer MODEL FILE --frame T --trace TRACE.npz`: the raw inputs of one velocity
evaluation (the subsampled cloud, the token centres and neighbours that FPS and kNN chose, the
instruction, C_t, both streams' x_tau and tau) and candle's outputs (PriorSeg's logits, both
velocities). Everything in between is recomputed here from the paper's definitions in float64:
Ego coordinates, relative-coordinate token features, the hashed bag of words, the eq. 11
bridge features (rot6d projected to SO(3) by Gram-Schmidt), the point MLPs, the transformer
blocks and both heads.

Prints JSON: each output's largest absolute difference relative to the output's largest
magnitude, and the NumPy timings (PriorSeg + encoders once, one velocity evaluation, and a
chunk = the first plus ten of the second, medians over --repeat runs). Exits 1 when an output
differs by more than the tolerance.
"""

import argparse
import json
import math
import sys
import time

import numpy as np
from safetensors.numpy import load_file

MASKED_SCORE = -1e9
LAYER_NORM_EPS = 1e-5
EULER_STEPS = 10


class Network:
    def __init__(self, model_dir):
        self.weights = {
            k: v.astype(np.float64) for k, v in load_file(f"{model_dir}/model.safetensors").items()
        }
        with open(f"{model_dir}/config.json") as f:
            meta = json.load(f)
        self.config = meta["policy"]
        self.activation = self.config.get("activation", "gelu")
        # Coordinates enter the network in this unit (checkpoints without it: metres).
        self.unit_m = self.config.get("coordinate_unit_mm", 1000) * 1e-3
        self.stats = [
            (np.array(meta[s]["mean"], dtype=np.float32), np.array(meta[s]["std"], dtype=np.float32))
            for s in ("world", "ego")
        ]

    def w(self, name):
        return self.weights[name]

    def act(self, x):
        if self.activation == "relu":
            return np.maximum(x, 0.0)
        if self.activation == "gelu":
            return 0.5 * x * (1.0 + np.tanh(math.sqrt(2.0 / math.pi) * (x + 0.044715 * x**3)))
        raise ValueError(f"unknown activation {self.activation!r}")

    def linear(self, name, x):
        return x @ self.w(f"{name}.weight").T + self.w(f"{name}.bias")

    def mlp(self, name, x):
        return self.linear(f"{name}.1", self.act(self.linear(f"{name}.0", x)))

    def layer_norm(self, name, x):
        mean = x.mean(-1, keepdims=True)
        var = ((x - mean) ** 2).mean(-1, keepdims=True)
        return (x - mean) / np.sqrt(var + LAYER_NORM_EPS) * self.w(f"{name}.weight") + self.w(
            f"{name}.bias"
        )

    def attention(self, name, x, mask):
        length, dim = x.shape
        heads = self.config["heads"]
        hd = dim // heads

        def split(t):
            return t.reshape(length, heads, hd).transpose(1, 0, 2)

        q = split(self.linear(f"{name}.query", x))
        k = split(self.linear(f"{name}.key", x))
        v = split(self.linear(f"{name}.value", x))
        scores = q @ k.transpose(0, 2, 1) / math.sqrt(hd)
        scores = scores + ((mask - 1.0) * -MASKED_SCORE)[None, None, :]
        scores = scores - scores.max(-1, keepdims=True)
        e = np.exp(scores)
        weights = e / e.sum(-1, keepdims=True)
        mixed = (weights @ v).transpose(1, 0, 2).reshape(length, dim)
        return self.linear(f"{name}.out", mixed)

    def block(self, name, x, mask):
        x = x + self.attention(f"{name}.attention", self.layer_norm(f"{name}.norm1", x), mask)
        hidden = self.act(self.linear(f"{name}.mlp1", self.layer_norm(f"{name}.norm2", x)))
        return x + self.linear(f"{name}.mlp2", hidden)


def inverse(pose):
    r, t = pose[:3, :3], pose[:3, 3]
    out = np.eye(4)
    out[:3, :3] = r.T
    out[:3, 3] = -r.T @ t
    return out


def transform(pose, points):
    return points @ pose[:3, :3].T + pose[:3, 3]


def bag_of_words(text, vocabulary):
    counts = np.zeros(vocabulary)
    words = [w for w in "".join(c if c.isalnum() else " " for c in text).split() if w]
    for word in words:
        h = 0xCBF29CE484222325
        for byte in word.lower().encode():
            h = ((h ^ byte) * 0x100000001B3) % (1 << 64)
        counts[h % vocabulary] += 1.0
    return counts / len(words) if words else counts


def tau_features(tau):
    return np.array(
        [
            (math.sin if j % 2 == 0 else math.cos)(math.pi * tau * (1 << (j // 2)))
            for j in range(16)
        ]
    )


def pose_of(v):
    """A pose from a physical 10-vector [t, rot6d columns, gripper] (Gram-Schmidt)."""
    a, b = v[3:6].astype(np.float64), v[6:9].astype(np.float64)
    pose = np.eye(4)
    pose[:3, 3] = v[:3]
    x = a / np.linalg.norm(a)
    y = b - x * (x @ b)
    y = y / np.linalg.norm(y)
    pose[:3, :3] = np.stack([x, y, np.cross(x, y)], axis=1)
    return pose


def bridges(c, stream, physical, unit_m):
    """eq. 11: G^E = C B C^-1 for Ego (stream 1), G^W = W C^-1 for World (0); translations
    in units of unit_m."""
    c_inv = inverse(c)
    out = []
    for v in physical:
        p = pose_of(v)
        g = c @ p @ c_inv if stream == 1 else p @ c_inv
        out.append(np.concatenate([g[:3, 3], g[:3, 0], g[:3, 1]]))
    out = np.array(out, dtype=np.float32)
    out[:, :3] /= np.float32(unit_m)
    return out.astype(np.float64)


def tokens(coordinates, colors, flags, centres, neighbours, unit_m):
    """Token features (T, k, 7), centres (T, 3), mask (T): -1 marks what is missing;
    coordinates in units of unit_m."""
    count, k = neighbours.shape
    features = np.zeros((count, k, 7))
    out_centres = np.zeros((count, 3))
    mask = np.zeros(count)
    for slot in range(count):
        c = centres[slot]
        if c < 0:
            continue
        listed = [i for i in neighbours[slot] if i >= 0]
        chosen = [listed[min(j, len(listed) - 1)] for j in range(k)]
        features[slot, :, :3] = (coordinates[chosen] - coordinates[c]) / unit_m
        features[slot, :, 3:6] = colors[chosen]
        features[slot, :, 6] = flags[chosen]
        out_centres[slot] = coordinates[c] / unit_m
        mask[slot] = 1.0
    return features, out_centres, mask


def forward(net, trace):
    cfg = net.config
    points = trace["points_world"].astype(np.float64)
    colors = trace["colors"].astype(np.float64)
    n = len(points)
    flags = (np.arange(n) >= int(trace["cloud_len"])).astype(np.float64)
    c = trace["world_from_ee"]
    ego = transform(inverse(c), points).astype(np.float32).astype(np.float64)

    started = time.perf_counter()
    # PriorSeg: per-point MLP on Ego coordinates, colour, flag; max-pooled global feature.
    seg_in = np.concatenate([ego / net.unit_m, colors, flags[:, None]], axis=1)
    per_point = net.act(net.mlp("prior_seg.points", seg_in))
    glob = np.repeat(per_point.max(0, keepdims=True), n, axis=0)
    logits = net.mlp("prior_seg.head", np.concatenate([per_point, glob], axis=1))[:, 0]

    # Encoders: World in W, Ego in E_t.
    fine, fine_mask, context, context_mask = [], [], [], []
    types = net.w("expert.types")
    for s, (stream, coords) in enumerate([("world", points), ("ego", ego)]):
        ff, fc, fm = tokens(
            coords, colors, flags, trace["fine_centres"], trace["fine_neighbours"], net.unit_m
        )
        cf, cc, cm = tokens(
            coords, colors, flags, trace["coarse_centres"], trace["coarse_neighbours"], net.unit_m
        )
        fine.append(
            net.mlp(f"{stream}.fine.points", ff).max(1) + net.mlp(f"{stream}.fine.centre", fc)
        )
        fine_mask.append(fm)
        context.append(
            net.mlp(f"{stream}.coarse.points", cf).max(1)
            + net.mlp(f"{stream}.coarse.centre", cc)
            + types[2 + s]
        )
        context_mask.append(cm)
    words = bag_of_words(str(trace["instruction"]), cfg["vocabulary"])
    context.append((words @ net.w("instruction.words") + types[4])[None, :])
    context_mask.append(np.ones(1))
    # The robot state: gripper, C_t's translation in the coordinate unit, its rot6d; and each
    # stream's mean real fine token: added to every action token of the stream.
    features = np.concatenate(
        [[float(trace["gripper"])], c[:3, 3] / net.unit_m, c[:3, 0], c[:3, 1]]
    ).astype(np.float32)
    state = net.linear("state", features.astype(np.float64))
    context.append((state + types[5])[None, :])
    context_mask.append(np.ones(1))
    conditioning = [
        (fine[s] * fine_mask[s][:, None]).sum(0) / max(fine_mask[s].sum(), 1.0) + state
        for s in range(2)
    ]
    context = np.concatenate(context)
    context_mask = np.concatenate(context_mask)

    encoded_s = time.perf_counter() - started
    started = time.perf_counter()
    h = cfg["horizon"]
    tau = net.mlp("tau", tau_features(float(trace["tau"])))
    actions = []
    for s, stream in enumerate(("world", "ego")):
        x = trace[f"x_{stream}"]
        mean, std = net.stats[s]
        physical = mean + std * x  # float32, as the bridges are computed from it
        t = (
            net.linear(f"{stream}.action", x.astype(np.float64))
            + net.linear(f"{stream}.bridge", bridges(c, s, physical, net.unit_m))
            + tau
            + conditioning[s]
            + net.w(f"{stream}.position")
        )
        sequence = np.concatenate([t, fine[s]])
        mask = np.concatenate([np.ones(h), fine_mask[s]])
        for i in range(cfg["adapter_layers"]):
            sequence = net.block(f"{stream}.adapter.{i}", sequence, mask)
        actions.append(sequence[:h] + types[s])
    sequence = np.concatenate(actions + [context])
    mask = np.concatenate([np.ones(2 * h), context_mask])
    for i in range(cfg["expert_layers"]):
        sequence = net.block(f"expert.{i}", sequence, mask)
    sequence = net.layer_norm("expert.norm", sequence)
    velocity = [
        net.linear("world.velocity", sequence[:h]),
        net.linear("ego.velocity", sequence[h : 2 * h]),
    ]

    velocity_s = time.perf_counter() - started
    outputs = {"prior_seg_logits": logits, "velocity_world": velocity[0], "velocity_ego": velocity[1]}
    return outputs, (encoded_s, velocity_s)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("model")
    parser.add_argument("trace")
    parser.add_argument("--tolerance", type=float, default=1e-4)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    net = Network(args.model)
    trace = dict(np.load(args.trace))
    timings = []
    for _ in range(max(args.repeat, 1)):
        outputs, timing = forward(net, trace)
        timings.append(timing)
    errors = {}
    for name, ours in outputs.items():
        theirs = trace[name].astype(np.float64)
        if ours.shape != theirs.shape:
            print(json.dumps({"error": f"{name}: shape {ours.shape} here, {theirs.shape} in the trace"}))
            return 1
        scale = max(np.abs(theirs).max(), 1e-12)
        errors[name] = float(np.abs(ours - theirs).max() / scale)
    encoded = sorted(t[0] for t in timings)[len(timings) // 2]
    velocity = sorted(t[1] for t in timings)[len(timings) // 2]
    report = {
        "activation": net.activation,
        "relative_error": errors,
        "tolerance": args.tolerance,
        "numpy_ms": {
            "prior_seg_and_encoders": encoded * 1e3,
            "velocity": velocity * 1e3,
            "chunk": (encoded + EULER_STEPS * velocity) * 1e3,
        },
    }
    print(json.dumps(report, indent=2))
    return 0 if all(e <= args.tolerance for e in errors.values()) else 1


if __name__ == "__main__":
    sys.exit(main())
