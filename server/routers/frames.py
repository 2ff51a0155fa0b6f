"""Camera frames of stored recordings, for previews: the operator UI shows costmaps of a few of a model's own
training frames under a new ranking before it is deployed (``POST /v1/models/{id}/costmap``)."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Query, Response

from alignav.store.bags import frame_jpeg
from alignav.store.errors import NotFound

from ..deps import ReaderRole, ServiceDep

router = APIRouter(prefix="/v1/recordings", tags=["recordings"])

At = Annotated[float, Query(ge=0.0, le=1.0, allow_inf_nan=False, description="how far through the recording: 0 first frame, 1 last")]
Profile = Annotated[str, Query(max_length=100, description="robot profile naming the camera topic")]


@router.get("/{recording_id}/frame", response_class=Response,
            responses={200: {"content": {"image/jpeg": {}}, "description": "the frame as JPEG"},
                       400: {"description": "the recording is truncated or corrupt"},
                       404: {"description": "unknown recording, or no decodable frame on the profile's camera topic"},
                       422: {"description": "unknown profile"}})
def recording_frame(recording_id: str, service: ServiceDep, _: ReaderRole, at: At = 0.5,
                    profile: Profile = "husky-sim") -> Response:
    """One camera frame of a recording as JPEG, ``at`` a fraction of the way through its frames."""
    rec = service.get_recording(recording_id)
    topic = service.profile(profile).topics["image"]
    count = int((rec.topics or {}).get(topic, {}).get("count", 0))
    jpeg = frame_jpeg(service.recording_path_of(rec.id, rec.format), topic, round(at * (count - 1))) if count else None
    if jpeg is None:
        raise NotFound(f"recording {recording_id} has no decodable frame on {topic} (profile {profile!r})")
    return Response(jpeg, media_type="image/jpeg", headers={"Cache-Control": "private, max-age=3600"})
