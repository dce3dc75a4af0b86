"""
rosbag2 writing, reading and crash recovery with the pure-Python ``rosbags`` library.

No rclpy import: the recorder node, the report and the tests share it.
:mod:`.writer` (:class:`~.writer.BagWriter`), :mod:`.reader` (:func:`~.reader.read_bag`, which
recovers an incomplete bag first), :mod:`.recovery` (:func:`~.recovery.recover_bag`),
:mod:`.storage` (what they share).
"""
