#!/usr/bin/python3
"""Small helpers for bench/align/run.sh: subsets of a survey, alignments restricted to or
expanded from a subset, and the result table. Standard library only.

  alignment_tools.py layout SURVEY_DIR CSV [--strip S --cameras 0,1] [--merge-cameras]
  alignment_tools.py subset-survey SURVEY_DIR OUT_JSON --strip S --cameras 0,1
  alignment_tools.py restrict ALIGNMENT SURVEY_DIR OUT --strip S --cameras 0,1
  alignment_tools.py expand ALIGNMENT SURVEY_DIR OUT --reason TEXT
  alignment_tools.py row TSV LABEL --eval EVAL_JSON [--alignment A] [--time TIME_LOG]
                         [--stderr LOG] [--seconds S] [--note TEXT]
  alignment_tools.py table TSV [TITLE]

A subset is one strip and some of the rig's cameras (indices into survey.json's cameras).
Images outside it stay in an alignment's list, unplaced with a reason, because
`soffit evaluate` wants the truth's images in the truth's order.
"""
import argparse
import csv
import json
import math
import os
import re
import sys


def load_survey(survey_dir):
    with open(os.path.join(survey_dir, "survey.json")) as f:
        survey = json.load(f)
    camera_index = {c["id"]: i for i, c in enumerate(survey["cameras"])}
    return survey, camera_index


def in_subset(image, camera_index, strip, cameras):
    return image["strip"] == strip and camera_index[image["camera"]] in cameras


def parse_cameras(text):
    return {int(c) for c in text.split(",") if c != ""}


def subset_reason(strip, cameras):
    return "not in the compared subset (strip %d, cameras %s)" % (
        strip, ",".join(str(c) for c in sorted(cameras)))


def write_json(path, value):
    tmp = path + ".tmp"
    with open(tmp, "w") as f:
        json.dump(value, f, indent=1)
        f.write("\n")
    os.replace(tmp, path)


def cmd_layout(args):
    """The folder form's layout. By default with the camera column (the survey camera's id),
    so each rig camera is a camera of its own with its own lens, and an instant's images
    share its order. With --merge-cameras, the old form without the column: one camera per
    image size, so the rig's cameras share one camera, and (strip, order) must be unique per
    image: order = order * cameras + camera."""
    survey, camera_index = load_survey(args.survey_dir)
    n = len(survey["cameras"])
    cameras = parse_cameras(args.cameras) if args.cameras else None
    with open(args.csv, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["path", "strip", "order"] + ([] if args.merge_cameras else ["camera"]))
        for im in survey["images"]:
            if cameras is not None and not in_subset(im, camera_index, args.strip, cameras):
                continue
            if args.merge_cameras:
                w.writerow([im["path"], im["strip"], im["order"] * n + camera_index[im["camera"]]])
            else:
                w.writerow([im["path"], im["strip"], im["order"], im["camera"]])


def cmd_subset_survey(args):
    survey, camera_index = load_survey(args.survey_dir)
    cameras = parse_cameras(args.cameras)
    survey["images"] = [im for im in survey["images"]
                        if in_subset(im, camera_index, args.strip, cameras)]
    survey["name"] = survey.get("name", "survey") + "-strip%d-subset" % args.strip
    write_json(args.out, survey)


def unplace(image, reason):
    image["placed"] = False
    image["reason"] = reason
    image.pop("canvas_from_image", None)


def cmd_restrict(args):
    """Marks every image outside the subset unplaced, so evaluate scores (and fits its gauge
    to) the subset alone."""
    survey, camera_index = load_survey(args.survey_dir)
    cameras = parse_cameras(args.cameras)
    with open(args.alignment) as f:
        a = json.load(f)
    reason = subset_reason(args.strip, cameras)
    for im, s in zip(a["images"], survey["images"]):
        if not in_subset(s, camera_index, args.strip, cameras) and im["placed"]:
            unplace(im, reason)
    write_json(args.out, a)


def cmd_expand(args):
    """An alignment of a sub-survey (same paths) put back into the full survey's image list."""
    survey, camera_index = load_survey(args.survey_dir)
    with open(args.alignment) as f:
        a = json.load(f)
    by_path = {os.path.normpath(im["path"]): im for im in a["images"]}
    new_index = {}
    images = []
    for i, s in enumerate(survey["images"]):
        im = by_path.get(os.path.normpath(s["path"]))
        if im is not None:
            new_index[im["index"]] = i
            im = dict(im)
        else:
            im = {"path": s["path"], "placed": False, "reason": args.reason}
        im["index"] = i
        im["camera"] = camera_index[s["camera"]]
        im["strip"] = s["strip"]
        im["order"] = s["order"]
        images.append(im)
    a["images"] = images
    pairs = []
    for p in a.get("pairs", []):
        if p["a"] in new_index and p["b"] in new_index:
            p["a"], p["b"] = new_index[p["a"]], new_index[p["b"]]
            pairs.append(p)
    a["pairs"] = pairs
    write_json(args.out, a)


