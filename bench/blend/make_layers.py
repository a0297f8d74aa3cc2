#!/usr/bin/python3
"""Makes a blending benchmark: a concrete-like truth texture and overlapping RGBA layers cut
from it, as nona would write them (8-bit RGBA TIFF, XPOSITION/YPOSITION at 150 dpi,
PIXAR_IMAGEFULLWIDTH/LENGTH, associated alpha), each with its own brightness gain and tint
and a slightly rotated footprint (what a warped photo covers inside its bounding box).

    make_layers.py OUT_DIR --cols C --rows R --layer-w W --layer-h H --overlap F [--seed S]

Writes OUT_DIR/truth.tif (RGB), OUT_DIR/layer_NNN.tif and OUT_DIR/layers.json (positions,
for peers that do not read TIFF position tags). Needs numpy and OpenCV (python3-opencv).
"""
import argparse
import json
import math
import os
import struct

import cv2
import numpy as np


def texture(w, h, rng):
    """Board-marked concrete: multi-octave noise, aggregate speckle, formwork boards and a few
    dark cracks, in 8-bit sRGB-ish RGB."""
    base = np.zeros((h, w), np.float32)
    amp = 1.0
    for octave in range(7):
        cell = max(2, int(512 / 2 ** octave))
        gh, gw = h // cell + 3, w // cell + 3
        grid = rng.standard_normal((gh, gw)).astype(np.float32)
        up = cv2.resize(grid, (gw * cell, gh * cell), interpolation=cv2.INTER_CUBIC)
        base += amp * up[:h, :w]
        amp *= 0.62
    base = (base - base.mean()) / (base.std() + 1e-6)
    speck = rng.standard_normal((h, w)).astype(np.float32)
    speck = cv2.GaussianBlur(speck, (0, 0), 0.8)
    boards = 0.06 * np.sign(np.sin(np.arange(h, dtype=np.float32) * (2 * math.pi / 700.0)))[:, None]
    grey = 0.55 + 0.09 * base + 0.05 * speck + boards
    cracks = np.zeros((h, w), np.uint8)
    for _ in range(max(3, (w * h) // 4_000_000)):
        x, y = rng.uniform(0, w), rng.uniform(0, h)
        ang = rng.uniform(0, 2 * math.pi)
        pts = []
        for _ in range(60):
            pts.append((int(x), int(y)))
            ang += rng.normal(0, 0.25)
            x += 25 * math.cos(ang)
            y += 25 * math.sin(ang)
        cv2.polylines(cracks, [np.array(pts, np.int32)], False, 255, thickness=2, lineType=cv2.LINE_AA)
    grey -= 0.35 * cracks.astype(np.float32) / 255.0
    rgb = np.stack([grey * 1.02, grey, grey * 0.95], axis=-1)
    return np.clip(rgb * 255.0 + 0.5, 0, 255).astype(np.uint8)


def write_tiff(path, pixels, x=None, y=None, full=None, alpha=False):
    """A baseline little-endian TIFF, uncompressed, one strip per 64 rows."""
    h, w, spp = pixels.shape
    rows_per_strip = 64
    strips = [pixels[r:r + rows_per_strip].tobytes() for r in range(0, h, rows_per_strip)]
    entries = []  # (tag, type, count, value bytes)
    def short(tag, *v): entries.append((tag, 3, len(v), struct.pack('<%dH' % len(v), *v)))
    def long_(tag, *v): entries.append((tag, 4, len(v), struct.pack('<%dI' % len(v), *v)))
    def rational(tag, value):
        num, den = int(round(value * 1_000_000)), 1_000_000
        entries.append((tag, 5, 1, struct.pack('<II', num, den)))
    long_(256, w)
    long_(257, h)
    short(258, *([8] * spp))
    short(259, 1)
    short(262, 2)
    long_(273, *([0] * len(strips)))  # patched below
    short(277, spp)
    long_(278, rows_per_strip)
    long_(279, *[len(s) for s in strips])
    res = 150.0
    rational(282, res)
    rational(283, res)
    short(284, 1)
    short(296, 2)
    if x is not None:
        rational(286, x / res)
        rational(287, y / res)
    if alpha:
        short(338, 1)  # associated alpha, as nona writes
    if full is not None:
        long_(33300, full[0])
        long_(33301, full[1])
    entries.sort(key=lambda e: e[0])
    ifd_size = 2 + 12 * len(entries) + 4
    data_at = 8 + ifd_size
    extra = b''
    offsets = {}
    for tag, typ, count, val in entries:
        if len(val) > 4:
            offsets[tag] = data_at + len(extra)
            extra += val + (b'\0' if len(val) % 2 else b'')
    strip_at = data_at + len(extra)
    strip_offsets, at = [], strip_at
    for s in strips:
        strip_offsets.append(at)
        at += len(s)
    out = bytearray(b'II*\0' + struct.pack('<I', 8))
    out += struct.pack('<H', len(entries))
    patched_extra = bytearray(extra)
    for tag, typ, count, val in entries:
        if tag == 273:
            val = struct.pack('<%dI' % len(strip_offsets), *strip_offsets)
            if len(val) > 4:
                o = offsets[tag] - data_at
                patched_extra[o:o + len(val)] = val
        if len(val) > 4:
            out += struct.pack('<HHII', tag, typ, count, offsets[tag])
        else:
            out += struct.pack('<HHI', tag, typ, count) + val.ljust(4, b'\0')
    out += struct.pack('<I', 0)
    out += patched_extra
    with open(path, 'wb') as f:
        f.write(out)
        for s in strips:
            f.write(s)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument('out')
    ap.add_argument('--cols', type=int, default=4)
    ap.add_argument('--rows', type=int, default=4)
    ap.add_argument('--layer-w', type=int, default=2000)
    ap.add_argument('--layer-h', type=int, default=1500)
    ap.add_argument('--overlap', type=float, default=0.17)
    ap.add_argument('--seed', type=int, default=1)
    # The layers' exposure differences: gain in 1 +- G, tint per channel in 1 +- T (0 and 0:
    # identical crops, which a blend should give back as the truth).
    ap.add_argument('--gain-spread', type=float, default=0.15)
    ap.add_argument('--tint-spread', type=float, default=0.03)
    a = ap.parse_args()
    rng = np.random.default_rng(a.seed)
    os.makedirs(a.out, exist_ok=True)
    step_x = int(a.layer_w * (1 - a.overlap))
    step_y = int(a.layer_h * (1 - a.overlap))
    cw = a.layer_w + (a.cols - 1) * step_x
    ch = a.layer_h + (a.rows - 1) * step_y
    truth = texture(cw, ch, rng)
    write_tiff(os.path.join(a.out, 'truth.tif'), truth)
    jitter = int(0.02 * min(a.layer_w, a.layer_h))
    layers = []
    for r in range(a.rows):
        for c in range(a.cols):
            x = min(max(0, c * step_x + int(rng.integers(-jitter, jitter + 1))), cw - a.layer_w)
            y = min(max(0, r * step_y + int(rng.integers(-jitter, jitter + 1))), ch - a.layer_h)
            crop = truth[y:y + a.layer_h, x:x + a.layer_w].astype(np.float32)
            # Drawn whatever the spreads, so the layers' placement does not depend on them.
            gain = rng.uniform(1 - a.gain_spread, 1 + a.gain_spread)
            tint = 1.0 + rng.uniform(-a.tint_spread, a.tint_spread, 3)
            rgb = np.clip(crop * gain * tint[None, None, :] + 0.5, 0, 255).astype(np.uint8)
            # A footprint rotated by up to 1.5 degrees and inset so it fits its box.
            ang = math.radians(rng.uniform(-1.5, 1.5))
            hw, hh = a.layer_w / 2, a.layer_h / 2
            inset = abs(math.sin(ang)) * max(hw, hh) + 2
            quad = []
            for sx, sy in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
                px, py = sx * (hw - inset), sy * (hh - inset)
                quad.append((hw + px * math.cos(ang) - py * math.sin(ang),
                             hh + px * math.sin(ang) + py * math.cos(ang)))
            mask = np.zeros((a.layer_h, a.layer_w), np.uint8)
            cv2.fillConvexPoly(mask, np.array(quad, np.float32).round().astype(np.int32), 255)
            rgb[mask == 0] = 0
            rgba = np.dstack([rgb, mask])
            name = 'layer_%03d.tif' % len(layers)
            write_tiff(os.path.join(a.out, name), rgba, x, y, (cw, ch), alpha=True)
            layers.append({'file': name, 'x': x, 'y': y, 'gain': gain})
    with open(os.path.join(a.out, 'layers.json'), 'w') as f:
        json.dump({'canvas': [cw, ch], 'layers': layers}, f, indent=1)
    print('%d layers of %dx%d on a %dx%d canvas (%.1f MP)' % (len(layers), a.layer_w, a.layer_h,
                                                                cw, ch, cw * ch / 1e6))


if __name__ == '__main__':
    main()
