"""Independent ROS 2 parameter client for tests/ros2/nodes_params.rs and
tests/ros2/params_rmw.rs, on PyPI cyclonedds (not RustDDS): what `ros2 param
set/get/list/describe` do, spoken directly as the rcl_interfaces services (types written here
from rcl_interfaces' .msg/.srv files), in the request/reply mapping of either rmw. Run it
inside the test's network namespace only.

argv: NODE (fully qualified, e.g. /radae_node), timeout seconds, OPS (a JSON list), and
optionally MAPPING: `enhanced` (default; rmw_fastrtps_cpp: bare request and reply bodies, the
request id travels outside the payload) or `cyclone` (rmw_cyclonedds_cpp, below). Ops:
  {"op": "set", "params": [[name, type, value], ...]}  type: bool | integer | double | string
  {"op": "set_atomically", "params": [...]}           as set; one result for all
  {"op": "get", "names": [...]}
  {"op": "types", "names": [...]}
  {"op": "describe", "names": [...]}
  {"op": "list"}
  {"op": "two_clients", "names": [a, b], "seq": N}     cyclone only (below)
Prints one JSON line per op: {"op": "set", "results": [{"successful", "reason"}, ...]},
{"op": "get", "values": [{"type", "value"}, ...]}, {"op": "list", "names": [...]},
{"op": "types", "types": [...]}, {"op": "describe", "descriptors": [{"name", "type"}, ...]},
{"op": "set_atomically", "result": {"successful", "reason"}}; in the cyclone mapping each
also has "wire": the request's and the accepted reply's first 20 bytes in hex, as sent and as
received (encapsulation header + cdds_request_header_t), "sends", and "dropped": replies seen
on the shared reply topic and dropped because their guid or seq was not this call's.
Exits 1 if a service does not answer within the timeout.

The cyclone mapping, as rmw_cyclonedds_cpp (jazzy branch) speaks it:
- serdata.hpp: `typedef struct cdds_request_header { uint64_t guid; int64_t seq; }
  cdds_request_header_t;` wraps every request and reply (`cdds_request_wrapper_t`).
- Serialization.cpp, `serialize_top_level(cursor, const cdds_request_wrapper_t &)`: the
  encapsulation header (plain CDR, little endian here: 00 01 00 00), then
  `put_bytes(&request.header.guid, 8)`, `put_bytes(&request.header.seq, 8)`, then the request
  or reply's own fields: so the body starts with guid and seq as native (LE) integers.
- rmw_node.cpp, `rmw_send_request`: `header.guid = info->client.pub->pubiid` (the request
  writer's instance handle, here `writer.instance_handle`) and `header.seq = *sequence_id =
  ++next_request_id` (one counter per process, from 1).
- rmw_node.cpp, `rmw_send_response`: the service copies guid and seq from the request into the
  reply's header unchanged.
- rmw_node.cpp, `rmw_take_response_request(..., srcfilter)` called by `rmw_take_response` with
  `srcfilter = info->client.pub->pubiid`: every client of a service reads every reply on the
  shared rr/ topic and drops those whose header guid is not its own. The sequence number then
  tells which of its requests a reply answers.
"""
import json
import struct
import sys
import time

from cyclonedds._clayer import ddspy_take
from cyclonedds.core import InstanceState, Policy, Qos, SampleState, ViewState
from cyclonedds.domain import DomainParticipant
from cyclonedds.idl import make_idl_struct
from cyclonedds.idl.types import float64, int64, sequence, uint8, uint64
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration

NOT_SET, BOOL, INTEGER, DOUBLE, STRING = 0, 1, 2, 3, 4
# Seconds without a reply before a request is sent again.
RESEND = 2.0
# plain CDR, little endian: what Serialization.cpp's put_rtps_header writes on x86.
CDR_LE = bytes([0, 1, 0, 0])

node, timeout, ops = sys.argv[1], float(sys.argv[2]), json.loads(sys.argv[3])
mapping = sys.argv[4] if len(sys.argv) > 4 else 'enhanced'
if mapping not in ('enhanced', 'cyclone'):
    sys.exit('unknown mapping ' + mapping)
cyclone = mapping == 'cyclone'


def msg(name, fields):
    return make_idl_struct(name, 'rcl_interfaces::msg::dds_::%s_' % name, fields)


ParameterValue = msg('ParameterValue', {
    'type': uint8, 'bool_value': bool, 'integer_value': int64, 'double_value': float64,
    'string_value': str, 'byte_array_value': sequence[uint8], 'bool_array_value': sequence[bool],
    'integer_array_value': sequence[int64], 'double_array_value': sequence[float64],
    'string_array_value': sequence[str]})
Parameter = msg('Parameter', {'name': str, 'value': ParameterValue})
SetParametersResult = msg('SetParametersResult', {'successful': bool, 'reason': str})
ListParametersResult = msg('ListParametersResult',
                           {'names': sequence[str], 'prefixes': sequence[str]})
