#!/usr/bin/env python3
"""Writes a tiny SAM image encoder and mask decoder exported by torch.onnx itself, so that the tests run the graph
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
  torch_export_sam_decoder.onnx           segment_anything/utils/onnx.py's SamOnnxModel over the
                                          prompt encoder, mask decoder and TwoWayTransformer
                                          (tiny; the I/O of tiny_sam_decoder_official_postprocess.onnx),
                                          opset 17, the point count free, as its export script writes it
  torch_export_sam_decoder_prepared.onnx  that file through the script with --set-input
                                          has_mask_input=0 --set-dim num_points=2 --outputs
                                          iou_predictions,low_res_masks
  torch_export_mobile_sam_encoder.onnx    MobileSAM's image encoder (TinyViT, mobile_sam/modeling/
                                          tiny_vit_sam.py's computation), tiny, the same I/O, opset 14
  torch_export_mobile_sam_encoder_prepared.onnx  that file through the script
  torch_export_sam_reference.json         torch's embeddings of the image sin(0.3 x + 0.2 y + c)
                                          (the SamOnnx tests' image) from both encoders and the
                                          decoder's outputs on SAM's for the tests' prompt

With --full-size DIR it writes instead, to DIR, MobileSAM's TinyViT-5M (1024x1024, stage widths
64/128/160/320, depths 2/2/6/2, heads 2/4/5/10, windows 7/7/14/7, 256 channels; 23 MB) and the
encoder at SAM ViT-B's size (1024x1024, patch 16, width 768, 12 heads, 12 blocks, window 14,
global blocks 2, 5, 8, 11, 256 channels; about 360 MB), random weights, each through the
script, and torch's embeddings of the same formula image at 1024x1024 as raw float32
(mobile_sam_tiny_vit_embeddings.f32, sam_vit_b_embeddings.f32), for docs/masks.md.
"""
import importlib.util
import json
import math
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


# --- MobileSAM's image encoder: TinyViT (mobile_sam/modeling/tiny_vit_sam.py), the SAM encoder
# a CPU user picks. Convolutions with BatchNorm (folded by torch.onnx in eval mode), MBConv
# blocks, patch merging by strided depthwise convolutions, windowed attention with learned
# biases per relative offset (a Gather of the bias table by a constant index), a depthwise
# local convolution between attention and MLP, SAM's neck.


class ConvBN(nn.Sequential):
    def __init__(self, a, b, ks=1, stride=1, pad=0, groups=1):
        super().__init__(nn.Conv2d(a, b, ks, stride, pad, groups=groups, bias=False), nn.BatchNorm2d(b))


class MBConv(nn.Module):
    def __init__(self, dim, expand):
        super().__init__()
        hidden = int(dim * expand)
        self.conv1, self.conv2 = ConvBN(dim, hidden), ConvBN(hidden, hidden, 3, 1, 1, groups=hidden)
        self.conv3 = ConvBN(hidden, dim)

    def forward(self, x):
        y = F.gelu(self.conv2(F.gelu(self.conv1(x))))
        return F.gelu(self.conv3(y) + x)


class PatchMerging(nn.Module):
    """From NCHW or [B, H*W, C] at `resolution` to [B, H'*W', out]; stride 1 for MobileSAM's
    widest stages (out 320, 448, 576), as its code has it; here for the last merge."""

    def __init__(self, resolution, dim, out, stride):
        super().__init__()
        self.resolution = resolution
        self.conv1, self.conv2 = ConvBN(dim, out), ConvBN(out, out, 3, stride, 1, groups=out)
        self.conv3 = ConvBN(out, out)

    def forward(self, x):
        if x.ndim == 3:
            H, W = self.resolution
            x = x.view(len(x), H, W, -1).permute(0, 3, 1, 2)
        x = self.conv3(F.gelu(self.conv2(F.gelu(self.conv1(x)))))
        return x.flatten(2).transpose(1, 2)


