"""What the 3-D view shows, one ``draw_*`` function per thing: the ground (a world's terrain or a plain one),
a robot, its path, its costmap as a textured plane in its base frame, the candidate arcs coloured by cost,
the goal, the people it tracks, and the social planner's plan coloured by the branch that chose it.

Poses are in a robot's odometry frame (x, y in m, yaw in rad; for a simulated robot that is its world's
frame); ``offset`` shifts a ground so several fit side by side. Costmaps follow the DESIGN.md contract
(row 0 at min y, Nav2 values, 255 unseen).
"""

from __future__ import annotations

import base64

import cv2
import numpy as np
import viser

CHASSIS_SIZE_M = (0.99, 0.67, 0.22)  # the simulated Husky's chassis (alignav.sim.robot), drawn for every robot
CHASSIS_Z_M = 0.25
PLAIN_GROUND_RGB = (222, 222, 218)
GROUND_MAX_PX = 1400  # the ground image's long side sent to the browser
COST_LUT = np.zeros((256, 4), dtype=np.uint8)


def _build_lut() -> None:
    c = np.linspace(0.0, 1.0, 253)
    # green (free) -> yellow -> red (costliest terrain), opaque enough to see, thin enough to see the ground
    COST_LUT[:253, 0] = np.clip(2 * c, 0, 1) * 255
    COST_LUT[:253, 1] = np.clip(2 * (1 - c), 0, 1) * 220
    COST_LUT[:253, 2] = 40
    COST_LUT[:253, 3] = 200
    COST_LUT[253:255] = (120, 0, 160, 230)  # inscribed / lethal
    COST_LUT[255] = (0, 0, 0, 0)  # unseen: transparent


_build_lut()


def yaw_wxyz(yaw: float) -> tuple[float, float, float, float]:
    return (float(np.cos(yaw / 2)), 0.0, 0.0, float(np.sin(yaw / 2)))


def cost_colour(values: np.ndarray) -> np.ndarray:
    """Nav2 uint8 cells -> RGBA uint8."""
    return COST_LUT[np.asarray(values, dtype=np.uint8)]


def costmap_cells(costmap: dict) -> np.ndarray:
    """The contract's cells as a [rows, cols] uint8 array, row 0 at min y."""
    cells = np.frombuffer(base64.b64decode(costmap["cells"]), dtype=np.uint8)
    return cells.reshape(costmap["height"], costmap["width"])


def costmap_image(costmap: dict, px_per_cell: int = 8) -> np.ndarray:
    """RGBA image of a costmap with image row 0 at max y (the plane's top edge)."""
    rgba = cost_colour(np.flipud(costmap_cells(costmap)))
    return cv2.resize(rgba, None, fx=px_per_cell, fy=px_per_cell, interpolation=cv2.INTER_NEAREST)


def ground_under_costmap(costmap: dict, pose: tuple[float, float, float], texture: np.ndarray,
                         texture_px_per_m: float, px_per_cell: int) -> np.ndarray:
    """The world's ground texture (row 0 at min y) resampled onto a costmap's image grid (row 0 at max y)
    for a robot at ``pose``: one affine warp from costmap pixels to texture pixels."""
    res = costmap["resolution_m"]
    w, h = costmap["width"] * px_per_cell, costmap["height"] * px_per_cell
    s = px_per_cell / res  # costmap image px per m
    x0 = costmap["origin"]["x"]
    y1 = costmap["origin"]["y"] + costmap["height"] * res
    # base = A_img @ (c, r, 1): bx = x0 + (c + 0.5) / s, by = y1 - (r + 0.5) / s
    a_img = np.array([[1 / s, 0, x0 + 0.5 / s], [0, -1 / s, y1 - 0.5 / s], [0, 0, 1]])
    x, y, yaw = pose
    a_world = np.array([[np.cos(yaw), -np.sin(yaw), x], [np.sin(yaw), np.cos(yaw), y], [0, 0, 1]])
    a_tex = np.array([[texture_px_per_m, 0, -0.5], [0, texture_px_per_m, -0.5], [0, 0, 1]])
    m = (a_tex @ a_world @ a_img)[:2]
    return cv2.warpAffine(texture, m, (w, h), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                          borderMode=cv2.BORDER_CONSTANT, borderValue=(235, 235, 235))


