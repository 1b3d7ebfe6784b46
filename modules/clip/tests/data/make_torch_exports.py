#!/usr/bin/env python3
"""Writes tiny CLIP encoders exported by torch.onnx itself, so that the tests run the graphs a
real export contains (nn.MultiheadAttention, nn.LayerNorm, the class-token concatenation, the
end-of-text pooling) rather than forms written by hand. Random weights, fixed seed; the
architecture is OpenAI CLIP's ViT and text transformer (sequence-first blocks, QuickGELU,
a constant causal mask), at width 16, 2 heads, 2 layers, projected to 8 dimensions. Needs
python3-torch and python3-onnx (`scripts/setup.sh --torch`, which the tests do not need: the
outputs are committed). Deterministic: a rerun writes the same bytes.

  torch_export_image_encoder_opset{14,17}.onnx   "image" [N,3,224,224] -> "image_features" [N,8]
  torch_export_text_encoder_opset{14,17}.onnx    "text" int64 [N,77] -> "text_features" [N,8]
  torch_export_{image,text}_encoder_batch_first_opset17.onnx  the same with batch-first
      attention (open_clip >= 2.21's form; other weights)
  torch_export_image_encoder_hf_opset14.onnx  the vision tower as HF transformers writes it
      (CLIPVisionModelWithProjection's computation; other weights)
  torch_export_text_encoder_hf_opset14.onnx  HF's text model (CLIPTextModelWithProjection's
      computation, its causal mask built at run time; the sequence axis free; other weights)
  torch_export_clip_hf_opset14.onnx  HF's whole CLIPModel as optimum exports it ("input_ids",
      "pixel_values", "attention_mask" -> logits, "text_embeds", "image_embeds"; other weights)
  ..._prepared.onnx (and the text encoders' ..._prepared_token_embedding.npy): the same files
      through scripts/prepare_onnx_model.py; the whole model's as ..._image_prepared.onnx
      (--outputs image_embeds) and ..._text_prepared.onnx (--outputs text_embeds
      --broadcast-input attention_mask=1)
  torch_export_reference.json   torch's outputs for the inputs of tiny_reference.json (the
      formula images, the two texts' ids), per variant

With --full-size DIR it writes instead, to DIR, ViT-B/16-sized image encoders (width 768, 12
heads, 12 layers, 512-d; about 350 MB each; OpenAI CLIP's and HF's forms) exported at opset
14, those files through the script, and torch's features of the first two formula images as
raw float32 (vit_b16[_hf]_features.f32); and HF's text model at CLIP ViT-B/16's text size
(vit_b16_hf_text_*: the export, its prepared file, the two tiny texts' embedded ids, their
end-of-text positions and torch's pooled features), for the full-size checks in docs/clip.md.
"""
import importlib.util
import json
import os
import sys

import numpy as np
import torch
from torch import nn

HERE = os.path.dirname(os.path.abspath(__file__))
WIDTH, HEADS, LAYERS, EMBED, CONTEXT, PATCH = 16, 2, 2, 8, 77, 32


def load(name, path):
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


class QuickGelu(nn.Module):
    def forward(self, x):
        return x * torch.sigmoid(1.702 * x)


class Block(nn.Module):
    """Pre-norm residual block on [L, N, D] (sequence first, as OpenAI CLIP runs
    nn.MultiheadAttention) or, batch_first, on [N, L, D] (as open_clip >= 2.21 does)."""

    def __init__(self, mask=None, batch_first=False):
        super().__init__()
        self.ln_1, self.ln_2 = nn.LayerNorm(WIDTH), nn.LayerNorm(WIDTH)
        self.attn = nn.MultiheadAttention(WIDTH, HEADS, batch_first=batch_first)
        self.mlp = nn.Sequential(nn.Linear(WIDTH, 4 * WIDTH), QuickGelu(), nn.Linear(4 * WIDTH, WIDTH))
        self.mask = mask

    def forward(self, x):
        h = self.ln_1(x)
        x = x + self.attn(h, h, h, need_weights=False, attn_mask=self.mask)[0]
        return x + self.mlp(self.ln_2(x))


