#!/usr/bin/python3
"""Writes a stand-in for OWL-ViT B/32 with the real model's compute shape (ViT-B: 12 layers, width
768, 12 heads, 768x768 input, patch 32 -> 576 boxes, 512-d embeddings) and random weights, in the
file layout of scripts/export_models.py, for timing the torch backend's per-frame CPU cost without
downloading the real weights. Not OWL-ViT (no pretrained weights, nn.TransformerEncoder layers, no
class-token merge), so its detections mean nothing; only its cost is representative.

Usage: /usr/bin/python3 make_b32_sized_models.py OUT_DIR
then:  OKROBOT_TORCH_BENCH_DIR=OUT_DIR build/bin/okrobot_unit_perception --gtest_filter='*PerFrame*'
"""
import json
import os
import sys

import torch

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import make_tiny_models as tiny  # noqa: E402  (vocab and tokenizer files)

SIZE, PATCH, WIDTH, LAYERS, HEADS, DIM = 768, 32, 768, 12, 12, 512


class Vision(torch.nn.Module):
    def __init__(self):
        super().__init__()
        n = (SIZE // PATCH) ** 2
        self.patch = torch.nn.Conv2d(3, WIDTH, PATCH, stride=PATCH)
        self.pos = torch.nn.Parameter(torch.randn(1, n, WIDTH) * 0.02)
        layer = torch.nn.TransformerEncoderLayer(WIDTH, HEADS, 4 * WIDTH, activation="gelu", batch_first=True,
                                                 norm_first=True)
        self.encoder = torch.nn.TransformerEncoder(layer, LAYERS)
        self.norm = torch.nn.LayerNorm(WIDTH)
        self.class_head = torch.nn.Linear(WIDTH, DIM)
        self.shift = torch.nn.Linear(WIDTH, 1)
        self.scale = torch.nn.Linear(WIDTH, 1)
        self.box = torch.nn.Sequential(torch.nn.Linear(WIDTH, WIDTH), torch.nn.GELU(), torch.nn.Linear(WIDTH, WIDTH),
                                       torch.nn.GELU(), torch.nn.Linear(WIDTH, 4))

    def forward(self, pixel_values, query_embeds):
        x = self.patch(pixel_values).flatten(2).transpose(1, 2) + self.pos
        x = self.norm(self.encoder(x))
        ce = self.class_head(x)
        cn = ce / (torch.linalg.norm(ce, dim=-1, keepdim=True) + 1e-6)
        qn = query_embeds / (torch.linalg.norm(query_embeds, dim=-1, keepdim=True) + 1e-6)
        logits = (torch.einsum("bnd,qd->bnq", cn, qn) + self.shift(x)) * (torch.nn.functional.elu(self.scale(x)) + 1)
        return logits, torch.sigmoid(self.box(x)), ce


class Text(torch.nn.Module):
    def __init__(self, vocab_size):
        super().__init__()
        self.embed = torch.nn.Embedding(vocab_size, DIM)
        self.pos = torch.nn.Parameter(torch.randn(1, tiny.MAX_LENGTH, DIM) * 0.02)
        layer = torch.nn.TransformerEncoderLayer(DIM, 8, 4 * DIM, activation="gelu", batch_first=True, norm_first=True)
        self.encoder = torch.nn.TransformerEncoder(layer, 12)
        self.proj = torch.nn.Linear(DIM, DIM)

    def forward(self, input_ids, attention_mask):
        x = self.encoder(self.embed(input_ids) + self.pos)
        pooled = x[torch.arange(x.shape[0]), input_ids.argmax(dim=-1)]
        return self.proj(pooled)


def main():
    out = sys.argv[1]
    os.makedirs(out, exist_ok=True)
    torch.manual_seed(7)
    v = tiny.vocab()
    with open(os.path.join(out, "vocab.json"), "w", encoding="utf-8") as f:
        json.dump(v, f, ensure_ascii=False)
    with open(os.path.join(out, "merges.txt"), "w", encoding="utf-8") as f:
        f.write("#version: 0.2\n" + "".join(f"{a} {b}\n" for a, b in tiny.MERGES))
    with torch.no_grad():
        ids = torch.zeros(3, tiny.MAX_LENGTH, dtype=torch.int64)
        ids[:, 0], ids[:, 1] = v["<|startoftext|>"], v["<|endoftext|>"]
        mask = (ids > 0).to(torch.int64)
        text = Text(len(v)).eval()
        torch.jit.trace(text, (ids, mask)).save(os.path.join(out, "owlvit_text.pt"))
        vision = Vision().eval()
        q = text(ids, mask)
        torch.jit.trace(vision, (torch.zeros(1, 3, SIZE, SIZE), q), check_trace=False).save(
            os.path.join(out, "owlvit_detector.pt"))
    manifest = {
        "format": "okrobot-perception-models/1",
        "model_id": "owlvit-b32-sized-random",
        "embedding_dim": DIM,
        "prompt_template": "a photo of {}",
        "default_prompts": tiny.PROMPTS,
        "detector": {"file": "owlvit_detector.pt", "nms_iou": 0.3,
                     "image": {"resize": {"height": SIZE, "width": SIZE}, "resample": "bicubic",
                               "center_crop": None, "rescale_factor": 1 / 255, "mean": tiny.CLIP_MEAN,
                               "std": tiny.CLIP_STD, "pad": None}},
        "text": {"file": "owlvit_text.pt", "vocab": "vocab.json", "merges": "merges.txt",
                 "max_length": tiny.MAX_LENGTH, "pad_token_id": tiny.PAD_ID, "bos_token": "<|startoftext|>",
                 "eos_token": "<|endoftext|>"},
        "sam": None,
    }
    with open(os.path.join(out, "preprocess.json"), "w") as f:
        json.dump(manifest, f, indent=1)


if __name__ == "__main__":
    main()