def costmap_over_ground(costmap: dict, ground: np.ndarray, px_per_cell: int) -> np.ndarray:
    """RGB: the cost colours blended over the ground they describe; unseen cells show the bare ground.
    Opaque on purpose: a transparent plane over another one is drawn in the browser's depth order, which
    hides the ground under the unseen cells from some viewpoints."""
    rgba = costmap_image(costmap, px_per_cell).astype(np.float32)
    alpha = rgba[:, :, 3:4] / 255.0 * 0.75
    return (ground * (1 - alpha) + rgba[:, :, :3] * alpha).astype(np.uint8)


def plain_ground(size_m: tuple[float, float], px_per_m: int, line_every_m: float = 1.0) -> np.ndarray:
    """A ground without terrain (a robot that names no world): light grey with a line every metre, RGB, row 0
    at min y like a world's texture."""
    w, h = int(round(size_m[0] * px_per_m)), int(round(size_m[1] * px_per_m))
    tex = np.empty((h, w, 3), np.uint8)
    tex[:] = PLAIN_GROUND_RGB
    step = max(1, int(round(line_every_m * px_per_m)))
    tex[::step, :] = (196, 196, 192)
    tex[:, ::step] = (196, 196, 192)
    return tex


def arc_points(curvature_per_m: float, length_m: float, n: int = 12) -> np.ndarray:
    """Points [n, 2] of a constant-curvature arc from the base origin heading +x (base frame, m)."""
    s = np.linspace(0.0, max(length_m, 1e-3), n)
    if abs(curvature_per_m) < 1e-6:
        return np.column_stack([s, np.zeros_like(s)])
    k = curvature_per_m
    return np.column_stack([np.sin(k * s) / k, (1 - np.cos(k * s)) / k])


def draw_ground(server: viser.ViserServer, name: str, texture: np.ndarray, size_m: tuple[float, float],
                offset: tuple[float, float] = (0.0, 0.0)) -> viser.ImageHandle:
    """The world's ground texture (row 0 at min y) as an image plane on z = 0."""
    h, w = texture.shape[:2]
    scale = min(1.0, GROUND_MAX_PX / max(h, w))
    img = cv2.resize(texture, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA) if scale < 1 else texture
    sx, sy = size_m
    return server.scene.add_image(name, np.flipud(img), sx, sy, format="jpeg", jpeg_quality=85,
                                  position=(offset[0] + sx / 2, offset[1] + sy / 2, -0.01), receive_shadow=False,
                                  cast_shadow=False)


def draw_world_layout(server: viser.ViserServer, prefix: str, spec, offset: tuple[float, float], label: str,
                      wall_rgb: tuple[int, int, int] = (150, 150, 160)) -> list:
    """A world's ground (its terrains' texture), walls and obstacles at ``offset``; the scene nodes, so that the
    caller can remove them when another world is drawn."""
    from alignav.sim.ground import draw_ground_texture
    scene = server.scene
    nodes = [draw_ground(server, f"{prefix}/ground", draw_ground_texture(spec, np.random.default_rng(0), px_per_m=24),
                         spec.size_m, offset)]
    ox, oy = offset
    for k, w in enumerate(spec.walls):
        (x0, y0), (x1, y1) = w.start, w.end
        yaw = float(np.arctan2(y1 - y0, x1 - x0))
        nodes.append(scene.add_box(f"{prefix}/walls/{k}", wall_rgb, (w.length(), w.thickness_m, w.height_m),
                                   position=(ox + (x0 + x1) / 2, oy + (y0 + y1) / 2, w.height_m / 2),
                                   wxyz=yaw_wxyz(yaw), opacity=0.6))
    for k, o in enumerate(spec.obstacles):
        size = o.size if o.kind == "box" else (2 * o.radius, 2 * o.radius, o.height)
        nodes.append(scene.add_box(f"{prefix}/obstacles/{k}", (110, 90, 70), size,
                                   position=(ox + o.center[0], oy + o.center[1], o.elevation_m + size[2] / 2),
                                   wxyz=yaw_wxyz(np.radians(o.yaw_deg))))
    nodes.append(scene.add_label(f"{prefix}/label", label, position=(ox, oy - 0.5, 0.1)))
    return nodes


