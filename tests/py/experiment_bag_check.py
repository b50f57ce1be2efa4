"""Independent readers for tests/cli/experiment_record.rs: PyPI rosbags and mcap, not our code.

  experiment_bag_check.py DIR     read the rosbag2 bag of an experiment run in full with
                                  rosbags (our types registered from the bag's own schemas,
                                  as a tool without our sources must), and its MCAP summary
                                  and indexes with mcap; print what it holds as JSON
"""
import json
import sys
from pathlib import Path

# Our own types (radae_nav/msg/*) are registered from the bag's schemas, whichever it holds.
OURS = 'radae_nav/msg/'


def stamp(h):
    return h.stamp.sec * 1_000_000_000 + h.stamp.nanosec


def main():
    path = Path(sys.argv[1])
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore
    store = get_typestore(Stores.ROS2_JAZZY)
    out = {'counts': {}, 'types': {}, 'actions': [], 'commands': [], 'statuses': [],
           'bumps': 0, 'episodes': [], 'images': set(), 'scan_beams': set(),
           'static': [], 'log_time_monotonic': True, 'stamps_match': True, 'contacts': set()}
    with Reader(path) as r:
        for c in r.connections:
            out['types'][c.topic] = c.msgtype
            if c.msgtype.startswith(OURS):
                text = c.msgdef.data.split('=' * 80)[0]
                store.register(get_types_from_msg(text, c.msgtype))
        last = -1
        for conn, t, raw in r.messages():
            msg = store.deserialize_cdr(raw, conn.msgtype)
            topic = conn.topic
            out['counts'][topic] = out['counts'].get(topic, 0) + 1
            if t < last:
                out['log_time_monotonic'] = False
            last = t
            if hasattr(msg, 'header') and stamp(msg.header) != t and topic != '/radae/bump':
                out['stamps_match'] = False
            if topic == '/camera/image_raw':
                assert len(msg.data) == msg.step * msg.height, (msg.step, msg.height)
                out['images'].add((msg.width, msg.height, msg.encoding, msg.header.frame_id))
            elif topic == '/scan':
                out['scan_beams'].add(len(msg.ranges))
            elif topic == '/radae/action':
                out['actions'].append([msg.episode, msg.move, msg.rule,
                                       [None if p != p else float(p) for p in msg.probabilities]])
            elif topic == '/radae/move_command':
                out['commands'].append([msg.episode, msg.move])
            elif topic == '/radae/move_status':
                out['statuses'].append([msg.episode, msg.move, msg.status])
            elif topic == '/radae/bump':
                out['bumps'] += 1
            elif topic == '/radae/episode':
                out['episodes'].append([msg.episode, msg.move, bool(msg.collided)])
            elif topic == '/diagnostics':
                for st in msg.status:
                    values = {kv.key: kv.value for kv in st.values}
                    out['contacts'].add(int(values['contacts']))
            elif topic == '/tf_static':
                out['static'] = [[tf.header.frame_id, tf.child_frame_id,
                                  tf.transform.translation.x] for tf in msg.transforms]
    # The MCAP file itself: summary, chunk indexes and statistics, as Foxglove reads them.
    from mcap.reader import make_reader
    mcap_file = next(path.glob('*.mcap'))
    with open(mcap_file, 'rb') as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        out['mcap'] = {
            'profile': reader.get_header().profile,
            'channels': len(summary.channels),
            'chunk_indexes': len(summary.chunk_indexes),
            'message_count': summary.statistics.message_count,
        }
    out['images'] = sorted(out['images'])
    out['scan_beams'] = sorted(out['scan_beams'])
    out['contacts'] = sorted(out['contacts'])
    print(json.dumps(out))


main()
