#!/usr/bin/env python3
"""Independent check of a GUARD plan with shapely.

Reads the farm map (GeoJSON, WGS84) and a plan JSON written by
`guard plan`, projects the map to local metres with its own implementation
of the tangent-plane projection, and checks with shapely that every drone's
path starts and ends at its station, stays inside the boundary (with the
margin), keeps the clearance from every obstacle it must fly round and from
every no-fly zone, visits each coverage waypoint once, and that the
reported distance matches the path. Exits 1 and says what is wrong.
"""
import json
import math
import sys

from shapely.geometry import LineString, Point, Polygon

A = 6378137.0
F = 1 / 298.257223563


def frame(origin_lon, origin_lat):
    e2 = F * (2 - F)
    phi = math.radians(origin_lat)
    w = math.sqrt(1 - e2 * math.sin(phi) ** 2)
    m_lat = math.radians(A * (1 - e2) / w ** 3)
    m_lon = math.radians(A / w * math.cos(phi))
    return lambda lon, lat: ((lon - origin_lon) * m_lon, (lat - origin_lat) * m_lat)


def main(farm_path, plan_path):
    farm = json.load(open(farm_path))
    plan = json.load(open(plan_path))
    feats = farm["features"]
    boundary = next(f for f in feats if f["properties"]["role"] == "boundary")
    origin = farm.get("guard:origin")
    if origin is None:
        ring = boundary["geometry"]["coordinates"][0]
        origin = [min(p[0] for p in ring), min(p[1] for p in ring)]
    to_local = frame(*origin)

    def geom(f):
        g = f["geometry"]
        if g["type"] == "Point":
            return Point(to_local(*g["coordinates"][:2])).buffer(f["properties"]["radius_m"], 64)
        rings = [[to_local(*p[:2]) for p in r] for r in g["coordinates"]]
        return Polygon(rings[0], rings[1:])

    field = geom(boundary)
    clearance = plan["clearance_m"]
    vclear = plan["vertical_clearance_m"]
    problems = []
    stations = {f["properties"]["id"]: Point(to_local(*f["geometry"]["coordinates"][:2]))
                for f in feats if f["properties"]["role"] == "station"}
    waypoints = [tuple(w) for w in plan["coverage_waypoints_local_m"]]
    seen = [0] * len(waypoints)
    for d in plan["drones"]:
        alt = d["altitude_m"]
        keepouts = []
        for f in feats:
            role = f["properties"]["role"]
            if role == "no_fly":
                keepouts.append((f["properties"].get("name", "no_fly"), geom(f), clearance))
            elif role == "obstacle":
                over = alt - f["properties"]["height_m"]
                if over < vclear:
                    # Ellipsoidal clearance: sideways clearance shrinks over the top.
                    h = clearance if over <= 0 else clearance * math.sqrt(1 - (over / vclear) ** 2)
                    keepouts.append((f["properties"].get("name", "obstacle"), geom(f), h))
        path = [tuple(p) for p in d["path_local_m"]]
        st = stations[d["station"]]
        if Point(path[0]).distance(st) > 1e-6 or Point(path[-1]).distance(st) > 1e-6:
            problems.append(f"drone {d['drone']}: path does not start and end at {d['station']}")
        line = LineString(path)
        if abs(line.length - d["distance_m"]) > 1e-6:
            problems.append(f"drone {d['drone']}: length {line.length:.3f} m, plan says {d['distance_m']:.3f}")
        for a, b in zip(path, path[1:]):
            seg = LineString([a, b])
            if not field.contains(seg) or seg.distance(field.exterior) < plan.get("boundary_margin_m", 0) - 1e-2:
                problems.append(f"drone {d['drone']}: segment {a}->{b} leaves the field")
            for name, shape, margin in keepouts:
                gap = seg.distance(shape)
                # The buffered circle is a 256-gon: allow for its chords.
                if gap < margin - 2e-2:
                    problems.append(f"drone {d['drone']}: segment {a}->{b} is {gap:.3f} m from {name} (needs {margin:.2f})")
        for k in d["waypoint_order"]:
            seen[k] += 1
    if any(n != 1 for n in seen):
        problems.append(f"waypoints not visited exactly once: {[k for k, n in enumerate(seen) if n != 1]}")
    if problems:
        print("\n".join(problems))
        return 1
    total = sum(len(d["path_local_m"]) - 1 for d in plan["drones"])
    print(f"ok: {plan_path}: {len(plan['drones'])} drone(s), {total} segments checked with shapely")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1], sys.argv[2]))
