"""Times OpenCV's ArucoDetector (DICT_4X4_50, CORNER_REFINE_SUBPIX, one
thread) on image files, for benches/aruco.rs: prints
`opencv_ms MEDIAN_MS_A_VIEW TAGS_FOUND`.

    .venv/bin/python scripts/bench/aruco_bench.py REPEATS IMAGE...
"""
import sys
import time

import cv2


def main() -> int:
    repeats, files = int(sys.argv[1]), sys.argv[2:]
    cv2.setNumThreads(1)
    p = cv2.aruco.DetectorParameters()
    p.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    det = cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_50), p)
    grey = [cv2.imread(f, cv2.IMREAD_GRAYSCALE) for f in files]
    found = sum(0 if det.detectMarkers(g)[1] is None else len(det.detectMarkers(g)[1]) for g in grey)
    times = []
    for _ in range(repeats):
        s = time.perf_counter()
        for g in grey:
            det.detectMarkers(g)
        times.append((time.perf_counter() - s) / len(grey))
    times.sort()
    print(f"opencv_ms {times[len(times) // 2] * 1e3:.3f} {found}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
