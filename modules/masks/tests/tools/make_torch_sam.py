#!/usr/bin/env python3
"""Writes a tiny SAM image encoder exported by torch.onnx itself, so that the tests run the graph
a real export of segment-anything's ImageEncoderViT contains rather than forms written by hand:
the patch embedding and NHWC tokens, the absolute position embedding, windowed attention
(window_partition's F.pad and reshapes, window_unpartition's crop) and one global block, the
decomposed relative positions (get_rel_pos's arange/index, the two einsums, the 5-D broadcast
add), unbind of q/k/v, nn.GELU, the neck's LayerNorm2d. Its computation follows
segment_anything/modeling/image_encoder.py; the sizes are tiny (64x64 input, patch 8, width 16,
2 heads, 2 blocks: window 3, which pads the 8x8 grid to 9x9, then global; 8 output channels,
so it has the I/O of tiny_sam_encoder.onnx), random weights, fixed seed. Needs python3-torch and
python3-onnx (scripts/setup.sh --torch); the outputs are committed. Deterministic.

    python3 make_torch_sam.py OUT_DIR     (OUT_DIR: modules/masks/tests/data)

  torch_export_sam_encoder.onnx           "image" [1,3,64,64] -> "image_embeddings" [1,8,8,8], opset 14
  torch_export_sam_encoder_prepared.onnx  that file through scripts/prepare_onnx_model.py
  torch_export_sam_reference.json         torch's embeddings of the image
                                          sin(0.3 x + 0.2 y + c) (the SamOnnx tests' image)

With --full-size DIR it writes instead, to DIR, the encoder at SAM ViT-B's size (1024x1024,
patch 16, width 768, 12 heads, 12 blocks, window 14, global blocks 2, 5, 8, 11, 256 channels;
about 360 MB, random weights), that file through the script, and torch's embeddings of the same
formula image at 1024x1024 as raw float32 (sam_vit_b_embeddings.f32), for docs/masks.md.
"""
import importlib.util
import json
import os
import sys

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

HERE = os.path.dirname(os.path.abspath(__file__))


class LayerNorm2d(nn.Module):
    def __init__(self, c, eps=1e-6):
        super().__init__()
        self.weight, self.bias, self.eps = nn.Parameter(torch.ones(c)), nn.Parameter(torch.zeros(c)), eps

    def forward(self, x):
        u = x.mean(1, keepdim=True)
        s = (x - u).pow(2).mean(1, keepdim=True)
        x = (x - u) / torch.sqrt(s + self.eps)
        return self.weight[:, None, None] * x + self.bias[:, None, None]


