"""Writes core/src/vision/aruco/dicts.rs: the ArUco dictionaries GUARD can draw,
as OpenCV defines them. Needs opencv-python (any environment that has it).

    python scripts/gen/gen_aruco.py
"""
import cv2

DICTS = [
    ("DICT_4X4_50", cv2.aruco.DICT_4X4_50, 4, 50),
    ("DICT_5X5_100", cv2.aruco.DICT_5X5_100, 5, 100),
    ("DICT_6X6_250", cv2.aruco.DICT_6X6_250, 6, 250),
]

out = [
    "//! ArUco dictionaries as OpenCV defines them (bit matrices, row-major,",
    "//! 1 = white), generated from OpenCV's `cv2.aruco.getPredefinedDictionary`",
    "//! by `scripts/gen/gen_aruco.py`. Data only.",
    "",
]
for name, key, n, count in DICTS:
    d = cv2.aruco.getPredefinedDictionary(key)
    rows = []
    for i in range(count):
        img = cv2.aruco.generateImageMarker(d, i, n + 2)
        v = 0
        for b in (img[1:-1, 1:-1] > 127).astype(int).flatten():
            v = (v << 1) | int(b)
        rows.append(v)
    out.append(f"/// `{name}`: {count} markers of {n} x {n} bits, first bit most significant.")
    out.append(f"pub const {name}: [u64; {count}] = [")
    for i in range(0, count, 6):
        out.append("    " + ", ".join(f"0x{v:0{(n * n + 3) // 4}x}" for v in rows[i : i + 6]) + ",")
    out.append("];")
    out.append("")
with open("core/src/vision/aruco/dicts.rs", "w") as f:
    f.write("\n".join(out))
