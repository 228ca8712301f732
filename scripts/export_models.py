#!/usr/bin/env python3
"""Export OWL-ViT (and optionally SAM) for okrobot's torch perception backend.

Run on a machine with internet access and Hugging Face transformers (pip install torch
transformers pillow); copy the output folder to the robot server and point
`perception.model_dir` at it (with `perception.backend: torch`).

    python3 scripts/export_models.py --out models/owlvit-b32
    python3 scripts/export_models.py --out models/owlvit-b32 --sam facebook/sam-vit-base
    python3 scripts/export_models.py --out DIR [--model google/owlvit-base-patch32]
        [--sam facebook/sam-vit-base] [--labels labels.txt] [--nms-iou 0.3]
        [--prompt-template "a photo of {}"]

The folder gets (engine/perception/model_files.h documents preprocess.json key by key):
  preprocess.json       every preprocessing value, read from the processors' own configs
  owlvit_detector.pt    TorchScript: (pixel_values f32[1,3,768,768], query_embeds f32[Q,512])
                        -> (logits f32[1,576,Q], pred_boxes f32[1,576,4] cx,cy,w,h in 0..1,
                            class_embeds f32[1,576,512])
  owlvit_text.pt        TorchScript: (input_ids i64[Q,16], attention_mask i64[Q,16])
                        -> text_embeds f32[Q,512]
  vocab.json, merges.txt  the CLIP tokenizer's files (okrobot tokenizes itself, in C++)
  sam_box_to_mask.pt    with --sam: (pixel_values f32[1,3,1024,1024], boxes f32[1,B,4] corners in
                        the resized image's pixels) -> mask logits f32[1,B,256,256] over the padded input

The image side and the text side are separate so that the server encodes its label prompts once
per map instead of once per frame. Before it finishes, the script runs the exported modules next
to the unmodified Hugging Face model on a test image and fails if they disagree.
"""
import argparse
import json
import os
import sys

import torch

# PIL's resampling filter numbers (PIL.Image.Resampling) -> the names preprocess.json uses.
PIL_FILTERS = {2: "bilinear", 3: "bicubic"}


def size_of(size):
    """A processor `size` / `crop_size` (an int or a dict) -> {"height", "width"} or {"longest_edge"}."""
    if size is None:
        return None
    if isinstance(size, int):
        return {"height": size, "width": size}
    size = dict(size)
    if "longest_edge" in size:
        return {"longest_edge": int(size["longest_edge"])}
    if "height" in size and "width" in size:
        return {"height": int(size["height"]), "width": int(size["width"])}
    if "shortest_edge" in size:
        sys.exit(f"unsupported resize {size}: okrobot's C++ side resizes to a fixed size or a longest edge")
    sys.exit(f"unrecognised size {size}")


def image_config(ip, pad=None):
    """The keys okrobot reads, taken from a Hugging Face image processor."""
    resample = int(getattr(ip, "resample", 3))
    if resample not in PIL_FILTERS:
        sys.exit(f"resample filter {resample} is not bilinear (2) or bicubic (3)")
    if not getattr(ip, "do_resize", True):
        sys.exit("the processor does not resize: not supported")
    return {
        "resize": size_of(ip.size),
        "resample": PIL_FILTERS[resample],
        "center_crop": size_of(ip.crop_size) if getattr(ip, "do_center_crop", False) else None,
        "rescale_factor": float(ip.rescale_factor) if getattr(ip, "do_rescale", True) else None,
        "mean": [float(x) for x in ip.image_mean] if getattr(ip, "do_normalize", True) else None,
        "std": [float(x) for x in ip.image_std] if getattr(ip, "do_normalize", True) else None,
        "pad": pad,
    }


class OwlDetector(torch.nn.Module):
    """OWL-ViT's image tower and its class and box heads, with the text queries as an input."""

    def __init__(self, model):
        super().__init__()
        self.model = model

    def forward(self, pixel_values, query_embeds):
        feature_map = self.model.image_embedder(pixel_values=pixel_values)[0]  # [1, h, w, C]
        b, h, w, c = feature_map.shape
        image_feats = torch.reshape(feature_map, (b, h * w, c))
        logits, class_embeds = self.model.class_predictor(image_feats, query_embeds[None], None)
        pred_boxes = self.model.box_predictor(image_feats, feature_map)
        return logits, pred_boxes, class_embeds


