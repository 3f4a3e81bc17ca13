#!/usr/bin/env python3
"""Trains shelfbot's ONNX product detector and writes models/detector.onnx.

The detector is a tiny fully-convolutional objectness network (no YOLO weights exist here, so
the project trains its own):

    image 1x3xHxW (RGB in [0, 1])
      -> Conv 3x3, 3 -> 16, pad 1 -> ReLU
      -> Conv 1x1, 16 -> 16      -> ReLU
      -> Conv 1x1, 16 -> 1       -> Sigmoid
      -> objectness 1x1xHxW (probability that the pixel belongs to a product)

Shelfbot decodes it (src/perception/onnx_detect.rs): threshold, shelf rows by projection
profile and products by connected components, as the classical detector does on its mask.

Training data: shelves rendered by shelfbot itself (`shelfbot perception render SPEC --out PNG
--gt JSON`), half procedural packages, half Grocery Store train photos, with render seeds
1000..1000+N (the tests use seeds below 1000) and, per class, only the first half of the class's
train photos (the tests use the second half). Labels: 1 inside a ground-truth box, 0 elsewhere;
a 1-pixel band on each box border is left out of the loss (resampled edges). The network is
trained as what it is, a per-pixel classifier on 3x3 RGB patches: numpy, binary cross-entropy,
Adam, class-balanced pixel samples, fixed seed.

It also writes tests/fixtures/onnx/wrong-input.onnx (an Identity model with a 1x1x8x8 input),
which the tests use to check the wrong-input-shape error.

Run (from the repo root, after `cargo build`):
    python3 -m venv target/onnx-venv
    target/onnx-venv/bin/pip install numpy==2.4.6 onnx==1.23.2 pillow==13.0.0
    target/onnx-venv/bin/python scripts/make_onnx_detector.py \
        --shelfbot target/debug/shelfbot --data ../shared/data/grocery
"""
import argparse
import csv
import json
import os
import subprocess
import sys
import tempfile

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper
from PIL import Image

HIDDEN = 16
TRAIN_SEED0 = 1000


def class_photo_counts(data):
    """Fine class name -> number of its photos in train.txt (the renderer's photo pool)."""
    names = {}
    with open(os.path.join(data, "classes.csv"), newline="") as f:
        rows = list(csv.reader(f))
    for r in rows[1:]:
        if len(r) >= 4:
            names[int(r[1])] = r[0].strip()
    counts = {}
    with open(os.path.join(data, "train.txt")) as f:
        for line in f:
            parts = [p.strip() for p in line.split(",")]
            if len(parts) >= 3 and parts[1].isdigit():
                n = names[int(parts[1])]
                counts[n] = counts.get(n, 0) + 1
    return counts


