#!/usr/bin/env python3
"""A client of the Lamina API in another language than the daemon's, for the
contract scenario (contract.sh): Debian's python3-websockets for the event
stream and python3-jsonschema against protocol/schema/lamina-api.schema.json.

    contract_client.py SCHEMA URL TOKEN events OUT.json [SECONDS]
        Follows /api/v1/events until the scan ends (state done, aborted or
        fault), checking every event against the schema, the sequence
        numbers for gaps, and each level_done's hits against the running
        total. Writes what it saw to OUT.json; exit 1 on any violation.
    contract_client.py SCHEMA URL TOKEN check DEF PATH
        GETs PATH and checks the JSON against $defs/DEF (status, levels, level).
    contract_client.py SCHEMA URL TOKEN levels EVENTS.json
        Compares each level's own hit count in the events with /api/v1/levels
        (by z) and their sum with the status.
    contract_client.py SCHEMA URL TOKEN resync
        Reconnects with ?since= beyond the history: the first message must be
        a valid resync event.
    contract_client.py - - - triangles FILE
        Prints the triangle count of a PLY, STL (binary), OBJ or OFF file,
        read from its own format (exit 1 when it does not parse).
"""
import asyncio
import json
import sys
import urllib.request

import jsonschema
import websockets


def validator(schema_path, definition):
    with open(schema_path) as f:
        schema = json.load(f)
    # One definition, resolved inside the whole document.
    wrapped = dict(schema)
    wrapped["$ref"] = "#/$defs/" + definition
    jsonschema.Draft202012Validator.check_schema(wrapped)
    return jsonschema.Draft202012Validator(wrapped)


def get(url, token, path):
    request = urllib.request.Request(url + path, headers={"Authorization": "Bearer " + token})
    with urllib.request.urlopen(request, timeout=30) as response:
        return json.load(response)


def violations(check, document):
    return [f"{'/'.join(map(str, e.absolute_path)) or '(root)'}: {e.message}" for e in check.iter_errors(document)]


async def follow(schema, url, token, out, seconds):
    check = validator(schema, "event")
    ws_url = url.replace("http://", "ws://", 1) + "/api/v1/events"
    seen = {"events": 0, "types": {}, "levels": [], "states": [], "errors": [], "last_seq": 0, "scan_hits": 0}
    expected_seq = None
    async with websockets.connect(ws_url, extra_headers={"Authorization": "Bearer " + token},
                                  open_timeout=30, max_size=None) as ws:
        print("subscribed", flush=True)
        while True:
            event = json.loads(await asyncio.wait_for(ws.recv(), seconds))
            seen["events"] += 1
            kind = event.get("type")
            seen["types"][kind] = seen["types"].get(kind, 0) + 1
            for problem in violations(check, event):
                seen["errors"].append(f"event {event.get('seq')} ({kind}): {problem}")
            if "seq" in event:
                if expected_seq is not None and event["seq"] != expected_seq:
                    seen["errors"].append(f"seq {event['seq']} after {expected_seq - 1}: a gap")
                expected_seq = event["seq"] + 1
                seen["last_seq"] = event["seq"]
            if kind == "level_done":
                # A level's own hits; the scan's total grows by exactly them.
                if event["scan_hits"] != seen["scan_hits"] + event["hits"]:
                    seen["errors"].append(
                        f"level_done z={event['z']}: scan_hits {event['scan_hits']} is not "
                        f"{seen['scan_hits']} + its own {event['hits']}")
                seen["scan_hits"] = event["scan_hits"]
                seen["levels"].append({"z": event["z"], "hits": event["hits"], "refined": event["refined"]})
            if kind == "state":
                seen["states"].append(event["state"])
                if event["state"] in ("done", "aborted", "fault"):
                    break
    with open(out, "w") as f:
        json.dump(seen, f, indent=1)
    for error in seen["errors"]:
        print("FAIL:", error)
    return 1 if seen["errors"] else 0