class OwlText(torch.nn.Module):
    """OWL-ViT's text tower + projection: the query embeddings its class head compares against."""

    def __init__(self, model):
        super().__init__()
        self.model = model

    def forward(self, input_ids, attention_mask):
        out = self.model.owlvit.get_text_features(input_ids=input_ids, attention_mask=attention_mask)
        return out if isinstance(out, torch.Tensor) else out.pooler_output


class SamBoxToMask(torch.nn.Module):
    """SAM with box prompts, one mask per box (multimask_output=False)."""

    def __init__(self, model):
        super().__init__()
        self.model = model

    def forward(self, pixel_values, boxes):
        out = self.model(pixel_values=pixel_values, input_boxes=boxes, multimask_output=False)
        return out.pred_masks[:, :, 0]


def test_image():
    from PIL import Image, ImageDraw
    img = Image.new("RGB", (720, 960), (200, 190, 170))
    d = ImageDraw.Draw(img)
    d.rectangle([100, 500, 300, 700], fill=(200, 30, 30))
    d.ellipse([400, 300, 600, 420], fill=(30, 60, 200))
    d.rectangle([0, 800, 720, 960], fill=(90, 70, 50))
    return img


def close(name, a, b, tol):
    diff = (a.float() - b.float()).abs().max().item()
    print(f"  {name}: max |exported - transformers| = {diff:.2e}")
    if not diff <= tol:
        sys.exit(f"{name} differs from transformers by {diff} (> {tol}): export not usable")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", required=True, help="output folder (perception.model_dir)")
    ap.add_argument("--model", default="google/owlvit-base-patch32", help="OWL-ViT checkpoint (OK-Robot: base patch32)")
    ap.add_argument("--sam", default=None, help="SAM checkpoint for box -> mask, e.g. facebook/sam-vit-base (OK-Robot: vit_b)")
    ap.add_argument("--labels", default=None, help="text file, one label per line: default prompts of maps")
    ap.add_argument("--prompt-template", default="a photo of {}", help="prompt per label / query ({} = the text)")
    ap.add_argument("--nms-iou", type=float, default=0.3, help="class-agnostic NMS IoU threshold written to preprocess.json")
    args = ap.parse_args()
    if "{}" not in args.prompt_template:
        sys.exit("--prompt-template must contain {}")

    from transformers import CLIPTokenizer, OwlViTForObjectDetection, OwlViTProcessor

    os.makedirs(args.out, exist_ok=True)
    torch.set_grad_enabled(False)
    print(f"loading {args.model}")
    processor = OwlViTProcessor.from_pretrained(args.model)
    model = OwlViTForObjectDetection.from_pretrained(args.model).eval()
    tokenizer = CLIPTokenizer.from_pretrained(args.model)  # the slow one: it writes vocab.json + merges.txt
    vocab_file, merges_file = tokenizer.save_vocabulary(args.out)

    prompts = [args.prompt_template.format(x) for x in ["mug", "kitchen sink", "blue bowl"]]
    image = test_image()
    inputs = processor(text=[prompts], images=image, return_tensors="pt")
    max_length = int(inputs["input_ids"].shape[-1])
    if tokenizer.pad_token_id is None:
        sys.exit("the tokenizer has no pad token")

    detector, text = OwlDetector(model).eval(), OwlText(model).eval()
    print("tracing the text tower")
    text_ts = torch.jit.trace(text, (inputs["input_ids"], inputs["attention_mask"]))
    query_embeds = text_ts(inputs["input_ids"], inputs["attention_mask"])
    print("tracing the image tower and heads")
    detector_ts = torch.jit.trace(detector, (inputs["pixel_values"], query_embeds))
    text_ts.save(os.path.join(args.out, "owlvit_text.pt"))
    detector_ts.save(os.path.join(args.out, "owlvit_detector.pt"))

    print("checking the exported modules against transformers")
    ref = model(**inputs)
    text_ts = torch.jit.load(os.path.join(args.out, "owlvit_text.pt"))
    detector_ts = torch.jit.load(os.path.join(args.out, "owlvit_detector.pt"))
    # Fewer queries than traced with: the query count must stay free in the exported graph.
    logits, boxes, class_embeds = detector_ts(inputs["pixel_values"], text_ts(inputs["input_ids"], inputs["attention_mask"]))
    close("logits", logits, ref.logits, 1e-3)
    close("pred_boxes", boxes, ref.pred_boxes, 1e-4)
    close("class_embeds", class_embeds, ref.class_embeds, 1e-4)
    two = detector_ts(inputs["pixel_values"], text_ts(inputs["input_ids"][:2], inputs["attention_mask"][:2]))
    close("logits with 2 queries", two[0], ref.logits[..., :2], 1e-3)
    embedding_dim = int(query_embeds.shape[-1])
    if class_embeds.shape[-1] != embedding_dim:
        sys.exit(f"class_embeds have {class_embeds.shape[-1]} dims, text_embeds {embedding_dim}")

    sam = None
    if args.sam:
        from transformers import SamModel, SamProcessor
        print(f"loading {args.sam}")
        sam_processor = SamProcessor.from_pretrained(args.sam)
        sam_model = SamModel.from_pretrained(args.sam).eval()
        boxes_px = [[100.0, 500.0, 300.0, 700.0], [400.0, 300.0, 600.0, 420.0]]
        sam_inputs = sam_processor(images=image, input_boxes=[boxes_px], return_tensors="pt")
        wrapper = SamBoxToMask(sam_model).eval()
        print("tracing SAM")
        sam_ts = torch.jit.trace(wrapper, (sam_inputs["pixel_values"], sam_inputs["input_boxes"]))
        sam_ts.save(os.path.join(args.out, "sam_box_to_mask.pt"))
        sam_ts = torch.jit.load(os.path.join(args.out, "sam_box_to_mask.pt"))
        ref_masks = sam_model(pixel_values=sam_inputs["pixel_values"], input_boxes=sam_inputs["input_boxes"],
                              multimask_output=False).pred_masks[:, :, 0]
        close("sam mask logits", sam_ts(sam_inputs["pixel_values"], sam_inputs["input_boxes"]), ref_masks, 1e-3)
        ip = sam_processor.image_processor
        pad = size_of(ip.pad_size) if getattr(ip, "do_pad", True) else None
        sam = {"file": "sam_box_to_mask.pt", "mask_threshold": float(getattr(sam_processor, "mask_threshold", 0.0)),
               "image": image_config(ip, pad)}
        if "longest_edge" not in sam["image"]["resize"]:
            sys.exit("the SAM processor does not resize by the longest edge")

    labels = None
    if args.labels:
        with open(args.labels, encoding="utf-8") as f:
            labels = [line.strip() for line in f if line.strip()]

    manifest = {
        "format": "okrobot-perception-models/1",
        "model_id": args.model,
        "embedding_dim": embedding_dim,
        "prompt_template": args.prompt_template,
        "default_prompts": labels,
        "detector": {"file": "owlvit_detector.pt", "nms_iou": args.nms_iou,
                     "image": image_config(processor.image_processor)},
        "text": {"file": "owlvit_text.pt", "vocab": os.path.basename(vocab_file),
                 "merges": os.path.basename(merges_file), "max_length": max_length,
                 "pad_token_id": int(tokenizer.pad_token_id), "bos_token": str(tokenizer.bos_token),
                 "eos_token": str(tokenizer.eos_token)},
        "sam": sam,
    }
    with open(os.path.join(args.out, "preprocess.json"), "w") as f:
        json.dump(manifest, f, indent=1)
    # Token ids transformers gives for the check prompts, for comparing with okrobot's tokenizer.
    with open(os.path.join(args.out, "token_check.json"), "w") as f:
        json.dump({p: ids for p, ids in zip(prompts, inputs["input_ids"].tolist())}, f, indent=1)
    print(f"wrote {args.out}: set perception.backend: torch and perception.model_dir: {os.path.abspath(args.out)}")


if __name__ == "__main__":
    main()