FloatingPointRange = msg('FloatingPointRange',
                         {'from_value': float64, 'to_value': float64, 'step': float64})
IntegerRange = msg('IntegerRange', {'from_value': int64, 'to_value': int64, 'step': uint64})
ParameterDescriptor = msg('ParameterDescriptor', {
    'name': str, 'type': uint8, 'description': str, 'additional_constraints': str,
    'read_only': bool, 'dynamic_typing': bool,
    'floating_point_range': sequence[FloatingPointRange, 1],
    'integer_range': sequence[IntegerRange, 1]})

# The cyclone mapping's header comes first in every request and reply (serdata.hpp).
HEADER = {'guid': uint64, 'seq': int64} if cyclone else {}


def srv(name, request, reply):
    """The request and reply types of service type NAME, in this mapping."""
    def make(kind, fields):
        return make_idl_struct('%s_%s' % (name, kind),
                               'rcl_interfaces::srv::dds_::%s_%s_' % (name, kind),
                               dict(HEADER, **fields))
    return make('Request', request), make('Response', reply)


SERVICES = {
    'set': ('set_parameters',) + srv('SetParameters', {'parameters': sequence[Parameter]},
                                     {'results': sequence[SetParametersResult]}),
    'set_atomically': ('set_parameters_atomically',) + srv(
        'SetParametersAtomically', {'parameters': sequence[Parameter]},
        {'result': SetParametersResult}),
    'get': ('get_parameters',) + srv('GetParameters', {'names': sequence[str]},
                                     {'values': sequence[ParameterValue]}),
    'types': ('get_parameter_types',) + srv('GetParameterTypes', {'names': sequence[str]},
                                            {'types': sequence[uint8]}),
    'describe': ('describe_parameters',) + srv(
        'DescribeParameters', {'names': sequence[str]},
        {'descriptors': sequence[ParameterDescriptor]}),
    'list': ('list_parameters',) + srv('ListParameters',
                                       {'prefixes': sequence[str], 'depth': uint64},
                                       {'result': ListParametersResult}),
}

dp = DomainParticipant(0)
reliable = Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.History.KeepLast(10))


def client(op):
    """A request writer and reply reader for OP's service: one rmw client."""
    name, req_t, rep_t = SERVICES[op]
    # ROS 2's DDS names for service SRV of node NODE: rq/NODE/SRVRequest, rr/NODE/SRVReply.
    w = DataWriter(dp, Topic(dp, 'rq%s/%sRequest' % (node, name), req_t), qos=reliable)
    r = DataReader(dp, Topic(dp, 'rr%s/%sReply' % (node, name), rep_t), qos=reliable)
    return w, r


clients = {op: client(op) for op in SERVICES}
next_request_id = 0


def wait_matched(w, r, what, end):
    # The reply topic is volatile: both ends must be matched before the request goes out.
    while (w.get_publication_matched_status().current_count == 0
           or r.get_subscription_matched_status().current_count == 0):
        if time.time() > end:
            sys.exit('%s %s: no server matched in %s s' % (node, what, timeout))
        time.sleep(0.02)


def guid_of(w):
    """rmw's header guid for writer W: its instance handle (`pub->pubiid`), a uint64 (the
    Python binding hands it out as a signed int64)."""
    return w.instance_handle & 0xFFFFFFFFFFFFFFFF


def take_raw(r):
    """Every sample waiting on R, as (the bytes received, the decoded sample)."""
    mask = SampleState.Any | ViewState.Any | InstanceState.Any
    out = []
    for data, info in ddspy_take(r._ref, mask, 100):
        if info.valid_data:
            out.append((bytes(data), r._topic.data_type.deserialize(data)))
    return out


def header_of(wire):
    """guid and seq from a body's first 16 bytes (after the 4-byte encapsulation header)."""
    return struct.unpack('<Qq', wire[4:20])


def send(w, fields, seq):
    """Writes one request; in the cyclone mapping returns the bytes rmw would send."""
    req_t = w.topic.data_type
    if cyclone:
        req = req_t(guid=guid_of(w), seq=seq, **fields)
        wire = req.serialize(use_version_2=False)
        # The layout of Serialization.cpp, checked on what we send before relying on it.
        assert wire[:4] == CDR_LE, wire[:4].hex()
        assert wire[4:20] == struct.pack('<Qq', guid_of(w), seq), wire[:20].hex()
    else:
        req, wire = req_t(**fields), b''
    w.write(req)
    return wire


