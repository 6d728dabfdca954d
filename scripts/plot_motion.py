#!/usr/bin/env python3
"""Bar chart of how rigid each part is, from report.json's "motion" (numpy and zlib only).

    plot_motion.py OUTDIR -o residuals.png [--scale 2]

One pair of bars per segment, in label order: RMS residual (dark) and max residual (light), as a
percentage of the part's size (rest bounding-box diagonal). The y axis has a gridline every 5 %
(labelled) and the segment labels run along the x axis.
"""
import argparse
import json
import os
import struct
import zlib

import numpy as np

# 3 x 5 pixel glyphs, rows top to bottom, 1 = ink.
GLYPHS = {
    "0": "111101101101111", "1": "010110010010111", "2": "111001111100111", "3": "111001111001111",
    "4": "101101111001001", "5": "111100111001111", "6": "111100111101111", "7": "111001001001001",
    "8": "111101111101111", "9": "111101111001111", "%": "101001010100101", ".": "000000000000010",
}


def text(img, x, y, s, colour, px=2):
    for ch in s:
        g = GLYPHS.get(ch)
        if g:
            for i, bit in enumerate(g):
                if bit == "1":
                    r, c = divmod(i, 3)
                    img[y + r * px:y + (r + 1) * px, x + c * px:x + (c + 1) * px] = colour
        x += 4 * px


def png(path, img):
    h, w, _ = img.shape
    raw = b"".join(b"\x00" + img[r].tobytes() for r in range(h))

    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    with open(path, "wb") as f:
        f.write(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
                + chunk(b"IDAT", zlib.compress(raw, 9)) + chunk(b"IEND", b""))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("outdir")
    ap.add_argument("-o", "--output", required=True)
    a = ap.parse_args()
    with open(os.path.join(a.outdir, "report.json")) as f:
        segs = json.load(f)["motion"]["segments"]
    rms = np.array([s["rms_fraction"] for s in segs]) * 100
    mx = np.array([s["max_fraction"] for s in segs]) * 100
    top = max(5.0, float(np.ceil(mx.max() / 5) * 5))
    bar, gap, left, bottom, height = 10, 8, 44, 24, 220
    width = left + len(segs) * (2 * bar + gap) + gap
    img = np.full((height + bottom + 10, width, 3), 255, np.uint8)
    y0 = 10 + height  # the x axis
    for k in range(int(top // 5) + 1):
        y = y0 - int(round(k * 5 / top * height))
        img[y, left - 4:] = (215, 215, 215)
        label = f"{k * 5}%"
        text(img, left - 8 - 8 * len(label), y - 5, label, (90, 90, 90))
    img[10:y0 + 1, left - 1] = (0, 0, 0)
    img[y0, left - 1:] = (0, 0, 0)
    for i in range(len(segs)):
        x = left + gap + i * (2 * bar + gap)
        for j, (v, colour) in enumerate(((rms[i], (40, 90, 160)), (mx[i], (150, 190, 230)))):
            h = int(round(min(v, top) / top * height))
            img[y0 - h:y0, x + j * bar:x + (j + 1) * bar] = colour
        text(img, x + bar - 4 * len(str(i)) + 1, y0 + 6, str(i), (0, 0, 0))
    png(a.output, img)


if __name__ == "__main__":
    main()