class ImageEncoder(nn.Module):
    def __init__(self, batch_first=False):
        super().__init__()
        self.batch_first = batch_first
        grid = 224 // PATCH
        self.conv1 = nn.Conv2d(3, WIDTH, PATCH, PATCH, bias=False)
        self.class_embedding = nn.Parameter(torch.randn(WIDTH) * 0.5)
        self.positional_embedding = nn.Parameter(torch.randn(grid * grid + 1, WIDTH) * 0.5)
        self.ln_pre, self.ln_post = nn.LayerNorm(WIDTH), nn.LayerNorm(WIDTH)
        self.blocks = nn.Sequential(*[Block(batch_first=batch_first) for _ in range(LAYERS)])
        self.proj = nn.Parameter(torch.randn(WIDTH, EMBED) * 0.3)

    def forward(self, image):
        x = self.conv1(image)
        x = x.reshape(x.shape[0], x.shape[1], -1).permute(0, 2, 1)  # [N, 49, D]
        cls = self.class_embedding + torch.zeros(x.shape[0], 1, x.shape[-1], dtype=x.dtype)
        x = torch.cat([cls, x], dim=1) + self.positional_embedding
        x = self.ln_pre(x)
        x = self.blocks(x) if self.batch_first else self.blocks(x.permute(1, 0, 2)).permute(1, 0, 2)
        return self.ln_post(x[:, 0, :]) @ self.proj


class TextEncoder(nn.Module):
    def __init__(self, vocab, batch_first=False):
        super().__init__()
        self.batch_first = batch_first
        self.token_embedding = nn.Embedding(vocab, WIDTH)
        self.positional_embedding = nn.Parameter(torch.randn(CONTEXT, WIDTH) * 0.1)
        mask = torch.full((CONTEXT, CONTEXT), float("-inf")).triu(1)
        self.blocks = nn.Sequential(*[Block(mask, batch_first) for _ in range(LAYERS)])
        self.ln_final = nn.LayerNorm(WIDTH)
        self.text_projection = nn.Parameter(torch.randn(WIDTH, EMBED) * 0.3)

    def forward(self, text):
        x = self.token_embedding(text) + self.positional_embedding
        x = self.blocks(x) if self.batch_first else self.blocks(x.permute(1, 0, 2)).permute(1, 0, 2)
        x = self.ln_final(x)
        return x[torch.arange(x.shape[0]), text.argmax(dim=-1)] @ self.text_projection


class HfAttention(nn.Module):
    """HF transformers' CLIPAttention as it computes: separate q/k/v projections, the query
    scaled first, heads folded into the batch for bmm."""

    def __init__(self):
        super().__init__()
        self.q_proj, self.k_proj, self.v_proj, self.out_proj = (nn.Linear(WIDTH, WIDTH) for _ in range(4))
        self.head_dim = WIDTH // HEADS
        self.scale = self.head_dim ** -0.5

    def split(self, t, n, length):
        return t.view(n, length, HEADS, self.head_dim).transpose(1, 2).contiguous()

    def forward(self, x, mask=None, padding=None):
        n, length, _ = x.size()
        flat = (n * HEADS, -1, self.head_dim)
        q = self.split(self.q_proj(x) * self.scale, n, length).view(*flat)
        k = self.split(self.k_proj(x), n, -1).view(*flat)
        v = self.split(self.v_proj(x), n, -1).view(*flat)
        w = torch.bmm(q, k.transpose(1, 2))
        if mask is not None:  # the text model's causal mask, added per sample and head
            w = (w.view(n, HEADS, length, -1) + mask).view(n * HEADS, length, -1)
        if padding is not None:  # then the padding mask from attention_mask, the same way
            w = (w.view(n, HEADS, length, -1) + padding).view(n * HEADS, length, -1)
        p = w.softmax(dim=-1)
        o = torch.bmm(p, v).view(n, HEADS, length, self.head_dim).transpose(1, 2).reshape(n, length, WIDTH)
        return self.out_proj(o)


class HfLayer(nn.Module):
    """HF's CLIPEncoderLayer: pre-norm attention, then the QuickGELU MLP."""

    def __init__(self):
        super().__init__()
        self.layer_norm1, self.layer_norm2 = nn.LayerNorm(WIDTH), nn.LayerNorm(WIDTH)
        self.self_attn = HfAttention()
        self.fc1, self.fc2 = nn.Linear(WIDTH, 4 * WIDTH), nn.Linear(4 * WIDTH, WIDTH)

    def forward(self, x, mask=None, padding=None):
        x = x + self.self_attn(self.layer_norm1(x), mask, padding)
        h = self.fc1(self.layer_norm2(x))
        return x + self.fc2(h * torch.sigmoid(1.702 * h))