class TinyAttention(nn.Module):
    def __init__(self, dim, heads, window):
        super().__init__()
        self.heads, self.key_dim = heads, dim // heads
        self.scale = self.key_dim ** -0.5
        self.norm = nn.LayerNorm(dim)
        self.qkv, self.proj = nn.Linear(dim, 3 * dim), nn.Linear(dim, dim)
        points = [(i, j) for i in range(window) for j in range(window)]
        offsets, idxs = {}, []
        for p1 in points:
            for p2 in points:
                idxs.append(offsets.setdefault((abs(p1[0] - p2[0]), abs(p1[1] - p2[1])), len(offsets)))
        self.attention_biases = nn.Parameter(torch.randn(heads, len(offsets)) * 0.5)
        self.register_buffer("attention_bias_idxs", torch.LongTensor(idxs).view(len(points), len(points)),
                             persistent=False)

    def forward(self, x):
        B, N, _ = x.shape
        q, k, v = self.qkv(self.norm(x)).view(B, N, self.heads, -1).split([self.key_dim] * 3, dim=3)
        q, k, v = q.permute(0, 2, 1, 3), k.permute(0, 2, 1, 3), v.permute(0, 2, 1, 3)
        attn = (q @ k.transpose(-2, -1)) * self.scale + self.attention_biases[:, self.attention_bias_idxs]
        x = (attn.softmax(dim=-1) @ v).transpose(1, 2).reshape(B, N, -1)
        return self.proj(x)


class TinyViTBlock(nn.Module):
    def __init__(self, dim, heads, window, resolution):
        super().__init__()
        self.window, self.resolution = window, resolution
        self.attn = TinyAttention(dim, heads, window)
        self.local_conv = ConvBN(dim, dim, 3, 1, 1, groups=dim)
        self.norm, self.fc1, self.fc2 = nn.LayerNorm(dim), nn.Linear(dim, 4 * dim), nn.Linear(4 * dim, dim)

    def forward(self, x):
        H, W = self.resolution
        B, L, C = x.shape
        ws = self.window
        res = x
        if H == ws and W == ws:
            x = self.attn(x)
        else:
            x = x.view(B, H, W, C)
            pad_b, pad_r = (ws - H % ws) % ws, (ws - W % ws) % ws
            if pad_b > 0 or pad_r > 0:
                x = F.pad(x, (0, 0, 0, pad_r, 0, pad_b))
            pH, pW = H + pad_b, W + pad_r
            nH, nW = pH // ws, pW // ws
            x = x.view(B, nH, ws, nW, ws, C).transpose(2, 3).reshape(B * nH * nW, ws * ws, C)
            x = self.attn(x)
            x = x.view(B, nH, nW, ws, ws, C).transpose(2, 3).reshape(B, pH, pW, C)
            if pad_b > 0 or pad_r > 0:
                x = x[:, :H, :W].contiguous()
            x = x.view(B, L, C)
        x = res + x
        x = self.local_conv(x.transpose(1, 2).reshape(B, C, H, W)).view(B, C, L).transpose(1, 2)
        return x + self.fc2(F.gelu(self.fc1(self.norm(x))))


