"""Camera effects for training on renders (`train_detector.py
--transfer-aug`): what a real camera does to a picture that GUARD's renderer
does not, applied to each training image at random, so that the detector
does not learn the renderer's clean pixels.

- greyscale, as an infrared night camera sees (with its own contrast curve);
- defocus (Gaussian) and motion blur along a random direction;
- sensor noise, and a grain that is coarser than a pixel;
- white balance and exposure off by a little;
- vignetting;
- JPEG compression at a random quality;
- cut-outs: grey or noise rectangles, as leaves and posts hide parts.

Pixel changes only: boxes stay where they are. Ultralytics' own
Albumentations step (which needs a library that is not installed) is where
it plugs in. Never reads or writes files.
"""

import random

import numpy as np

# Each effect's chance per image.
P = {
    "grey": 0.2,
    "blur": 0.3,
    "motion": 0.15,
    "noise": 0.35,
    "white_balance": 0.4,
    "vignette": 0.3,
    "jpeg": 0.5,
    "cutout": 0.3,
}


def camera_effects(img: np.ndarray, rng: random.Random) -> np.ndarray:
    """A BGR uint8 image with some of the effects applied (a new array)."""
    import cv2

    out = img.astype(np.float32)
    h, w = out.shape[:2]
    if rng.random() < P["white_balance"]:
        out *= np.array([rng.uniform(0.8, 1.2) for _ in range(3)], np.float32) * rng.uniform(0.7, 1.3)
    if rng.random() < P["grey"]:
        g = out @ np.array([0.114, 0.587, 0.299], np.float32)
        g = 255.0 * (np.clip(g, 0, 255) / 255.0) ** rng.uniform(0.6, 1.4)
        out = np.repeat(g[..., None], 3, axis=2)
    if rng.random() < P["blur"]:
        out = cv2.GaussianBlur(out, (0, 0), rng.uniform(0.5, 2.0))
    if rng.random() < P["motion"]:
        k = rng.randrange(3, 10)
        kernel = np.zeros((k, k), np.float32)
        kernel[k // 2, :] = 1.0 / k
        rot = cv2.getRotationMatrix2D((k / 2 - 0.5, k / 2 - 0.5), rng.uniform(0, 180), 1.0)
        kernel = cv2.warpAffine(kernel, rot, (k, k))
        kernel /= max(kernel.sum(), 1e-6)
        out = cv2.filter2D(out, -1, kernel)
    if rng.random() < P["vignette"]:
        yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
        r2 = ((xx - w / 2) / (w / 2)) ** 2 + ((yy - h / 2) / (h / 2)) ** 2
        out *= (1.0 - rng.uniform(0.1, 0.45) * r2 / 2.0)[..., None]
    if rng.random() < P["noise"]:
        sigma = rng.uniform(2.0, 14.0)
        n = np.random.default_rng(rng.randrange(1 << 30)).normal(0, sigma, (h // 2 + 1, w // 2 + 1, 1))
        coarse = cv2.resize(n.astype(np.float32), (w, h))[..., None] if rng.random() < 0.5 else 0.0
        fine = np.random.default_rng(rng.randrange(1 << 30)).normal(0, sigma, out.shape).astype(np.float32)
        out += fine + coarse
    if rng.random() < P["cutout"]:
        for _ in range(rng.randrange(1, 4)):
            cw, ch = int(w * rng.uniform(0.03, 0.15)), int(h * rng.uniform(0.03, 0.2))
            x, y = rng.randrange(0, max(1, w - cw)), rng.randrange(0, max(1, h - ch))
            out[y : y + ch, x : x + cw] = rng.uniform(30, 200)
    out = np.clip(out, 0, 255).astype(np.uint8)
    if rng.random() < P["jpeg"]:
        ok, enc = cv2.imencode(".jpg", out, [cv2.IMWRITE_JPEG_QUALITY, rng.randrange(25, 92)])
        if ok:
            out = cv2.imdecode(enc, cv2.IMREAD_COLOR)
    return out


def install() -> None:
    """Puts camera_effects in Ultralytics' Albumentations step."""
    from ultralytics.data import augment

    rng = random.Random()

    def call(self, labels):
        im = labels["img"]
        if im.ndim == 3 and im.shape[2] == 3:
            labels["img"] = camera_effects(im, rng)
        return labels

    augment.Albumentations.__call__ = call
