"""Importers: other tools' calibration data to an exocal capture folder (SPEC section 4).

``industrial_calibration`` reads ros-industrial/industrial_calibration's ``cal_data.yaml``;
``poses_folder`` reads a folder of images with one pose file each. Both build the capture in a
temporary folder beside the output and rename it into place (:mod:`~exocal.files.importers.staging`),
so bad input leaves nothing behind.
"""

from exocal.files.importers.industrial_calibration import import_industrial_calibration
from exocal.files.importers.poses_folder import PosesFolderOptions, import_poses_folder
from exocal.files.importers.staging import ImportResult

#: ``exocal import FORMAT`` choices.
FORMATS = ("industrial-calibration", "poses-folder")

__all__ = ["FORMATS", "ImportResult", "PosesFolderOptions", "import_industrial_calibration", "import_poses_folder"]
