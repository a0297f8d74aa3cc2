#!/usr/bin/python3
"""Quality of blended results against the truth texture the layers were cut from.

    metrics.py LAYER_DIR NAME=OUT.tif ...

PSNR (dB, 8-bit) over the pixels every result covers. Seam visibility: the mean gradient
magnitude of the error image (result - truth) on seam pixels over its mean elsewhere. The
layers differ by brightness gains, so a hard cut puts a step into the error image at every
seam (ratio well above 1) and a smooth blend spreads it (ratio near 1). Seam pixels are the
borders of the nearest-feature owner map (the seams soffit and the OpenCV peer use; Enblend
starts from the same rule and then optimises its seam lines). A hard cut along those seams
is scored too, as the scale. Pixels within 16 px of the union's edge are left out. The two
means are printed as well (grey levels per pixel): where a result is nearly exact (layers at
one exposure) both are close to 0 and their ratio says little on its own.
"""
import json
import os
import sys

import cv2
import numpy as np


def load_rgba(path, cw, ch):
    im = cv2.imread(path, cv2.IMREAD_UNCHANGED)
    if im is None:
        raise SystemExit('cannot read ' + path)
    if im.shape[2] == 3:
        im = np.dstack([im, np.full(im.shape[:2], 255, np.uint8)])
    if im.dtype == np.uint16:
        im = (im / 257.0 + 0.5).astype(np.uint8)
    if im.shape[0] != ch or im.shape[1] != cw:
        # Enblend crops its output to the layers' union and places it by XPOSITION/YPOSITION,
        # as nona places a layer: put it back on the canvas.
        x, y = position(path)
        h, w = im.shape[:2]
        if x < 0 or y < 0 or x + w > cw or y + h > ch:
            raise SystemExit('%s is %dx%d at (%d, %d), not inside the %dx%d canvas'
                             % (path, w, h, x, y, cw, ch))
        full = np.zeros((ch, cw, 4), np.uint8)
        full[y:y + h, x:x + w] = im
        im = full
    return im


def position(path):
    """The pixel offset a TIFF's XPOSITION/YPOSITION give (0, 0 without them)."""
    import tifffile
    with tifffile.TiffFile(path) as tif:
        tags = tif.pages[0].tags
        def value(name):
            t = tags.get(name)
            if t is None:
                return None
            v = t.value
            return v[0] / v[1] if isinstance(v, tuple) else float(v)
        xp, yp = value('XPosition'), value('YPosition')
        if xp is None or yp is None:
            return 0, 0
        xr, yr = value('XResolution') or 1.0, value('YResolution') or 1.0
        return int(round(xp * xr)), int(round(yp * yr))


def main():
    layer_dir = sys.argv[1]
    with open(os.path.join(layer_dir, 'layers.json')) as f:
        meta = json.load(f)
    cw, ch = meta['canvas']
    truth = cv2.imread(os.path.join(layer_dir, 'truth.tif'), cv2.IMREAD_UNCHANGED)[:, :, ::-1]
    truth = np.ascontiguousarray(truth)  # RGB, 8-bit: the errors are taken band by band
    best = np.full((ch, cw), -1.0, np.float32)
    owner = np.full((ch, cw), -1, np.int16)
    hard = np.zeros((ch, cw, 3), np.uint8)
    for k, l in enumerate(meta['layers']):
        img = cv2.imread(os.path.join(layer_dir, l['file']), cv2.IMREAD_UNCHANGED)
        valid = (img[:, :, 3] >= 128).astype(np.uint8)
        dist = cv2.distanceTransform(valid, cv2.DIST_L2, 3)
        dist[valid == 0] = -1
        h, w = dist.shape
        sl = (slice(l['y'], l['y'] + h), slice(l['x'], l['x'] + w))
        take = dist > best[sl]
        best[sl][take] = dist[take]
        owner[sl][take] = k
        hard[sl][take] = img[:, :, 2::-1][take]
    covered = owner >= 0
    seam = np.zeros((ch, cw), bool)
    seam[:, 1:] |= (owner[:, 1:] != owner[:, :-1]) & covered[:, 1:] & covered[:, :-1]
    seam[1:, :] |= (owner[1:, :] != owner[:-1, :]) & covered[1:, :] & covered[:-1, :]
    seam = cv2.dilate(seam.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
    inner = cv2.erode(covered.astype(np.uint8), np.ones((33, 33), np.uint8)) > 0
    results = [('hard cut', hard, covered)]
    for arg in sys.argv[2:]:
        name, path = arg.split('=', 1)
        im = load_rgba(path, cw, ch)
        results.append((name, im[:, :, 2::-1].copy(), im[:, :, 3] > 0))
    common = inner.copy()
    for _, _, cov in results:
        common &= cov
    print('%-12s %9s %12s %11s %11s' % ('result', 'PSNR dB', 'seam ratio', 'on seams', 'elsewhere'))
    # Bands of rows, each with one row either side for the 3x3 Sobel (the same values as over
    # the whole image, whose edges it reflects), so memory stays a few bands of floats
    # whatever the canvas (whole, a 165-MP canvas took 16 GB).
    band = 512
    for name, rgb, _ in results:
        sq, n, on_sum, on_n, off_sum, off_n = 0.0, 0, 0.0, 0, 0.0, 0
        for y0 in range(0, ch, band):
            y1 = min(ch, y0 + band)
            a, b = max(0, y0 - 1), min(ch, y1 + 1)
            err = rgb[a:b].astype(np.float32) - truth[a:b].astype(np.float32)
            core = slice(y0 - a, y0 - a + (y1 - y0))
            c = common[y0:y1]
            sq += float(np.sum((err[core][c].astype(np.float64)) ** 2))
            n += 3 * int(c.sum())
            e = err.mean(axis=2)
            gx = cv2.Sobel(e, cv2.CV_32F, 1, 0, ksize=3) / 8
            gy = cv2.Sobel(e, cv2.CV_32F, 0, 1, ksize=3) / 8
            g = np.sqrt(gx * gx + gy * gy)[core]
            sm = seam[y0:y1]
            on_sum += float(g[sm & c].astype(np.float64).sum())
            on_n += int((sm & c).sum())
            off_sum += float(g[~sm & c].astype(np.float64).sum())
            off_n += int((~sm & c).sum())
        mse = sq / max(n, 1)
        psnr = 10 * np.log10(255.0 ** 2 / max(mse, 1e-12))
        on = on_sum / max(on_n, 1)
        off = off_sum / max(off_n, 1)
        ratio = on / off if off > 0 else float('nan')
        print('%-12s %9.2f %12.3f %11.4f %11.4f' % (name, psnr, ratio, on, off))


if __name__ == '__main__':
    main()
