#!/usr/bin/python3
"""OpenCV's SCANS-mode stitching pipeline on a subset of a soffit survey, for bench/align.

  opencv_scans.py --survey DIR --out ALIGNMENT.json [--strip 0] [--cameras 0,1]
                  [--features orb|sift] [--registration-mpx 0.6] [--summary FILE]
  opencv_scans.py --survey DIR --stitch [--strip 0] [--cameras 0,1] [--summary FILE]

Registration (default): the registration half of cv::Stitcher in SCANS mode, through
cv2.detail, so that each image's transform can be read out (cv2.Stitcher in Python returns
only the panorama). Step by step what Stitcher::matchImages and estimateCameraParams do in
OpenCV 4.x for SCANS: each image scaled to --registration-mpx megapixels (Stitcher's
registrationResol, 0.6 by default; 0 or less: full resolution), features (Stitcher's default
ORB, 500 per image, or SIFT), AffineBestOf2NearestMatcher(full_affine=false, match_conf=0.3)
over every pair, leaveBiggestComponent at panoConfidenceThresh 1, AffineBasedEstimator,
BundleAdjusterAffinePartial (conf 1), no wave correction. Each image's canvas transform is
then what Stitcher's composition step uses at ORIG compositing resolution: the AffineWarper
at scale 1/work_scale with the camera's K rescaled to full resolution. It is read out by
pushing points through cv2.PyRotationWarper("affine").warpPoint, so it is OpenCV's own
mapping, not a re-derivation.

The result is written as a soffit alignment.json (docs/alignment-format.md): posed false, a
nominal canvas at the survey's GSD, canvas_from_image = the 3x3 affine from recorded pixels,
every survey image listed in survey order, the ones outside the subset, dropped by
leaveBiggestComponent or shrunk to a point by the bundle adjuster (a singular transform)
unplaced with the reason. `soffit evaluate` scores it. OpenCV knows no
lens model: it registers the recorded (distorted) pixels, while evaluate feeds undistorted
pixels through canvas_from_image; on a distortion-free survey the two are the same.

--stitch runs cv2.Stitcher_create(cv2.Stitcher_SCANS).stitch() on the same full-resolution
images, defaults untouched, and reports its status, panorama size and time.
"""
import argparse
import json
import math
import os
import sys
import time

import cv2
import numpy as np

STATUS_NAMES = {
    cv2.Stitcher_OK: "OK",
    cv2.Stitcher_ERR_NEED_MORE_IMGS: "ERR_NEED_MORE_IMGS",
    cv2.Stitcher_ERR_HOMOGRAPHY_EST_FAIL: "ERR_HOMOGRAPHY_EST_FAIL",
    cv2.Stitcher_ERR_CAMERA_PARAMS_ADJUST_FAIL: "ERR_CAMERA_PARAMS_ADJUST_FAIL",
}


def load_subset(survey_dir, strip, cameras):
    with open(os.path.join(survey_dir, "survey.json")) as f:
        survey = json.load(f)
    camera_index = {c["id"]: i for i, c in enumerate(survey["cameras"])}
    subset = [i for i, im in enumerate(survey["images"])
              if im["strip"] == strip and camera_index[im["camera"]] in cameras]
    return survey, camera_index, subset


def image_file(survey_dir, path):
    return path if os.path.isabs(path) else os.path.join(survey_dir, path)


def read_image(survey_dir, path):
    img = cv2.imread(image_file(survey_dir, path), cv2.IMREAD_COLOR)
    if img is None:
        raise SystemExit("opencv_scans: cannot read " + path)
    return img


def make_finder(name):
    if name == "orb":
        return cv2.ORB_create()  # Stitcher's default features finder
    if name == "sift":
        return cv2.SIFT_create()
    raise SystemExit("opencv_scans: unknown --features " + name)


def affine_from_warper(camera, work_scale, full_size):
    """The full-resolution image-to-panorama map that Stitcher::composePanorama uses for this
    camera at ORIG compositing resolution, as a 3x3 matrix."""
    aspect = 1.0 / work_scale
    cam = cv2.detail.CameraParams()
    cam.focal = camera.focal * aspect
    cam.aspect = camera.aspect
    cam.ppx = camera.ppx * aspect
    cam.ppy = camera.ppy * aspect
    K = cam.K().astype(np.float32)
    R = camera.R.astype(np.float32)
    warper = cv2.PyRotationWarper("affine", float(aspect))  # median focal (1) x aspect
    w, h = full_size
    src = [(0.0, 0.0), (w - 1.0, 0.0), (0.0, h - 1.0)]
    dst = [warper.warpPoint(p, K, R) for p in src]
    A = cv2.getAffineTransform(np.float32(src), np.float32(dst)).astype(np.float64)
    H = np.vstack([A, [0.0, 0.0, 1.0]])
    # The warper is affine for this camera model: a fourth point must agree.
    check = warper.warpPoint((w - 1.0, h - 1.0), K, R)
    predicted = H @ np.array([w - 1.0, h - 1.0, 1.0])
    if np.hypot(*(predicted[:2] - np.array(check))) > 1e-2 * max(1.0, aspect):
        raise SystemExit("opencv_scans: the affine warper's map is not affine here")
    return H


