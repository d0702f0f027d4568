"""Times Ultralytics' Python `predict` on an ONNX model and one image: the
median wall time of N calls after warm-up, in milliseconds, printed as
`ultralytics_predict_ms <value>`. Called by `cargo bench --bench detector`;
needs an environment with ultralytics and onnxruntime (.venv-train).
Offline: no downloads, no settings sync.
"""
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

cfg = Path(tempfile.gettempdir()) / "guard-yolo-config"
(cfg / "Ultralytics").mkdir(parents=True, exist_ok=True)
font = cfg / "Ultralytics" / "Arial.ttf"
if not font.exists() and os.path.exists("/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf"):
    import shutil

    shutil.copy("/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf", font)
os.environ.update({"YOLO_CONFIG_DIR": str(cfg), "YOLO_OFFLINE": "1", "YOLO_AUTOINSTALL": "false"})

from ultralytics import YOLO  # noqa: E402

model_path, image, n, imgsz, threads = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4]), int(sys.argv[5])
import onnxruntime  # noqa: E402,F401

os.environ["OMP_NUM_THREADS"] = str(threads)
model = YOLO(model_path, task="detect")
for _ in range(3):
    model.predict(image, imgsz=imgsz, device="cpu", verbose=False)
times = []
for _ in range(n):
    t = time.perf_counter()
    model.predict(image, imgsz=imgsz, device="cpu", verbose=False)
    times.append(time.perf_counter() - t)
print(f"ultralytics_predict_ms {statistics.median(times) * 1e3:.3f}")
