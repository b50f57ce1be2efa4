"""What `ros2 node list` and `ros2 param` learn of a node, on PyPI cyclonedds: the
ros_discovery_info topic (rmw_dds_common/msg/ParticipantEntitiesInfo, which every rmw
publishes: reliable, transient local) and DDS's own endpoint discovery, for
tests/ros2/params_rmw.rs. Run it inside the test's network namespace only.

argv: NODE_NAME (e.g. radae_node), timeout seconds.
Waits until a ParticipantEntitiesInfo names NODE_NAME and every rq/ and rr/ endpoint of its
participant has been discovered, then prints one JSON line:
{"gid": participant gid hex, "node": {"namespace", "name", "readers": [gid hex],
"writers": [gid hex]}, "endpoints": {"readers": {topic: guid hex}, "writers": {...}}}, the
endpoints being those DDS discovery reports for that participant. Exits 1 on timeout."""
import json
import os
import sys
import time

from cyclonedds.builtin import (BuiltinDataReader, BuiltinTopicDcpsPublication,
                                BuiltinTopicDcpsSubscription)
from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from ros2_types import ParticipantEntitiesInfo  # noqa: E402

name, timeout = sys.argv[1], float(sys.argv[2])
dp = DomainParticipant(0)
qos = Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.History.KeepLast(1),
          Policy.Durability.TransientLocal)
info = DataReader(dp, Topic(dp, 'ros_discovery_info', ParticipantEntitiesInfo), qos=qos)
pubs = BuiltinDataReader(dp, BuiltinTopicDcpsPublication)
subs = BuiltinDataReader(dp, BuiltinTopicDcpsSubscription)

state = None
latest = {}   # participant gid hex -> latest ParticipantEntitiesInfo
readers, writers = {}, {}   # participant key hex -> {topic: endpoint key hex}
end = time.time() + timeout
while time.time() < end:
    for s in info.take(N=100):
        latest[bytes(s.gid.data).hex()] = s
    for s in subs.take(N=500):
        readers.setdefault(s.participant_key.bytes.hex(), {})[s.topic_name] = s.key.bytes.hex()
    for s in pubs.take(N=500):
        writers.setdefault(s.participant_key.bytes.hex(), {})[s.topic_name] = s.key.bytes.hex()
    for gid, pei in latest.items():
        for n in pei.node_entities_info_seq:
            if n.node_name != name:
                continue
            rd = {t: k for t, k in readers.get(gid, {}).items() if t.startswith('rq/')}
            wr = {t: k for t, k in writers.get(gid, {}).items() if t.startswith('rr/')}
            state = {
                'gid': gid,
                'node': {'namespace': n.node_namespace, 'name': n.node_name,
                         'readers': [bytes(g.data).hex() for g in n.reader_gid_seq],
                         'writers': [bytes(g.data).hex() for g in n.writer_gid_seq]},
                'endpoints': {'readers': rd, 'writers': wr}}
            # Done once the node's six parameter services (a request reader and a reply
            # writer each) are discovered and the latest info names all of them; entities
            # come one by one, each followed by a new ros_discovery_info.
            if (len(rd) >= 6 and len(wr) >= 6
                    and set(rd.values()) <= set(state['node']['readers'])
                    and set(wr.values()) <= set(state['node']['writers'])):
                print(json.dumps(state))
                sys.exit(0)
    time.sleep(0.05)
sys.exit('no ros_discovery_info naming %s with its services in %s s; nodes seen: %s; last '
         'state: %s' % (name, timeout, [[n.node_name for n in p.node_entities_info_seq]
                                        for p in latest.values()], json.dumps(state)))
