#!/usr/bin/env python3
"""Camera test vectors made with OpenCV, an independent implementation, for
tests/cli_camera.rs: raw YUYV and I420 buffers with OpenCV's RGB of them, and
a Motion JPEG and a Y4M clip of the rendered fixture frames with OpenCV's
decoding of every frame.

Usage: camera_vectors.py OUT_DIR
"""
import sys
from pathlib import Path

import cv2
import numpy as np


def main() -> int:
    out = Path(sys.argv[1])
    out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(7)
    h, w = 48, 64
    yuyv = rng.integers(0, 256, size=(h, w, 2), dtype=np.uint8)
    (out / "yuyv.bin").write_bytes(yuyv.tobytes())
    (out / "yuyv_rgb.bin").write_bytes(cv2.cvtColor(yuyv, cv2.COLOR_YUV2RGB_YUYV).tobytes())
    i420 = rng.integers(0, 256, size=(h * 3 // 2, w), dtype=np.uint8)
    (out / "i420.bin").write_bytes(i420.tobytes())
    (out / "i420_rgb.bin").write_bytes(cv2.cvtColor(i420, cv2.COLOR_YUV2RGB_I420).tobytes())

    root = Path(__file__).resolve().parents[2] / "fixtures" / "render"
    frames = [cv2.imread(str(root / f"{n}.png"), cv2.IMREAD_COLOR) for n in ("day", "dusk", "night")]
    fh, fw = frames[0].shape[:2]
    mjpeg, mjpeg_rgb = bytearray(), bytearray()
    y4m = bytearray(f"YUV4MPEG2 W{fw} H{fh} F4:1 Ip A1:1 C420jpeg\n".encode())
    y4m_rgb = bytearray()
    for bgr in frames:
        ok, jpg = cv2.imencode(".jpg", bgr, [cv2.IMWRITE_JPEG_QUALITY, 90])
        assert ok
        mjpeg += jpg.tobytes()
        dec = cv2.imdecode(jpg, cv2.IMREAD_COLOR)
        mjpeg_rgb += cv2.cvtColor(dec, cv2.COLOR_BGR2RGB).tobytes()
        yuv = cv2.cvtColor(bgr, cv2.COLOR_BGR2YUV_I420)
        y4m += b"FRAME\n" + yuv.tobytes()
        y4m_rgb += cv2.cvtColor(yuv, cv2.COLOR_YUV2RGB_I420).tobytes()
    (out / "clip.mjpeg").write_bytes(bytes(mjpeg))
    (out / "clip_mjpeg_rgb.bin").write_bytes(bytes(mjpeg_rgb))
    (out / "clip.y4m").write_bytes(bytes(y4m))
    (out / "clip_y4m_rgb.bin").write_bytes(bytes(y4m_rgb))
    print(f"{fw} {fh} {len(frames)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
