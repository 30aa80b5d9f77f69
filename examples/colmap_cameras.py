"""Perspective Fields of the cameras in a COLMAP ``cameras.txt``, and their OpenCV form.

Each line of COLMAP's ``cameras.txt`` is ``CAMERA_ID MODEL WIDTH HEIGHT PARAMS…``;
``pfields.interop.colmap_files.load_colmap_cameras`` reads the whole file in one call into
pfields batches (one per COLMAP model and image size; no half-pixel shift: COLMAP's pixel
centres are pfields'), and ``write_cameras`` writes them back byte for byte. Each camera's
exact field is drawn over a view rendered from the synthetic panorama. The cameras OpenCV
can take are printed as ``K`` and ``distCoeffs`` (OpenCV's integer pixel centres:
``cx − 0.5``).

Run: ``python examples/colmap_cameras.py [OUT_DIR]`` (default ``colmap_cameras``).
"""

import math
import sys
from pathlib import Path

import numpy as np

import pfields as pf
from pfields.interop import colmap, opencv
from pfields.interop.colmap_files import load_colmap_cameras, write_cameras

CAMERAS_TXT = """\
# Camera list with one line of data per camera:
#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]
1 OPENCV 320 240 260 262 161.2 119.4 -0.28 0.09 0.0008 -0.0005
2 OPENCV_FISHEYE 320 240 110 110 160.5 120.5 0.04 -0.01 0.002 -0.0004
3 RAD_TAN_THIN_PRISM_FISHEYE 320 240 105 105 160 120 .03 -.008 .001 0 0 0 4e-4 -3e-4 1e-4 0 -2e-4 0
4 DIVISION 320 240 190 192 158 122 -0.25
"""


def main(out_dir: Path) -> None:
    out_dir.mkdir(parents=True, exist_ok=True)
    pano = pf.synthetic_panorama(1024, 512, seed=0)
    (out_dir / "cameras.txt").write_text(CAMERAS_TXT)
    cameras = load_colmap_cameras(out_dir / "cameras.txt")  # every camera, in batches
    for key, group in cameras.items():
        print(f"{key.model} {key.width}×{key.height}: cameras {group.ids}, one batch")
    write_cameras(out_dir / "cameras.bin", cameras)  # COLMAP's binary form of the same
    assert load_colmap_cameras(out_dir / "cameras.bin") == cameras
    images, labels = [], []
    for camera_id, plain in cameras.by_id().items():
        entry = colmap.camera_to_colmap(plain)  # the model and parameters of its line
        # COLMAP cameras have no orientation; give each view a roll and pitch
        cam = plain.replace(roll=math.radians(8), pitch=math.radians(-12 + 8 * camera_id))
        field = pf.perspective_field(cam)
        view = pf.render(pano, cam, yaw=0.6 * camera_id).image
        images.append(pf.viz.draw_field(view, field, spacing=20))
        labels.append(f"{camera_id} {entry.model} -> {type(cam).__name__}")
        print(f"camera {camera_id}: {entry.model} is {cam}")
        print(
            f"  valid pixels {field.valid.mean():.1%}, largest ray angle "
            f"{math.degrees(cam.max_angle):.1f}°"
        )
        try:
            k, dist, fisheye = opencv.opencv_from_camera(cam)
        except pf.PFieldsError as error:
            print(f"  OpenCV: {error}")
        else:
            name = "cv2.fisheye D" if fisheye else "distCoeffs"
            print(f"  OpenCV K = {np.round(k, 3).tolist()}, {name} = {dist.tolist()}")
        pf.save_field(out_dir / f"camera_{camera_id}.npz", field, camera=cam)
    sheet = pf.viz.contact_sheet(images, columns=2, labels=labels)
    print(pf.viz.save_png(out_dir / "colmap_cameras.png", sheet))


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path("colmap_cameras"))
