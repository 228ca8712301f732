#!/usr/bin/python3
"""Writes tiny stand-ins for the torch backend's model folder, with the same file names, tensor
signatures and preprocess.json keys that scripts/export_models.py writes for OWL-ViT and SAM, plus
what Python (torch, independently of the C++) computes on a test image, for
tests/unit/engine/perception/torch_backend_test.cpp.

Usage: /usr/bin/python3 make_tiny_models.py OUT_DIR

OUT_DIR gets: preprocess.json, owlvit_detector.pt, owlvit_text.pt, sam_box_to_mask.pt, vocab.json,
merges.txt, and for the test: image.rgb (raw interleaved RGB), pixel_values.f32 (the detector input
Python computed with torch's antialiased bicubic, PIL's filter, one axis at a time with PIL's 8-bit
rounding between the passes), logits.f32 / pred_boxes.f32 / class_embeds.f32 (the tiny detector run on
that input), expected.json (sizes, the decoded detections, token ids from a separate Python BPE,
text embeddings).
"""
import json
import math
import os
import sys

import torch
import torch.nn.functional as F

IMAGE_W, IMAGE_H = 96, 72        # the test image (landscape, so the resize changes the aspect)
MODEL_SIZE = 64                  # detector input: 64 x 64, patch 16 -> 4 x 4 = 16 boxes
PATCH = 16
HIDDEN = 32
DIM = 24                         # embedding dim (512 for OWL-ViT B/32)
SAM_SIZE = 32                    # SAM input: longest edge 32, padded to 32 x 32
SAM_LOWRES = 16                  # SAM mask logits: 16 x 16 over the padded input
MAX_LENGTH = 16
PAD_ID = 0                       # OWL-ViT's tokenizer pads with "!" (id 0)
CLIP_MEAN = [0.48145466, 0.4578275, 0.40821073]
CLIP_STD = [0.26862954, 0.26130258, 0.27577711]
IMAGENET_MEAN = [0.485, 0.456, 0.406]
IMAGENET_STD = [0.229, 0.224, 0.225]
SCORE_THRESHOLD = 0.3
NMS_IOU = 0.3
PROMPTS = ["mug", "tv", "photo"]


# ---------------------------------------------------------------- tokenizer files
def byte_symbols():
    """GPT-2 / CLIP: printable Latin-1 bytes map to themselves, the others to U+0100 upwards."""
    keep = list(range(0x21, 0x7F)) + list(range(0xA1, 0xAD)) + list(range(0xAE, 0x100))
    table, extra = {}, 0
    for b in range(256):
        if b in keep:
            table[b] = chr(b)
        else:
            table[b] = chr(256 + extra)
            extra += 1
    return table


MERGES = [("o", "f</w>"), ("p", "h"), ("o", "t"), ("ph", "ot"), ("phot", "o</w>"), ("m", "u"),
          ("mu", "g</w>"), ("t", "v</w>")]


def vocab():
    """CLIP's vocabulary layout: bytes in table order, the same with </w>, merges, specials."""
    sym = byte_symbols()
    # CLIP orders the base symbols by the table's construction order: printable bytes first.
    keep = list(range(0x21, 0x7F)) + list(range(0xA1, 0xAD)) + list(range(0xAE, 0x100))
    order = keep + [b for b in range(256) if b not in keep]
    tokens = [sym[b] for b in order]
    tokens += [t + "</w>" for t in tokens]
    tokens += [a + b for a, b in MERGES]
    tokens += ["<|startoftext|>", "<|endoftext|>"]
    return {t: i for i, t in enumerate(tokens)}