def register(args, survey, camera_index, subset):
    timings = {}
    work_scale = None
    features = []
    sizes = []
    finder = make_finder(args.features)
    t0 = time.monotonic()
    for k, i in enumerate(subset):
        img = read_image(args.survey, survey["images"][i]["path"])
        h, w = img.shape[:2]
        sizes.append((w, h))
        if work_scale is None:
            work_scale = 1.0 if args.registration_mpx <= 0 else min(
                1.0, math.sqrt(args.registration_mpx * 1e6 / (w * h)))
        if work_scale < 1.0:
            img = cv2.resize(img, None, fx=work_scale, fy=work_scale,
                             interpolation=cv2.INTER_LINEAR_EXACT)
        feat = cv2.detail.computeImageFeatures2(finder, img)
        feat.img_idx = k
        features.append(feat)
    timings["features_s"] = time.monotonic() - t0

    matcher = cv2.detail_AffineBestOf2NearestMatcher(False, False, 0.3)
    t0 = time.monotonic()
    pairwise = matcher.apply2(features)
    matcher.collectGarbage()
    kept = list(cv2.detail.leaveBiggestComponent(features, pairwise, 1.0))
    if len(kept) < len(features):
        # Python passes copies: cut out the component as the C++ call does in place (the
        # kept images' features and their pairs' matches, renumbered; nothing rematched).
        n = len(features)
        subset_pairs = []
        for a, i in enumerate(kept):
            for b, j in enumerate(kept):
                m = pairwise[i * n + j]
                m.src_img_idx, m.dst_img_idx = a, b
                subset_pairs.append(m)
        features = [features[k] for k in kept]
        for j, f in enumerate(features):
            f.img_idx = j
        pairwise = subset_pairs
    timings["matching_s"] = time.monotonic() - t0
    confident = sum(1 for m in pairwise if m.src_img_idx < m.dst_img_idx and m.confidence > 1.0)

    t0 = time.monotonic()
    ok, cameras = cv2.detail_AffineBasedEstimator().apply(features, pairwise, None)
    timings["estimation_s"] = time.monotonic() - t0
    status = "OK"
    if not ok:
        status = "ERR_HOMOGRAPHY_EST_FAIL"
    else:
        for c in cameras:
            c.R = c.R.astype(np.float32)
        adjuster = cv2.detail_BundleAdjusterAffinePartial()
        adjuster.setConfThresh(1.0)
        t0 = time.monotonic()
        ok, cameras = adjuster.apply(features, pairwise, cameras)
        timings["bundle_adjustment_s"] = time.monotonic() - t0
        if not ok:
            status = "ERR_CAMERA_PARAMS_ADJUST_FAIL"

    transforms, collapsed = {}, []
    if status == "OK":
        for j, k in enumerate(kept):
            H = affine_from_warper(cameras[j], work_scale, sizes[k])
            # The bundle adjuster can report success with an image shrunk to a point; such a
            # transform is no placement (and evaluate rejects a singular one).
            if abs(np.linalg.det(H[:2, :2])) < 1e-6:
                collapsed.append(subset[k])
            else:
                transforms[subset[k]] = H
    info = {
        "opencv": cv2.__version__, "features": args.features,
        "registration_mpx": args.registration_mpx, "work_scale": work_scale,
        "images": len(subset), "kept_by_leaveBiggestComponent": len(kept),
        "mean_keypoints": float(np.mean([len(f.getKeypoints()) for f in features])) if features else 0,
        "confident_pairs": confident, "collapsed": len(collapsed), "status": status,
        "timings": timings,
    }
    return transforms, collapsed, info, sizes