def draw_robot(server: viser.ViserServer, name: str, colour: tuple[int, int, int]) -> viser.FrameHandle:
    """The robot: a frame at base_footprint (moved with ``place``) holding its chassis and a label."""
    frame = server.scene.add_frame(name, show_axes=True, axes_length=0.6, axes_radius=0.02)
    server.scene.add_box(f"{name}/chassis", colour, CHASSIS_SIZE_M, position=(0.0, 0.0, CHASSIS_Z_M))
    server.scene.add_label(f"{name}/label", name.rsplit("/", 1)[-1], position=(0.0, 0.0, 0.8))
    return frame


PERSON_RGB = (200, 70, 70)
MAX_PEOPLE_DRAWN = 64


def draw_people(server: viser.ViserServer, name: str, people_xy, nodes: list, offset: tuple[float, float] = (0.0, 0.0)
                ) -> None:
    """Each person ``(x, y, ...)`` (in ``name``'s frame, plus ``offset``) as an upright body; ``nodes`` keeps the
    bodies, and those beyond the count now are hidden, not removed (people come and go every update)."""
    for k, p in enumerate(list(people_xy)[:MAX_PEOPLE_DRAWN]):
        if k == len(nodes):
            nodes.append(server.scene.add_cylinder(f"{name}/{k}", 0.25, 1.7, PERSON_RGB))
        nodes[k].position = (float(p[0]) + offset[0], float(p[1]) + offset[1], 0.85)
        nodes[k].visible = True
    for node in nodes[len(people_xy):]:
        node.visible = False


def place(frame: viser.FrameHandle, pose: tuple[float, float, float], offset: tuple[float, float]) -> None:
    x, y, yaw = pose
    frame.position = (x + offset[0], y + offset[1], 0.0)
    frame.wxyz = yaw_wxyz(yaw)


def draw_costmap(server: viser.ViserServer, name: str, costmap: dict, image: np.ndarray,
                 handle: viser.ImageHandle | None = None) -> viser.ImageHandle:
    """The costmap as a textured plane in the base frame of the pose it was seen from (``name`` under a
    frame placed there); ``image`` from ``costmap_over_ground`` or ``costmap_image``."""
    if handle is not None:
        handle.image = image
        return handle
    res = costmap["resolution_m"]
    w_m, h_m = costmap["width"] * res, costmap["height"] * res
    centre = (costmap["origin"]["x"] + w_m / 2, costmap["origin"]["y"] + h_m / 2, 0.02)
    return server.scene.add_image(name, image, w_m, h_m, position=centre, receive_shadow=False, cast_shadow=False)


def polyline_segments(points_xy, z: float) -> np.ndarray:
    """float32 ``[S, 2, 3]``: the line segments of a polyline ``[K, 2]`` at height ``z`` (none for fewer than 2)."""
    p = np.asarray(points_xy, dtype=np.float32).reshape(-1, 2)
    p3 = np.column_stack([p, np.full(len(p), z, dtype=np.float32)])
    return np.stack([p3[:-1], p3[1:]], axis=1) if len(p3) >= 2 else np.zeros((0, 2, 3), np.float32)