def make_spec(rng, seed, photo_classes, data):
    """A random shelf spec: 2-4 rows of 3-9 products, procedural or photo (first half of each
    class's train photos), random item size and noise."""
    rows = []
    use_photos = photo_classes and seed % 2 == 1
    for r in range(int(rng.integers(2, 5))):
        n = int(rng.integers(3, 10))
        group = f"g{seed}-{r}"
        colour = [int(c) for c in rng.integers(0, 256, 3)]
        cls = None
        if use_photos:
            cls = photo_classes[int(rng.integers(len(photo_classes)))]
        slots = []
        for s in range(n):
            odd = rng.random() < 0.25
            if cls is not None and rng.random() < 0.85:
                name, count = cls if not odd else photo_classes[int(rng.integers(len(photo_classes)))]
                app = {
                    "dataset": {
                        "root": data,
                        "class": name,
                        "variant": int(rng.integers(0, max(1, count // 2))),
                    }
                }
            else:
                g, c = (group, colour)
                if odd:
                    g, c = (f"odd{seed}-{r}-{s}", [int(v) for v in rng.integers(0, 256, 3)])
                app = {"procedural": {"group": g, "colour": c}}
            slots.append({"item_id": f"r{r}s{s}", "appearance": app})
        rows.append({"slots": slots})
    return {
        "rows": rows,
        "seed": seed,
        "item_size": [int(rng.integers(40, 90)), int(rng.integers(60, 130))],
        "noise": float(rng.choice([0.0, 2.0, 3.0, 3.0, 5.0, 8.0, 12.0, 16.0])),
    }


def render(shelfbot, spec, work, k):
    sp = os.path.join(work, f"spec{k}.json")
    png = os.path.join(work, f"shelf{k}.png")
    gt = os.path.join(work, f"boxes{k}.json")
    with open(sp, "w") as f:
        json.dump(spec, f)
    subprocess.run(
        [shelfbot, "perception", "render", sp, "--out", png, "--gt", gt],
        check=True,
        stdout=subprocess.DEVNULL,
    )
    img = np.asarray(Image.open(png).convert("RGB"), dtype=np.float32) / 255.0
    with open(gt) as f:
        boxes = [b["bbox"] for row in json.load(f) for b in row]
    return img, boxes


def labels(h, w, boxes):
    """1 inside boxes, 0 outside, -1 (ignored) on a 1-pixel band around each box border."""
    y = np.zeros((h, w), dtype=np.int8)
    for b in boxes:
        x0, y0, x1, y1 = b["x"], b["y"], b["x"] + b["w"], b["y"] + b["h"]
        y[max(0, y0 - 1) : y1 + 1, max(0, x0 - 1) : x1 + 1] = -1
    for b in boxes:
        x0, y0, x1, y1 = b["x"], b["y"], b["x"] + b["w"], b["y"] + b["h"]
        y[y0 + 1 : y1 - 1, x0 + 1 : x1 - 1] = 1
    return y


def patches(img):
    """HxWx3 -> (H*W)x27 3x3 patches, zero padded, in ONNX Conv weight order (c, ky, kx)."""
    h, w, _ = img.shape
    p = np.zeros((h + 2, w + 2, 3), dtype=np.float32)
    p[1:-1, 1:-1] = img
    cols = []
    for c in range(3):
        for ky in range(3):
            for kx in range(3):
                cols.append(p[ky : ky + h, kx : kx + w, c])
    return np.stack(cols, axis=-1).reshape(h * w, 27)


def forward(params, x):
    w1, b1, w2, b2, w3, b3 = params
    z1 = x @ w1 + b1
    a1 = np.maximum(z1, 0)
    z2 = a1 @ w2 + b2
    a2 = np.maximum(z2, 0)
    z3 = a2 @ w3 + b3
    return z1, a1, z2, a2, z3[:, 0]


def train(x, y, rng, epochs, batch=2048, lr=3e-3):
    he = lambda i, o: (rng.standard_normal((i, o)) * np.sqrt(2.0 / i)).astype(np.float32)
    params = [
        he(27, HIDDEN),
        np.zeros(HIDDEN, np.float32),
        he(HIDDEN, HIDDEN),
        np.zeros(HIDDEN, np.float32),
        he(HIDDEN, 1),
        np.zeros(1, np.float32),
    ]
    m = [np.zeros_like(p) for p in params]
    v = [np.zeros_like(p) for p in params]
    t = 0
    n = len(y)
    for ep in range(epochs):
        order = rng.permutation(n)
        total = 0.0
        for s in range(0, n, batch):
            idx = order[s : s + batch]
            xb, yb = x[idx], y[idx].astype(np.float32)
            z1, a1, z2, a2, z3 = forward(params, xb)
            # BCE with logits: loss = softplus(z) - y z
            loss = np.mean(np.logaddexp(0, z3) - yb * z3)
            total += loss * len(idx)
            g3 = ((1 / (1 + np.exp(-z3))) - yb)[:, None] / len(idx)
            gw3 = a2.T @ g3
            gb3 = g3.sum(0)
            g2 = (g3 @ params[4].T) * (z2 > 0)
            gw2 = a1.T @ g2
            gb2 = g2.sum(0)
            g1 = (g2 @ params[2].T) * (z1 > 0)
            gw1 = xb.T @ g1
            gb1 = g1.sum(0)
            grads = [gw1, gb1, gw2, gb2, gw3, gb3]
            t += 1
            a = lr * (0.3 if ep >= epochs * 2 // 3 else 1.0)
            for i, g in enumerate(grads):
                m[i] = 0.9 * m[i] + 0.1 * g
                v[i] = 0.999 * v[i] + 0.001 * g * g
                mh = m[i] / (1 - 0.9**t)
                vh = v[i] / (1 - 0.999**t)
                params[i] = (params[i] - a * mh / (np.sqrt(vh) + 1e-8)).astype(np.float32)
        print(f"epoch {ep + 1}/{epochs}: loss {total / n:.4f}", flush=True)
    return params


def to_onnx(params, meta):
    w1, b1, w2, b2, w3, b3 = params
    inits = [
        numpy_helper.from_array(w1.T.reshape(HIDDEN, 3, 3, 3).astype(np.float32), "conv1.w"),
        numpy_helper.from_array(b1.astype(np.float32), "conv1.b"),
        numpy_helper.from_array(w2.T.reshape(HIDDEN, HIDDEN, 1, 1).astype(np.float32), "conv2.w"),
        numpy_helper.from_array(b2.astype(np.float32), "conv2.b"),
        numpy_helper.from_array(w3.T.reshape(1, HIDDEN, 1, 1).astype(np.float32), "conv3.w"),
        numpy_helper.from_array(b3.astype(np.float32), "conv3.b"),
    ]
    nodes = [
        helper.make_node("Conv", ["image", "conv1.w", "conv1.b"], ["c1"], kernel_shape=[3, 3],
                         pads=[1, 1, 1, 1], name="conv1"),
        helper.make_node("Relu", ["c1"], ["r1"], name="relu1"),
        helper.make_node("Conv", ["r1", "conv2.w", "conv2.b"], ["c2"], kernel_shape=[1, 1],
                         name="conv2"),
        helper.make_node("Relu", ["c2"], ["r2"], name="relu2"),
        helper.make_node("Conv", ["r2", "conv3.w", "conv3.b"], ["c3"], kernel_shape=[1, 1],
                         name="conv3"),
        helper.make_node("Sigmoid", ["c3"], ["objectness"], name="sigmoid"),
    ]
    graph = helper.make_graph(
        nodes,
        "shelfbot-objectness",
        [helper.make_tensor_value_info("image", TensorProto.FLOAT, [1, 3, "height", "width"])],
        [helper.make_tensor_value_info("objectness", TensorProto.FLOAT,
                                       [1, 1, "height", "width"])],
        inits,
    )
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 13)],
                              producer_name="shelfbot scripts/make_onnx_detector.py")
    model.ir_version = 8
    helper.set_model_props(model, meta)
    onnx.checker.check_model(model)
    return model


def wrong_input_model():
    graph = helper.make_graph(
        [helper.make_node("Identity", ["x"], ["y"])],
        "wrong-input",
        [helper.make_tensor_value_info("x", TensorProto.FLOAT, [1, 1, 8, 8])],
        [helper.make_tensor_value_info("y", TensorProto.FLOAT, [1, 1, 8, 8])],
    )
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 13)],
                              producer_name="shelfbot scripts/make_onnx_detector.py")
    model.ir_version = 8
    onnx.checker.check_model(model)
    return model


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--shelfbot", default="target/debug/shelfbot")
    ap.add_argument("--data", default="../shared/data/grocery")
    ap.add_argument("--out", default="models/detector.onnx")
    ap.add_argument("--fixture", default="tests/fixtures/onnx/wrong-input.onnx")
    ap.add_argument("--shelves", type=int, default=40, help="training shelves")
    ap.add_argument("--per-shelf", type=int, default=8000, help="pixel samples per shelf")
    ap.add_argument("--epochs", type=int, default=12)
    ap.add_argument("--seed", type=int, default=7)
    a = ap.parse_args()

    rng = np.random.default_rng(a.seed)
    data = os.path.abspath(a.data)
    photo_classes = []
    if os.path.exists(os.path.join(data, "classes.csv")):
        photo_classes = sorted(class_photo_counts(data).items())
    else:
        print(f"no dataset at {data}: procedural shelves only", file=sys.stderr)
    xs, ys = [], []
    held = []
    with tempfile.TemporaryDirectory() as work:
        for k in range(a.shelves):
            seed = TRAIN_SEED0 + k
            img, boxes = render(a.shelfbot, make_spec(rng, seed, photo_classes, data), work, k)
            h, w, _ = img.shape
            lab = labels(h, w, boxes).reshape(-1)
            x = patches(img)
            if k == a.shelves - 1:
                held = (x, lab)  # the last shelf: a pixel-accuracy check, not trained on
                continue
            pos = np.flatnonzero(lab == 1)
            neg = np.flatnonzero(lab == 0)
            half = a.per_shelf // 2
            pick = np.concatenate([rng.choice(pos, half), rng.choice(neg, half)])
            xs.append(x[pick])
            ys.append(lab[pick])
            print(f"shelf {k + 1}/{a.shelves}: seed {seed}, {w}x{h}, {len(boxes)} boxes",
                  flush=True)
    x = np.concatenate(xs)
    y = np.concatenate(ys)
    print(f"{len(y)} pixel samples ({y.mean():.2f} positive)")
    params = train(x, y, rng, a.epochs)
    hx, hl = held
    p = 1 / (1 + np.exp(-forward(params, hx)[4]))
    keep = hl >= 0
    acc = np.mean((p[keep] >= 0.5) == (hl[keep] == 1))
    print(f"held-out shelf pixel accuracy at 0.5: {acc:.4f}")
    meta = {
        "shelfbot.input": "1x3xHxW RGB in [0, 1]",
        "shelfbot.output": "1x1xHxW objectness (sigmoid)",
        "shelfbot.train": f"{a.shelves - 1} rendered shelves, seeds {TRAIN_SEED0}..",
        "shelfbot.heldout_pixel_accuracy": f"{acc:.4f}",
    }
    model = to_onnx(params, meta)
    # Check the exported graph against the numpy network on the held-out shelf.
    try:
        from onnx.reference import ReferenceEvaluator

        side = 48
        sample = np.random.default_rng(1).random((side, side, 3), dtype=np.float32)
        with np.errstate(over="ignore", invalid="ignore"):  # the evaluator's sigmoid
            ref = ReferenceEvaluator(model).run(None, {"image": sample.transpose(2, 0, 1)[None]})[0]
        ours = 1 / (1 + np.exp(-forward(params, patches(sample))[4]))
        err = float(np.abs(ref.reshape(-1) - ours).max())
        print(f"onnx reference vs numpy: max abs diff {err:.2e}")
        assert err < 1e-4, err
    except ImportError:
        print("onnx.reference not available: export not cross-checked", file=sys.stderr)
    os.makedirs(os.path.dirname(a.out) or ".", exist_ok=True)
    onnx.save(model, a.out)
    print(f"wrote {a.out} ({os.path.getsize(a.out)} bytes)")
    os.makedirs(os.path.dirname(a.fixture) or ".", exist_ok=True)
    onnx.save(wrong_input_model(), a.fixture)
    print(f"wrote {a.fixture}")


if __name__ == "__main__":
    main()