def write_alignment(args, survey, camera_index, subset, transforms, collapsed, sizes, status,
                    seconds):
    gsd = survey.get("output", {}).get("gsd_mm", 0.5) / 1000.0
    size_of = {i: sizes[k] for k, i in enumerate(subset)}
    # Shift the panorama so its bounding box starts at canvas pixel (0, 0).
    corners = []
    for i, H in transforms.items():
        w, h = size_of[i]
        for x, y in ((0, 0), (w - 1, 0), (0, h - 1), (w - 1, h - 1)):
            p = H @ np.array([x, y, 1.0])
            corners.append(p[:2] / p[2])
    if corners:
        lo, hi = np.min(corners, axis=0), np.max(corners, axis=0)
    else:
        lo, hi = np.zeros(2), np.ones(2)
    shift = np.array([[1.0, 0.0, -lo[0]], [0.0, 1.0, -lo[1]], [0.0, 0.0, 1.0]])
    width = int(math.ceil(hi[0] - lo[0])) + 1
    height = int(math.ceil(hi[1] - lo[1])) + 1
    in_subset = set(subset)
    subset_text = "strip %d, cameras %s" % (args.strip, ",".join(str(c) for c in sorted(args.cameras)))
    images, dropped = [], []
    for i, s in enumerate(survey["images"]):
        im = {"index": i, "path": s["path"], "camera": camera_index[s["camera"]],
              "strip": s["strip"], "order": s["order"]}
        if i in transforms:
            H = shift @ transforms[i]
            H = H / H[2, 2]
            im["placed"] = True
            im["canvas_from_image"] = [float(x) for x in H.reshape(-1)]
        else:
            if i not in in_subset:
                reason = "not in the OpenCV subset (%s)" % subset_text
            elif i in collapsed:
                reason = "OpenCV's bundle adjustment collapsed its transform (singular)"
            elif status != "OK":
                reason = "OpenCV registration failed: " + status
            else:
                reason = "left out by OpenCV's leaveBiggestComponent (confidence < 1)"
            im["placed"] = False
            im["reason"] = reason
            if i in in_subset:
                dropped.append({"what": "image %d (%s)" % (i, s["path"]), "reason": reason})
        images.append(im)
    alignment = {
        "format": "soffit-alignment", "version": 1,
        "survey_name": survey.get("name", ""),
        "survey_manifest": os.path.join(args.survey, "survey.json"),
        "posed": False,
        "canvas": {
            "plane": {"id": "opencv-scans-nominal", "origin": [0.0, 0.0, 0.0],
                      "u_axis": [1.0, 0.0, 0.0], "v_axis": [0.0, 1.0, 0.0],
                      "extent": {"u": [0.0, width * gsd], "v": [0.0, height * gsd]}},
            "gsd_m": gsd, "width": width, "height": height},
        "images": images,
        "dropped": dropped,
        "seconds": seconds,
    }
    tmp = args.out + ".tmp"
    with open(tmp, "w") as f:
        json.dump(alignment, f, indent=1)
        f.write("\n")
    os.replace(tmp, args.out)
    return [width, height]


def stitch(args, survey, subset):
    t0 = time.monotonic()
    imgs = [read_image(args.survey, survey["images"][i]["path"]) for i in subset]
    read_s = time.monotonic() - t0
    stitcher = cv2.Stitcher_create(cv2.Stitcher_SCANS)
    t0 = time.monotonic()
    status, pano = stitcher.stitch(imgs)
    seconds = time.monotonic() - t0
    info = {"opencv": cv2.__version__, "images": len(subset),
            "status": STATUS_NAMES.get(status, str(status)), "read_s": read_s,
            "stitch_s": seconds,
            "panorama": None if pano is None or status != cv2.Stitcher_OK else
            [int(pano.shape[1]), int(pano.shape[0])]}
    if args.pano and pano is not None and status == cv2.Stitcher_OK:
        scale = min(1.0, 4000.0 / pano.shape[1])
        cv2.imwrite(args.pano, cv2.resize(pano, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA))
    return info


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--survey", required=True, help="a soffit synth folder (survey.json, images/)")
    p.add_argument("--strip", type=int, default=0)
    p.add_argument("--cameras", default="0,1", help="camera indices of the subset")
    p.add_argument("--out", help="alignment.json to write (registration mode)")
    p.add_argument("--features", default="orb", choices=["orb", "sift"])
    p.add_argument("--registration-mpx", type=float, default=0.6)
    p.add_argument("--stitch", action="store_true", help="run cv2.Stitcher SCANS instead")
    p.add_argument("--pano", help="with --stitch: write a preview of the panorama (4000 px wide)")
    p.add_argument("--summary", help="write what happened as JSON")
    args = p.parse_args()
    args.cameras = {int(c) for c in args.cameras.split(",") if c != ""}
    survey, camera_index, subset = load_subset(args.survey, args.strip, args.cameras)
    if not subset:
        raise SystemExit("opencv_scans: the subset is empty")
    if args.stitch:
        info = stitch(args, survey, subset)
    else:
        if not args.out:
            raise SystemExit("opencv_scans: --out is required without --stitch")
        t0 = time.monotonic()
        transforms, collapsed, info, sizes = register(args, survey, camera_index, subset)
        seconds = time.monotonic() - t0
        info["seconds"] = seconds
        info["canvas"] = write_alignment(args, survey, camera_index, subset, transforms, collapsed,
                                         sizes, info["status"], seconds)
    print(json.dumps(info), file=sys.stderr)
    if args.summary:
        with open(args.summary, "w") as f:
            json.dump(info, f, indent=1)
            f.write("\n")
    return 0 if info["status"] == "OK" else 3


if __name__ == "__main__":
    sys.exit(main())