def arcs_segments(arcs: list[dict], chosen: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Line segments [S, 2, 3] and colours [S, 2, 3] of every candidate arc (green cheap -> red costly,
    grey discarded), and the chosen arc's segments."""
    totals = np.array([a["total"] if a["total"] is not None else np.nan for a in arcs], dtype=float)
    finite = totals[np.isfinite(totals)]
    lo, hi = (finite.min(), finite.max()) if finite.size else (0.0, 1.0)
    segs, cols = [], []
    chosen_segs = np.zeros((0, 2, 3))
    for i, a in enumerate(arcs):
        s = polyline_segments(arc_points(a["curvature"], a["length"]), 0.06)
        if np.isfinite(totals[i]):
            t = 0.0 if hi <= lo else (totals[i] - lo) / (hi - lo)
            colour = (255 * min(1.0, 2 * t), 220 * min(1.0, 2 * (1 - t)), 40)
        else:
            colour = (110, 110, 110)
        segs.append(s)
        cols.append(np.broadcast_to(np.array(colour, dtype=np.uint8), s.shape).copy())
        if i == chosen:
            chosen_segs = s + np.array([0, 0, 0.02])
    return np.concatenate(segs), np.concatenate(cols), chosen_segs


def draw_arcs(server: viser.ViserServer, name: str, arcs: list[dict], chosen: int) -> None:
    """Candidate arcs under ``name`` (in the robot's base frame) and the chosen one, thicker, in blue."""
    segs, cols, chosen_segs = arcs_segments(arcs, chosen)
    server.scene.add_line_segments(f"{name}/candidates", segs.astype(np.float32), cols, thickness=0.025)
    if len(chosen_segs):
        server.scene.add_line_segments(f"{name}/chosen", chosen_segs.astype(np.float32), (40, 90, 255),
                                       thickness=0.07)


def draw_path(server: viser.ViserServer, name: str, path_xy: np.ndarray, offset: tuple[float, float],
              colour: tuple[int, int, int]) -> None:
    """The path driven so far, world frame."""
    if len(path_xy) < 2:
        return
    server.scene.add_line_segments(name, polyline_segments(np.asarray(path_xy) + offset, 0.04), colour, thickness=0.05)


def draw_goal(server: viser.ViserServer, name: str, goal_xy: tuple[float, float], offset: tuple[float, float],
              handle: viser.IcosphereHandle | None = None) -> viser.IcosphereHandle:
    """The goal marker, made once and then moved (a node made again and again can show up at the origin: the
    browser may apply the move before it has made the node again)."""
    position = (goal_xy[0] + offset[0], goal_xy[1] + offset[1], 0.3)
    if handle is not None:
        handle.position = position
        return handle
    return server.scene.add_icosphere(name, radius=0.3, color=(230, 40, 200), position=position)


def look_at(server: viser.ViserServer, x: float, y: float, span_m: float) -> None:
    """Point every browser's camera (and new ones') at a ground of ``span_m`` centred at (x, y), seen from
    behind and above."""
    set_camera(server, (x - 0.2 * span_m, y - 1.0 * span_m, 0.8 * span_m), (x, y, 0.0))


def set_camera(server: viser.ViserServer, position: tuple[float, float, float], target: tuple[float, float, float]) -> None:
    """Every browser's camera, and that of browsers that connect later."""
    server.initial_camera.position, server.initial_camera.look_at = position, target
    for client in server.get_clients().values():
        client.camera.position, client.camera.look_at = position, target


SOCIAL_BRANCH_RGB = {"classical": (255, 150, 30), "learned": (170, 60, 230)}  # orange: C planned; violet: L did
SOCIAL_CLASSICAL_RGB = (150, 150, 150)  # C's own plan, beside the learned one that was followed
SOCIAL_Z_M = 0.1


def social_label(social: dict) -> str:
    """What the gate chose, in words: the branch, p_compliant against the threshold, a veto; or the error."""
    if social.get("error"):
        return f"social planner: {str(social['error'].get('detail', ''))[:80]}"
    text = f"social: {social['branch']} (p_compliant {social['p_compliant']:.2f}, threshold {social['threshold']:.2f})"
    return text + ", learned path vetoed" if social.get("vetoed") else text


def draw_social_plan(server: viser.ViserServer, name: str, social: dict) -> dict:
    """The social planner's answer under ``name`` (in the robot's base frame): the plan followed, coloured by the
    branch that chose it (``SOCIAL_BRANCH_RGB``), C's own plan in grey where the learned one was followed, and
    a label saying which branch and p_compliant. Returns the nodes drawn (``plan``, ``classical``, ``label``)."""
    nodes: dict = {}
    server.scene.remove_by_name(f"{name}/classical")  # only there while the learned branch plans
    if not social.get("error"):
        plan = polyline_segments(social.get("plan") or [], SOCIAL_Z_M)
        colour = SOCIAL_BRANCH_RGB.get(social.get("branch", ""), SOCIAL_CLASSICAL_RGB)
        if len(plan):
            nodes["plan"] = server.scene.add_line_segments(f"{name}/plan", plan, colour, thickness=0.08)
        else:
            server.scene.remove_by_name(f"{name}/plan")
        classical = polyline_segments(social.get("classical_plan") or [], SOCIAL_Z_M - 0.02)
        if social.get("branch") == "learned" and len(classical):
            nodes["classical"] = server.scene.add_line_segments(f"{name}/classical", classical, SOCIAL_CLASSICAL_RGB,
                                                                thickness=0.03)
    else:
        server.scene.remove_by_name(f"{name}/plan")
    nodes["label"] = server.scene.add_label(f"{name}/label", social_label(social), position=(0.0, 0.0, 1.2))
    return nodes
