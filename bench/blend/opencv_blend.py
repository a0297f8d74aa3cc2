#!/usr/bin/python3
"""The OpenCV peer: cv2.detail_MultiBandBlender (5 bands, CPU) on the same layers, with the
same nearest-feature seams soffit uses (each canvas pixel to the valid layer whose alpha
border is farthest, from cv2.distanceTransform of each layer's alpha).

    opencv_blend.py LAYER_DIR OUT.tif [--bands 5]

Reads LAYER_DIR/layers.json for the positions (OpenCV does not read TIFF position tags).
Writes an uncompressed RGBA TIFF of the whole canvas.
"""
import argparse
import json
import os

import cv2
import numpy as np


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument('layers')
    ap.add_argument('out')
    ap.add_argument('--bands', type=int, default=5)
    a = ap.parse_args()
    with open(os.path.join(a.layers, 'layers.json')) as f:
        meta = json.load(f)
    cw, ch = meta['canvas']
    best = np.full((ch, cw), -1.0, np.float32)
    owner = np.full((ch, cw), -1, np.int16)
    for k, l in enumerate(meta['layers']):
        alpha = cv2.imread(os.path.join(a.layers, l['file']), cv2.IMREAD_UNCHANGED)[:, :, 3]
        valid = (alpha >= 128).astype(np.uint8)
        dist = cv2.distanceTransform(valid, cv2.DIST_L2, 3)
        dist[valid == 0] = -1
        h, w = dist.shape
        b = best[l['y']:l['y'] + h, l['x']:l['x'] + w]
        o = owner[l['y']:l['y'] + h, l['x']:l['x'] + w]
        take = dist > b
        b[take] = dist[take]
        o[take] = k
    blender = cv2.detail_MultiBandBlender(0, a.bands)
    blender.prepare((0, 0, cw, ch))
    for k, l in enumerate(meta['layers']):
        img = cv2.imread(os.path.join(a.layers, l['file']), cv2.IMREAD_UNCHANGED)
        h, w = img.shape[:2]
        mask = ((owner[l['y']:l['y'] + h, l['x']:l['x'] + w] == k) * 255).astype(np.uint8)
        blender.feed(img[:, :, :3].copy(), mask, (l['x'], l['y']))
    result, result_mask = blender.blend(None, None)
    out = np.dstack([np.clip(result, 0, 255).astype(np.uint8), result_mask])
    cv2.imwrite(a.out, out, [cv2.IMWRITE_TIFF_COMPRESSION, 1])


if __name__ == '__main__':
    main()
