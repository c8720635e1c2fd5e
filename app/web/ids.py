"""The formats of the ids the API takes in its paths, checked at the route.

Every path id is matched against the format its owner generates (a FastAPI
``Path`` pattern), so a malformed one is a 422 naming the parameter before
any handler runs: a 300-character run id never reaches the file system
(it was a 500, ``ENAMETOOLONG``), ``..%2F`` never names a file.

- run ids: ``<server session, 8 hex digits>-<mission id, m1, m2, ...>``
  (``app.runtime.store.RunRecorder.run_id``);
- tuning job ids: 12 hex digits (``experiments.tuning.store.TuningStore.create_job``);
- recording ids of the replay API: a run id, ``tuning-<episode key, 16 hex
  digits>`` (``app.web.tuning_recordings.recording_id``) or ``file`` (``peekpass replay``).
"""

from __future__ import annotations

import re
from typing import Annotated

from fastapi import Path

RUN_ID = r"[0-9a-f]{8}-m[0-9]{1,12}"
JOB_ID = r"[0-9a-f]{12}"
TUNING_RECORDING_ID = r"tuning-[0-9a-f]{16}"
#: the recording ``peekpass replay`` serves
FILE_RECORDING_ID = "file"

RUN_ID_PATTERN = f"^{RUN_ID}$"
JOB_ID_PATTERN = f"^{JOB_ID}$"
RECORDING_ID_PATTERN = f"^(?:{RUN_ID}|{TUNING_RECORDING_ID}|{FILE_RECORDING_ID})$"

RunId = Annotated[str, Path(pattern=RUN_ID_PATTERN, max_length=32, description="run id, e.g. 3f2a9c1e-m12",
                            examples=["3f2a9c1e-m12"])]
JobId = Annotated[str, Path(pattern=JOB_ID_PATTERN, max_length=12, description="tuning job id (12 hex digits)",
                            examples=["5d41402abc4b"])]
RecordingId = Annotated[str, Path(pattern=RECORDING_ID_PATTERN, max_length=40,
                                  description="recording id: a run id, tuning-<episode key> or file",
                                  examples=["3f2a9c1e-m12"])]


def is_stored_recording_id(text: str) -> bool:
    """Whether ``text`` has the format of a recording in the data directory: a run id or a tuning one."""
    return re.fullmatch(f"{RUN_ID}|{TUNING_RECORDING_ID}", text) is not None
