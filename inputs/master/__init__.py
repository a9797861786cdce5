"""Master-tool input: the recorded session format, its driver and writer, a JIGSAWS importer.

`inputs.master.driver` registers the input kind "master" (file format "master-tool").
The format, and how it maps onto the da Vinci Research Kit's CRTK topics and the JIGSAWS
kinematics, is in `inputs/master/FORMAT.md`.
"""

from inputs.master.driver import (
    FORMAT,
    QUATERNION_TOLERANCE,
    MasterFileConfig,
    MasterFileDriver,
    MasterHeader,
    MasterLineParser,
    MasterSessionWriter,
    arm_to_json,
    frame_from_json,
    frame_to_json,
    header_from_json,
    master_header_json,
    parse_header,
)
from inputs.master.jigsaws import (
    JigsawsImport,
    Segment,
    import_jigsaws,
    read_frames,
    read_kinematics,
    read_transcription,
)

__all__ = [
    "FORMAT",
    "QUATERNION_TOLERANCE",
    "JigsawsImport",
    "MasterFileConfig",
    "MasterFileDriver",
    "MasterHeader",
    "MasterLineParser",
    "MasterSessionWriter",
    "Segment",
    "arm_to_json",
    "frame_from_json",
    "frame_to_json",
    "header_from_json",
    "import_jigsaws",
    "master_header_json",
    "parse_header",
    "read_frames",
    "read_kinematics",
    "read_transcription",
]