def python_bpe_ids(text, v):
    """A plain Python reading of CLIP's tokenizer (ASCII text only) for cross-checking the C++."""
    import re
    sym = byte_symbols()
    ranks = {m: i for i, m in enumerate(MERGES)}
    words = re.findall(r"'s|'t|'re|'ve|'m|'ll|'d|[a-z]+|[0-9]|[^\sa-z0-9]+", text.lower())
    ids = [v["<|startoftext|>"]]
    for w in words:
        parts = [sym[b] for b in w.encode("utf-8")]
        parts[-1] += "</w>"
        while len(parts) > 1:
            pairs = [(ranks.get((parts[i], parts[i + 1]), 1 << 30), i) for i in range(len(parts) - 1)]
            best, _ = min(pairs)
            if best == 1 << 30:
                break
            a, b = MERGES[best]
            out, i = [], 0
            while i < len(parts):
                if i + 1 < len(parts) and parts[i] == a and parts[i + 1] == b:
                    out.append(a + b)
                    i += 2
                else:
                    out.append(parts[i])
                    i += 1
            parts = out
        ids += [v[p] for p in parts]
    ids = ids[:MAX_LENGTH - 1] + [v["<|endoftext|>"]]
    mask = [1] * len(ids) + [0] * (MAX_LENGTH - len(ids))
    return ids + [PAD_ID] * (MAX_LENGTH - len(ids)), mask


# ---------------------------------------------------------------- models
class TinyText(torch.nn.Module):
    """(input_ids [Q, L] int64, attention_mask [Q, L] int64) -> text_embeds [Q, D]."""

    def __init__(self, vocab_size):
        super().__init__()
        self.embed = torch.nn.Embedding(vocab_size, HIDDEN)
        self.proj = torch.nn.Linear(HIDDEN, DIM)

    def forward(self, input_ids: torch.Tensor, attention_mask: torch.Tensor) -> torch.Tensor:
        m = attention_mask.to(torch.float32).unsqueeze(-1)
        pooled = (self.embed(input_ids) * m).sum(1) / m.sum(1).clamp(min=1.0)
        return self.proj(torch.tanh(pooled))


