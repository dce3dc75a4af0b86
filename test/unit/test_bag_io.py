"""The bag package: rosbag2 v9 bags that read back; recovery of a writer killed by SIGKILL."""

import os
import signal
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from wmr_adp_control.bag import reader as bag_reader
from wmr_adp_control.bag import recovery as bag_recovery
from wmr_adp_control.bag import storage as bag_storage
from wmr_adp_control.bag import writer as bag_writer

import yaml

F64 = 'std_msgs/msg/Float64MultiArray'
CLOCK = 'rosgraph_msgs/msg/Clock'


def _f64(ts, values, label='t,a'):
    T = ts.types
    return bytes(ts.serialize_cdr(T[F64](
        layout=T['std_msgs/msg/MultiArrayLayout'](
            dim=[T['std_msgs/msg/MultiArrayDimension'](label=label, size=len(values),
                                                       stride=len(values))], data_offset=0),
        data=np.asarray(values, dtype=float)), F64))


def _clock(ts, ns):
    T = ts.types
    return bytes(ts.serialize_cdr(T[CLOCK](clock=T['builtin_interfaces/msg/Time'](
        sec=ns // 10**9, nanosec=ns % 10**9)), CLOCK))


RELIABLE = bag_writer.qos_from_fields(history=3, depth=0, reliability=1, durability=2)
LATCHED = bag_writer.qos_from_fields(history=3, depth=0, reliability=1, durability=1)


@pytest.mark.parametrize('storage', bag_storage.STORAGES)
def test_written_bag_reads_back_with_jazzy_metadata(tmp_path, storage):
    ts = bag_storage.jazzy_typestore()
    path = tmp_path / 'bag'
    with bag_writer.BagWriter(path, storage) as w:
        w.add_topic('/a', F64, [RELIABLE])
        w.add_topic('/clock', CLOCK, [LATCHED, RELIABLE])
        for i in range(250):
            w.write('/clock', i * 10_000_000, _clock(ts, i * 10_000_000))
            w.write('/a', i * 10_000_000, _f64(ts, [i * 0.01, i]))
            if i % 100 == 0:
                w.flush()
    files = sorted(p.name for p in path.iterdir())
    assert files == sorted(['metadata.yaml', 'bag.' + ('db3' if storage == 'sqlite3' else 'mcap')])
    info = yaml.safe_load((path / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['version'] == 9
    assert info['storage_identifier'] == storage
    assert info['message_count'] == 500
    assert info['duration']['nanoseconds'] == 249 * 10_000_000
    topics = {t['topic_metadata']['name']: t for t in info['topics_with_message_count']}
    assert topics['/a']['message_count'] == 250
    meta = topics['/clock']['topic_metadata']
    assert meta['type'] == CLOCK
    assert meta['serialization_format'] == 'cdr'
    assert meta['type_description_hash'] == ts.hash_rihs01(CLOCK)
    assert meta['type_description_hash'].startswith('RIHS01_')
    # Jazzy (v9) writes the QoS list as YAML with lower-case policy names.
    assert ([q['durability'] for q in meta['offered_qos_profiles']]
            == ['transient_local', 'volatile'])
    assert meta['offered_qos_profiles'][0]['deadline'] == {'sec': 9223372036,
                                                           'nsec': 854775807}

    bag = bag_reader.read_bag(path)
    assert not bag.recovered
    assert bag.topics == {'/a': F64, '/clock': CLOCK}
    assert bag.counts == {'/a': 250, '/clock': 250}
    stamps = [t for t, _m in bag.messages['/a']]
    assert stamps == sorted(stamps)
    assert [m.data[1] for _t, m in bag.messages['/a']] == list(range(250))
    assert bag.messages['/clock'][7][1].clock.nanosec == 70_000_000
    assert bag.find('a') == '/a' and bag.find('clock') == '/clock' and bag.find('b') is None


def test_bag_find_matches_namespaced_suffixes():
    bag = bag_reader.Bag(path=None, topics={'/r1/odom': 'x', '/r1/controller/tracking_error': 'y',
                                            '/myodom': 'z'})
    assert bag.find('odom') == '/r1/odom'
    assert bag.find('controller/tracking_error') == '/r1/controller/tracking_error'
    assert bag.find('tracking_error') == '/r1/controller/tracking_error'
    assert bag.find('error') is None


def test_type_hash_mismatch_is_refused(tmp_path):
    with bag_writer.BagWriter(tmp_path / 'bag') as w:
        with pytest.raises(ValueError, match='type hash'):
            w.add_topic('/a', F64, rihs01='RIHS01_' + '0' * 64)
        with pytest.raises(ValueError, match='already added'):
            w.add_topic('/b', F64)
            w.add_topic('/b', F64)


def test_writer_refuses_existing_directory_and_unknown_storage(tmp_path):
    with pytest.raises(ValueError, match='storage'):
        bag_writer.BagWriter(tmp_path / 'x', 'rosbag1')
    (tmp_path / 'exists').mkdir()
    with pytest.raises(Exception, match='exists'):
        bag_writer.BagWriter(tmp_path / 'exists')


CHILD = textwrap.dedent("""
    import os, signal, sys, time
    sys.path.insert(0, {root!r})
    import numpy as np
    from wmr_adp_control.bag import reader as bag_reader
    from wmr_adp_control.bag import recovery as bag_recovery
    from wmr_adp_control.bag import storage as bag_storage
    from wmr_adp_control.bag import writer as bag_writer
    sys.path.insert(0, {here!r})
    from test_bag_io import _f64, RELIABLE
    ts = bag_storage.jazzy_typestore()
    w = bag_writer.BagWriter({path!r}, {storage!r})
    w.add_topic('/a', 'std_msgs/msg/Float64MultiArray', [RELIABLE])
    for i in range(3000):
        w.write('/a', i * 10_000_000, _f64(ts, [i * 0.01, i]))
        if i == 1999:
            w.flush()
    # 1000 messages written after the last flush; killed before the next one.
    print('READY', flush=True)
    time.sleep(60)
""")


@pytest.mark.parametrize('storage', bag_storage.STORAGES)
def test_sigkill_leaves_a_bag_recovered_up_to_the_last_flush(tmp_path, storage, source_root):
    path = tmp_path / 'bag'
    code = CHILD.format(root=str(source_root), here=os.path.dirname(__file__), path=str(path),
                        storage=storage)
    proc = subprocess.Popen([sys.executable, '-c', code], stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == 'READY'
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
    assert not bag_storage.bag_is_complete(path)
    with pytest.raises(FileNotFoundError, match='metadata.yaml'):
        bag_reader.read_bag(path, recover=False)

    bag = bag_reader.read_bag(path)
    assert bag.recovered
    assert bag.counts == {'/a': 2000}
    assert [m.data[1] for _t, m in bag.messages['/a']] == list(range(2000))
    # Complete again: metadata.yaml rebuilt, storage self-contained (no -wal/-shm left).
    assert bag_storage.bag_is_complete(path)
    leftovers = [p.name for p in path.iterdir() if p.name.endswith(('-wal', '-shm'))]
    assert leftovers == []
    info = yaml.safe_load((path / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['version'] == 9 and info['message_count'] == 2000
    assert info['topics_with_message_count'][0]['topic_metadata']['type_description_hash'] == \
        bag_storage.jazzy_typestore().hash_rihs01(F64)
    again = bag_reader.read_bag(path)
    assert not again.recovered and again.counts == {'/a': 2000}
    # recover_bag on a complete bag changes nothing.
    before = (path / 'metadata.yaml').read_text()
    assert bag_recovery.recover_bag(path)['message_count'] == 2000
    assert (path / 'metadata.yaml').read_text() == before


def test_recover_mcap_cut_mid_chunk(tmp_path):
    """
    Recovery drops a chunk torn by the kill (partial write) and keeps the complete ones.

    The messages come back in time order even if they were written out of order.
    """
    ts = bag_storage.jazzy_typestore()
    path = tmp_path / 'bag'
    w = bag_writer.BagWriter(path, 'mcap')
    w.add_topic('/a', F64, [RELIABLE])
    for i in range(100):
        w.write('/a', 49 - i if i < 50 else i, _f64(ts, [49 - i if i < 50 else i, i]))
    w.flush()
    f = path / 'bag.mcap'
    first = f.stat().st_size
    for i in range(100, 150):
        w.write('/a', i, _f64(ts, [i, i]))
    w.flush()
    w._writer.storage.bio.close()  # the process "dies" here: no summary, no footer
    with open(f, 'r+b') as fh:
        fh.truncate(first + 500)     # ... and the second chunk was only partly written
    bag = bag_reader.read_bag(path)
    assert bag.recovered
    assert [m.data[0] for _t, m in bag.messages['/a']] == list(range(100))
    assert [t for t, _m in bag.messages['/a']] == list(range(100))
    assert sorted(p.name for p in path.iterdir()) == ['bag.mcap', 'metadata.yaml']
    info = yaml.safe_load((path / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['version'] == 9 and info['message_count'] == 100
    assert info['topics_with_message_count'][0]['topic_metadata']['offered_qos_profiles'][0][
        'reliability'] == 'reliable'