def window_partition(x, ws):
    B, H, W, C = x.shape
    pad_h = (ws - H % ws) % ws
    pad_w = (ws - W % ws) % ws
    if pad_h > 0 or pad_w > 0:
        x = F.pad(x, (0, 0, 0, pad_w, 0, pad_h))
    Hp, Wp = H + pad_h, W + pad_w
    x = x.view(B, Hp // ws, ws, Wp // ws, ws, C)
    return x.permute(0, 1, 3, 2, 4, 5).contiguous().view(-1, ws, ws, C), (Hp, Wp)


def window_unpartition(windows, ws, pad_hw, hw):
    Hp, Wp = pad_hw
    H, W = hw
    B = windows.shape[0] // (Hp * Wp // ws // ws)
    x = windows.view(B, Hp // ws, Wp // ws, ws, ws, -1)
    x = x.permute(0, 1, 3, 2, 4, 5).contiguous().view(B, Hp, Wp, -1)
    if Hp > H or Wp > W:
        x = x[:, :H, :W, :].contiguous()
    return x


def get_rel_pos(q_size, k_size, rel_pos):
    # segment-anything resizes rel_pos when its length is not 2 max(q, k) - 1; at its own sizes
    # (and here) it is, so that branch is left out.
    rel_pos_resized = rel_pos
    q_coords = torch.arange(q_size)[:, None] * max(k_size / q_size, 1.0)
    k_coords = torch.arange(k_size)[None, :] * max(q_size / k_size, 1.0)
    relative_coords = (q_coords - k_coords) + (k_size - 1) * max(q_size / k_size, 1.0)
    return rel_pos_resized[relative_coords.long()]


def add_decomposed_rel_pos(attn, q, rel_pos_h, rel_pos_w, q_size, k_size):
    q_h, q_w = q_size
    k_h, k_w = k_size
    Rh = get_rel_pos(q_h, k_h, rel_pos_h)
    Rw = get_rel_pos(q_w, k_w, rel_pos_w)
    B, _, dim = q.shape
    r_q = q.reshape(B, q_h, q_w, dim)
    rel_h = torch.einsum("bhwc,hkc->bhwk", r_q, Rh)
    rel_w = torch.einsum("bhwc,wkc->bhwk", r_q, Rw)
    return (attn.view(B, q_h, q_w, k_h, k_w) + rel_h[:, :, :, :, None] + rel_w[:, :, :, None, :]).view(
        B, q_h * q_w, k_h * k_w)


class Attention(nn.Module):
    def __init__(self, dim, heads, input_size):
        super().__init__()
        self.num_heads = heads
        hd = dim // heads
        self.scale = hd ** -0.5
        self.qkv, self.proj = nn.Linear(dim, dim * 3), nn.Linear(dim, dim)
        self.rel_pos_h = nn.Parameter(torch.randn(2 * input_size[0] - 1, hd) * 0.3)
        self.rel_pos_w = nn.Parameter(torch.randn(2 * input_size[1] - 1, hd) * 0.3)

    def forward(self, x):
        B, H, W, _ = x.shape
        qkv = self.qkv(x).reshape(B, H * W, 3, self.num_heads, -1).permute(2, 0, 3, 1, 4)
        q, k, v = qkv.reshape(3, B * self.num_heads, H * W, -1).unbind(0)
        attn = (q * self.scale) @ k.transpose(-2, -1)
        attn = add_decomposed_rel_pos(attn, q, self.rel_pos_h, self.rel_pos_w, (H, W), (H, W))
        attn = attn.softmax(dim=-1)
        x = (attn @ v).view(B, self.num_heads, H, W, -1).permute(0, 2, 3, 1, 4).reshape(B, H, W, -1)
        return self.proj(x)


class Block(nn.Module):
    def __init__(self, dim, heads, window, grid):
        super().__init__()
        self.norm1, self.norm2 = nn.LayerNorm(dim, eps=1e-6), nn.LayerNorm(dim, eps=1e-6)
        self.attn = Attention(dim, heads, (window, window) if window > 0 else (grid, grid))
        self.lin1, self.lin2 = nn.Linear(dim, 4 * dim), nn.Linear(4 * dim, dim)
        self.window = window

    def forward(self, x):
        shortcut = x
        x = self.norm1(x)
        if self.window > 0:
            H, W = x.shape[1], x.shape[2]
            x, pad_hw = window_partition(x, self.window)
        x = self.attn(x)
        if self.window > 0:
            x = window_unpartition(x, self.window, pad_hw, (H, W))
        x = shortcut + x
        return x + self.lin2(F.gelu(self.lin1(self.norm2(x))))


class ImageEncoderViT(nn.Module):
    def __init__(self, img=64, patch=8, dim=16, depth=2, heads=2, out=8, window=3, global_idx=(1,)):
        super().__init__()
        grid = img // patch
        self.patch_embed = nn.Conv2d(3, dim, patch, patch)
        self.pos_embed = nn.Parameter(torch.randn(1, grid, grid, dim) * 0.1)
        self.blocks = nn.ModuleList([Block(dim, heads, 0 if i in global_idx else window, grid) for i in range(depth)])
        self.neck = nn.Sequential(nn.Conv2d(dim, out, 1, bias=False), LayerNorm2d(out),
                                  nn.Conv2d(out, out, 3, padding=1, bias=False), LayerNorm2d(out))

    def forward(self, x):
        x = self.patch_embed(x).permute(0, 2, 3, 1)
        x = x + self.pos_embed
        for b in self.blocks:
            x = b(x)
        return self.neck(x.permute(0, 3, 1, 2))


def formula_image(side):
    # The SamOnnx tests' image: x[c, y, x] = sin(0.3 x + 0.2 y + c).
    c, y, x = np.meshgrid(np.arange(3), np.arange(side), np.arange(side), indexing="ij")
    return torch.from_numpy(np.sin(0.3 * x + 0.2 * y + c).astype(np.float32)[None])


def build(**sizes):
    torch.manual_seed(20261225)
    model = ImageEncoderViT(**sizes).eval()
    for m in model.modules():  # LayerNorms away from 1 and 0, so that their affine part counts
        if isinstance(m, (nn.LayerNorm, LayerNorm2d)):
            nn.init.uniform_(m.weight, 0.8, 1.2)
            nn.init.normal_(m.bias, 0.0, 0.1)
    return model


def export_and_prepare(model, image, raw):
    torch.onnx.export(model, image, raw, input_names=["image"], output_names=["image_embeddings"],
                      opset_version=14, do_constant_folding=True)
    spec = importlib.util.spec_from_file_location(
        "prepare_onnx_model", os.path.join(HERE, "../../../../scripts/prepare_onnx_model.py"))
    prepare = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(prepare)
    if prepare.main(["", raw, raw.replace(".onnx", "_prepared.onnx")]) != 0:
        sys.exit(f"{raw}: prepare_onnx_model.py failed")


def main():
    if len(sys.argv) == 3 and sys.argv[1] == "--full-size":
        out = sys.argv[2]
        os.makedirs(out, exist_ok=True)
        model = build(img=1024, patch=16, dim=768, depth=12, heads=12, out=256, window=14, global_idx=(2, 5, 8, 11))
        image = formula_image(1024)
        with torch.no_grad():
            model(image).numpy().astype(np.float32).tofile(os.path.join(out, "sam_vit_b_embeddings.f32"))
            export_and_prepare(model, image, os.path.join(out, "sam_vit_b_torch_export.onnx"))
        return
    if len(sys.argv) != 2:
        sys.exit("usage: make_torch_sam.py OUT_DIR | --full-size DIR")
    out = sys.argv[1]
    model = build()
    image = formula_image(64)
    with torch.no_grad():
        embeddings = model(image).numpy()
        export_and_prepare(model, image, os.path.join(out, "torch_export_sam_encoder.onnx"))
    with open(os.path.join(out, "torch_export_sam_reference.json"), "w") as f:
        json.dump({"image": "sin(0.3 x + 0.2 y + c), 1x3x64x64", "torch": torch.__version__,
                   "image_embeddings": [float(v) for v in embeddings.reshape(-1)]}, f, indent=1)
        f.write("\n")


if __name__ == "__main__":
    main()
