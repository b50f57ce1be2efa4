"""Independent CDR check for tests/ros2/cdr.rs: builds each sample with PyPI rosbags (jazzy type
store plus radae_nav's .msg files registered from their text), serializes it, and compares the
bytes with ours; also decodes ours and re-encodes, and parses our full ROS 2 definition. Prints one JSON report; exit 1 on mismatch."""
import json
import os
import sys

import numpy as np
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Nodetype

samples_path, msg_dir = sys.argv[1], sys.argv[2]
ts = get_typestore(Stores.ROS2_JAZZY)
ours = {}
for f in sorted(os.listdir(msg_dir)):
    if f.endswith('.msg'):
        with open(os.path.join(msg_dir, f)) as fh:
            ours.update(get_types_from_msg(fh.read(), f'radae_nav/msg/{f[:-4]}'))
ts.register(ours)

DTYPES = {
    'bool': np.bool_, 'byte': np.uint8, 'char': np.uint8, 'int8': np.int8, 'uint8': np.uint8,
    'int16': np.int16, 'uint16': np.uint16, 'int32': np.int32, 'uint32': np.uint32,
    'int64': np.int64, 'uint64': np.uint64, 'float32': np.float32, 'float64': np.float64,
}


def build(typename, value):
    _, fields = ts.fielddefs[typename]
    missing = [f for f, _ in fields if f not in value]
    extra = set(value) - {f for f, _ in fields}
    if missing or extra:
        raise ValueError(f'{typename}: fields differ, missing {missing}, extra {sorted(extra)}')
    return ts.types[typename](**{f: conv(d, value[f]) for f, d in fields})


def conv(desc, v):
    kind, arg = desc
    if kind == Nodetype.BASE:
        return v
    if kind == Nodetype.NAME:
        return build(arg, v)
    sub, _ = arg
    if sub[0] == Nodetype.BASE and sub[1][0] != 'string':
        return np.array(v, dtype=DTYPES[sub[1][0]])
    return [conv(sub, e) for e in v]


report = []
for s in json.load(open(samples_path)):
    t = s['type']
    entry = {'type': t}
    try:
        ref = bytes(ts.serialize_cdr(build(t, s['value']), t))
        mine = bytes.fromhex(s['cdr'])
        entry['equal'] = ref == mine
        if ref != mine:
            first = next((i for i, (a, b) in enumerate(zip(ref, mine)) if a != b),
                         min(len(ref), len(mine)))
            entry['detail'] = (f'lengths rosbags {len(ref)} ours {len(mine)}, first difference '
                               f'at byte {first}: rosbags {ref[first:first + 16].hex()} '
                               f'ours {mine[first:first + 16].hex()}')
        else:
            again = bytes(ts.serialize_cdr(ts.deserialize_cdr(mine, t), t))
            entry['equal'] = again == ref
            if again != ref:
                entry['detail'] = 'rosbags decoded our bytes to a different message'
        # The full definition we would write as an MCAP ros2msg schema must parse to the same
        # types (fields, constants) as rosbags knows.
        parsed = get_types_from_msg(s['msgdef'], t)
        if t not in parsed:
            entry['equal'] = False
            entry['detail'] = f'our definition does not define {t}'
        for name, defs in parsed.items():
            if tuple(defs) != tuple(ts.fielddefs[name]):
                entry['equal'] = False
                entry['detail'] = f'definition of {name} parses to {defs}, not {ts.fielddefs[name]}'
    except Exception as e:  # a failure to build or decode is a mismatch too
        entry['equal'] = False
        entry['detail'] = f'{type(e).__name__}: {e}'
    report.append(entry)
print(json.dumps(report))
sys.exit(0 if all(e['equal'] for e in report) else 1)