class HfVision(nn.Module):
    """HF transformers' CLIPVisionModelWithProjection: the class token by expand(N, 1, -1),
    positions by an embedding of a position-id buffer, pre- and post-LayerNorm."""

    def __init__(self):
        super().__init__()
        grid = 224 // PATCH
        self.patch_embedding = nn.Conv2d(3, WIDTH, PATCH, PATCH, bias=False)
        self.class_embedding = nn.Parameter(torch.randn(WIDTH))
        self.position_embedding = nn.Embedding(grid * grid + 1, WIDTH)
        self.register_buffer("position_ids", torch.arange(grid * grid + 1).expand((1, -1)))
        self.pre_layrnorm, self.post_layernorm = nn.LayerNorm(WIDTH), nn.LayerNorm(WIDTH)
        self.layers = nn.ModuleList([HfLayer() for _ in range(LAYERS)])
        self.visual_projection = nn.Linear(WIDTH, EMBED, bias=False)

    def forward(self, pixel_values):
        n = pixel_values.shape[0]
        patches = self.patch_embedding(pixel_values).flatten(2).transpose(1, 2)
        cls = self.class_embedding.expand(n, 1, -1)
        x = torch.cat([cls, patches], dim=1) + self.position_embedding(self.position_ids)
        x = self.pre_layrnorm(x)
        for layer in self.layers:
            x = layer(x)
        return self.visual_projection(self.post_layernorm(x[:, 0, :]))


class HfText(nn.Module):
    """HF transformers' CLIPTextModelWithProjection: positions by an embedding of a
    position-id buffer sliced to the ids' length, the causal mask built at run time for that
    length (transformers' _make_causal_mask: a masked fill by an arange comparison, expanded
    over the batch), pooling at the highest id (the end-of-text token)."""

    def __init__(self, vocab):
        super().__init__()
        self.token_embedding = nn.Embedding(vocab, WIDTH)
        self.position_embedding = nn.Embedding(CONTEXT, WIDTH)
        self.register_buffer("position_ids", torch.arange(CONTEXT).expand((1, -1)))
        self.layers = nn.ModuleList([HfLayer() for _ in range(LAYERS)])
        self.final_layer_norm = nn.LayerNorm(WIDTH)
        self.text_projection = nn.Linear(WIDTH, EMBED, bias=False)

    def forward(self, input_ids, attention_mask=None):
        n, length = input_ids.shape
        x = self.token_embedding(input_ids) + self.position_embedding(self.position_ids[:, :length])
        mask = torch.full((length, length), torch.finfo(x.dtype).min)
        cond = torch.arange(mask.size(-1))
        mask.masked_fill_(cond < (cond + 1).view(mask.size(-1), 1), 0)
        mask = mask[None, None, :, :].expand(n, 1, length, length)
        padding = None
        if attention_mask is not None:
            # transformers' _prepare_4d_attention_mask: 0 where attended, the float minimum at
            # padding, expanded to [N, 1, L, L] from the mask's own sizes.
            rows, columns = attention_mask.size()
            expanded = attention_mask[:, None, None, :].expand(rows, 1, length, columns).to(x.dtype)
            inverted = 1.0 - expanded
            padding = inverted.masked_fill(inverted.to(torch.bool), torch.finfo(x.dtype).min)
        for layer in self.layers:
            x = layer(x, mask, padding)
        x = self.final_layer_norm(x)
        pooled = x[torch.arange(x.shape[0]), input_ids.to(dtype=torch.int).argmax(dim=-1)]
        return self.text_projection(pooled)


class HfClip(nn.Module):
    """HF transformers' CLIPModel as optimum exports it whole (its CLIPOnnxConfig): inputs
    input_ids, pixel_values and attention_mask; outputs logits_per_image, logits_per_text and
    the L2-normalised text_embeds and image_embeds."""

    def __init__(self, vocab):
        super().__init__()
        self.vision_model, self.text_model = HfVision(), HfText(vocab)
        self.logit_scale = nn.Parameter(torch.tensor(2.6592))

    def forward(self, input_ids, pixel_values, attention_mask):
        image = self.vision_model(pixel_values)
        text = self.text_model(input_ids, attention_mask)
        image = image / image.norm(p=2, dim=-1, keepdim=True)
        text = text / text.norm(p=2, dim=-1, keepdim=True)
        logits_per_text = torch.matmul(text, image.t()) * self.logit_scale.exp()
        return logits_per_text.t(), logits_per_text, text, image


