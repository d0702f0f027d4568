"""OpenCV's aruco module on a folder of images: the independent reference
that tests/tag_opencv.rs checks GUARD's ArUco detector against.

    .venv/bin/python scripts/check/aruco_reference.py DIR --dict DICT_4X4_50 --side-m 0.16 --hfov-deg 90

First writes blurred copies of the images named `*-sharp.png` (Gaussian,
sigma 1.2, in linear light as a lens blurs, then encoded to sRGB again) as
`*-blur.png`, then prints one JSON line an image: OpenCV's
ids, corners refined with CORNER_REFINE_SUBPIX, and the pose from
solvePnP (SOLVEPNP_IPPE_SQUARE; left out where it gives no finite pose) with the same centred pinhole camera GUARD
assumes (principal point at w/2 - 0.5, h/2 - 0.5).
"""

import argparse
import json
import math
import sys
from pathlib import Path

import cv2
import numpy as np


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("dir")
    ap.add_argument("--dict", default="DICT_4X4_50")
    ap.add_argument("--side-m", type=float, default=0.16)
    ap.add_argument("--hfov-deg", type=float, default=90.0)
    a = ap.parse_args()
    d = Path(a.dir)
    if not d.is_dir():
        print(f"{d}: no such folder", file=sys.stderr)
        return 2
    for p in sorted(d.glob("*-sharp.png")):
        img = cv2.imread(str(p)).astype(np.float64) / 255.0
        lin = np.where(img <= 0.04045, img / 12.92, ((img + 0.055) / 1.055) ** 2.4)
        lin = cv2.GaussianBlur(lin, (0, 0), 1.2)
        out = np.where(lin <= 0.0031308, lin * 12.92, 1.055 * np.power(np.clip(lin, 0, 1), 1 / 2.4) - 0.055)
        cv2.imwrite(str(p).replace("-sharp.png", "-blur.png"), np.clip(np.round(out * 255), 0, 255).astype(np.uint8))
    dictionary = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, a.dict))
    params = cv2.aruco.DetectorParameters()
    params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    det = cv2.aruco.ArucoDetector(dictionary, params)
    h = a.side_m / 2
    obj = np.array([[-h, h, 0], [h, h, 0], [h, -h, 0], [-h, -h, 0]], dtype=np.float64)
    for p in sorted(d.glob("*.png")):
        grey = cv2.imread(str(p), cv2.IMREAD_GRAYSCALE)
        hh, ww = grey.shape
        f = ww / 2 / math.tan(math.radians(a.hfov_deg) / 2)
        k = np.array([[f, 0, ww / 2 - 0.5], [0, f, hh / 2 - 0.5], [0, 0, 1]], dtype=np.float64)
        corners, ids, _ = det.detectMarkers(grey)
        tags = []
        for c, i in zip(corners, [] if ids is None else ids.flatten()):
            c = c.reshape(4, 2).astype(np.float64)
            ok, rvec, tvec = cv2.solvePnP(obj, c, k, None, flags=cv2.SOLVEPNP_IPPE_SQUARE)
            tag = {"id": int(i), "corners_px": c.tolist()}
            if ok and np.all(np.isfinite(tvec)) and np.all(np.isfinite(rvec)):
                r, _ = cv2.Rodrigues(rvec)
                tag["translation_m"] = tvec.flatten().tolist()
                tag["rotation"] = r.tolist()
            tags.append(tag)
        print(json.dumps({"image": str(p), "tags": tags}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