async def resync(schema, url, token):
    check = validator(schema, "event")
    ws_url = url.replace("http://", "ws://", 1) + "/api/v1/events?since=999999999"
    async with websockets.connect(ws_url, extra_headers={"Authorization": "Bearer " + token}, open_timeout=30) as ws:
        event = json.loads(await asyncio.wait_for(ws.recv(), 30))
    problems = violations(check, event)
    if event.get("type") != "resync" or problems:
        print("FAIL: not a valid resync:", event, problems)
        return 1
    return 0


def compare_levels(schema, url, token, events_file):
    with open(events_file) as f:
        seen = json.load(f)
    levels = get(url, token, "/api/v1/levels")
    status = get(url, token, "/api/v1/status")
    problems = violations(validator(schema, "levels"), levels)
    by_z = {round(level["z"], 9): level for level in levels}
    for done in seen["levels"]:
        level = by_z.get(round(done["z"], 9))
        if level is None:
            problems.append(f"level_done z={done['z']} is not among /levels")
        elif level["hits"] != done["hits"]:
            problems.append(f"z={done['z']}: level_done says {done['hits']} hits, /levels {level['hits']}")
    if sum(level["hits"] for level in levels) != status["hits"]:
        problems.append(f"the levels' hits add up to {sum(l['hits'] for l in levels)}, the status says {status['hits']}")
    if len({d["hits"] for d in seen["levels"]}) < 2 and len(seen["levels"]) > 2:
        problems.append("every level has the same hit count: a running total or a constant, not each level's own")
    for problem in problems:
        print("FAIL:", problem)
    print(f"{len(seen['levels'])} levels, {status['hits']} hits, per level {[d['hits'] for d in seen['levels']]}")
    return 1 if problems else 0


def triangles(path):
    data = open(path, "rb").read()
    if path.endswith(".ply"):
        header, _, body = data.partition(b"end_header\n")
        lines = header.decode().splitlines()
        assert lines[0] == "ply", "no ply magic"
        vertices = faces = None
        for line in lines:
            words = line.split()
            if words[:2] == ["element", "vertex"]:
                vertices = int(words[2])
            if words[:2] == ["element", "face"]:
                faces = int(words[2])
        assert "format binary_little_endian 1.0" in lines, "not binary PLY"
        assert vertices and faces, "no vertex or face element"
        return faces
    if path.endswith(".stl"):
        count = int.from_bytes(data[80:84], "little")
        assert len(data) == 84 + 50 * count, f"binary STL of {len(data)} bytes for {count} triangles"
        return count
    text = data.decode()
    if path.endswith(".obj"):
        faces = [line for line in text.splitlines() if line.startswith("f ")]
        assert all(len(f.split()) == 4 for f in faces), "a face that is not a triangle"
        return len(faces)
    if path.endswith(".off"):
        words = text.split()
        assert words[0] == "OFF", "no OFF magic"
        vertices, faces = int(words[1]), int(words[2])
        rows = text.splitlines()
        # After the header line: the vertices, then one "3 a b c" per face.
        face_rows = [r for r in rows[2 + vertices:] if r.strip()]
        assert len(face_rows) == faces and all(r.split()[0] == "3" for r in face_rows), "bad OFF faces"
        return faces
    raise AssertionError("unknown format " + path)


def main(argv):
    schema, url, token, mode = argv[1:5]
    if mode == "triangles":
        try:
            print(triangles(argv[5]))
            return 0
        except (AssertionError, ValueError, IndexError, UnicodeDecodeError) as error:
            print(f"FAIL: {argv[5]}: {error}")
            return 1
    if mode == "events":
        return asyncio.run(follow(schema, url, token, argv[5], float(argv[6]) if len(argv) > 6 else 120))
    if mode == "check":
        document = get(url, token, argv[6])
        problems = violations(validator(schema, argv[5]), document)
        for problem in problems:
            print(f"FAIL: {argv[6]} {problem}")
        return 1 if problems else 0
    if mode == "levels":
        return compare_levels(schema, url, token, argv[5])
    if mode == "resync":
        return asyncio.run(resync(schema, url, token))
    print("unknown mode", mode)
    return 2


if __name__ == "__main__":
    sys.exit(main(sys.argv))