def randomise_norms(model):
    # nn.LayerNorm starts at gamma 1, beta 0; other values test that they are applied.
    for m in model.modules():
        if isinstance(m, nn.LayerNorm):
            nn.init.uniform_(m.weight, 0.8, 1.2)
            nn.init.normal_(m.bias, 0.0, 0.1)


def export(model, example, path, input_name, output_name, opset, free_length=False):
    # free_length: the sequence axis left free too, as optimum exports HF's text models.
    axes = {0: "N", 1: "sequence"} if free_length else {0: "N"}
    torch.onnx.export(model, example, path, input_names=[input_name], output_names=[output_name],
                      dynamic_axes={input_name: axes, output_name: {0: "N"}}, opset_version=opset,
                      do_constant_folding=True)


def full_size(out_dir, tiny, tiny_ref, prepare):
    global WIDTH, HEADS, LAYERS, EMBED, PATCH
    WIDTH, HEADS, LAYERS, EMBED, PATCH = 768, 12, 12, 512, 16
    os.makedirs(out_dir, exist_ok=True)
    image = torch.from_numpy(tiny.image_input(2))
    for stem, model in (("vit_b16", ImageEncoder()), ("vit_b16_hf", HfVision())):
        model.eval()
        randomise_norms(model)
        raw = os.path.join(out_dir, stem + "_torch_export.onnx")
        with torch.no_grad():
            model(image).numpy().astype(np.float32).tofile(os.path.join(out_dir, stem + "_features.f32"))
            export(model, image[:1], raw, "image", "image_features", 14)
        if prepare.main(["", raw, raw.replace(".onnx", "_prepared.onnx")]) != 0:
            sys.exit(f"{raw}: prepare_onnx_model.py failed")
    # HF's text model at ViT-B/16's text size (width 512, 8 heads, 12 layers, CLIP's 49,408
    # ids), on the two tiny texts' ids: the embedded ids (what pugs feeds after the cut) and
    # torch's pooled features, raw float32.
    WIDTH, HEADS, EMBED = 512, 8, 512
    ids = np.zeros((2, CONTEXT), np.int64)
    for r, row in enumerate(tiny_ref["text"]["ids"]):
        ids[r, :len(row)] = row
    text = torch.from_numpy(ids)
    model = HfText(49408).eval()
    randomise_norms(model)
    raw = os.path.join(out_dir, "vit_b16_hf_text_torch_export.onnx")
    with torch.no_grad():
        model(text).numpy().astype(np.float32).tofile(os.path.join(out_dir, "vit_b16_hf_text_features.f32"))
        model.token_embedding(text).numpy().astype(np.float32).tofile(os.path.join(out_dir, "vit_b16_hf_text_input.f32"))
        ids.argmax(axis=1).astype(np.int32).tofile(os.path.join(out_dir, "vit_b16_hf_text_eot.i32"))
        export(model, text[:1], raw, "text", "text_features", 14, free_length=True)
    if prepare.main(["", raw, raw.replace(".onnx", "_prepared.onnx")]) != 0:
        sys.exit(f"{raw}: prepare_onnx_model.py failed")