def call(op, fields, w=None, r=None):
    """One service call as an rmw client makes it; returns (reply, extra output)."""
    global next_request_id
    w, r = (w, r) if w is not None else clients[op]
    end = time.time() + timeout
    wait_matched(w, r, op, end)
    # Matched here does not mean matched there: the server's reply writer may not know our
    # reader yet, and a volatile reply sent before it does is lost. So the request goes out
    # again every RESEND s (all of ours are idempotent) as a new request with a new seq, as
    # a second rmw call would be; an answer to any of them is the answer.
    sent, dropped = {}, 0
    while time.time() < end:
        next_request_id += 1
        sent[next_request_id] = send(w, fields, next_request_id)
        resend = min(end, time.time() + RESEND)
        while time.time() < resend:
            for wire, reply in take_raw(r):
                if cyclone:
                    guid, seq = header_of(wire)
                    # rmw_take_response's srcfilter, then the seq of one of our requests.
                    if guid != guid_of(w) or seq not in sent:
                        dropped += 1
                        continue
                    extra = {'wire': {'request': sent[seq][:20].hex(), 'reply': wire[:20].hex()},
                             'sends': len(sent), 'dropped': dropped}
                else:
                    if len(sent) > 1:
                        # The answer to an earlier copy may still be on its way: let it land
                        # and drop it, so that the next call of this op cannot take it.
                        time.sleep(0.5)
                        take_raw(r)
                    extra = {'sends': len(sent)}
                if len(sent) > 1:
                    sys.stderr.write('%s %s: answered after %d sends\n' % (node, op, len(sent)))
                return reply, extra
            time.sleep(0.01)
    sys.exit('%s %s: no reply in %s s' % (node, op, timeout))


def value(kind, v):
    p = ParameterValue(type=NOT_SET, bool_value=False, integer_value=0, double_value=0.0,
                       string_value='', byte_array_value=[], bool_array_value=[],
                       integer_array_value=[], double_array_value=[], string_array_value=[])
    if kind == 'bool':
        p.type, p.bool_value = BOOL, bool(v)
    elif kind == 'integer':
        p.type, p.integer_value = INTEGER, int(v)
    elif kind == 'double':
        p.type, p.double_value = DOUBLE, float(v)
    elif kind == 'string':
        p.type, p.string_value = STRING, str(v)
    else:
        sys.exit('unknown parameter type ' + kind)
    return p


def plain(p):
    kinds = {NOT_SET: ('not set', None), BOOL: ('bool', p.bool_value),
             INTEGER: ('integer', p.integer_value), DOUBLE: ('double', p.double_value),
             STRING: ('string', p.string_value)}
    kind, v = kinds.get(p.type, ('array', None))
    return {'type': kind, 'value': v}


def result(x):
    return {'successful': x.successful, 'reason': x.reason}


def two_clients(names, seq):
    """Two get_parameters clients of one service, each asking for one name with the same
    seq at the same time: both read both replies on the shared reply topic, and only the
    guid tells them apart (rmw_take_response's srcfilter). Each must keep exactly its own."""
    pair = [client('get'), client('get')]
    end = time.time() + timeout
    for w, r in pair:
        wait_matched(w, r, 'two_clients', end)
    for (w, _), name in zip(pair, names):
        send(w, {'names': [name]}, seq)
    out = []
    for (w, r), name in zip(pair, names):
        own, foreign = [], 0
        # Both replies are due; wait for ours, then a little longer for the other's.
        deadline = None
        while time.time() < end and (deadline is None or time.time() < deadline):
            for wire, reply in take_raw(r):
                guid, rseq = header_of(wire)
                if guid == guid_of(w) and rseq == seq:
                    own.append({'values': [plain(v) for v in reply.values],
                                'reply': wire[:20].hex()})
                    deadline = deadline or time.time() + 1.0
                else:
                    foreign += 1
            if own and foreign:
                break
            time.sleep(0.01)
        out.append({'name': name, 'guid': guid_of(w), 'own': own, 'foreign': foreign})
    return out


for o in ops:
    op = o['op']
    extra = {}
    if op in ('set', 'set_atomically'):
        params = [Parameter(name=n, value=value(k, v)) for n, k, v in o['params']]
        rep, extra = call(op, {'parameters': params})
        out = ({'results': [result(x) for x in rep.results]} if op == 'set'
               else {'result': result(rep.result)})
    elif op == 'get':
        rep, extra = call(op, {'names': o['names']})
        out = {'values': [plain(v) for v in rep.values]}
    elif op == 'types':
        rep, extra = call(op, {'names': o['names']})
        out = {'types': list(rep.types)}
    elif op == 'describe':
        rep, extra = call(op, {'names': o['names']})
        out = {'descriptors': [{'name': d.name, 'type': d.type} for d in rep.descriptors]}
    elif op == 'list':
        rep, extra = call(op, {'prefixes': [], 'depth': 0})
        out = {'names': list(rep.result.names)}
    elif op == 'two_clients' and cyclone:
        out = {'clients': two_clients(o['names'], o['seq'])}
    else:
        sys.exit('unknown op %s in the %s mapping' % (op, mapping))
    out = dict({'op': op}, **out, **extra)
    sys.stdout.write(json.dumps(out) + '\n')
    sys.stdout.flush()