class TinyViT(nn.Module):
    """MobileSAM's encoder: stage 0 MBConv blocks, then TinyViT blocks; each stage but the last
    ends in a patch merging (stride 2, the last one stride 1); the neck as SAM's. The default
    sizes are tiny (64x64 input, the I/O of tiny_sam_encoder.onnx: 8 channels on an 8x8 grid;
    windows 5 (the 8x8 grid padded to 10x10) and 8 (the whole grid: no partition))."""

    def __init__(self, img=64, dims=(8, 16, 16), depths=(1, 1, 1), heads=(0, 2, 2), windows=(0, 5, 8), out=8):
        super().__init__()
        self.patch_embed = nn.Sequential(ConvBN(3, dims[0] // 2, 3, 2, 1), nn.GELU(), ConvBN(dims[0] // 2, dims[0], 3, 2, 1))
        r = img // 4
        self.stages = nn.ModuleList()
        for i, (dim, depth) in enumerate(zip(dims, depths)):
            blocks = [MBConv(dim, 4.0) if i == 0 else TinyViTBlock(dim, heads[i], windows[i], (r, r))
                      for _ in range(depth)]
            if i + 1 < len(dims):
                stride = 1 if dims[i + 1] in (320, 448, 576) or i + 2 == len(dims) else 2
                blocks.append(PatchMerging((r, r), dim, dims[i + 1], stride))
                r //= stride
            self.stages.append(nn.Sequential(*blocks))
        self.grid = r
        self.neck = nn.Sequential(nn.Conv2d(dims[-1], out, 1, bias=False), LayerNorm2d(out),
                                  nn.Conv2d(out, out, 3, padding=1, bias=False), LayerNorm2d(out))

    def forward(self, x):
        x = self.patch_embed(x)
        for stage in self.stages:
            x = stage(x)
        B, _, C = x.shape
        return self.neck(x.view(B, self.grid, self.grid, C).permute(0, 3, 1, 2))


def build_tiny_vit(**sizes):
    torch.manual_seed(20261226)
    model = TinyViT(**sizes)
    for m in model.modules():  # running statistics and affine parts away from 0 and 1
        if isinstance(m, nn.BatchNorm2d):
            nn.init.uniform_(m.weight, 0.5, 1.5)
            nn.init.normal_(m.bias, 0.0, 0.2)
            m.running_mean.normal_(0.0, 0.2)
            m.running_var.uniform_(0.5, 2.0)
        elif isinstance(m, (nn.LayerNorm, LayerNorm2d)):
            nn.init.uniform_(m.weight, 0.8, 1.2)
            nn.init.normal_(m.bias, 0.0, 0.1)
    return model.eval()


# --- The decoder: segment_anything/utils/onnx.py's SamOnnxModel over the prompt encoder, the
# mask decoder and its TwoWayTransformer (segment_anything/modeling), tiny: an 8x8x8 embedding,
# 64 px image, 4 mask tokens, low-res masks 32x32 (the sizes of tiny_sam_decoder.onnx).
E, C, S = 8, 8, 64


class MLP(nn.Module):
    def __init__(self, i, h, o, n, sigmoid=False):
        super().__init__()
        dims = [h] * (n - 1)
        self.layers = nn.ModuleList(nn.Linear(a, b) for a, b in zip([i] + dims, dims + [o]))
        self.n, self.sigmoid = n, sigmoid
    def forward(self, x):
        for k, layer in enumerate(self.layers):
            x = F.relu(layer(x)) if k < self.n - 1 else layer(x)
        return torch.sigmoid(x) if self.sigmoid else x

class DecoderAttention(nn.Module):
    def __init__(self, dim, heads, downsample=1):
        super().__init__()
        self.internal, self.heads = dim // downsample, heads
        self.q_proj, self.k_proj, self.v_proj = (nn.Linear(dim, self.internal) for _ in range(3))
        self.out_proj = nn.Linear(self.internal, dim)
    def _separate(self, x):
        b, n, c = x.shape
        return x.reshape(b, n, self.heads, c // self.heads).transpose(1, 2)
    def _recombine(self, x):
        b, h, n, c = x.shape
        return x.transpose(1, 2).reshape(b, n, h * c)
    def forward(self, q, k, v):
        q, k, v = self._separate(self.q_proj(q)), self._separate(self.k_proj(k)), self._separate(self.v_proj(v))
        _, _, _, c = q.shape
        attn = q @ k.permute(0, 1, 3, 2)
        attn = attn / math.sqrt(c)
        attn = torch.softmax(attn, dim=-1)
        return self.out_proj(self._recombine(attn @ v))

class TwoWayBlock(nn.Module):
    def __init__(self, dim, heads, mlp, skip_first_pe):
        super().__init__()
        self.self_attn = DecoderAttention(dim, heads)
        self.norm1, self.norm2, self.norm3, self.norm4 = (nn.LayerNorm(dim) for _ in range(4))
        self.cross_t2i, self.cross_i2t = DecoderAttention(dim, heads, 2), DecoderAttention(dim, heads, 2)
        self.mlp = nn.Sequential(nn.Linear(dim, mlp), nn.ReLU(), nn.Linear(mlp, dim))
        self.skip_first_pe = skip_first_pe
    def forward(self, queries, keys, query_pe, key_pe):
        if self.skip_first_pe:
            queries = self.self_attn(queries, queries, queries)
        else:
            q = queries + query_pe
            queries = queries + self.self_attn(q, q, queries)
        queries = self.norm1(queries)
        q, k = queries + query_pe, keys + key_pe
        queries = self.norm2(queries + self.cross_t2i(q, k, keys))
        queries = self.norm3(queries + self.mlp(queries))
        q, k = queries + query_pe, keys + key_pe
        keys = self.norm4(keys + self.cross_i2t(k, q, queries))
        return queries, keys

class TwoWayTransformer(nn.Module):
    def __init__(self, depth=2, dim=C, heads=2, mlp=16):
        super().__init__()
        self.layers = nn.ModuleList(TwoWayBlock(dim, heads, mlp, i == 0) for i in range(depth))
        self.final_attn = DecoderAttention(dim, heads, 2)
        self.norm_final = nn.LayerNorm(dim)
    def forward(self, image_embedding, image_pe, point_embedding):
        bs, c, h, w = image_embedding.shape
        image_embedding = image_embedding.flatten(2).permute(0, 2, 1)
        image_pe = image_pe.flatten(2).permute(0, 2, 1)
        queries, keys = point_embedding, image_embedding
        for layer in self.layers:
            queries, keys = layer(queries, keys, point_embedding, image_pe)
        q, k = queries + point_embedding, keys + image_pe
        queries = self.norm_final(queries + self.final_attn(q, k, keys))
        return queries, keys

class SamOnnxModel(nn.Module):
    def __init__(self):
        super().__init__()
        self.gaussian = nn.Parameter(torch.randn(2, C // 2))  # PositionEmbeddingRandom's buffer
        self.point_embeddings = nn.ParameterList(nn.Parameter(torch.randn(1, C)) for _ in range(4))
        self.not_a_point = nn.Parameter(torch.randn(1, C))
        self.no_mask = nn.Parameter(torch.randn(1, C))
        self.mask_downscaling = nn.Sequential(nn.Conv2d(1, 2, 2, 2), LayerNorm2d(2), nn.GELU(), nn.Conv2d(2, 4, 2, 2),
                                              LayerNorm2d(4), nn.GELU(), nn.Conv2d(4, C, 1))
        self.num_mask_tokens = 4
        self.iou_token, self.mask_tokens = nn.Embedding(1, C), nn.Embedding(4, C)
        self.transformer = TwoWayTransformer()
        self.output_upscaling = nn.Sequential(nn.ConvTranspose2d(C, C // 4, 2, 2), LayerNorm2d(C // 4), nn.GELU(),
                                              nn.ConvTranspose2d(C // 4, C // 8, 2, 2), nn.GELU())
        self.hypers = nn.ModuleList(MLP(C, C, C // 8, 3) for _ in range(4))
        self.iou_head = MLP(C, 16, 4, 3)
    def _pe_encoding(self, coords):
        coords = 2 * coords - 1
        coords = coords @ self.gaussian
        coords = 2 * np.pi * coords
        return torch.cat([torch.sin(coords), torch.cos(coords)], dim=-1)
    def get_dense_pe(self):
        y = (torch.arange(E, dtype=torch.float32) + 0.5) / E
        x = (torch.arange(E, dtype=torch.float32) + 0.5) / E
        grid = torch.stack([x[None, :].expand(E, E), y[:, None].expand(E, E)], dim=-1)
        return self._pe_encoding(grid).permute(2, 0, 1).unsqueeze(0)
    def _embed_points(self, point_coords, point_labels):
        point_coords = point_coords + 0.5
        point_coords = point_coords / S
        point_embedding = self._pe_encoding(point_coords)
        point_labels = point_labels.unsqueeze(-1).expand_as(point_embedding)
        point_embedding = point_embedding * (point_labels != -1)
        point_embedding = point_embedding + self.not_a_point * (point_labels == -1)
        for i in range(4):
            point_embedding = point_embedding + self.point_embeddings[i] * (point_labels == i)
        return point_embedding
    def _embed_masks(self, input_mask, has_mask_input):
        mask_embedding = has_mask_input * self.mask_downscaling(input_mask)
        return mask_embedding + (1 - has_mask_input) * self.no_mask.reshape(1, -1, 1, 1)
    def forward(self, image_embeddings, point_coords, point_labels, mask_input, has_mask_input, orig_im_size):
        sparse = self._embed_points(point_coords, point_labels)
        dense = self._embed_masks(mask_input, has_mask_input)
        output_tokens = torch.cat([self.iou_token.weight, self.mask_tokens.weight], dim=0)
        output_tokens = output_tokens.unsqueeze(0).expand(sparse.size(0), -1, -1)
        tokens = torch.cat((output_tokens, sparse), dim=1)
        src = torch.repeat_interleave(image_embeddings, tokens.shape[0], dim=0)
        src = src + dense
        pos_src = torch.repeat_interleave(self.get_dense_pe(), tokens.shape[0], dim=0)
        b, c, h, w = src.shape
        hs, src = self.transformer(src, pos_src, tokens)
        iou_token_out = hs[:, 0, :]
        mask_tokens_out = hs[:, 1:(1 + self.num_mask_tokens), :]
        src = src.transpose(1, 2).view(b, c, h, w)
        up = self.output_upscaling(src)
        hyper_in = torch.stack([self.hypers[i](mask_tokens_out[:, i, :]) for i in range(4)], dim=1)
        b, c, h, w = up.shape
        masks = (hyper_in @ up.view(b, c, h * w)).view(b, -1, h, w)
        scores = self.iou_head(iou_token_out)
        # mask_postprocessing (sized at run time by orig_im_size)
        upscaled = F.interpolate(masks, (S, S), mode="bilinear", align_corners=False)
        prepadded = self.resize_longest(orig_im_size).to(torch.int64)
        upscaled = upscaled[..., : prepadded[0], : prepadded[1]]
        orig = orig_im_size.to(torch.int64)
        upscaled = F.interpolate(upscaled, size=(orig[0], orig[1]), mode="bilinear", align_corners=False)
        return upscaled, scores, masks
    def resize_longest(self, input_image_size):
        input_image_size = input_image_size.to(torch.float32)
        scale = S / torch.max(input_image_size)
        return torch.floor(scale * input_image_size + 0.5)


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


def load_prepare():
    spec = importlib.util.spec_from_file_location(
        "prepare_onnx_model", os.path.join(HERE, "../../../../scripts/prepare_onnx_model.py"))
    prepare = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(prepare)
    return prepare


def export_and_prepare(model, image, raw):
    torch.onnx.export(model, image, raw, input_names=["image"], output_names=["image_embeddings"],
                      opset_version=14, do_constant_folding=True)
    if load_prepare().main(["", raw, raw.replace(".onnx", "_prepared.onnx")]) != 0:
        sys.exit(f"{raw}: prepare_onnx_model.py failed")


def full_size(out):
    os.makedirs(out, exist_ok=True)
    image = formula_image(1024)
    # MobileSAM's TinyViT-5M (mobile_sam's build_sam_vit_t), then SAM ViT-B.
    models = (("mobile_sam_tiny_vit", build_tiny_vit(img=1024, dims=(64, 128, 160, 320), depths=(2, 2, 6, 2),
                                                     heads=(2, 4, 5, 10), windows=(7, 7, 14, 7), out=256)),
              ("sam_vit_b", build(img=1024, patch=16, dim=768, depth=12, heads=12, out=256, window=14,
                                  global_idx=(2, 5, 8, 11))))
    for stem, model in models:
        with torch.no_grad():
            model(image).numpy().astype(np.float32).tofile(os.path.join(out, stem + "_embeddings.f32"))
            export_and_prepare(model, image, os.path.join(out, stem + "_torch_export.onnx"))


def main():
    if len(sys.argv) == 3 and sys.argv[1] == "--full-size":
        return full_size(sys.argv[2])
    if len(sys.argv) != 2:
        sys.exit("usage: make_torch_sam.py OUT_DIR | --full-size DIR")
    out = sys.argv[1]
    model = build()
    image = formula_image(64)
    with torch.no_grad():
        embeddings = model(image)
        export_and_prepare(model, image, os.path.join(out, "torch_export_sam_encoder.onnx"))
    # The decoder on those embeddings and the tests' prompt: point (20, 30) and the padding
    # point, no mask, a 48x64 image. Exported as segment-anything's export script does (opset
    # 17, the point count free); prepared with the options docs/masks.md gives.
    decoder = SamOnnxModel().eval()
    for m in decoder.modules():
        if isinstance(m, (nn.LayerNorm, LayerNorm2d)):
            nn.init.uniform_(m.weight, 0.8, 1.2)
            nn.init.normal_(m.bias, 0.0, 0.1)
    prompt = (embeddings, torch.tensor([[[20.0, 30.0], [0.0, 0.0]]]), torch.tensor([[1.0, -1.0]]),
              torch.zeros(1, 1, 4 * E, 4 * E), torch.tensor([0.0]), torch.tensor([48.0, 64.0]))
    raw = os.path.join(out, "torch_export_sam_decoder.onnx")
    with torch.no_grad():
        _, scores, low_res = decoder(*prompt)
        torch.onnx.export(decoder, prompt, raw,
                          input_names=["image_embeddings", "point_coords", "point_labels", "mask_input",
                                       "has_mask_input", "orig_im_size"],
                          output_names=["masks", "iou_predictions", "low_res_masks"],
                          dynamic_axes={"point_coords": {1: "num_points"}, "point_labels": {1: "num_points"}},
                          opset_version=17, do_constant_folding=True)
    if load_prepare().main(["", raw, raw.replace(".onnx", "_prepared.onnx"), "--set-input", "has_mask_input=0",
                            "--set-dim", "num_points=2", "--outputs", "iou_predictions,low_res_masks"]) != 0:
        sys.exit(f"{raw}: prepare_onnx_model.py failed")
    # MobileSAM's encoder, tiny, with the same I/O (so the same decoder reads its embeddings).
    mobile = build_tiny_vit()
    with torch.no_grad():
        mobile_embeddings = mobile(image)
        export_and_prepare(mobile, image, os.path.join(out, "torch_export_mobile_sam_encoder.onnx"))
    with open(os.path.join(out, "torch_export_sam_reference.json"), "w") as f:
        json.dump({"image": "sin(0.3 x + 0.2 y + c), 1x3x64x64", "torch": torch.__version__,
                   "image_embeddings": [float(v) for v in embeddings.numpy().reshape(-1)],
                   "mobile_sam_image_embeddings": [float(v) for v in mobile_embeddings.numpy().reshape(-1)],
                   "prompt": "point (20, 30) label 1, padding point (0, 0) label -1, no mask, image 48x64",
                   "iou_predictions": [float(v) for v in scores.numpy().reshape(-1)],
                   "low_res_masks": [float(v) for v in low_res.numpy().reshape(-1)]}, f, indent=1)
        f.write("\n")


if __name__ == "__main__":
    main()
