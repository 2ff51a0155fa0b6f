"""The UI's client of the alignav HTTP API: nothing but requests any other client could make.

Errors come back as ``ApiError`` with the HTTP status and the server's ``detail``, so the UI can say what
went wrong (a stale ranking is a 412, a missing deployment a 409) instead of failing.
"""

from __future__ import annotations

from dataclasses import dataclass

import httpx


class ApiError(Exception):
    def __init__(self, status: int, detail: str):
        super().__init__(f"HTTP {status}: {detail}")
        self.status = status
        self.detail = detail


@dataclass(frozen=True)
class ModelSnapshot:
    """A model as the operator sees it: its clusters and the revision a new ranking must name."""
    model: dict
    clusters: list[dict]
    etag: str


class ApiClient:
    def __init__(self, base_url: str, token: str, timeout_s: float = 30.0):
        self.base_url = base_url.rstrip("/")
        self.token = token
        self._http = httpx.Client(base_url=self.base_url, timeout=timeout_s,
                                  headers={"Authorization": f"Bearer {token}"})

    def close(self) -> None:
        self._http.close()

    def _call(self, method: str, path: str, **kw) -> httpx.Response:
        try:
            r = self._http.request(method, path, **kw)
        except httpx.HTTPError as err:
            raise ApiError(0, f"cannot reach {self.base_url}: {err}") from err
        if r.status_code >= 400:
            try:
                detail = r.json().get("detail", r.text)
            except ValueError:
                detail = r.text
            raise ApiError(r.status_code, str(detail))
        return r

    def health(self) -> dict:
        return self._call("GET", "/healthz").json()

    def upload_recording(self, name: str, data: bytes) -> dict:
        return self._call("POST", "/v1/recordings", params={"name": name}, content=data,
                          headers={"content-type": "application/octet-stream"}).json()

    def create_dataset(self, recording_ids: list[str], profile: str = "husky-sim") -> dict:
        return self._call("POST", "/v1/datasets", json={"recording_ids": recording_ids, "profile": profile}).json()

    def create_model(self, dataset_id: str, config: dict, method: str = "sterling") -> dict:
        return self._call("POST", "/v1/models", json={"dataset_id": dataset_id, "method": method,
                                                      "config": config}).json()

    def models(self) -> list[dict]:
        return self._call("GET", "/v1/models").json()

    def snapshot(self, model_id: str) -> ModelSnapshot:
        r = self._call("GET", f"/v1/models/{model_id}")
        clusters = self._call("GET", f"/v1/models/{model_id}/clusters").json()
        return ModelSnapshot(r.json(), clusters, r.headers["etag"])

    def revision(self, model_id: str) -> str:
        """The model's ranking revision (its ETag)."""
        return self._call("GET", f"/v1/models/{model_id}").headers["etag"]

    def cluster_png(self, samples_url: str) -> bytes:
        return self._call("GET", samples_url).content

    def put_ranking(self, model_id: str, ranking: list[list[int]], etag: str) -> tuple[str, str]:
        """(job_id, new etag). 412 when someone ranked the model since ``etag``."""
        r = self._call("PUT", f"/v1/models/{model_id}/ranking", json={"ranking": ranking},
                       headers={"If-Match": etag})
        return r.json()["job_id"], r.headers["etag"]

    def job(self, job_id: str) -> dict:
        return self._call("GET", f"/v1/jobs/{job_id}").json()

    def preview_costmap(self, model_id: str, jpeg: bytes, profile: str = "husky-sim") -> dict:
        return self._call("POST", f"/v1/models/{model_id}/costmap?profile={profile}", content=jpeg,
                          headers={"content-type": "image/jpeg"}).json()

    def create_adaptation(self, model_id: str, recording_ids: list[str], threshold: float | None = None) -> dict:
        body = {"recording_ids": recording_ids} | ({"threshold": threshold} if threshold is not None else {})
        return self._call("POST", f"/v1/models/{model_id}/adaptations", json=body).json()

    def adaptation(self, model_id: str) -> dict:
        return self._call("GET", f"/v1/models/{model_id}/adaptation").json()

    def deploy(self, model_id: str) -> dict:
        return self._call("POST", "/v1/deployments", json={"model_id": model_id}).json()

    def active_deployment(self) -> dict | None:
        try:
            return self._call("GET", "/v1/deployments/active").json()
        except ApiError as err:
            if err.status == 409:
                return None
            raise

    def dataset(self, dataset_id: str) -> dict:
        return self._call("GET", f"/v1/datasets/{dataset_id}").json()

    def frame(self, recording_id: str, at: float, profile: str = "husky-sim") -> bytes:
        """A camera frame of a recording as JPEG, ``at`` a fraction of the way through it (0 first, 1 last)."""
        return self._call("GET", f"/v1/recordings/{recording_id}/frame", params={"at": at, "profile": profile}).content

    def robots(self) -> list[dict]:
        """Every robot the server knows (streaming now or lately): name, connected, pose, goal, info, ..."""
        return self._call("GET", "/v1/robots").json()

    def set_goal(self, robot: str, x: float, y: float) -> None:
        """Send a robot a goal in its odometry frame (404 unknown robot, 409 not connected)."""
        self._call("POST", f"/v1/robots/{robot}/goal", json={"x": x, "y": y})

    def _ws_base(self) -> str:
        ws = "wss" if self.base_url.startswith("https") else "ws"
        return f"{ws}://{self.base_url.split('://', 1)[1]}"

    def watch_url(self) -> str:
        """The robots' watch WebSocket: every robot's newest state, pushed as it changes."""
        return f"{self._ws_base()}/v1/robots/watch?token={self.token}"

    def stream_url(self, profile: str = "husky-sim", costmap: bool = True, token: str | None = None,
                   robot: str | None = None) -> str:
        name = f"&robot={robot}" if robot else ""
        return (f"{self._ws_base()}/v1/stream?profile={profile}&costmap={str(costmap).lower()}{name}"
                f"&token={token or self.token}")

    # -------------------------------------------------------------------------------------------- VOILA
    def demonstrations(self) -> list[dict]:
        return self._call("GET", "/v1/demonstrations").json()

    def upload_demonstration(self, filename: str, data: bytes) -> dict:
        """A video (or bag) as a multipart file; the same bytes again answer the stored demonstration."""
        return self._call("POST", "/v1/demonstrations", files={"file": (filename, data)}).json()

    def film_demonstration(self, world: str, agent: str) -> dict:
        """{id, job_id}: the simulator films it; the demonstration is there once the job has succeeded."""
        return self._call("POST", "/v1/demonstrations/film", json={"world": world, "agent": agent}).json()

    def demonstration(self, demo_id: str) -> dict:
        return self._call("GET", f"/v1/demonstrations/{demo_id}").json()

    def demonstration_path(self, demo_id: str) -> list[list[float]] | None:
        """A simulated demonstration's true path ([t, x, y, yaw] rows), None for a user's own video."""
        try:
            return self._call("GET", f"/v1/demonstrations/{demo_id}/path").json()
        except ApiError as err:
            if err.status == 404:
                return None
            raise

    def png(self, url: str) -> bytes:
        return self._call("GET", url).content

    def create_policy(self, demo_id: str, world: str, method: str, config: dict) -> dict:
        return self._call("POST", "/v1/policies", json={"demonstration_id": demo_id, "world": world, "method": method,
                                                        "config": config}).json()

    def policies(self) -> list[dict]:
        return self._call("GET", "/v1/policies").json()

    def policy(self, policy_id: str) -> dict:
        return self._call("GET", f"/v1/policies/{policy_id}").json()

    def episodes(self, policy_id: str) -> list[dict]:
        return self._call("GET", f"/v1/policies/{policy_id}/episodes").json()

    def deploy_policy(self, policy_id: str) -> dict:
        return self._call("POST", "/v1/policy-deployments", json={"policy_id": policy_id}).json()

    def rollback_policy(self) -> dict:
        return self._call("POST", "/v1/policy-deployments/rollback").json()

    def active_policy(self) -> dict | None:
        try:
            return self._call("GET", "/v1/policy-deployments/active").json()
        except ApiError as err:
            if err.status == 409:
                return None
            raise
