#!/usr/bin/env python3
"""Where the simulated Stretch stands on a map: the alignment a person would click, computed.

`okrobot sim` prints its start pose in the synthetic home's world frame ("okrobot sim: ready ...
start=x,y,yaw"); the map knows the scan's frame (T_scan_map); the home's scene.json (inside the
.r3d) ties the scan file to the world (T_world_file). The robot's pose on the map is then
inverse(T_world_file * T_scan_map) * T_world_robot, reduced to (x, y, yaw) on the floor.

Used by scripts/demo, scripts/container-test and tests/integration/test_jobs_e2e.py.

usage: sim_alignment.py SCAN.r3d MAP.json X,Y,YAW   -> prints {"x":..,"y":..,"yaw":..} (map frame)
"""
import json
import math
import sys
import zipfile


def matmul(a, b):
    return [[sum(a[i][k] * b[k][j] for k in range(4)) for j in range(4)] for i in range(4)]


def inverse(T):
    """The inverse of a rigid 4x4 transform."""
    R = [[T[j][i] for j in range(3)] for i in range(3)]
    t = [-sum(R[i][k] * T[k][3] for k in range(3)) for i in range(3)]
    return [R[0] + [t[0]], R[1] + [t[1]], R[2] + [t[2]], [0, 0, 0, 1]]


def quat_pose(p):
    """A {"t": [x, y, z], "q_xyzw": [...]} pose (scene.json) as a 4x4 matrix."""
    x, y, z, w = p["q_xyzw"]
    t = p["t"]
    return [[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w), t[0]],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w), t[1]],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y), t[2]],
            [0, 0, 0, 1]]


def pose_matrix(x, y, yaw):
    c, s = math.cos(yaw), math.sin(yaw)
    return [[c, -s, 0, x], [s, c, 0, y], [0, 0, 1, 0], [0, 0, 0, 1]]


def planar(T):
    """(x, y, yaw) of a 4x4 transform."""
    return T[0][3], T[1][3], math.atan2(T[1][0], T[0][0])


def map_from_world(scene, map_row):
    """T_map_world for a map (a GET /api/v1/maps/{id} answer) built from the home of `scene`."""
    T_scan_map = map_row.get("T_scan_map") or map_row["result"]["T_scan_map"]
    return inverse(matmul(quat_pose(scene["T_world_file"]), T_scan_map))


def scene_of(scan_path):
    """The synthetic home's scene.json from its .r3d."""
    with zipfile.ZipFile(scan_path) as z:
        return json.loads(z.read("okrobot/scene.json"))


def robot_on_map(scene, map_row, start):
    """The robot's pose on the map as an alignment body's "pose": start is (x, y, yaw), world frame."""
    x, y, yaw = planar(matmul(map_from_world(scene, map_row), pose_matrix(*start)))
    return {"x": x, "y": y, "yaw": yaw}


def main(argv):
    if len(argv) != 4:
        sys.exit(__doc__.strip().splitlines()[-1])
    with open(argv[2]) as f:
        map_row = json.load(f)
    start = tuple(float(v) for v in argv[3].split(","))
    if len(start) != 3:
        sys.exit("the start pose is x,y,yaw (what `okrobot sim` prints after start=)")
    print(json.dumps(robot_on_map(scene_of(argv[1]), map_row, start)))


if __name__ == "__main__":
    main(sys.argv)