class TinyDetector(torch.nn.Module):
    """(pixel_values [1, 3, H, W], query_embeds [Q, D]) -> (logits [1, N, Q], pred_boxes [1, N, 4]
    normalised cx, cy, w, h, class_embeds [1, N, D]); the structure of OWL-ViT's heads."""

    def __init__(self):
        super().__init__()
        self.patch = torch.nn.Conv2d(3, HIDDEN, PATCH, stride=PATCH)
        self.class_head = torch.nn.Linear(HIDDEN, DIM)
        self.box_head = torch.nn.Linear(HIDDEN, 4)
        g = MODEL_SIZE // PATCH
        centres = [((i % g + 0.5) / g, (i // g + 0.5) / g) for i in range(g * g)]
        bias = [[math.log(cx / (1 - cx)), math.log(cy / (1 - cy)), math.log(0.4 / 0.6), math.log(0.4 / 0.6)]
                for cx, cy in centres]
        self.register_buffer("box_bias", torch.tensor(bias, dtype=torch.float32))

    def forward(self, pixel_values: torch.Tensor, query_embeds: torch.Tensor):
        feats = self.patch(pixel_values).flatten(2).transpose(1, 2)          # [1, N, HIDDEN]
        class_embeds = self.class_head(feats)
        ce = class_embeds / (torch.linalg.norm(class_embeds, dim=-1, keepdim=True) + 1e-6)
        q = query_embeds / (torch.linalg.norm(query_embeds, dim=-1, keepdim=True) + 1e-6)
        logits = torch.einsum("bnd,qd->bnq", ce, q) * 6.0 - 1.0
        boxes = torch.sigmoid(self.box_head(feats) * 0.5 + self.box_bias)
        return logits, boxes, class_embeds


class TinySam(torch.nn.Module):
    """(pixel_values [1, 3, S, S], boxes [1, B, 4] x0, y0, x1, y1 in input pixels) -> mask logits
    [1, B, h, w] over the padded input: positive inside the box (distance to its nearest edge, in
    input pixels), negative outside. Reads the image only to depend on it."""

    def __init__(self):
        super().__init__()
        cell = SAM_SIZE / SAM_LOWRES
        self.register_buffer("centres", (torch.arange(SAM_LOWRES, dtype=torch.float32) + 0.5) * cell)

    def forward(self, pixel_values: torch.Tensor, boxes: torch.Tensor) -> torch.Tensor:
        n = self.centres.shape[0]
        x = self.centres.view(1, 1, 1, n)
        y = self.centres.view(1, 1, n, 1)
        b = boxes.unsqueeze(-1).unsqueeze(-1)                                   # [1, B, 4, 1, 1]
        d = torch.min(torch.min(x - b[:, :, 0], b[:, :, 2] - x), torch.min(y - b[:, :, 1], b[:, :, 3] - y))
        return d + 0.0 * pixel_values.mean()


def image_bytes():
    """A deterministic test picture: gradients, a bright block, a dark stripe, a checker patch."""
    data = bytearray()
    for y in range(IMAGE_H):
        for x in range(IMAGE_W):
            r = (x * 255) // (IMAGE_W - 1)
            g = (y * 255) // (IMAGE_H - 1)
            b = ((x * 7 + y * 13) % 256)
            if 20 <= x < 44 and 10 <= y < 34:
                r, g, b = 250, 240, 30
            if 60 <= x < 66:
                r, g, b = 5, 5, 5
            if 70 <= x < 90 and 40 <= y < 66 and ((x // 3 + y // 3) % 2 == 0):
                r, g, b = 255, 255, 255
            data += bytes((r, g, b))
    return bytes(data)


def preprocess(rgb):
    """What the HF OWL-ViT image processor computes. Its PIL resize is separable and stores 8-bit
    pixels between the passes, so do the same with torch's antialiased bicubic (PIL's kernel):
    resize the width, round and clip to 0..255, resize the height, round and clip; then rescale,
    normalise, channels first."""
    img = torch.tensor(list(rgb), dtype=torch.float64).view(IMAGE_H, IMAGE_W, 3).permute(2, 0, 1)[None]
    img = F.interpolate(img, size=(IMAGE_H, MODEL_SIZE), mode="bicubic", antialias=True, align_corners=False)
    img = torch.floor(img + 0.5).clamp(0, 255)
    img = F.interpolate(img, size=(MODEL_SIZE, MODEL_SIZE), mode="bicubic", antialias=True, align_corners=False)
    img = torch.floor(img + 0.5).clamp(0, 255) / 255.0
    mean = torch.tensor(CLIP_MEAN, dtype=torch.float64).view(1, 3, 1, 1)
    std = torch.tensor(CLIP_STD, dtype=torch.float64).view(1, 3, 1, 1)
    return ((img - mean) / std).to(torch.float32)


def decode(logits, boxes):
    """OWL-ViT post-processing + greedy class-agnostic NMS, written out in Python."""
    scores, labels = torch.sigmoid(logits[0]).max(dim=-1)
    cx, cy, w, h = boxes[0].unbind(-1)
    corners = torch.stack([(cx - w / 2) * IMAGE_W, (cy - h / 2) * IMAGE_H,
                           (cx + w / 2) * IMAGE_W, (cy + h / 2) * IMAGE_H], dim=-1)
    cand = [i for i in range(len(scores)) if scores[i] > SCORE_THRESHOLD]
    cand.sort(key=lambda i: -float(scores[i]))

    def iou(a, b):
        iw = min(a[2], b[2]) - max(a[0], b[0])
        ih = min(a[3], b[3]) - max(a[1], b[1])
        if iw <= 0 or ih <= 0:
            return 0.0
        inter = iw * ih
        return inter / ((a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter)

    kept = []
    for i in cand:
        box = [float(v) for v in corners[i]]
        if all(iou(box, [float(v) for v in corners[k]]) <= NMS_IOU for k in kept):
            kept.append(i)
    return [{"index": i, "label": int(labels[i]), "score": float(scores[i]),
             "box": [float(v) for v in corners[i]]} for i in kept], [float(s) for s in scores]


def write_f32(path, t):
    with open(path, "wb") as f:
        f.write(t.detach().contiguous().to(torch.float32).numpy().tobytes())


def main():
    out = sys.argv[1]
    os.makedirs(out, exist_ok=True)
    torch.manual_seed(1234)
    v = vocab()
    with open(os.path.join(out, "vocab.json"), "w", encoding="utf-8") as f:
        json.dump(v, f, ensure_ascii=False)
    with open(os.path.join(out, "merges.txt"), "w", encoding="utf-8") as f:
        f.write("#version: 0.2\n" + "".join(f"{a} {b}\n" for a, b in MERGES))

    text = TinyText(len(v)).eval()
    det = TinyDetector().eval()
    sam = TinySam().eval()
    torch.jit.script(text).save(os.path.join(out, "owlvit_text.pt"))
    torch.jit.script(det).save(os.path.join(out, "owlvit_detector.pt"))
    torch.jit.script(sam).save(os.path.join(out, "sam_box_to_mask.pt"))

    image = {"resample": "bicubic", "center_crop": None, "rescale_factor": 1 / 255, "mean": CLIP_MEAN,
             "std": CLIP_STD, "pad": None, "resize": {"height": MODEL_SIZE, "width": MODEL_SIZE}}
    manifest = {
        "format": "okrobot-perception-models/1",
        "model_id": "tiny-owlvit-test",
        "embedding_dim": DIM,
        "prompt_template": "a photo of {}",
        "default_prompts": PROMPTS,
        "detector": {"file": "owlvit_detector.pt", "nms_iou": NMS_IOU, "image": image},
        "text": {"file": "owlvit_text.pt", "vocab": "vocab.json", "merges": "merges.txt",
                 "max_length": MAX_LENGTH, "pad_token_id": PAD_ID, "bos_token": "<|startoftext|>",
                 "eos_token": "<|endoftext|>"},
        "sam": {"file": "sam_box_to_mask.pt", "mask_threshold": 0.0,
                "image": {"resize": {"longest_edge": SAM_SIZE}, "resample": "bilinear", "center_crop": None,
                          "rescale_factor": 1 / 255, "mean": IMAGENET_MEAN, "std": IMAGENET_STD,
                          "pad": {"height": SAM_SIZE, "width": SAM_SIZE}}},
    }
    with open(os.path.join(out, "preprocess.json"), "w") as f:
        json.dump(manifest, f, indent=1)

    rgb = image_bytes()
    with open(os.path.join(out, "image.rgb"), "wb") as f:
        f.write(rgb)
    pixel_values = preprocess(rgb)
    write_f32(os.path.join(out, "pixel_values.f32"), pixel_values)

    with torch.no_grad():
        prompts = ["a photo of " + p for p in PROMPTS]
        tok = [python_bpe_ids(p, v) for p in prompts]
        ids = torch.tensor([t[0] for t in tok], dtype=torch.int64)
        mask = torch.tensor([t[1] for t in tok], dtype=torch.int64)
        queries = text(ids, mask)
        logits, boxes, class_embeds = det(pixel_values, queries)
        write_f32(os.path.join(out, "logits.f32"), logits)
        write_f32(os.path.join(out, "pred_boxes.f32"), boxes)
        write_f32(os.path.join(out, "class_embeds.f32"), class_embeds)
        detections, all_scores = decode(logits, boxes)
        text_embeds = F.normalize(queries, dim=-1)

    expected = {
        "image": {"width": IMAGE_W, "height": IMAGE_H},
        "model_size": MODEL_SIZE,
        "boxes": (MODEL_SIZE // PATCH) ** 2,
        "dim": DIM,
        "prompts": PROMPTS,
        "score_threshold": SCORE_THRESHOLD,
        "scores": all_scores,
        "detections": detections,
        "tokens": {p: python_bpe_ids(p, v)[0] for p in
                   ["a photo of mug", "Mug #2!", "a photo of a tv", "mug's photo", "photophoto of"]},
        "text_embeds": {p: [float(x) for x in e] for p, e in zip(PROMPTS, text_embeds)},
    }
    with open(os.path.join(out, "expected.json"), "w") as f:
        json.dump(expected, f, indent=1)


if __name__ == "__main__":
    main()
