"""Independent readers for tests/cli/bag_record.rs: PyPI rosbags and mcap, not our code.

  bag_check.py rosbags DIR N      read the rosbag2 directory with rosbags; check N messages of
                                  each topic with the values bag_peer.py sent
  bag_check.py ros1 FILE N        the same on a ROS 1 bag (rosbags-convert output)
  bag_check.py truncated FILE     read an MCAP cut short with mcap's stream reader: print the
                                  NavAction episodes it holds, as JSON
"""
import json
import sys
from pathlib import Path


def check(reader, typestore, n, ros1):
    seen = {'/radae/action': [], '/camera/image_raw': [], '/chatter': []}
    for conn, _t, raw in reader.messages():
        if ros1:
            msg = typestore.deserialize_ros1(raw, conn.msgtype)
        else:
            msg = typestore.deserialize_cdr(raw, conn.msgtype)
        seen[conn.topic].append(msg)
    acts, imgs = seen['/radae/action'], seen['/camera/image_raw']
    assert len(acts) == n and len(imgs) == n, (len(acts), len(imgs))
    for i, a in enumerate(acts):
        assert a.episode == i and a.move == i % 3 and a.rule == 1, a
        assert a.header.frame_id == 'base_link' and a.header.stamp.sec == i
        assert abs(a.probabilities[0] - i / 100) < 1e-6 and abs(a.probabilities[2] - (1 - i / 100)) < 1e-6
    for i, m in enumerate(imgs):
        assert (m.width, m.height, m.encoding, m.step) == (32, 24, 'rgb8', 96), m
        assert bytes(m.data) == bytes((i + k) % 256 for k in range(32 * 24 * 3)), i
    chatter = [m.data for m in seen['/chatter']]
    assert chatter in ([f'hello {i}' for i in range(n)], []), chatter
    types = sorted({c.msgtype for c in reader.connections})
    print(json.dumps({'actions': len(acts), 'images': len(imgs), 'chatter': len(chatter), 'types': types}))


def main():
    mode, path = sys.argv[1], Path(sys.argv[2])
    if mode == 'rosbags':
        from rosbags.rosbag2 import Reader
        from rosbags.typesys import Stores, get_types_from_msg, get_typestore
        store = get_typestore(Stores.ROS2_JAZZY)
        with Reader(path) as r:
            # Our own type comes from the bag's schema, as a tool without our sources must.
            for c in r.connections:
                if c.msgtype == 'radae_nav/msg/NavAction':
                    text = c.msgdef.data.split('=' * 80)[0]
                    store.register(get_types_from_msg(text, c.msgtype))
            check(r, store, int(sys.argv[3]), False)
    elif mode == 'ros1':
        from rosbags.rosbag1 import Reader
        from rosbags.typesys import Stores, get_types_from_msg, get_typestore
        store = get_typestore(Stores.ROS1_NOETIC)
        with Reader(path) as r:
            for c in r.connections:
                if c.msgtype == 'radae_nav/msg/NavAction':
                    text = c.msgdef.data.split('=' * 80)[0]
                    store.register(get_types_from_msg(text, c.msgtype))
            check(r, store, int(sys.argv[3]), True)
    elif mode == 'truncated':
        from mcap.stream_reader import StreamReader
        from mcap.records import Channel, Message
        from mcap_ros2.decoder import DecoderFactory
        episodes, channels, error = [], {}, None
        decoder = DecoderFactory()
        schemas = {}
        with open(path, 'rb') as f:
            try:
                for rec in StreamReader(f, skip_magic=False).records:
                    if type(rec).__name__ == 'Schema':
                        schemas[rec.id] = rec
                    elif isinstance(rec, Channel):
                        channels[rec.id] = rec
                    elif isinstance(rec, Message):
                        ch = channels[rec.channel_id]
                        if ch.topic == '/radae/action':
                            dec = decoder.decoder_for('cdr', schemas[ch.schema_id])
                            episodes.append(dec(rec.data).episode)
            except Exception as e:  # the cut: everything before it was read
                error = f'{type(e).__name__}: {e}'
        print(json.dumps({'episodes': episodes, 'error': error}))
    else:
        raise SystemExit(f'unknown mode {mode}')


main()