def parse_time_log(path):
    """(wall s, user + system cpu s, peak RSS MiB) from /usr/bin/time -v's report."""
    wall = cpu = rss = None
    if path and os.path.exists(path):
        with open(path) as f:
            for line in f:
                value = line.rsplit(": ", 1)[-1].strip()
                if "Elapsed (wall clock)" in line:
                    t = value.split(":")
                    wall = sum(float(x) * 60 ** k for k, x in enumerate(reversed(t)))
                elif "User time (seconds)" in line or "System time (seconds)" in line:
                    cpu = (cpu or 0.0) + float(value)
                elif "Maximum resident set size" in line:
                    rss = int(value) / 1024.0
    return wall, cpu, rss


def fmt(x, digits=2):
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "-"
    return "%.*f" % (digits, x)


COLUMNS = ["configuration", "placed/total", "reg median px", "reg p95 px", "reg max px",
           "abs median px", "drift max px/100 fr", "align s", "wall s", "cpu s", "peak RSS MiB",
           "notes"]


def cmd_row(args):
    ev = {}
    if args.eval and os.path.exists(args.eval) and os.path.getsize(args.eval) > 0:
        with open(args.eval) as f:
            ev = json.load(f)
    seconds = args.seconds
    if seconds is None and args.alignment and os.path.exists(args.alignment):
        with open(args.alignment) as f:
            seconds = json.load(f).get("seconds")
    wall, cpu, rss = parse_time_log(args.time)
    notes = [args.note] if args.note else []
    if args.stderr and os.path.exists(args.stderr):
        with open(args.stderr) as f:
            text = f.read()
        m = re.search(r"(\d+) of (\d+) pairs used \((\d+) reused from the store, (\d+) not matched\)",
                      text)
        if m:
            notes.append("pairs used %s/%s, %s reused" % (m.group(1), m.group(2), m.group(3)))
        m = re.search(r"selection kept (\d+) of (\d+)", text)
        if m:
            notes.append("selected %s/%s" % (m.group(1), m.group(2)))
    if ev:
        reg, ab, drift, ims = ev["registration"], ev["absolute"], ev["drift"], ev["images"]
        cells = ["%d/%d" % (ims["placed"], ims["total"]), fmt(reg["median_px"]),
                 fmt(reg["p95_px"]), fmt(reg["max_px"]),
                 fmt(ab["median_px"]) if ab.get("meaningful", True) else "n/a",
                 fmt(drift.get("max_slope_px_per_100_frames"))]
    else:
        cells = ["failed", "-", "-", "-", "-", "-"]
    cells += [fmt(seconds, 1), fmt(wall, 1), fmt(cpu, 1), fmt(rss, 0), "; ".join(notes)]
    with open(args.tsv, "a") as f:
        f.write("\t".join([args.label] + cells) + "\n")


def cmd_table(args):
    if not os.path.exists(args.tsv):
        return
    with open(args.tsv) as f:
        rows = [line.rstrip("\n").split("\t") for line in f if line.strip()]
    if not rows:
        return
    header = COLUMNS if len(rows[0]) == len(COLUMNS) else ["column %d" % i for i in range(len(rows[0]))]
    if rows[0][0] == "#":
        header, rows = rows[0][1:], rows[1:]
    if args.title:
        print("\n### " + args.title + "\n")
    print("| " + " | ".join(header) + " |")
    print("|" + "|".join("---" for _ in header) + "|")
    for r in rows:
        print("| " + " | ".join(r) + " |")


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="cmd", required=True)
    s = sub.add_parser("layout")
    s.add_argument("survey_dir"); s.add_argument("csv")
    s.add_argument("--strip", type=int, default=0); s.add_argument("--cameras")
    s.add_argument("--merge-cameras", action="store_true")
    s.set_defaults(fn=cmd_layout)
    s = sub.add_parser("subset-survey")
    s.add_argument("survey_dir"); s.add_argument("out")
    s.add_argument("--strip", type=int, default=0); s.add_argument("--cameras", default="0,1")
    s.set_defaults(fn=cmd_subset_survey)
    s = sub.add_parser("restrict")
    s.add_argument("alignment"); s.add_argument("survey_dir"); s.add_argument("out")
    s.add_argument("--strip", type=int, default=0); s.add_argument("--cameras", default="0,1")
    s.set_defaults(fn=cmd_restrict)
    s = sub.add_parser("expand")
    s.add_argument("alignment"); s.add_argument("survey_dir"); s.add_argument("out")
    s.add_argument("--reason", required=True)
    s.set_defaults(fn=cmd_expand)
    s = sub.add_parser("row")
    s.add_argument("tsv"); s.add_argument("label")
    s.add_argument("--eval"); s.add_argument("--alignment"); s.add_argument("--time")
    s.add_argument("--stderr"); s.add_argument("--seconds", type=float); s.add_argument("--note")
    s.set_defaults(fn=cmd_row)
    s = sub.add_parser("table")
    s.add_argument("tsv"); s.add_argument("title", nargs="?")
    s.set_defaults(fn=cmd_table)
    args = p.parse_args()
    args.fn(args)


if __name__ == "__main__":
    sys.exit(main())
