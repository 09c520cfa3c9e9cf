"""The ctypes mirrors have exactly the layout `dp protocol --json` reads off the Rust types:
size, alignment, every field's offset and size, and the type names of the services."""

import ctypes
import json
import subprocess

from dp_client import payloads as p
from dp_client.run import CHANNELS, buffer, is_tap, service_buffer


def protocol(dp):
    out = subprocess.run([dp, "protocol", "--json"], check=True, capture_output=True, text=True)
    return json.loads(out.stdout)


def leaves(mirror, prefix="", base=0):
    """The mirror's fields as `dp protocol` lists them: nested structs field by field, their
    path joined with dots, each with its offset from the payload's start and its size."""
    out = {}
    for name, _ in mirror._fields_:
        desc = getattr(mirror, name)
        t = dict(mirror._fields_)[name]
        path = prefix + name
        if isinstance(t, type) and issubclass(t, ctypes.Structure) and t not in p.TEXTS.values():
            out.update(leaves(t, path + ".", base + desc.offset))
        else:
            out[path] = (base + desc.offset, desc.size)
    return out


def check_struct(mirror, layout):
    name = layout["type_name"]
    assert ctypes.sizeof(mirror) == layout["size"], f"{name}: size"
    assert ctypes.alignment(mirror) == layout["align"], f"{name}: alignment"
    fields = leaves(mirror)
    assert set(fields) == {f["name"] for f in layout["fields"]}, f"{name}: field names"
    for f in layout["fields"]:
        offset, size = fields[f["name"]]
        assert offset == f["offset"], f"{name}.{f['name']}: offset {offset} != {f['offset']}"
        assert size == f["size"], f"{name}.{f['name']}: size {size} != {f['size']}"


def test_every_payload_mirror_matches_the_rust_layout(dp):
    doc = protocol(dp)
    assert doc["protocol_version"] == 2
    names = {pl["type_name"] for pl in doc["payloads"]}
    assert names == set(p.PAYLOADS), "a mirror for every payload and no other"
    for layout in doc["payloads"]:
        mirror = p.PAYLOADS[layout["type_name"]]
        assert mirror.type_name() == layout["type_name"]
        check_struct(mirror, layout)
    for layout in doc["texts"]:
        check_struct(p.TEXTS[layout["type_name"]], layout)


def test_enum_values_and_constants_match(dp):
    doc = protocol(dp)
    enums = {e["name"]: {v["name"]: v["value"] for v in e["values"]} for e in doc["enums"]}
    assert enums["EstStatus"] == {"Valid": p.EstStatus.VALID, "Absent": p.EstStatus.ABSENT, "Diverged": p.EstStatus.DIVERGED}
    assert enums["RunCommand"]["Stop"] == p.RunCommand.STOP and enums["RunCommand"]["Start"] == p.RunCommand.START
    assert enums["ProcessState"]["Ready"] == p.ProcessState.READY
    assert enums["ProcessState"]["Finished"] == p.ProcessState.FINISHED
    assert enums["ProcessState"]["Degraded"] == p.ProcessState.DEGRADED
    assert enums["Role"]["Observer"] == p.Role.OBSERVER
    assert all(e["size"] == 4 for e in doc["enums"])


def test_services_match(dp):
    doc = protocol(dp)
    by_name = {s["name"]: s for s in doc["services"]}
    assert set(by_name) == {c[0] for c in CHANNELS.values()}
    for service, mirror, lossless in CHANNELS.values():
        s = by_name[service]
        assert s["type_name"] == mirror.type_name(), service
        assert s["kind"] == ("lossless" if lossless else "monitoring"), service
        tap = is_tap(service)
        assert s["buffer"] == buffer(lossless, tap) and s["max_buffer"] == service_buffer(lossless, tap), service
    assert doc["max_ports_per_service"] == 8