def main():
    torch.manual_seed(20261224)
    tiny = load("make_tiny_models", os.path.join(HERE, "make_tiny_models.py"))
    prepare = load("prepare_onnx_model", os.path.join(HERE, "../../../../scripts/prepare_onnx_model.py"))
    if len(sys.argv) == 3 and sys.argv[1] == "--full-size":
        return full_size(sys.argv[2], tiny, json.load(open(os.path.join(HERE, "tiny_reference.json"))), prepare)
    if len(sys.argv) != 1:
        sys.exit("usage: make_torch_exports.py [--full-size DIR]")
    tiny_ref = json.load(open(os.path.join(HERE, "tiny_reference.json")))
    ids = np.zeros((2, CONTEXT), np.int64)
    for r, row in enumerate(tiny_ref["text"]["ids"]):
        ids[r, :len(row)] = row
    image = torch.from_numpy(tiny.image_input(3))
    text = torch.from_numpy(ids)

    ref = {"image_input": "tiny_reference.json image", "text_ids": "tiny_reference.json text",
           "torch": torch.__version__}
    # Sequence-first blocks (OpenAI CLIP) at opsets 14 and 17; batch-first ones (open_clip's
    # newer form, other weights) at 17.
    for layout, opsets in (("", (14, 17)), ("_batch_first", (17,))):
        batch_first = bool(layout)
        image_model = ImageEncoder(batch_first).eval()
        text_model = TextEncoder(tiny_ref["vocab_size"], batch_first).eval()
        for m in (image_model, text_model):
            randomise_norms(m)
        with torch.no_grad():
            ref["image_features" + layout] = image_model(image).numpy().tolist()
            ref["text_features" + layout] = text_model(text).numpy().tolist()
        # Exported with gradients on: in eval mode without them, batch-first attention takes
        # torch's fused path, which torch.onnx cannot export.
        for opset in opsets:
            for kind, model, example, names in (("image", image_model, image[:1], ("image", "image_features")),
                                                ("text", text_model, text[:1], ("text", "text_features"))):
                raw = os.path.join(HERE, f"torch_export_{kind}_encoder{layout}_opset{opset}.onnx")
                export(model, example, raw, *names, opset)
                if prepare.main(["", raw, raw.replace(".onnx", "_prepared.onnx")]) != 0:
                    sys.exit(f"{raw}: prepare_onnx_model.py failed")
    # The vision tower as HF transformers writes it (exported at opset 14, as optimum does).
    hf_model = HfVision().eval()
    randomise_norms(hf_model)
    with torch.no_grad():
        ref["image_features_hf"] = hf_model(image).numpy().tolist()
    raw = os.path.join(HERE, "torch_export_image_encoder_hf_opset14.onnx")
    export(hf_model, image[:1], raw, "image", "image_features", 14)
    if prepare.main(["", raw, raw.replace(".onnx", "_prepared.onnx")]) != 0:
        sys.exit(f"{raw}: prepare_onnx_model.py failed")
    # HF's text model, its sequence length free as optimum exports it.
    hf_text = HfText(tiny_ref["vocab_size"]).eval()
    randomise_norms(hf_text)
    with torch.no_grad():
        ref["text_features_hf"] = hf_text(text).numpy().tolist()
    raw = os.path.join(HERE, "torch_export_text_encoder_hf_opset14.onnx")
    export(hf_text, text[:1], raw, "text", "text_features", 14, free_length=True)
    if prepare.main(["", raw, raw.replace(".onnx", "_prepared.onnx")]) != 0:
        sys.exit(f"{raw}: prepare_onnx_model.py failed")
    # HF's whole CLIPModel as optimum exports it (three inputs, four outputs; other weights),
    # cut to either half by the script's --outputs. Reference: torch's normalised image_embeds,
    # and the texts' projected features before the normalisation (what the text cut gives: it
    # ends at the projection), both with the texts' true attention masks.
    clip = HfClip(tiny_ref["vocab_size"]).eval()
    randomise_norms(clip)
    attention = (text != 0).to(torch.int64)
    with torch.no_grad():
        _, _, text_embeds, image_embeds = clip(text, image, attention)
        text_features = clip.text_model(text, attention)
        assert torch.allclose(text_embeds, text_features / text_features.norm(dim=-1, keepdim=True))
        ref["image_embeds_hf_clip"] = image_embeds.numpy().tolist()
        ref["text_features_hf_clip"] = text_features.numpy().tolist()
    raw = os.path.join(HERE, "torch_export_clip_hf_opset14.onnx")
    torch.onnx.export(clip, (text[:1], image[:1], attention[:1]), raw,
                      input_names=["input_ids", "pixel_values", "attention_mask"],
                      output_names=["logits_per_image", "logits_per_text", "text_embeds", "image_embeds"],
                      dynamic_axes={"input_ids": {0: "text_batch", 1: "sequence"},
                                    "attention_mask": {0: "text_batch", 1: "sequence"},
                                    "pixel_values": {0: "image_batch"},
                                    "logits_per_image": {0: "image_batch", 1: "text_batch"},
                                    "logits_per_text": {0: "text_batch", 1: "image_batch"},
                                    "text_embeds": {0: "text_batch"}, "image_embeds": {0: "image_batch"}},
                      opset_version=14, do_constant_folding=True)
    for half, options in (("image", ["--outputs", "image_embeds"]),
                          ("text", ["--outputs", "text_embeds", "--broadcast-input", "attention_mask=1"])):
        if prepare.main(["", raw, raw.replace(".onnx", f"_{half}_prepared.onnx")] + options) != 0:
            sys.exit(f"{raw}: prepare_onnx_model.py --outputs {half} failed")
    with open(os.path.join(HERE, "torch_export_reference.json"), "w") as f:
        json.dump(ref, f, indent=1)


if __name__ == "__main__":
    main()
