"""Python reader for ALPER datasets (docs/dataset-format.md) and campaign
results (docs/campaigns.md). numpy, plus OpenCV's cv2 for the PNG images.
See docs/interop.md."""
from .campaign import RUN_COLUMN_NAMES, read_runs, read_summary, runs_column
from .dataset import (POSE_COLUMNS, ROCK_COLUMNS, Calibration, CameraModel, Dataset, Frame,
                      OrthoInfo, PtuSetting, pose_matrix, quaternion_to_matrix, read_calibration,
                      read_georef, read_ortho_info, read_poses, read_rocks, yaw_rad)
from .errors import Error, MissingFileError
from .exr import channel_names as exr_channel_names, read_exr
from .georef import Georef, Raster, sample_bilinear
from .images import read_png

__all__ = [
    "Calibration", "CameraModel", "Dataset", "Error", "Frame", "Georef", "MissingFileError",
    "OrthoInfo", "POSE_COLUMNS", "PtuSetting", "ROCK_COLUMNS", "RUN_COLUMN_NAMES", "Raster",
    "exr_channel_names", "pose_matrix", "quaternion_to_matrix", "read_calibration", "read_exr",
    "read_georef", "read_ortho_info", "read_png", "read_poses", "read_rocks", "read_runs",
    "read_summary", "runs_column", "sample_bilinear", "yaw_rad",
]
